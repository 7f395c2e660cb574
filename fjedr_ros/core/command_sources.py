"""Which nodes may drive the actuator: `command_sources`, judged per command at its arrival.

rclpy 7.1's MessageInfo carries no publisher GID, so a received command cannot be attributed to
its sender; the graph can say who publishes on a command topic (node name and endpoint GID), the
reader's DDS status how many writers it ever matched, and the MessageInfo when the command was
received. `TopicJudge` puts these together: the allowed nodes' writers are pinned by GID when the
run starts; while any other writer is on a command topic (a second node under an allowed name,
another node, one not yet named), and for a quarantine after it leaves, no command received on
that topic is applied (the actuator holds 0 V), so that a stranger's command is never applied
whoever sent a given message. Then the pinned writers drive again. No names: any node drives, and
the node says so at start.
"""

import re
from dataclasses import dataclass
from typing import Dict, Optional, Sequence, Tuple

from .errors import ParameterError

__all__ = [
    'full_node_name',
    'CommandSources',
    'Matched',
    'TopicJudge',
    'UNKNOWN_NODE',
    'Writer',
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

    def describe(self) -> str:
        if not self.enforced:
            return (
                'command_sources is not set: any node publishing on the command topics drives '
                'the actuator'
            )
        return (
            f'only {", ".join(self.allowed)} drive the actuator (the writer under each name when '
            'the run starts, by its GID): while any other writer is on a command topic, and for '
            'command_timeout after it left, no command received on that topic is applied (0 V)'
        )


UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'  # how rmw names the node of an endpoint it has not placed yet


@dataclass(frozen=True)
class Writer:
    """One writer on a command topic, as the graph lists it: its node's full name (rmw names a
    node it has not yet heard of _NODE_NAME_UNKNOWN_) and its endpoint GID."""

    node: str
    gid: Tuple[int, ...]


@dataclass(frozen=True)
class Matched:
    """The command reader's matched writers, from DDS: how many ever matched, and now."""

    total: int
    current: int


class TopicJudge:
    """Whether a command received on one topic may drive: judged at its arrival, by endpoint.

    A node's name is not an identity (any process may take it), so the writer that drives is the
    endpoint (GID) found under an allowed name when the run starts (`pin`), or, for a name not yet
    there then, the first one seen alone under it. Any other writer is a stranger: a second writer
    under an allowed name, any writer under another name or none yet. A writer can also match,
    publish and leave between two looks at the graph; the reader's cumulative matched count
    (DDS's, read as the command is taken) still shows it, so a rise in it that no newly pinned
    writer explains counts as a stranger that came and went.

    From the moment a stranger is seen until `quarantine_ns` after none is left, no command is
    applied: one received while a stranger was on the topic may be its own, and commands queued
    before the stranger left arrive after it. A command is judged by its received time against
    that span (`admits`), not by when its callback runs.
    """

    def __init__(self, sources: CommandSources, quarantine_ns: int, accounted: int = 0) -> None:
        self.sources = sources
        self.quarantine_ns = int(quarantine_ns)
        self.pinned: Dict[str, Tuple[int, ...]] = {}
        self.cause = ''  # why commands are not applied, '' when they are
        self.clear_after: Optional[int] = None  # received times up to this are refused; None: none
        self._stranger_here = False
        # the matched total the judge has explained: a reader that outlives a run starts a judge
        # of the next with the writers that matched and left before it
        self._accounted = accounted
        self._unnamed_seen: set = set()  # GIDs listed before the graph named their node
        self._other_seen = False  # any other stranger before the start

    def pin(self, writers: Sequence[Writer], matched: Matched) -> None:
        """The run starts: the writer alone under each allowed name is the one that drives.

        Before the start the judge may have taken a writer for a stranger because the graph
        listed it before it named its node; if each such writer is now pinned, and no other
        stranger was seen, it was this run's own, and the run starts with nothing held (a UR5e
        run's plant held 0 V for the quarantine after its start for that)."""
        self._pin_alone(writers)
        self._accounted = matched.total
        own = set(self.pinned.values())
        now_strangers = [w for w in writers if self.pinned.get(w.node) != w.gid]
        pinned_here = sum(self.pinned.get(w.node) == w.gid for w in writers)
        if (
            self._unnamed_seen
            and self._unnamed_seen <= own
            and not self._other_seen
            and not now_strangers
            and matched.current <= pinned_here
        ):
            self._stranger_here, self.clear_after, self.cause = False, None, ''

    def observe(self, now_ns: int, writers: Sequence[Writer], matched: Matched) -> None:
        """Look at the topic's writers now (the graph's list and the reader's matched counts)."""
        newly_pinned = self._pin_alone(writers)
        rise = matched.total - self._accounted
        joined_unseen = rise > newly_pinned
        self._accounted = matched.total
        strangers = [w for w in writers if self.pinned.get(w.node) != w.gid]
        pinned_here = sum(self.pinned.get(w.node) == w.gid for w in writers)
        unlisted = matched.current > pinned_here + len(strangers)
        here = bool(strangers) or unlisted
        unnamed = [w for w in strangers if UNKNOWN_NODE in w.node]
        self._unnamed_seen.update(w.gid for w in unnamed)
        # anything but a listed unnamed writer (whose GID the start may then pin) stays a stranger
        self._other_seen |= (
            len(unnamed) < len(strangers) or unlisted or rise > newly_pinned + len(unnamed)
        )
        if here or joined_unseen:
            self.cause = self._describe(writers, strangers)
        if here:
            self._stranger_here = True
            self.clear_after = None
        elif self._stranger_here or joined_unseen:
            # none is left, as far as this node can tell: the quarantine runs from now
            self._stranger_here = False
            self.clear_after = now_ns + self.quarantine_ns

    def admits(self, received_ns: int) -> bool:
        """A command received at `received_ns` (the clock `observe` is given) may drive."""
        if self._stranger_here:
            return False
        return self.clear_after is None or received_ns > self.clear_after

    def holding(self, now_ns: int) -> bool:
        """Commands are not applied now: a stranger is on the topic or its quarantine runs."""
        return self._stranger_here or (self.clear_after is not None and now_ns <= self.clear_after)

    def _pin_alone(self, writers: Sequence[Writer]) -> int:
        by_name: Dict[str, set] = {}
        for w in writers:
            by_name.setdefault(w.node, set()).add(w.gid)
        pinned = 0
        for name in self.sources.allowed:
            gids = by_name.get(name, set())
            if name not in self.pinned and len(gids) == 1:
                self.pinned[name] = next(iter(gids))
                pinned += 1
        return pinned

    def _describe(self, writers: Sequence[Writer], strangers: Sequence[Writer]) -> str:
        parts = []
        for name in sorted({w.node for w in strangers}):
            if UNKNOWN_NODE in name:
                parts.append(NOT_YET_NAMED)
            elif name in self.sources.allowed:
                count = sum(w.node == name for w in writers)
                parts.append(f'{_COUNT.get(count, str(count))} nodes named {name}')
            else:
                parts.append(name)
        return ', '.join(parts) or UNNAMED_WRITER


_COUNT = {2: 'two', 3: 'three', 4: 'four'}
UNNAMED_WRITER = 'a writer the graph did not name (it matched, and may have left)'
NOT_YET_NAMED = 'a writer whose node the graph had not named yet'
