"""How late the samples reach a node in real time, without ROS.

Across a network a sample can come late: a link down for half a second, or a lost packet that
reliable delivery sends again. A sample that comes more than `limit` later than usual is still
one to learn from, but a command computed from it would reach the plant after the plant gave up
waiting (the launcher sets `limit` to the plant's command timeout): applied, it would act on a
state that is gone, a burst of them after the link returns. So a real-time controller steps on it
and does not send that command, and a pause in the samples longer than `limit` is reported as a
gap (the plant, on its side, holds 0 V and counts a stale-command episode).

"Usual" is the smallest delay (receive time minus the sample's stamp) over the last `window`
samples: stamps are the plant's clock and receive times this node's, on another machine perhaps,
so only the changes of their difference mean anything, and the smallest is the link at its best.
Over a recent window, not the whole run: a real-time plant's clock falls behind the wall clock by
each period it was late (0.1 % is common), which over minutes would make every sample "late".
A plant that loses many periods at once (its process descheduled 0.2 s on a loaded machine: its
timer skips the periods it missed) moves its clock behind in one step: the samples after it come
at the usual pace but all "late" against the window, and for the window's 2 s the controller
would answer none (seen: a 1.9 s hold at 0 V). So a late sample that comes at the usual pace
(not in a burst: at least half a period after the one before), as late as the one before it, is
taken as the new usual delay: one sample is late, not two seconds of them.

What reaches the plant is the answer, so the answer is judged too, when it is ready to be sent
(`late_answer`): more than `limit` beyond the usual delay, it is not sent either. A state a little
less than `limit` late, then a step a little less than its deadline (or descheduled on a loaded
machine), passed both checks before: seen in CI, an answer that reached the plant 60-70 ms after
its sample and was applied, since the plant's timeout counts from a command's arrival.
A plant judges the way back the same way (`samples_on_its_way`): a std_msgs/Float64 command names
no sample, but a command that, beyond its topic's usual delay, was on its way while the plant
published more than `limit` of its samples answers one of those the plant has left (seen on a
loaded machine: the plant's queued ticks ran one after another, and answers eight periods old
were applied). Counted in the plant's samples, not in seconds: a plant whose process was stopped
published none meanwhile, and its clock stood still with it, so the command that waited for it
still answers its latest sample.
Times are integer nanoseconds.
"""

from collections import deque
from dataclasses import dataclass
from typing import Deque, Optional, Sequence, Tuple

__all__ = [
    'WINDOW',
    'Gap',
    'Arrival',
    'ArrivalWatch',
    'samples_on_its_way',
]

WINDOW = 200  # samples (2 s at 100 Hz) over which the usual delay is the smallest one


@dataclass(frozen=True)
class Gap:
    """No sample came for `seconds` (this node's clock): from the sample stamped `after_ns` to
    the one stamped `until_ns`."""

    after_ns: int
    until_ns: int
    seconds: float

    def describe(self) -> str:
        return (
            f'no joint state for {self.seconds:.3f} s, between the samples of '
            f't = {self.after_ns * 1e-9:.3f} s and t = {self.until_ns * 1e-9:.3f} s'
        )


@dataclass(frozen=True)
class Arrival:
    late_ns: int  # how much later than the usual delay this sample came
    late: bool  # more than the limit: do not answer it
    gap: Optional[Gap]  # the pause before it, if longer than the limit


class ArrivalWatch:
    """The arrivals of one stream of samples. A limit of 0 watches nothing (lock-step)."""

    def __init__(self, limit_s: float, window: int = WINDOW) -> None:
        self.limit_ns = round(limit_s * 1e9)
        self.window = window
        self.count = 0
        # (index, delay) with increasing delays: the front is the window's smallest
        self.smallest: Deque[Tuple[int, int]] = deque()
        self.previous: Optional[tuple] = None  # (stamp, received) of the previous sample
        self._previous_late: Optional[int] = None  # the previous sample's delay, if it was late
        self.rebased = 0  # times the usual delay moved at once (the plant's clock fell behind)
        self.late_samples = 0
        self.late_answers = 0  # samples that came on time, their answers ready too late
        self.gaps = 0
        self.longest_gap_s = 0.0

    @property
    def active(self) -> bool:
        return self.limit_ns > 0

    def arrived(self, stamp_ns: int, received_ns: int) -> Arrival:
        """A sample stamped `stamp_ns` came at `received_ns` (this node's clock)."""
        if not self.active or stamp_ns == 0:
            # the first sample is not on the real-time clock: a plant publishes it, again if
            # need be, until it is answered, and only then starts its timer
            return Arrival(0, False, None)
        delay = received_ns - stamp_ns
        while self.smallest and self.smallest[-1][1] >= delay:
            self.smallest.pop()
        self.smallest.append((self.count, delay))
        if self.smallest[0][0] <= self.count - self.window:
            self.smallest.popleft()
        self.count += 1
        late_ns = delay - self.smallest[0][1]
        gap = None
        if self.previous is not None:
            before_stamp, before_received = self.previous
            pause = received_ns - before_received
            if pause > self.limit_ns and stamp_ns > before_stamp:
                gap = Gap(before_stamp, stamp_ns, pause * 1e-9)
                self.gaps += 1
                self.longest_gap_s = max(self.longest_gap_s, gap.seconds)
            at_pace = 2 * pause >= stamp_ns - before_stamp > 0
            if (
                late_ns > self.limit_ns
                and at_pace
                and self._previous_late is not None
                and abs(delay - self._previous_late) <= self.limit_ns // 2
            ):
                self.smallest.clear()
                self.smallest.append((self.count - 1, delay))
                self.rebased += 1
                late_ns = 0
        self.previous = (stamp_ns, received_ns)
        late = late_ns > self.limit_ns
        self._previous_late = delay if late else None
        self.late_samples += late
        return Arrival(late_ns, late, gap)

    def late_answer(self, stamp_ns: int, now_ns: int) -> bool:
        """Whether the answer to the sample stamped `stamp_ns`, ready at `now_ns`, leaves more
        than `limit` beyond the usual delay (the state's own lateness and the step's time
        together); counted in `late_answers`. Call it only for samples that did not come late."""
        if not self.active or stamp_ns == 0 or not self.smallest:
            return False
        late = (now_ns - stamp_ns) - self.smallest[0][1] > self.limit_ns
        self.late_answers += late
        return late


def samples_on_its_way(published_ns: Sequence[int], received_ns: int, late_ns: int) -> int:
    """How many of a plant's samples, published at `published_ns` (its clock, oldest first),
    went out while a command received at `received_ns` was on its way beyond its usual delay
    (`late_ns`, an ArrivalWatch's of the command's source timestamps; 0 or less: none). Read from
    the newest back, so that a command on time looks at a sample or two, not the whole record."""
    if late_ns <= 0:
        return 0
    since, count = received_ns - late_ns, 0
    for t in reversed(published_ns):
        if t <= since:
            break
        count += t < received_ns
    return count
