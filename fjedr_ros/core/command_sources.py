"""Which nodes may drive the actuator: `command_sources`, judged against the graph.

rclpy 7.1's MessageInfo carries no publisher GID, so a received command cannot be attributed to
its sender; the graph can say who publishes on a command topic. The rule is therefore about the
topic, not the message: while any publisher other than the named nodes is on a command topic,
no command from that topic is applied (the actuator holds 0 V), so that a stranger's command is
never applied whoever sent a given message; when the stranger leaves, the named nodes drive
again. A publisher whose node the graph does not know yet (rmw names it _NODE_NAME_UNKNOWN_
until the node's discovery information arrives) is a stranger too. No names: any node drives,
and the node says so at start.
"""

import re
from typing import Iterable, Sequence, Tuple

from .errors import ParameterError

__all__ = [
    'full_node_name',
    'CommandSources',
]

_NODE_NAME = re.compile(r'^(/[A-Za-z_][A-Za-z0-9_]*)+$')


def full_node_name(text: str, field: str = 'command_sources') -> str:
    """'/ns/name' from 'ns/name' or '/ns/name'; ParameterError naming the field otherwise."""
    name = '/' + str(text).strip().lstrip('/')
    if not _NODE_NAME.match(name):
        raise ParameterError(
            field, f'{text!r} is not a node name (such as /fat_controller or /lab/fat_controller)'
        )
    return name


class CommandSources:
    def __init__(self, allowed: Sequence[str] = ()) -> None:
        self.allowed = tuple(sorted({full_node_name(a) for a in allowed}))

    @property
    def enforced(self) -> bool:
        return bool(self.allowed)

    def strangers(self, publishers: Iterable[str]) -> Tuple[str, ...]:
        """The publishers (full node names) that may not drive; () when any may."""
        if not self.enforced:
            return ()
        return tuple(sorted({p for p in publishers if p not in self.allowed}))

    def describe(self) -> str:
        if not self.enforced:
            return (
                'command_sources is not set: any node publishing on the command topics drives '
                'the actuator'
            )
        return (
            f'only {", ".join(self.allowed)} drive the actuator: while any other node publishes '
            'on a command topic, it holds 0 V'
        )
