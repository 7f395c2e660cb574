"""External disturbance phi(t) per joint: none, a step, or a sine (volts)."""
import numpy as np

KINDS = ('none', 'step', 'sine')
# A step that starts at a sample instant must count at that instant despite rounding of k*h.
_TIME_TOL = 1e-9


class Disturbance:
    """phi(t) = amplitude * s(t), with s a unit step at `time` or sin(2*pi*frequency*(t - time))."""

    def __init__(self, kind, amplitude, time, frequency=0.0):
        if kind not in KINDS:
            raise ValueError(f'disturbance kind {kind!r} is not one of {KINDS}')
        self.kind = kind
        self.amplitude = np.atleast_1d(np.asarray(amplitude, dtype=float))
        self.time = np.atleast_1d(np.asarray(time, dtype=float))
        self.frequency = float(frequency)
        self._start = self.time - _TIME_TOL

    def __call__(self, t):
        if self.kind == 'none':
            return np.zeros_like(self.amplitude)
        active = t >= self._start
        if self.kind == 'step':
            return self.amplitude * active
        return np.where(active, self.amplitude * np.sin(2 * np.pi * self.frequency * (t - self.time)), 0.0)


NO_DISTURBANCE = Disturbance('none', 0.0, 0.0)
