"""The regressor-free robust adaptive controller (FAT), eqs. (36), (38), (41), (43), (46).

u = q_d_ddot + Gd (q_d_dot - q_dot) + Gp (q_d - q) + W^T Z(t)           (36), (41)
dW/dt = Q_phi^-1 (Z H^T P x - sigma W),  x = [e, e_dot]                    (43)
with Z(t) = [1, sin wt, cos wt, ..., sin Hwt, cos Hwt] and P from (46).
"""

import numpy as np

from ..sensing import Measurement
from ..trajectory import Reference
from ..types import FloatArray, Vector
from .base import AdaptiveController


class FATController(AdaptiveController):
    _lyapunov_gain_names = ('gamma_p', 'gamma_d')

    def __init__(
        self,
        n: int,
        gamma_p: Vector,
        gamma_d: Vector,
        fourier_period: Vector,
        harmonics: int = 2,
        adaptation_gain: Vector = 50.0,
        sigma: Vector = 0.0,
        lyapunov_q: Vector = (1.0, 1.0),
        adapt: bool = True,
        initial_weight: Vector = 0.0,
    ) -> None:
        self.gamma_p = np.broadcast_to(np.asarray(gamma_p, dtype=float), (n,)).copy()
        self.gamma_d = np.broadcast_to(np.asarray(gamma_d, dtype=float), (n,)).copy()
        self.omega = 2 * np.pi / np.broadcast_to(np.asarray(fourier_period, dtype=float), (n,))
        self.harmonics = int(harmonics)
        self.adaptation_gain = np.broadcast_to(
            np.asarray(adaptation_gain, dtype=float), (n,)
        ).copy()
        self.sigma = np.broadcast_to(np.asarray(sigma, dtype=float), (n,)).copy()
        super().__init__(
            n, 1 + 2 * self.harmonics, (self.gamma_p, self.gamma_d), lyapunov_q, adapt, 0.0
        )
        # Only the constant term gets the initial weight: W(0) = [w0, 0, ..., 0]
        self.weights[:, 1:] = 0.0
        self.weights[:, 0] = np.broadcast_to(np.asarray(initial_weight, dtype=float), (n,))

    def basis(self, t: float) -> FloatArray:
        """Z(t) per joint: shape (n, 1 + 2*harmonics)."""
        k = np.arange(1, self.harmonics + 1)
        arg = self.omega[:, None] * k[None, :] * t
        z = np.empty((self.n, 1 + 2 * self.harmonics))
        z[:, 0] = 1.0
        z[:, 1::2] = np.sin(arg)
        z[:, 2::2] = np.cos(arg)
        return z

    def step(
        self, t: float, dt: float, reference: Reference, measurement: Measurement
    ) -> FloatArray:
        self._advance(dt)
        e = reference.q - measurement.q
        edot = reference.qd - measurement.qdot
        z = self.basis(t)
        estimate = np.add.reduce(
            self.weights * z, axis=1
        )  # .sum(axis=1), without its Python layer
        u = reference.qdd + self.gamma_d * edot + self.gamma_p * e + estimate
        if self.adapt:
            s = self._error_gradient(e, edot)
            self._weight_rate = (
                z * s[:, None] - self.sigma[:, None] * self.weights
            ) / self.adaptation_gain[:, None]
        self._record(e, edot, u, estimate)
        return u
