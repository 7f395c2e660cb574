"""External disturbance phi(t) per joint: none, a step, or a sine (volts).

phi has the sign of eq. (3) wherever it enters: a positive phi opposes a positive voltage, in the
armature circuit (R I_a + L dI_a/dt + Kb theta_m_dot + phi = v) and at the amplifier's input
(v = sat(u - phi)) alike.

phi switches on at its start time (a step jumps there; a sine starts there with a kink), so an
integrator must not step across a start: `breakpoints` lists the starts inside an interval, and
`on_segment` gives phi on a piece of time that contains none, each joint on or off as at the
piece's start. A start at a sample instant thus belongs to the period that begins there.
"""

from bisect import bisect_right
from typing import Callable, List

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    'KINDS',
    'TIME_TOL',
    'FloatArray',
    'Disturbance',
    'starts_inside',
    'NO_DISTURBANCE',
]

KINDS = ('none', 'step', 'sine')
# k*h is not exactly a sample instant in floating point: a start within this of an interval's
# end is at that end (a step "at 15 s" belongs to the period starting at 1500*0.01).
TIME_TOL = 1e-9

FloatArray = NDArray[np.float64]


class Disturbance:
    """phi(t) = amplitude * s(t - time), a unit step or sin(2 pi f (t - time)); 0 before."""

    def __init__(
        self, kind: str, amplitude: ArrayLike, time: ArrayLike, frequency: float = 0.0
    ) -> None:
        if kind not in KINDS:
            raise ValueError(f'disturbance kind {kind!r} is not one of {KINDS}')
        self.kind = kind
        self.amplitude = np.atleast_1d(np.asarray(amplitude, dtype=float))
        self.time = np.atleast_1d(np.asarray(time, dtype=float))
        self.frequency = float(frequency)
        self._start = self.time - TIME_TOL
        self.starts: List[float] = sorted({float(s) for s in self.time}) if kind != 'none' else []
        self._zero = np.zeros_like(self.amplitude)
        self._step_values: dict = {}  # a step's value on each stretch between its starts

    @property
    def piecewise_constant(self) -> bool:
        """True when phi is constant between its starts (none, step)."""
        return self.kind != 'sine'

    def __call__(self, t: float) -> FloatArray:
        """phi at the instant t; a start at t counts (within TIME_TOL)."""
        if self.kind == 'none':
            return self._zero
        if self.kind == 'step':
            return self._step_from(t)
        return self._value(t, t >= self._start)

    def _step_from(self, start: float) -> FloatArray:
        """A step's value from `start` to its next start (one bisection, then a cached array)."""
        stretch = bisect_right(self.starts, start + TIME_TOL)
        value = self._step_values.get(stretch)
        if value is None:
            value = self._step_values[stretch] = self.amplitude * (start >= self._start)
        return value

    def _value(self, t: float, active: NDArray[np.bool_]) -> FloatArray:
        if self.kind == 'step':
            return self.amplitude * active
        return np.where(
            active, self.amplitude * np.sin(2 * np.pi * self.frequency * (t - self.time)), 0.0
        )

    def breakpoints(self, start: float, end: float) -> List[float]:
        """The starts strictly inside (start, end), farther than TIME_TOL from either end."""
        return starts_inside(self.starts, start, end)

    def on_segment(self, start: float) -> Callable[[float], FloatArray]:
        """phi on a piece of time from `start` that holds no breakpoint: which joints are on is
        decided once, at `start` (so a stage evaluated at the piece's far end does not see a
        start that lies there)."""
        if self.kind == 'none':
            zero = self._zero
            return lambda t: zero
        if self.kind == 'step':
            value = self._step_from(start)
            return lambda t: value
        active = start >= self._start
        return lambda t: self._value(t, active)

    def constant_on_segment(self, start: float) -> FloatArray:
        """phi on a piece from `start` without breakpoints, for a piecewise-constant phi."""
        if self.kind == 'sine':
            raise ValueError('a sine disturbance is not constant on a segment')
        return self._zero if self.kind == 'none' else self._step_from(start)


def starts_inside(starts: List[float], start: float, end: float) -> List[float]:
    """The sorted `starts` strictly inside (start, end), farther than TIME_TOL from either end: a
    start within TIME_TOL of a sample instant is at that instant, and splits nothing."""
    return [s for s in starts if start + TIME_TOL < s < end - TIME_TOL]


NO_DISTURBANCE = Disturbance('none', 0.0, 0.0)
