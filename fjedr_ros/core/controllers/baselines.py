"""Baselines the paper does not have, to show what adaptation buys: registered as any plug-in.

PD: the FAT's error dynamics with no estimate, u = q_d_ddot + Gd e_dot + Gp e (eq. (36) with
W = 0): what the FAT and the DAFC reduce to with adaptation off and zero weights.

PID with anti-windup (back-calculation, Astrom & Hagglund): v = kp e + kd e_dot + I,
u = sat(v) at +-u_limit, dI/dt = ki e + (u - v) / tracking_time. While the command is saturated
the integral is pulled back towards the value that just saturates it, so that it does not wind
up (under the paper's 60 V step it would otherwise grow for as long as the step lasts).
"""

from typing import Any, Optional, Tuple

import numpy as np

from ..parameters import Param, Validation
from ..sensing import Measurement
from ..shared_params import GAIN_CEILING, RATE_CEILING, VOLTAGE_CEILING, positive_per_joint
from ..trajectory import Reference
from ..types import FloatArray, Vector
from .base import ControllerState
from .plugin import ControllerPlugin, Tunable, Values, per_joint

__all__ = [
    'FixedGainController',
    'PDController',
    'PIDController',
    'PD_PARAMS',
    'PID_PARAMS',
    'build_pd',
    'build_pid',
    'PD_PLUGIN',
    'PID_PLUGIN',
]


class FixedGainController:
    """What a controller without adaptive weights shares: per-joint gains that may change while
    it runs, and its state after a step (no weights: an (n, 0) array)."""

    gain_names: Tuple[str, ...] = ()

    def __init__(self, n: int, **gains: Vector) -> None:
        self.n = n
        for name in self.gain_names:
            self.set_gain(name, gains[name])
        self.weights = np.zeros((n, 0))
        self.reset()

    def set_gain(self, name: str, value: Vector) -> None:
        """Change one of `gain_names` while running.

        Raises:
            ValueError: `name` is not one of `gain_names`.
        """
        if name not in self.gain_names:
            raise ValueError(
                f'{type(self).__name__} has the gains {", ".join(self.gain_names)}, not {name!r}'
            )
        setattr(self, name, np.broadcast_to(np.asarray(value, dtype=float), (self.n,)).copy())

    def reset(self) -> None:
        self.state: Optional[ControllerState] = None
        self._held = False
        self._reset_extra()

    def hold(self) -> None:
        """The previous command was not applied: the next step carries no integrator over its
        interval (base.hold_adaptation)."""
        self._held = True

    def _carry_over(self, dt: float) -> bool:
        """Whether the integrators are carried over the interval just passed (False once after a
        hold)."""
        held, self._held = self._held, False
        return dt > 0 and not held

    def _reset_extra(self) -> None:
        """Reset the controller's own integrator states."""

    def _record(
        self, e: FloatArray, edot: FloatArray, u: FloatArray, estimate: FloatArray
    ) -> None:
        self.state = ControllerState(e, edot, u, estimate, self.weights)


class PDController(FixedGainController):
    gain_names = ('gamma_p', 'gamma_d')
    gamma_p: FloatArray
    gamma_d: FloatArray

    def step(
        self, t: float, dt: float, reference: Reference, measurement: Measurement
    ) -> FloatArray:
        e = reference.q - measurement.q
        edot = reference.qd - measurement.qdot
        u = reference.qdd + self.gamma_d * edot + self.gamma_p * e
        self._record(e, edot, u, np.zeros(self.n))
        return u


class PIDController(FixedGainController):
    gain_names = ('kp', 'ki', 'kd', 'u_limit', 'tracking_time')
    kp: FloatArray
    ki: FloatArray
    kd: FloatArray
    u_limit: FloatArray
    tracking_time: FloatArray

    def _reset_extra(self) -> None:
        self.integral = np.zeros(self.n)
        self._integral_rate = np.zeros(self.n)

    def step(
        self, t: float, dt: float, reference: Reference, measurement: Measurement
    ) -> FloatArray:
        # forward Euler over the interval just passed, as the adaptive laws
        if self._carry_over(dt):
            self.integral = self.integral + dt * self._integral_rate
        e = reference.q - measurement.q
        edot = reference.qd - measurement.qdot
        v = self.kp * e + self.kd * edot + self.integral
        u = np.clip(v, -self.u_limit, self.u_limit)
        self._integral_rate = self.ki * e + (u - v) / self.tracking_time
        self._record(e, edot, u, self.integral)
        return u


PD_PARAMS = (
    positive_per_joint(
        'gamma_p', 'Proportional gain Gamma_p, as the FAT\'s', '1/s^2', le=GAIN_CEILING
    ),
    positive_per_joint(
        'gamma_d', 'Derivative gain Gamma_d, as the FAT\'s', '1/s', le=RATE_CEILING
    ),
)

PID_PARAMS = (
    positive_per_joint('kp', 'Proportional gain', 'V/rad', le=GAIN_CEILING),
    positive_per_joint('ki', 'Integral gain', 'V/(rad*s)', le=GAIN_CEILING),
    positive_per_joint('kd', 'Derivative gain', 'V*s/rad', le=RATE_CEILING),
    positive_per_joint(
        'u_limit',
        'The command limit the integral respects (the actuator\'s u_max)',
        'V',
        le=VOLTAGE_CEILING,
    ),
    Param(
        'tracking_time',
        'double[]',
        'Anti-windup tracking time constant T_t of the back-calculation',
        units='s',
        validation=Validation(gt=0.0, le=1.0e3, length='n'),
    ),
)


def _gains(p: Values, names: Tuple[str, ...]) -> dict:
    return {name: per_joint(p, name) for name in names}


def build_pd(p: Values, trajectory: Optional[Any] = None) -> PDController:
    return PDController(len(p['joint_names']), **_gains(p, PDController.gain_names))


def build_pid(p: Values, trajectory: Optional[Any] = None) -> PIDController:
    return PIDController(len(p['joint_names']), **_gains(p, PIDController.gain_names))


PD_PLUGIN = ControllerPlugin(
    'pd',
    'PD (baseline)',
    PD_PARAMS,
    build_pd,
    description='The FAT\'s error dynamics without its estimate (eq. (36) with W = 0)',
    dynamic=PDController.gain_names,
    baseline=True,
    colour='tab:gray',
    tunable=(Tunable('gamma_p', 10.0, 1000.0), Tunable('gamma_d', 2.0, 100.0)),
)

PID_PLUGIN = ControllerPlugin(
    'pid',
    'PID (baseline)',
    PID_PARAMS,
    build_pid,
    description='PID with back-calculation anti-windup at the actuator limit',
    dynamic=('kp', 'ki', 'kd', 'tracking_time'),
    baseline=True,
    colour='tab:green',
    tunable=(
        Tunable('kp', 10.0, 1000.0),
        Tunable('ki', 1.0, 1000.0),
        Tunable('kd', 2.0, 100.0),
    ),
)
