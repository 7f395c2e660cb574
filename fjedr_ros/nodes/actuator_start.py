"""When an actuator node (the plant simulator, the hardware bridge) may start: every reader of its
samples matched, its command writers matched and named, and the nodes it waits for ready."""

import functools
import time
from typing import TYPE_CHECKING, List, Tuple

from ..core.command_sources import UNKNOWN_NODE
from ..recording.topics import READY

if TYPE_CHECKING:
    from .actuator_node import ActuatorNode

__all__ = ['START_MATCH_WAIT', 'start_when_matched', 'unmatched_readers']

START_MATCH_WAIT = 5.0  # s a start waits for this node's writers to match the graph's readers


def unmatched_readers(node: 'ActuatorNode') -> List[Tuple[str, object, object]]:
    """Topics where the graph lists more readers than this node's writer has matched yet (or
    the launcher's start_readers says there are more; or, for its command readers, more
    writers), as (topic, matched, in the graph); and the start_after nodes not yet ready.
    Discovery is not symmetric: another machine's reader is in this node's graph some time
    before this writer sends to it (seen across two hosts: a metrics node that never got a
    sample of a 3 s lock-step run), and a volatile reader gets nothing sent before."""
    counts = [
        (
            pub.topic_name,
            pub.get_subscription_count(),
            max(
                node.count_subscribers(pub.topic_name),
                node.start_readers.get(pub.topic_name, 0),
            ),
        )
        for pub in node.data_publishers()
    ]
    # and the command readers: every writer the graph lists matched, and one of the
    # command_sources among them (the launcher starts the plant when its graph is complete,
    # but that is the launcher's view of the graph, not this node's)
    counts += [
        (topic, sub.get_publisher_count(), node.count_publishers(topic))
        for topic, sub in node.command_subs.items()
    ]
    unmatched: List[Tuple[str, object, object]] = [c for c in counts if c[1] < c[2]]
    # and every command writer named: the writers are pinned by name at the start, and one
    # whose node the graph does not name yet (rmw's _NODE_NAME_UNKNOWN_, or matched but not
    # listed) would be a stranger at once (seen: a UR5e run's controller held 0 V for 0.06 s,
    # its seven command topics' names not all heard when the plant started)
    if node.sources.enforced:
        for topic in node.command_subs:
            writers = node._writers(topic)
            unnamed = sum(UNKNOWN_NODE in w.node for w in writers)
            unlisted = max(0, node._matched(topic).current - len(writers))
            if unnamed or unlisted:
                unmatched.append((topic, 'writers not yet named', unnamed + unlisted))
    # and the readers' side of their matches, which only their nodes see
    waiting = sorted(node.start_after - node.ready_nodes)
    if waiting:
        unmatched.append((READY, 'not yet from', ', '.join(waiting)))
    if node.sources.enforced and not any(
        set(node.sources.allowed) & node._publisher_names(t) for t in node.command_subs
    ):
        unmatched.append(('command topics', 'none of', ', '.join(node.sources.allowed)))
    return unmatched


def start_when_matched(node: 'ActuatorNode') -> None:
    """/fjedr/start: start once every reader the graph lists is matched by this node's writers
    (checked every 10 ms), or after START_MATCH_WAIT s anyway, saying which were not."""
    if node.started or node._start_check is not None:
        return
    node._start_asked_ns = time.monotonic_ns()
    node._start_check = node.create_timer(0.01, functools.partial(_check_start, node))


def _check_start(node: 'ActuatorNode') -> None:
    unmatched = unmatched_readers(node)
    waited = (time.monotonic_ns() - node._start_asked_ns) * 1e-9
    if unmatched and waited < START_MATCH_WAIT:
        return
    if node._start_check is not None:
        node.destroy_timer(node._start_check)
    if unmatched:
        node.get_logger().warning(
            f'starting after {waited:.1f} s with readers not yet matched (topic, matched, in '
            f'the graph): {unmatched}; they may miss the first samples'
        )
    node.start()
