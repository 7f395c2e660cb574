"""The actuator limiter, eqs. (10)-(11): the one place where a voltage is saturated."""

import math

import numpy as np
from .disturbance import Disturbance
from .types import FloatArray, Vector

__all__ = [
    'SATURATION_TOLERANCE',
    'saturate',
    'at_limit',
    'dead_zone',
    'Actuator',
]

SATURATION_TOLERANCE = 1e-9  # V: an applied voltage this close to u_max counts as saturated


def saturate(u: Vector, u_max: float) -> FloatArray:
    """sat(u) = clip(u, -u_max, u_max), eq. (10). A non-finite input is not a voltage: 0 V."""
    u = np.asarray(u, dtype=float)
    # minimum/maximum rather than np.clip, a finite sum rather than isfinite for the usual case:
    # the same values, a fraction of the cost on the small arrays of a control step
    if math.isfinite(u.sum()):
        return np.minimum(np.maximum(u, -u_max), u_max)
    return np.where(np.isfinite(u), np.minimum(np.maximum(u, -u_max), u_max), 0.0)


def at_limit(v: Vector, u_max: Vector) -> np.ndarray:
    """Per joint, whether an applied voltage sat at the limit (within SATURATION_TOLERANCE: a
    rig's duty, turned back into volts, may round below u_max): what ActuatorState.saturated
    reports and the PID's anti-windup reads."""
    return np.abs(np.asarray(v, dtype=float)) >= np.asarray(u_max) - SATURATION_TOLERANCE


def dead_zone(u: Vector, u_max: float) -> FloatArray:
    """dzn(u, u_max) = u - sat(u): the part of the command the actuator cannot apply, eq. (11)."""
    u = np.asarray(u, dtype=float)
    return u - np.clip(u, -u_max, u_max)


class Actuator:
    """The amplifier seen from the command: v = sat(u - phi(t)), eq. (10), for a disturbance phi
    that enters before the limiter (the paper's software-injected step), with eq. (3)'s sign: a
    positive phi opposes a positive voltage at either entry. The plant and the rig bridge share
    it, so there is one limiter."""

    def __init__(self, u_max: float, command_disturbance: Disturbance) -> None:
        self.u_max = float(u_max)
        self.command_disturbance = command_disturbance

    def __call__(self, t: float, u: Vector) -> FloatArray:
        return saturate(np.asarray(u, dtype=float) - self.command_disturbance(t), self.u_max)
