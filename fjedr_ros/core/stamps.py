"""Which message stamps a node may believe, without ROS.

A sample's stamp is the plant's clock. A message stamped far ahead of the receiving node's own
clock (sim time from /clock, or the wall clock) is not a sample of this run: a forged or stray
message. Believed, it would become the node's "latest" stamp and every real sample after it would
look old, which once disabled a controller for good. So a stamp too far ahead is rejected and
never moves "latest". The clock may go back (sim time restarted: a new run), or "latest" may have
come from a message that slipped through: the node follows the stamps again at once when its own
clock went back since "latest" was taken, or is now far behind it, and otherwise after
`resync_after` stamps behind "latest" that increase among themselves.

Stamps are integer nanoseconds. Times that do not fit builtin_interfaces/Time (int32 seconds,
from 0 here: a plant's clock starts at 0) are refused by `fits_time`.
"""

from dataclasses import dataclass, field
from enum import Enum
from typing import List, Optional

__all__ = [
    'AHEAD_TOLERANCE_NS',
    'RESYNC_AFTER',
    'TIME_MAX_NS',
    'fits_time',
    'Verdict',
    'StampGate',
    'resync_reason',
    'SamplePeriod',
]

# How far ahead of a node's clock a stamp may be: the trajectory's look-ahead is one sample
# period (at most 1 s, SAMPLE_PERIOD's ceiling), and a /clock message may still be in flight
# behind its sample (the plant publishes it after the joint state): twice the longest period.
AHEAD_TOLERANCE_NS = 2_000_000_000
RESYNC_AFTER = 3  # stamps behind "latest", increasing, before the node follows them
TIME_MAX_NS = (2**31 - 1) * 1_000_000_000 + 999_999_999  # builtin_interfaces/Time's largest


def fits_time(stamp_ns: int) -> bool:
    """True if the stamp is a time builtin_interfaces/Time can carry (0 <= sec < 2**31)."""
    return 0 <= stamp_ns <= TIME_MAX_NS


class Verdict(Enum):
    NEW = 'new'  # later than every stamp so far: use it
    REPEAT = 'repeat'  # the latest stamp again (a lock-step plant re-announcing a sample)
    AHEAD = 'ahead'  # too far ahead of the node's clock: reject, report
    BEHIND = 'behind'  # earlier than the latest: reject, report
    RESYNC = 'resync'  # the clock went back and stayed back: follow it from this stamp on


@dataclass
class StampGate:
    """The latest believable stamp of one stream of samples."""

    ahead_tolerance_ns: int = AHEAD_TOLERANCE_NS
    resync_after: int = RESYNC_AFTER
    latest: Optional[int] = None
    behind: List[int] = field(default_factory=list)  # the current run of stamps behind latest
    clock_at_latest: Optional[int] = None  # the node's clock when latest was taken

    def ahead(self, stamp: int, now: int) -> bool:
        return stamp > now + self.ahead_tolerance_ns or not fits_time(stamp)

    def check(self, stamp: int, now: int) -> Verdict:
        """What to do with a message stamped `stamp` when the node's clock reads `now` (ns)."""
        if self.ahead(stamp, now):
            return Verdict.AHEAD
        clock_went_back = self.clock_at_latest is not None and now < self.clock_at_latest
        if (
            self.latest is not None
            and stamp < self.latest
            and (clock_went_back or self.ahead(self.latest, now))
        ):
            # the node's own clock went back (sim time restarted: a new run), or it is now far
            # behind the latest stamp (which came from a message that slipped through)
            self._take(stamp, now)
            return Verdict.RESYNC
        if self.latest is None or stamp > self.latest:
            self._take(stamp, now)
            return Verdict.NEW
        if stamp == self.latest:
            return Verdict.REPEAT
        if self.behind and stamp <= self.behind[-1]:
            self.behind.clear()  # not a consistent new timeline: start counting again
        self.behind.append(stamp)
        if len(self.behind) >= self.resync_after:
            self._take(stamp, now)
            return Verdict.RESYNC
        return Verdict.BEHIND

    def _take(self, stamp: int, now: int) -> None:
        self.latest, self.clock_at_latest = stamp, now
        self.behind.clear()


def resync_reason(last: Optional[int], clock_at_last: Optional[int], stamp: int, now: int) -> str:
    """Why a node that last used stamp `last` (its clock then `clock_at_last`) follows the stamps
    again from `stamp`, its clock now `now`: its clock went back (the plant restarted), or it did
    not and `last` is ahead of it: that stamp had jumped ahead of the clock, not a sample of this
    run (once logged as "went back" too)."""
    if last is not None and clock_at_last is not None and now >= clock_at_last and last > now:
        return (
            f"the latest joint-state stamp, {last} ns, had jumped ahead of this node's clock "
            f'({now} ns now): it was not a sample of this run'
        )
    return f"the joint states' stamps went back from {last} ns to {stamp} ns"


class SamplePeriod:
    """A plant's sample period, from its clock's ticks: the shortest interval between two since
    the clock last went back (a new run). A sample the plant missed, or a plant that stalled
    and stamps its next sample at its own instant, leaves a longer interval, never a shorter one,
    so a look-ahead by this period stays one sample on across them (by the last interval, it
    went to a stamp no sample has, and a reader waiting for the next sample's reference took
    that one as a sign the reference was lost). An interval longer than `longest_ns` (the
    schema's longest period: a stray /clock far ahead) is not a period."""

    def __init__(self, longest_ns: int) -> None:
        self.longest_ns = longest_ns
        self.period_ns: Optional[int] = None
        self._last: Optional[int] = None

    def tick(self, now_ns: int) -> Optional[int]:
        """The period after a tick at now_ns, for a look-ahead from it: None while none is known,
        and for the same tick again (a sample re-announced: its look-ahead went out)."""
        last, self._last = self._last, now_ns
        if last is None or now_ns == last:
            return None
        if now_ns < last:  # a new run: its period may be another
            self.period_ns = None
            return None
        interval = now_ns - last
        if interval <= self.longest_ns:
            self.period_ns = interval if self.period_ns is None else min(self.period_ns, interval)
        return self.period_ns
