"""An actuator node's real-time loop, timed: its sample timer, the latency from a sample's
messages to its last command, the timer's period error, and the periods it missed and skipped,
in constant memory however long a run (duration 0 runs for ever)."""

import time
from typing import Callable, Optional

from rclpy.node import Node
from rclpy.timer import Timer

from ..core.streaming import StreamingHistogram, periods_skipped, timing_summary

__all__ = ['LoopTiming']


class LoopTiming:
    def __init__(self, h: float) -> None:
        self.h, self.h_ns = h, round(h * 1e9)  # the sample period, s and ns
        # state published -> every command in, and the timer's period (ns)
        self.latencies, self.period_errors = StreamingHistogram(), StreamingHistogram()
        self.missed_periods = 0  # ticks more than 1.5 periods after the one before
        # the periods the timer skipped: a hold measured in samples is short of the same hold on
        # the wall clock by these, and a rig missed their samples
        self.skipped_periods = 0
        self._published_at: Optional[int] = None
        self._last_tick: Optional[int] = None
        self._last_due: Optional[int] = None  # the timer's next call, as its last tick left it
        self._node: Optional[Node] = None
        self._timer: Optional[Timer] = None

    def start(self, node: Node, callback: Callable[[], None]) -> Timer:
        """The sample timer of `node`, its grid noted for the periods it will skip."""
        self._node = node
        self._timer = node.create_timer(self.h, callback)
        self._last_due = self._next_call_ns()
        return self._timer

    def _next_call_ns(self) -> Optional[int]:
        if self._timer is None or self._node is None:
            return None
        until = self._timer.time_until_next_call()
        return None if until is None else self._node.get_clock().now().nanoseconds + until

    def tick(self) -> int:
        """A tick of the timer; returns how many periods the timer skipped before it (rcl's
        grid: core/streaming.periods_skipped)."""
        now = time.perf_counter_ns()
        if self._last_tick is not None:
            period = now - self._last_tick
            self.period_errors.add(period - self.h_ns)
            self.missed_periods += period > 1.5 * self.h_ns
        self._last_tick = now
        due, skipped = self._next_call_ns(), 0
        if due is not None and self._last_due is not None:
            skipped = periods_skipped(self._last_due, due, self.h_ns)
            self.skipped_periods += skipped
        self._last_due = due
        return skipped

    def published(self) -> None:
        """A sample's messages are going out now."""
        self._published_at = time.perf_counter_ns()

    def answered(self) -> None:
        """The sample's last command came now."""
        if self._published_at is not None:
            self.latencies.add(time.perf_counter_ns() - self._published_at)

    def summary(self) -> str:
        """Latency and period error; a missed period is one longer than 1.5 h, and the periods
        the timer skipped are counted."""
        return timing_summary(
            self.latencies, self.period_errors, self.missed_periods, self.skipped_periods
        )
