"""Performance indexes over a time window: max|e|, RMS e by eq. (62), IAE, peak |v|, RMS v and
the fraction of samples in saturation.

RMS is the discrete RMS over the samples taken: sqrt(sum_k e(k h)^2 h / T) with T = N h for the N
samples with window_start <= t <= window_end, so that the RMS of a constant is that constant.
Eq. (62)
divides by the window's length instead (15 s for 1501 samples: a bias of +0.03 %); see
docs/parameters.md. The accumulator takes samples one at a time (the
metrics node) or in blocks (the batch simulator, the report): the same code serves all three.
Each sample may carry its own interval (the time since the previous sample) in place of h: a
sample missed on a rig then leaves its neighbour to stand for both, as the integral that eq. (62)
approximates would, instead of the whole sum being weighted by one interval; T is then the sum of
the intervals. A sample that stands for no time (the first of a run: none came before it) stands
for the interval of the sample after it, so that a stream fed sample by sample equals the batch.
"""

from dataclasses import dataclass
from typing import Dict, List, Optional, Tuple

import numpy as np
from numpy.typing import NDArray

from .types import FloatArray, Vector

__all__ = [
    'INDEX_NAMES',
    'StaleCommandEpisodes',
    'LATE_SAMPLE_SHARE',
    'RunHealth',
    'RunHealthAccumulator',
    'IndexAccumulator',
    'compute_indexes',
    'indexes_of_samples',
]

INDEX_NAMES = ('max_abs_e', 'rms_e', 'iae', 'peak_abs_v', 'rms_v', 'saturation_fraction')
_TIME_TOL = 1e-9


class StaleCommandEpisodes:
    """The episodes in which the plant held 0 V for one cause (its command had gone stale: no
    valid command for command_timeout after one had come; or strangers on a command topic): a
    run with any is not the controller's alone, and its results must say so. Each sample says
    whether it was held; an episode is a run of held samples; its time is theirs, each standing
    for the time since the previous sample (as the indexes count them)."""

    def __init__(self, cause: str = 'a stale command') -> None:
        self.cause = cause
        self.episodes = 0
        self.samples = 0
        self.seconds = 0.0
        self._held = False

    def update(self, held: bool, interval: float) -> None:
        if held:
            self.episodes += not self._held
            self.samples += 1
            self.seconds += interval
        self._held = bool(held)

    def text(self) -> str:
        """'' for a run without any, else what its results must carry."""
        if not self.episodes:
            return ''
        return (
            f'the plant held 0 V for {self.cause} in {self.episodes} episode(s), '
            f'{self.seconds:.3g} s in all: these indexes are not the controller\'s alone'
        )


# A real-time run in which more than this share of the samples had their commands come after
# their tick (the actuator held the previous command one period more) did not keep real time: its
# results are not the controller's at its sample period. 5 %, one sample in twenty: an idle
# machine here is late at a few samples in 3000, a link losing 1 % of its packets each way at
# 2.7 % (indexes unchanged to 0.1 %), one losing 10 % at 26 % (docs/network_faults.md). A sample
# a rig missed (its board's reply did not come in time) held the previous duty one period more
# too, so it counts in the same share, out of the samples taken and missed.
LATE_SAMPLE_SHARE = 0.05


@dataclass(frozen=True)
class RunHealth:
    """What, beside the controller, acted on a run: the reasons its results are marked. Counted
    over the whole run (not only the index window) from the actuator's own reports."""

    samples: int = 0
    stale_episodes: int = 0
    stale_seconds: float = 0.0
    stranger_episodes: int = 0
    stranger_seconds: float = 0.0
    commands_beyond_limit: int = 0
    late_samples: int = 0
    missed_samples: int = 0  # a rig's, not among `samples` (no actuator report went out for them)
    # what a report left out of a bag: messages its recorder did not trust (a stranger's writer
    # was on their topic), one line per topic
    left_out: Tuple[str, ...] = ()

    def reasons(self) -> List[str]:
        """One line per reason the run is degraded; [] for a clean run."""
        out = []
        if self.stale_episodes:
            out.append(
                f'the plant held 0 V for a stale command: {self.stale_episodes} episode(s), '
                f'{self.stale_seconds:.3g} s in all'
            )
        if self.stranger_episodes:
            out.append(
                f'the plant held 0 V while nodes not among command_sources published commands: '
                f'{self.stranger_episodes} episode(s), {self.stranger_seconds:.3g} s in all'
            )
        if self.commands_beyond_limit:
            out.append(f'{self.commands_beyond_limit} command(s) beyond the command limit')
        held, total = self.late_samples + self.missed_samples, self.samples + self.missed_samples
        if held > LATE_SAMPLE_SHARE * total:
            how = (
                f'had their commands late or were missed ({self.late_samples} late, '
                f'{self.missed_samples} missed: the rig sampled nothing then)'
                if self.missed_samples
                else 'had their commands late'
            )
            out.append(
                f'{held} of {total} samples {how} (more than {LATE_SAMPLE_SHARE:.0%}): the loop '
                'did not keep real time'
            )
        return out + list(self.left_out)

    @property
    def degraded(self) -> bool:
        return bool(self.reasons())


class RunHealthAccumulator:
    """RunHealth sample by sample, from each sample's actuator report: the metrics node feeds it
    live, the report from a bag, so that both count alike."""

    def __init__(self) -> None:
        self.stale = StaleCommandEpisodes('a stale command')
        self.strangers = StaleCommandEpisodes('strangers on a command topic')
        self.samples = 0
        self.beyond_limit = 0
        self.late = 0
        self.missed = 0

    def update(
        self,
        interval: float,
        stale: bool,
        strangers: bool = False,
        beyond_limit: int = 0,
        late: int = 0,
        missed: int = 0,
    ) -> bool:
        """One sample; `beyond_limit`, `late` and `missed` are the actuator's counts over the run
        so far. True if a hold episode began at this sample."""
        episodes = self.stale.episodes + self.strangers.episodes
        self.samples += 1
        self.stale.update(stale, interval)
        self.strangers.update(strangers, interval)
        self.beyond_limit = max(self.beyond_limit, int(beyond_limit))
        self.late = max(self.late, int(late))
        self.missed = max(self.missed, int(missed))
        return self.stale.episodes + self.strangers.episodes > episodes

    def health(self) -> RunHealth:
        return RunHealth(
            samples=self.samples,
            stale_episodes=self.stale.episodes,
            stale_seconds=self.stale.seconds,
            stranger_episodes=self.strangers.episodes,
            stranger_seconds=self.strangers.seconds,
            commands_beyond_limit=self.beyond_limit,
            late_samples=self.late,
            missed_samples=self.missed,
        )


class IndexAccumulator:
    def __init__(
        self,
        n: int,
        u_max: Optional[float],
        sample_period: float,
        window: Tuple[float, float] = (15.0, 30.0),
    ) -> None:
        """u_max None: every update says which samples saturated (the actuator's own flags)."""
        self.n = n
        self.u_max = None if u_max is None else float(u_max)
        self.h = float(sample_period)
        self.window = (float(window[0]), float(window[1]))
        self.count = 0
        self._max_e = np.zeros(n)
        self._sum_e2 = np.zeros(n)
        self._time = 0.0  # T: the time the samples in the window stand for
        self._pending = (
            np.zeros((0, n)),
            np.zeros((0, n)),
        )  # e, v of samples awaiting an interval
        self._sum_abs_e = np.zeros(n)
        self._max_v = np.zeros(n)
        self._sum_v2 = np.zeros(n)
        self._saturated = np.zeros(n)

    def update(
        self,
        t: Vector,
        e: Vector,
        v: Vector,
        saturated: Optional[Vector] = None,
        interval: Optional[Vector] = None,
    ) -> None:
        """Add samples: t scalar with e, v of shape (n,), or t of shape (k,) with (k, n).

        saturated: which samples the actuator limited; by default |v| >= u_max.
        interval: the time each sample stands for (scalar or (k,)); by default the sample period.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        w = np.broadcast_to(
            np.asarray(self.h if interval is None else interval, dtype=float), t.shape
        )
        e = np.asarray(e, dtype=float).reshape(len(t), self.n)
        v = np.asarray(v, dtype=float).reshape(len(t), self.n)
        if saturated is None:
            if self.u_max is None:
                raise ValueError('without u_max, update() needs the saturated flags')
            saturated = np.abs(v) >= self.u_max
        saturated = np.asarray(saturated, dtype=bool).reshape(len(t), self.n)
        inside = self.inside(t)
        if not np.any(inside):
            return
        e, v, saturated, w = e[inside], v[inside], saturated[inside], w[inside]
        self.count += len(e)
        self._max_e = np.maximum(self._max_e, np.max(np.abs(e), axis=0))
        self._max_v = np.maximum(self._max_v, np.max(np.abs(v), axis=0))
        self._saturated += np.sum(saturated, axis=0)
        # samples that stand for no time take the interval of the next sample that does
        e = np.concatenate([self._pending[0], e])
        v = np.concatenate([self._pending[1], v])
        w = np.concatenate([np.zeros(len(self._pending[0])), w])
        timed = np.flatnonzero(w > 0)
        after = np.searchsorted(
            timed, np.arange(len(w))
        )  # the first timed sample at or after each
        known = after < len(timed)
        w = np.where(
            known, w[timed[np.minimum(after, len(timed) - 1)]] if len(timed) else 0.0, 0.0
        )
        self._pending = (e[~known], v[~known])
        self._add(e[known], v[known], w[known])

    def _add(self, e, v, w):
        w = w[:, None]
        self._time += float(np.sum(w))
        self._sum_e2 += np.sum(w * e**2, axis=0)
        self._sum_abs_e += np.sum(w * np.abs(e), axis=0)
        self._sum_v2 += np.sum(w * v**2, axis=0)

    def inside(self, t: FloatArray) -> NDArray[np.bool_]:
        return (t >= self.window[0] - _TIME_TOL) & (t <= self.window[1] + _TIME_TOL)

    def complete(self, t: float) -> bool:
        """True once a sample at or past the window's end has been seen."""
        return t >= self.window[1] - _TIME_TOL

    def result(self) -> Dict[str, List[float]]:
        """The indexes, each a list with one value per joint."""
        if self.count == 0:
            raise ValueError(f'no sample fell in the index window {self.window} s')
        if len(self._pending[0]):  # nothing came after them: each stands for one sample period
            self._add(
                *self._pending, np.full(len(self._pending[0]), self.h if self.h > 0 else 1.0)
            )
            self._pending = (self._pending[0][:0], self._pending[1][:0])
        values = {
            'max_abs_e': self._max_e,
            'rms_e': np.sqrt(self._sum_e2 / self._time),
            'iae': self._sum_abs_e,
            'peak_abs_v': self._max_v,
            'rms_v': np.sqrt(self._sum_v2 / self._time),
            'saturation_fraction': self._saturated / self.count,
        }
        return {k: [float(x) for x in values[k]] for k in INDEX_NAMES}


def compute_indexes(
    t: Vector,
    e: Vector,
    v: Vector,
    u_max: Optional[float],
    sample_period: float,
    window: Tuple[float, float] = (15.0, 30.0),
) -> Dict[str, List[float]]:
    """The indexes of whole recorded signals (t: (k,), e and v: (k, n))."""
    e = np.asarray(e, dtype=float)
    acc = IndexAccumulator(e.shape[1] if e.ndim == 2 else 1, u_max, sample_period, window)
    acc.update(t, e, v)
    return acc.result()


def indexes_of_samples(
    t: Vector,
    e: Vector,
    v: Vector,
    saturated: Optional[Vector],
    u_max: Optional[float],
    sample_period: float,
    window: Tuple[float, float],
) -> Dict[str, List[float]]:
    """The indexes as the metrics node computes them from the samples it got: each sample stands
    for the time since the previous one (the first for none), so samples a rig missed are
    accounted for. saturated None: |v| >= u_max."""
    t = np.asarray(t, dtype=float)
    acc = IndexAccumulator(np.asarray(e).shape[1], u_max, sample_period, window)
    acc.update(t, e, v, saturated, np.diff(t, prepend=t[0]))
    return acc.result()
