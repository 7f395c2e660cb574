"""Which of a bag's messages its run's own nodes sent: the recorder's judgement, kept in the bag.

rclpy's MessageInfo names no sender, so the recorder judges as the plant judges its commands
(core/command_sources.TopicJudge): on each topic a report reads, the writer of the node that owns
it (the plant's samples, the trajectory's reference, the metrics node's indexes, a controller's
state) is pinned by GID when it appears; a message received while another writer was on the topic
(a stranger, a second node under the owner's name, one that matched and left unseen), or within
a quarantine after it left, is recorded but not trusted. The bag's metadata then holds, per topic,
those messages' spans of bag time and what was there (`fjedr.untrusted`), which fjedr-report
leaves out and says so. No ROS here: the recorder node wires it, the report reads it.
"""

import json
from typing import Any, Dict, List, Optional, Sequence, Tuple

from ..core.command_sources import UNKNOWN_NODE, CommandSources, Matched, TopicJudge, Writer
from .topics import ACTUATOR, GROUND_TRUTH, INDEXES, JOINT_STATES, REFERENCE, START

__all__ = [
    'UNTRUSTED_KEY',
    'QUARANTINE_NS',
    'owners',
    'TopicProvenance',
    'untrusted_spans',
    'recorded_window',
    'left_out_line',
    'WINDOW_KEY',
]

UNTRUSTED_KEY = 'fjedr.untrusted'  # the bag's custom_data entry
WINDOW_KEY = 'fjedr.window'  # the metrics' window the run was planned with, [start, end] in s
QUARANTINE_NS = 1_000_000_000  # after a stranger left: queued messages may still be its own
_PLANTS = ('/plant_simulator', '/hardware_bridge')
_OWNERS = {
    JOINT_STATES: _PLANTS,
    GROUND_TRUTH: _PLANTS,
    ACTUATOR: _PLANTS,
    REFERENCE: ('/trajectory_generator',),
    INDEXES: ('/metrics',),
    START: ('/fjedr_launcher', '/fjedr_launcher_control'),
}


def owners(topic: str) -> Optional[Tuple[str, ...]]:
    """The nodes whose messages on `topic` a report trusts (None: a topic it does not read)."""
    if topic in _OWNERS:
        return _OWNERS[topic]
    if topic.endswith('_controller/state') and topic.count('/') == 2:
        return (topic[: -len('/state')],)
    return None


class TopicProvenance:
    """One recorded topic's judge, and the spans (receive times, ns) of messages not trusted."""

    def __init__(self, topic: str, allowed: Sequence[str], left_before: int = 0) -> None:
        """`left_before`: writers the reader matched before this judgement began and that have
        left (a launcher's reader outlives its runs), so not strangers of this one."""
        self.topic = topic
        self.judge = TopicJudge(CommandSources(allowed), QUARANTINE_NS, left_before)
        self.spans: List[List[int]] = []
        self.causes: List[str] = []
        self.untrusted = 0
        self._matched: Optional[Matched] = None
        self._pinned = False

    def observe(self, now_ns: int, writers: Sequence[Writer], matched: Matched) -> None:
        """Look at the topic's writers (the graph's list, the reader's matched counts). The first
        time all are named, the owner's is pinned; a writer the graph listed before naming its
        node, and that is the owner's, was no stranger: what it sent is trusted after all."""
        self.judge.observe(now_ns, writers, matched)
        self._matched = matched
        if not self._pinned and writers and not any(UNKNOWN_NODE in w.node for w in writers):
            self._pinned = True
            self.judge.pin(writers, matched)
            if not self.judge.cause:
                self.spans, self.causes, self.untrusted = [], [], 0

    def needs_a_look(self, matched: Matched) -> bool:
        """Whether the writers must be looked at again before this message is judged: a writer
        matched or left since the last look (a stranger matches before its first message)."""
        return matched != self._matched

    def message(self, received_ns: int, logged_ns: int) -> bool:
        """Whether the message received at `received_ns` is trusted; an untrusted one extends the
        current span of bag times (`logged_ns`, its time in the bag) or opens one, and its cause is
        kept."""
        if self.judge.admits(received_ns):
            return True
        self.untrusted += 1
        cause = self.judge.cause or 'a writer other than its own node'
        if cause not in self.causes:
            self.causes.append(cause)
        if self.spans and logged_ns - self.spans[-1][1] <= QUARANTINE_NS:
            self.spans[-1][1] = logged_ns
        else:
            self.spans.append([logged_ns, logged_ns])
        return False

    def record(self) -> Dict[str, Any]:
        return {'messages': self.untrusted, 'causes': self.causes, 'spans': self.spans}

    def left_out(self) -> List[str]:
        """The line that says what was not trusted ([] when all was)."""
        return [left_out_line(self.topic, self.untrusted, self.causes)] if self.untrusted else []


def left_out_line(topic: str, count: int, causes: Sequence[str]) -> str:
    """How a report and the launcher say that `count` messages on `topic` were left out."""
    return (
        f'{count} message(s) on {topic} left out: they came while {" or ".join(causes)} was on '
        "it, not only the run's own node"
    )


def untrusted_spans(custom_data: Optional[Dict[str, str]]) -> Dict[str, Dict[str, Any]]:
    """{topic: {'messages', 'causes', 'spans'}} from a bag's custom_data ({} when none was not
    trusted, or the bag predates the judgement)."""
    if not custom_data or UNTRUSTED_KEY not in custom_data:
        return {}
    return dict(json.loads(custom_data[UNTRUSTED_KEY]))


def recorded_window(custom_data: Optional[Dict[str, str]]) -> Optional[Tuple[float, float]]:
    """The index window the run was planned with, as its recorder kept it (None: not kept)."""
    if not custom_data or WINDOW_KEY not in custom_data:
        return None
    start, end = json.loads(custom_data[WINDOW_KEY])
    return float(start), float(end)
