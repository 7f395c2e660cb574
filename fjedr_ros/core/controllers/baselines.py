"""Baselines the paper does not have, to show what adaptation buys: registered as any plug-in.

PD: the FAT's error dynamics with no estimate, u = q_d_ddot + Gd e_dot + Gp e (eq. (36) with
W = 0): what the FAT and the DAFC reduce to with adaptation off and zero weights.

PID with anti-windup by conditional integration (clamping; Astrom & Hagglund, Advanced PID
Control, 3.5): v = kp e + kd e_dot + I, u = sat(v) at +-output_limit, dI/dt = ki e, except over
an interval in which growing I would push further into a limit: the actuator's (the voltage it
applied over that interval at +-u_limit, on the side I grows to: Measurement.applied, the plant's
report) or the PID's own output limit. Only the applied voltage tells the actuator's saturation:
the paper's disturbance enters the command before the limiter (v = sat(u - phi)), so a PID that
judged it by its own command would see none while the actuator sat at -12 V, and one clipped at
u_max could never command the ~65 V that rejecting the 60 V step takes. output_limit stays within
the plant's command_limit, beyond which a command is a fault.
"""

from typing import Any, Dict, Optional, Tuple

import numpy as np

from ..actuator import at_limit
from ..sensing import Measurement
from ..shared_params import (
    COMMAND_CEILING,
    GAIN_CEILING,
    RATE_CEILING,
    VOLTAGE_CEILING,
    positive_per_joint,
)
from ..trajectory import Reference
from ..types import FloatArray, Vector
from .base import ControllerState, GainSetter, apply_gain, per_joint_array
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

    def __init__(self, n: int) -> None:
        self.n = n
        self.weights = np.zeros((n, 0))
        self.reset()

    def set_gain(self, name: str, value: Vector) -> None:
        """Change one of the gains its plug-in declares dynamic while running.

        Raises:
            ValueError: `name` is not one of them.
        """
        apply_gain(self, self.run_time_setters(), name, value)

    def run_time_setters(self) -> Dict[str, GainSetter]:
        """Each gain that may change while it runs, with what changes it (a per-joint
        array)."""
        return {}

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

    def __init__(self, n: int, *, gamma_p: Vector, gamma_d: Vector) -> None:
        self.gamma_p = per_joint_array(gamma_p, n)
        self.gamma_d = per_joint_array(gamma_d, n)
        super().__init__(n)

    def run_time_setters(self) -> Dict[str, GainSetter]:
        return {'gamma_p': self._set_gamma_p, 'gamma_d': self._set_gamma_d}

    def _set_gamma_p(self, value: FloatArray) -> None:
        self.gamma_p = value

    def _set_gamma_d(self, value: FloatArray) -> None:
        self.gamma_d = value

    def step(
        self, t: float, dt: float, reference: Reference, measurement: Measurement
    ) -> FloatArray:
        e = reference.q - measurement.q
        edot = reference.qd - measurement.qdot
        u = reference.qdd + self.gamma_d * edot + self.gamma_p * e
        self._record(e, edot, u, np.zeros(self.n))
        return u


class PIDController(FixedGainController):
    gain_names = ('kp', 'ki', 'kd', 'u_limit', 'output_limit')
    uses_applied = True  # the anti-windup reads Measurement.applied (base.uses_applied)

    def __init__(
        self,
        n: int,
        *,
        kp: Vector,
        ki: Vector,
        kd: Vector,
        u_limit: Vector,
        output_limit: Vector,
    ) -> None:
        self.kp = per_joint_array(kp, n)
        self.ki = per_joint_array(ki, n)
        self.kd = per_joint_array(kd, n)
        self.u_limit = per_joint_array(u_limit, n)  # the actuator's: fixed while it runs
        self.output_limit = per_joint_array(output_limit, n)
        super().__init__(n)

    def run_time_setters(self) -> Dict[str, GainSetter]:
        return {'kp': self._set_kp, 'ki': self._set_ki, 'kd': self._set_kd}

    def _set_kp(self, value: FloatArray) -> None:
        self.kp = value

    def _set_ki(self, value: FloatArray) -> None:
        self.ki = value

    def _set_kd(self, value: FloatArray) -> None:
        self.kd = value

    def _reset_extra(self) -> None:
        self.integral = np.zeros(self.n)
        self._integral_rate = np.zeros(self.n)
        self._command = np.zeros(self.n)

    def _clamps(self, applied: Optional[FloatArray]) -> np.ndarray:
        """Per joint: the interval just passed is not integrated, because the integral would have
        grown towards a limit its command or the actuator sat at."""
        towards = np.sign(self._integral_rate)
        clamped = (np.abs(self._command) >= self.output_limit) & (
            np.sign(self._command) == towards
        )
        if applied is not None:  # saturated as ActuatorState.saturated reports it
            clamped |= at_limit(applied, self.u_limit) & (np.sign(applied) == towards)
        return clamped & (towards != 0)

    def step(
        self, t: float, dt: float, reference: Reference, measurement: Measurement
    ) -> FloatArray:
        # forward Euler over the interval just passed, as the adaptive laws
        if self._carry_over(dt):
            clamped = self._clamps(measurement.applied)
            self.integral = self.integral + dt * np.where(clamped, 0.0, self._integral_rate)
        e = reference.q - measurement.q
        edot = reference.qd - measurement.qdot
        v = self.kp * e + self.kd * edot + self.integral
        u = np.clip(v, -self.output_limit, self.output_limit)
        self._integral_rate = self.ki * e
        self._command = u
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
        'The actuator\'s limit u_max: an applied voltage at it stops the integral growing '
        'that way',
        'V',
        le=VOLTAGE_CEILING,
    ),
    positive_per_joint(
        'output_limit',
        'The largest command it gives (within the plant\'s command_limit, beyond which a command '
        'is a fault); the integral does not grow beyond it either',
        'V',
        le=COMMAND_CEILING,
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
    description='PID whose integral stops where the actuator (its report) or its output saturates',
    dynamic=('kp', 'ki', 'kd'),  # PIDController.run_time_setters
    baseline=True,
    colour='tab:green',
    tunable=(
        Tunable('kp', 10.0, 1000.0),
        Tunable('ki', 1.0, 1000.0),
        Tunable('kd', 2.0, 100.0),
    ),
)
