"""Reference trajectories per joint, with exact first and second derivatives.

Every reference is
    q_d(t) = offset + sum_i a_i sin(2 pi t / T_i + p_i) + step_size * H(t - step_time):
a constant (no sines, no step), eq. (60) (offset 1.26, one sine of amplitude -0.63 and period 5 s),
a step, or a multi-sine are its special cases. The step's derivatives are taken as zero.
"""

from dataclasses import dataclass, field

from typing import Tuple

import numpy as np
from .types import FloatArray, Vector, read_only

__all__ = [
    'JointReference',
    'paper_reference',
    'Reference',
    'Trajectory',
]

_TIME_TOL = 1e-9


@dataclass(frozen=True)
class JointReference:
    offset: float = 0.0
    sine_amplitudes: tuple = ()
    sine_periods: tuple = ()
    sine_phases: tuple = ()
    step_size: float = 0.0
    step_time: float = 0.0

    def __post_init__(self) -> None:
        if not (len(self.sine_amplitudes) == len(self.sine_periods) == len(self.sine_phases)):
            raise ValueError(
                'sine_amplitudes, sine_periods and sine_phases must have the same length'
            )
        if any(p <= 0 for p in self.sine_periods):
            raise ValueError('every sine period must be > 0 s')

    @property
    def fundamental_period(self) -> float:
        """The longest sine period (0 when there is no sine)."""
        return max(self.sine_periods, default=0.0)


def paper_reference() -> 'JointReference':
    """Eq. (60): q_d(t) = 1.26 - 0.63 sin(2 pi t / 5)."""
    return JointReference(
        offset=1.26, sine_amplitudes=(-0.63,), sine_periods=(5.0,), sine_phases=(0.0,)
    )


@dataclass
class Reference:
    """q_d, q_d_dot, q_d_ddot at one instant, one entry per joint; read-only (a controller
    that writes into them raises, rather than rewriting the reference it is judged by)."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    def __post_init__(self) -> None:
        self.q, self.qd, self.qdd = read_only(self.q), read_only(self.qd), read_only(self.qdd)


@dataclass
class Trajectory:
    joints: list = field(default_factory=list)

    def __post_init__(self) -> None:
        self.n = len(self.joints)
        width = max((len(j.sine_amplitudes) for j in self.joints), default=0)
        # pad every joint to the same number of sines (amplitude 0) so evaluation is vectorized
        self._amp = np.zeros((self.n, width))
        self._omega = np.ones((self.n, width))
        self._phase = np.zeros((self.n, width))
        for i, j in enumerate(self.joints):
            k = len(j.sine_amplitudes)
            self._amp[i, :k] = j.sine_amplitudes
            self._omega[i, :k] = 2 * np.pi / np.asarray(j.sine_periods, dtype=float)
            self._phase[i, :k] = j.sine_phases
        self._offset = np.array([j.offset for j in self.joints], dtype=float)
        self._step_size = np.array([j.step_size for j in self.joints], dtype=float)
        self._step_time = np.array([j.step_time for j in self.joints], dtype=float)

    def sample(self, times: Vector) -> Tuple[FloatArray, FloatArray, FloatArray]:
        """q_d, q_d_dot, q_d_ddot at many instants at once, each of shape (len(times), n): the
        reference depends on time only, so a batch run evaluates it once, vectorized."""
        t = np.asarray(times, dtype=float)[:, None, None]
        arg = self._omega * t + self._phase
        s, c = np.sin(arg), np.cos(arg)
        step = np.where(t[:, :, 0] >= self._step_time - _TIME_TOL, self._step_size, 0.0)
        q = self._offset + step + np.sum(self._amp * s, axis=2)
        qd = np.sum(self._amp * self._omega * c, axis=2)
        qdd = -np.sum(self._amp * self._omega**2 * s, axis=2)
        return q, qd, qdd

    def __call__(self, t: float) -> 'Reference':
        q, qd, qdd = self.sample([t])
        return Reference(q[0], qd[0], qdd[0])
