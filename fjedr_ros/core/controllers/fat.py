"""The regressor-free robust adaptive controller (FAT), eqs. (36), (38), (41), (43), (46).

u = q_d_ddot + Gd (q_d_dot - q_dot) + Gp (q_d - q) + W^T Z(t)           (36), (41)
dW/dt = Q_phi^-1 (Z H^T P x - sigma W),  x = [e, e_dot]                    (43)
with Z(t) = [1, sin wt, cos wt, ..., sin Hwt, cos Hwt] and P from (46).
"""

from typing import Dict, Optional

import numpy as np

from ..errors import ParameterError
from ..parameters import Param, Validation
from ..sensing import Measurement
from ..shared_params import (
    ADAPT,
    GAIN_CEILING,
    LYAPUNOV_Q,
    RATE_CEILING,
    nonnegative_per_joint,
    positive_per_joint,
    volts_per_joint,
)
from ..trajectory import Reference, Trajectory
from ..types import FloatArray, Vector
from .base import AdaptiveController, GainSetter, per_joint_array
from .plugin import ControllerPlugin, Tunable, Values, per_joint

__all__ = [
    'FATController',
    'FAT_PARAMS',
    'NODE',
    'fourier_periods',
    'build',
    'periods_for_the_node',
    'PLUGIN',
]


class FATController(AdaptiveController):
    run_time_gains = ('gamma_p', 'gamma_d', 'adaptation_gain', 'sigma')

    def __init__(
        self,
        n: int,
        *,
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
        self.gamma_p = per_joint_array(gamma_p, n)
        self.gamma_d = per_joint_array(gamma_d, n)
        self.omega = 2 * np.pi / np.broadcast_to(np.asarray(fourier_period, dtype=float), (n,))
        self.harmonics = int(harmonics)
        # k omega_i of each harmonic k of joint i: Z(t)'s arguments are these times t
        self._rates = self.omega[:, None] * np.arange(1, self.harmonics + 1)[None, :]
        self.adaptation_gain = np.broadcast_to(
            np.asarray(adaptation_gain, dtype=float), (n,)
        ).copy()
        self.sigma = per_joint_array(sigma, n)
        super().__init__(
            n, 1 + 2 * self.harmonics, (self.gamma_p, self.gamma_d), lyapunov_q, adapt, 0.0
        )
        # Only the constant term gets the initial weight: W(0) = [w0, 0, ..., 0]
        self.weights[:, 1:] = 0.0
        self.weights[:, 0] = np.broadcast_to(np.asarray(initial_weight, dtype=float), (n,))

    def run_time_setters(self) -> Dict[str, GainSetter]:
        return {
            'gamma_p': self._set_gamma_p,
            'gamma_d': self._set_gamma_d,
            'adaptation_gain': self._set_adaptation_gain,
            'sigma': self._set_sigma,
        }

    def _set_gamma_p(self, value: FloatArray) -> None:
        self.gamma_p = value
        self._set_lyapunov(self.gamma_p, self.gamma_d)  # Gamma_p, Gamma_d are A's, eq. (45)

    def _set_gamma_d(self, value: FloatArray) -> None:
        self.gamma_d = value
        self._set_lyapunov(self.gamma_p, self.gamma_d)

    def _set_adaptation_gain(self, value: FloatArray) -> None:
        self.adaptation_gain = value

    def _set_sigma(self, value: FloatArray) -> None:
        self.sigma = value

    def basis(self, t: float) -> FloatArray:
        """Z(t) per joint: shape (n, 1 + 2*harmonics)."""
        arg = self._rates * t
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


FAT_PARAMS = (
    LYAPUNOV_Q,
    ADAPT,
    positive_per_joint('gamma_p', 'Proportional gain Gamma_p, eq. (36)', '1/s^2', le=GAIN_CEILING),
    positive_per_joint('gamma_d', 'Derivative gain Gamma_d, eq. (36)', '1/s', le=RATE_CEILING),
    nonnegative_per_joint(
        'fourier_period',
        'Period of the Fourier basis (0: the reference\'s longest period)',
        's',
        le=1.0e4,
    ),
    Param(
        'harmonics',
        'integer',
        'Harmonics in the Fourier basis (2: the paper\'s five terms)',
        validation=Validation(ge=0, le=50),
    ),
    positive_per_joint(
        'adaptation_gain', 'Q_phi = adaptation_gain * I, eq. (43)', '', le=GAIN_CEILING
    ),
    nonnegative_per_joint('sigma', 'Sigma-modification sigma_phi, eq. (43)', '', le=1.0e3),
    volts_per_joint('initial_weight', 'Initial constant Fourier weight'),
)


NODE = 'fat_controller'  # PLUGIN.node, which errors here name before PLUGIN exists


def fourier_periods(p: Values, trajectory: Optional[Trajectory]) -> FloatArray:
    """fourier_period per joint, a 0 replaced by the reference's longest sine period."""
    periods = np.asarray(p['fourier_period'], dtype=float).copy()
    if trajectory is None:
        if np.any(periods == 0.0):
            raise ParameterError(
                f'{NODE}.fourier_period',
                'is 0 (take it from the trajectory), but this '
                'node does not see the trajectory: set the period in seconds',
            )
        return periods
    for i, joint in enumerate(trajectory.joints):
        if periods[i] == 0.0:
            if joint.fundamental_period == 0.0:
                raise ParameterError(
                    f'{NODE}.fourier_period',
                    f'is 0 for joint {i} but its reference has no sine to take it from',
                )
            periods[i] = joint.fundamental_period
    return periods


def build(p: Values, trajectory: Optional[Trajectory] = None) -> FATController:
    return FATController(
        len(p['joint_names']),
        **{name: per_joint(p, name) for name in FATController.run_time_gains},
        fourier_period=fourier_periods(p, trajectory),
        harmonics=p['harmonics'],
        lyapunov_q=p['lyapunov_q'],
        adapt=p['adapt'],
        initial_weight=per_joint(p, 'initial_weight'),
    )


def periods_for_the_node(p: Values, trajectory: Trajectory) -> Values:
    """A 0 period means "the trajectory's": the node cannot see the trajectory; the launcher
    can."""
    return {'fourier_period': [float(x) for x in fourier_periods(p, trajectory)]}


PLUGIN = ControllerPlugin(
    'fat',
    'FAT (proposed)',
    FAT_PARAMS,
    build,
    description='Regressor-free adaptive controller, a Fourier-series estimate: eqs. (34)-(46)',
    dynamic=FATController.run_time_gains,
    node_overrides=periods_for_the_node,
    colour='tab:blue',
    tunable=(
        Tunable('gamma_p', 10.0, 1000.0),
        Tunable('gamma_d', 2.0, 100.0),
        Tunable('adaptation_gain', 0.5, 500.0),
    ),
)
