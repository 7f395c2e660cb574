"""Who drives an actuator node, and with what: its command topics' writers judged against
command_sources (core/command_sources.py) when each command arrives, strangers said when they come
and go; and in real time, each command's way here judged against the usual (core/arrival.py)."""

import time
from typing import TYPE_CHECKING, Any, Iterable, Mapping

from ..core.arrival import samples_on_its_way
from ..core.command_sources import TopicJudge

if TYPE_CHECKING:
    from .actuator_node import ActuatorNode

# a refusal's cause, as a 0 V hold that follows names it (CommandGate.refusals_since_valid)
FROM_STRANGERS = 'from_strangers'
LATE_ON_ITS_WAY = 'late_on_its_way'

__all__ = [
    'pinned',
    'judge_now',
    'from_strangers',
    'late_on_its_way',
    'follow',
    'recheck_strangers',
]


def pinned(node: 'ActuatorNode') -> str:
    """The writers pinned as command sources, by name and GID."""
    pins = {name: gid for judge in node.judges.values() for name, gid in judge.pinned.items()}
    return (
        ', '.join(f'{name} ({bytes(gid[:12]).hex()})' for name, gid in sorted(pins.items()))
        or 'none yet'
    )


def judge_now(node: 'ActuatorNode', topic: str) -> TopicJudge:
    """Look at the topic's writers now; its judge then says what a command received when may
    do (the system clock: MessageInfo's received_timestamp is on it)."""
    judge = node.judges[topic]
    judge.observe(time.time_ns(), node._writers(topic), node._matched(topic))
    return judge


def from_strangers(
    node: 'ActuatorNode', topic: str, joints: Iterable[int], info: Mapping[str, Any]
) -> bool:
    """True if this command is not applied: a stranger was on its topic when it was received,
    or its quarantine had not ended (core/command_sources.TopicJudge). Then the actuator holds
    0 V, and in lock-step the sample still counts as answered, so that the run goes on at
    0 V rather than stall."""
    if not node.sources.enforced:
        return False
    judge = judge_now(node, topic)
    follow(node, topic, judge)
    if judge.admits(info['received_timestamp']):
        return False
    node.foreign_commands += 1
    node.gate.refuse(FROM_STRANGERS)
    node.count_received(joints)
    return True


def late_on_its_way(node: 'ActuatorNode', topic: str, info: Mapping[str, Any]) -> bool:
    """True if this command is not applied: in real time, beyond the topic's usual delay (its
    writer's source timestamp against this node's clock as its callback runs, so that a wait in
    this node's own queue counts) it was on its way while this node published more than
    command_timeout of samples (core/arrival.samples_on_its_way): it answers a sample the plant
    has left, and applied it would act on a state that is gone. The sample it was taken for is
    then late, as if it had not come: counted, and the run marked."""
    way = node.command_ways[topic]
    if not way.active:
        return False
    now = time.time_ns()
    late_ns = way.arrived(info['source_timestamp'], now).late_ns
    passed = samples_on_its_way(node.published_ns, now, late_ns)
    if passed <= round(node.gate.timeout / node.h):
        return False
    node.late_commands += 1
    node.gate.refuse(LATE_ON_ITS_WAY)
    node.warn(
        ('late on its way', topic),
        f'a command on {topic} was on its way {late_ns * 1e-6:.1f} ms longer than usual, while '
        f'{passed} samples went out (more than command_timeout, {node.gate.timeout:g} s): it '
        f'answers a sample long gone and is not applied ({node.late_commands} so far)',
    )
    return True


def follow(node: 'ActuatorNode', topic: str, judge: TopicJudge) -> None:
    """Say when a topic's commands stop being applied, and when they drive again."""
    holding = judge.holding(time.time_ns())
    if holding and node.foreign.get(topic) != judge.cause:
        node.get_logger().error(
            f'{judge.cause} publish on {topic}, where only {", ".join(node.sources.allowed)} '
            f'(pinned: {pinned(node)}) may: no command received on it is applied while '
            f'they do, nor for {judge.quarantine_ns * 1e-9:g} s after; holding 0 V'
        )
        node.foreign[topic] = judge.cause
    elif not holding and topic in node.foreign:
        del node.foreign[topic]
        node.get_logger().info(f'no stranger on {topic} any more: its commands drive again')


def recheck_strangers(node: 'ActuatorNode') -> None:
    """Strangers seen between commands, and topics whose quarantine has ended."""
    if node.sources.enforced:
        for topic in node.judges:
            follow(node, topic, judge_now(node, topic))
