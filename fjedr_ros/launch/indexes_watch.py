"""The launcher's reading of /fjedr/indexes: the run's progress from every message, its Table 1
only from what the run's own metrics node sent, judged as the recorder judges
(recording/provenance.py)."""

import time
from typing import Any, Dict, List, Optional

from ..core.command_sources import Matched
from ..recording.messages import ns_from_time
from ..recording.provenance import TopicProvenance, owners
from ..recording.topics import INDEXES


class IndexesWatch:
    """One subscription for the launcher's life; a judge per run (`begin`)."""

    def __init__(self, node: Any, qos: Any) -> None:
        from fjedr_msgs.msg import Indexes

        from ..nodes.rclpy_private import MatchedWriters, with_message_info

        self.node = node
        subscription = node.create_subscription(
            Indexes, INDEXES, with_message_info(self._on_message), qos
        )
        self.matched = MatchedWriters(subscription)
        self.judge: Optional[TopicProvenance] = None
        self.latest: Any = None  # the last trusted Indexes of this run
        self.heard_ns, self.heard_count = 0, 0  # the latest stamp and the count, of any writer

    def begin(self) -> None:
        """A new run: the writers that matched and left before it are the previous runs' (their
        nodes were stopped before this run's started), not strangers of this one."""
        total, current = self.matched.read()
        self.judge = TopicProvenance(INDEXES, owners(INDEXES) or (), total - current)
        self.latest, self.heard_ns, self.heard_count = None, 0, 0
        self.look()

    def look(self) -> None:
        """Judge the topic's writers now (a stranger's quarantine runs from a look)."""
        from ..nodes.convert import topic_writers

        if self.judge is not None:
            matched = Matched(*self.matched.read())
            self.judge.observe(time.time_ns(), topic_writers(self.node, INDEXES), matched)

    def left_out(self) -> List[str]:
        """What of this run's indexes was not taken, and why (the run is marked for it)."""
        return self.judge.left_out() if self.judge is not None else []

    def _on_message(self, msg: Any, info: Dict[str, Any]) -> None:
        if self.judge is None:  # before the first run
            return
        if self.judge.needs_a_look(Matched(*self.matched.read())):
            self.look()
        # while a stranger is on the topic the metrics node's messages cannot be told from its
        self.heard_ns = max(self.heard_ns, ns_from_time(msg.header.stamp))
        self.heard_count += 1
        if self.judge.message(info['received_timestamp'], time.time_ns()):
            self.latest = msg
