"""Statistics of a stream that may never end, in constant memory, without ROS.

A real-time plant with `duration: 0` runs for days: keeping every latency and period (once two
lists, about 350 MB a day) is not an option. A histogram of geometric bins keeps the quantiles
to within one bin (1 %), and the count, the maximum and the count above a threshold exactly.
"""

import math
from typing import Optional

import numpy as np
from numpy.typing import NDArray

__all__ = [
    'StreamingHistogram',
    'periods_skipped',
    'timing_summary',
]


class StreamingHistogram:
    """Non-negative values (ns here) in geometric bins from `low` to `high`; below `low` one
    bin, above `high` the last."""

    def __init__(self, low: float = 100.0, high: float = 100e9, ratio: float = 1.01) -> None:
        self.low, self.ratio = float(low), float(ratio)
        self.bins = int(math.ceil(math.log(high / low) / math.log(ratio))) + 2
        self.counts: NDArray[np.int64] = np.zeros(self.bins, dtype=np.int64)
        self.count = 0
        self.max: Optional[float] = None

    def _bin(self, value: float) -> int:
        if value < self.low:
            return 0
        return min(self.bins - 1, 1 + int(math.log(value / self.low) / math.log(self.ratio)))

    def add(self, value: float) -> None:
        value = abs(float(value))
        self.counts[self._bin(value)] += 1
        self.count += 1
        self.max = value if self.max is None else max(self.max, value)

    def quantile(self, q: float) -> float:
        """The value below which a share q of the values lie, to within one bin (its middle)."""
        if not self.count:
            raise ValueError('no values yet')
        index = int(np.searchsorted(np.cumsum(self.counts), q * self.count, side='left'))
        if index == 0:
            return self.low / 2
        lower = self.low * self.ratio ** (index - 1)
        return min(lower * math.sqrt(self.ratio), self.max if self.max is not None else math.inf)


def periods_skipped(previous_due_ns: int, due_ns: int, h_ns: int) -> int:
    """The periods a timer skipped between two of its ticks, from the next call each tick left
    scheduled (`due`): rcl calls a late timer once and schedules its next call on the period
    grid, past the present, so both instants are on the grid and a whole number of periods apart
    (a sample clock counting ticks, k h, falls behind the wall clock by the ones skipped). One
    period apart is none skipped, however late the tick came: jitter is not a skip. The instants
    are read beside the timer's own, so they are rounded to the grid."""
    return max(0, round((due_ns - previous_due_ns) / h_ns) - 1)


def timing_summary(
    latencies: StreamingHistogram,
    period_errors: StreamingHistogram,
    missed_periods: int,
    skipped_periods: int = 0,
) -> str:
    """A real-time loop's timing in one line: latency and period error (ns in, microseconds out),
    their median, p99 and largest, the periods missed (ticks more than 1.5 periods after the one
    before) and the periods those ticks skipped (a tick 3 periods late skipped 2)."""
    lat, err = latencies, period_errors
    if lat.max is None or err.max is None:
        return 'no samples'
    return (
        f'latency median {lat.quantile(0.5) * 1e-3:.0f} us, '
        f'p99 {lat.quantile(0.99) * 1e-3:.0f} us, '
        f'max {lat.max * 1e-3:.0f} us over {lat.count} samples; period error median '
        f'{err.quantile(0.5) * 1e-3:.0f} us, p99 {err.quantile(0.99) * 1e-3:.0f} us, '
        f'max {err.max * 1e-3:.0f} us; missed periods {missed_periods} '
        f'({skipped_periods} skipped)'
    )
