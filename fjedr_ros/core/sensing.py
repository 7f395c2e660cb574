"""What the controllers see, as on the paper's rig: potentiometer positions through an ADC, and
velocities from filtered differentiation of those positions (or the exact ones).

Velocity filter: the backward difference of the sampled position through a first-order low-pass
with cut-off f_c, discretized exactly: v_k = a v_(k-1) + (1 - a) (p_k - p_(k-1)) / h,
a = exp(-2 pi f_c h).
"""

from dataclasses import dataclass

from typing import Optional, Sequence, Union

import numpy as np
from .types import FloatArray, Vector, read_only

__all__ = [
    'VELOCITY_MODES',
    'Measurement',
    'VelocityFilter',
    'Sensor',
]

VELOCITY_MODES = ('filtered', 'exact')


@dataclass
class Measurement:
    """Sampled joint and motor positions and velocities, one entry per joint; read-only (a
    controller that writes into them raises, rather than changing the run's record).

    applied: the voltage the actuator applied over the interval before this sample (V, per joint,
    as the plant or the bridge reports it), given to a controller that declares `uses_applied`
    (controllers/base.py); None where there is none (the first sample) or it is not given."""

    q: np.ndarray
    qdot: np.ndarray
    theta_m: np.ndarray
    theta_m_dot: np.ndarray
    applied: Optional[np.ndarray] = None

    def __post_init__(self) -> None:
        self.q = read_only(self.q)
        self.qdot = read_only(self.qdot)
        self.theta_m = read_only(self.theta_m)
        self.theta_m_dot = read_only(self.theta_m_dot)
        if self.applied is not None:
            self.applied = read_only(self.applied)


class VelocityFilter:
    """Filtered backward difference of sampled positions (the formula above), one per signal."""

    def __init__(self, cutoff_hz: float) -> None:
        self.cutoff_hz = float(cutoff_hz)
        self._dt: Optional[float] = None
        self._a = 0.0
        self.reset()

    def reset(self) -> None:
        self._last_positions: Optional[np.ndarray] = None
        self._velocities: Optional[np.ndarray] = None

    def update(self, positions: Vector, dt: float, initial_velocities: Vector) -> FloatArray:
        """The velocities at these positions, dt seconds after the previous ones; the first call
        (or dt <= 0) returns initial_velocities, from which the filter starts."""
        positions = np.asarray(positions, dtype=float)
        if self._last_positions is None or dt <= 0:
            velocities = np.asarray(initial_velocities, dtype=float)
        else:
            if dt != self._dt:
                self._dt, self._a = dt, np.exp(-2 * np.pi * self.cutoff_hz * dt)
            a = self._a
            assert self._velocities is not None  # set with the positions, on the first call
            velocities = a * self._velocities + (1 - a) * (positions - self._last_positions) / dt
        self._last_positions = positions
        self._velocities = velocities
        return velocities


class _OneStream:
    """Standard normal noise for all 2n positions from one generator (a run's own seed)."""

    def __init__(self, seed: int, size: int) -> None:
        self._rng = np.random.default_rng(seed)
        self._size = size

    def draw(self) -> FloatArray:
        return self._rng.normal(0.0, 1.0, size=self._size)


class _JointStreams:
    """One generator per joint, so that a joint's noise does not depend on how many joints share
    the sensor: in a sweep a joint is a run, and its noise must be the same whatever the chunk it
    falls in. Joint j's draws are [q_j, theta_m_j] per sample, the order of a one-joint sensor
    seeded with seeds[j]. Drawn in blocks: one generator call per joint every BLOCK samples."""

    BLOCK = 512

    def __init__(self, seeds: Union[Sequence[int], np.ndarray], n: int) -> None:
        if len(seeds) != n:
            raise ValueError(f'{len(seeds)} noise seeds for {n} joints')
        self._seeds = [int(s) for s in seeds]
        self._rngs: list = []  # made at the first draw: a sensor without noise never draws
        self._block = np.empty((0, 0, 2))
        self._next = 0

    def draw(self) -> FloatArray:
        if not self._rngs:
            self._rngs = [np.random.default_rng(s) for s in self._seeds]
        if self._next == self._block.shape[1]:
            self._block = np.stack([r.normal(0.0, 1.0, size=(self.BLOCK, 2)) for r in self._rngs])
            self._next = 0
        pair = self._block[:, self._next, :]
        self._next += 1
        return np.concatenate([pair[:, 0], pair[:, 1]])


class Sensor:
    def __init__(
        self,
        n: int,
        resolution: float = 0.0,
        noise: float = 0.0,
        velocity: str = 'filtered',
        cutoff_hz: float = 20.0,
        seed: Union[int, Sequence[int], np.ndarray] = 0,
    ) -> None:
        if velocity not in VELOCITY_MODES:
            raise ValueError(f'velocity mode {velocity!r} is not one of {VELOCITY_MODES}')
        self.n = n
        self.resolution = float(resolution)
        self.noise = float(noise)
        self.velocity = velocity
        self.cutoff_hz = float(cutoff_hz)
        self._noise: Union[_OneStream, _JointStreams] = (
            _OneStream(int(seed), 2 * n)
            if isinstance(seed, (int, np.integer))
            else _JointStreams(seed, n)
        )
        self._filter = VelocityFilter(cutoff_hz)
        # where q, theta_m and their rates sit in the state [q, q_dot, theta_m, theta_m_dot, I_a]
        self._positions = np.r_[0:n, 2 * n : 3 * n]
        self._rates = self._positions + n

    def _adc(self, p):
        if self.noise > 0:
            p = p + self.noise * self._noise.draw()
        if self.resolution > 0:
            p = self.resolution * np.round(p / self.resolution)
        return p

    def reset(self) -> None:
        self._filter.reset()

    def measure(self, x: Vector, dt: float) -> 'Measurement':
        """The measurement of state x, dt seconds after the previous one."""
        x = np.asarray(x, dtype=float)
        positions = self._adc(x[self._positions])
        exact = x[self._rates]
        # the filter starts from the true velocity (the rig starts at rest)
        velocities = (
            exact if self.velocity == 'exact' else self._filter.update(positions, dt, exact)
        )
        n = self.n
        return Measurement(positions[:n], velocities[:n], positions[n:], velocities[n:])
