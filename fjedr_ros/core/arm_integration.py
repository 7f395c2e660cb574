"""An arm's ETDRK4 (D(q) varies): its nonlinear part N = rhs - A x for the A of
FJEDRPlant.linear_part, in full (the general path) and in low-rank form (the default).

Only the link's accelerations are nonlinear (gravity, Coriolis, D(q) away from the D that A was
made at); the other rows of rhs are A's own, so that their N is the armature's input alone,
net / L. The low-rank form multiplies ETDRK4's coefficients once, when A is made, by the n columns
of the link's rows and the n of the armature's input, so that each stage takes n entries of N and
the held voltage as a constant input (integration.LowRankETDRK4).
"""

from typing import TYPE_CHECKING, Callable

import numpy as np

from .integration import ETDRK4, LowRankETDRK4
from .types import FloatArray, NetVoltage

if TYPE_CHECKING:  # plant.py imports this module
    from .plant import MotorParameters

__all__ = ['general_nonlinear_part', 'LowRankArm', 'low_rank_arm']

Accelerations = Callable[[FloatArray, FloatArray, FloatArray], FloatArray]  # q, q_dot, torque


def general_nonlinear_part(
    a: FloatArray,
    net: NetVoltage,
    motors: 'MotorParameters',
    friction: FloatArray,
    accelerations: Accelerations,
) -> Callable[[float, FloatArray], FloatArray]:
    """N(tau, y) = rhs - A y, all 5n entries: the same as rhs_net(y, net) - a @ y, in a fraction
    of its operations."""
    n = a.shape[0] // 5
    link = a[n : 2 * n]
    k, r, inv_l = motors.stiffness, motors.gear_ratio, 1.0 / motors.inductance

    def forcing(voltage: FloatArray) -> FloatArray:
        out = np.zeros(5 * n)
        out[4 * n :] = voltage * inv_l
        return out

    def with_link_rows(out: FloatArray, y: FloatArray) -> FloatArray:
        q, qd, th = y[:n], y[n : 2 * n], y[2 * n : 3 * n]
        out[n : 2 * n] = accelerations(q, qd, k * (r * th - q) - friction * qd) - link.dot(y)
        return out

    if callable(net):
        voltage_of_time = net

        def nonlinear(tau: float, y: FloatArray) -> FloatArray:
            return with_link_rows(forcing(voltage_of_time(tau)), y)
    else:
        constant = forcing(net)

        def nonlinear(tau: float, y: FloatArray) -> FloatArray:
            return with_link_rows(constant.copy(), y)

    return nonlinear


class LowRankArm:
    """The low-rank coefficients of one A, and the link's part of N for them."""

    def __init__(
        self,
        stepper: LowRankETDRK4,
        link_part: Callable[[float, FloatArray], FloatArray],
        voltage_of_time: bool,
    ) -> None:
        self.stepper, self.link_part, self.voltage_of_time = stepper, link_part, voltage_of_time

    def advance(self, t: float, x: FloatArray, net: NetVoltage, substeps: int) -> FloatArray:
        """x after `substeps` steps from t, for the net armature voltage `net` (held, or a
        function of time when voltage_of_time)."""
        hs, step, w = self.stepper.h, self.stepper.step, self.link_part
        if self.voltage_of_time:
            n = x.shape[0] // 5

            def with_voltage(tau: float, y: FloatArray) -> FloatArray:
                out = np.empty(2 * n)
                out[:n] = w(tau, y)
                out[n:] = net(tau)  # type: ignore[operator]
                return out

            for i in range(substeps):
                x = step(t + i * hs, x, with_voltage)
            return x
        for i in range(substeps):
            x = step(t + i * hs, x, w, net)  # type: ignore[arg-type]
        return x


def low_rank_arm(
    full: ETDRK4,
    a: FloatArray,
    hs: float,
    motors: 'MotorParameters',
    friction: FloatArray,
    accelerations: Accelerations,
    voltage_of_time: bool,
) -> LowRankArm:
    """The low-rank form of `full` (ETDRK4's coefficients for A = a over a step of hs), and
    w(y) = q_ddot(y) - A's link rows times y, with the joint torque K (r theta_m - q) - F q_dot
    and those rows in one product."""
    n = a.shape[0] // 5
    link_rows = np.zeros((5 * n, n))
    link_rows[n : 2 * n] = np.eye(n)
    armature = np.zeros((5 * n, n))
    armature[4 * n :] = np.diag(1.0 / motors.inductance)
    if voltage_of_time:
        stepper = LowRankETDRK4(a, np.hstack([link_rows, armature]), hs, full=full)
    else:
        stepper = LowRankETDRK4(a, link_rows, hs, g_u=armature, full=full)
    torque = np.zeros((n, 5 * n))
    torque[:, :n] = -np.diag(motors.stiffness)
    torque[:, n : 2 * n] = -np.diag(friction)
    torque[:, 2 * n : 3 * n] = np.diag(motors.stiffness * motors.gear_ratio)
    both = np.vstack([torque, a[n : 2 * n]])

    def w(tau: float, y: FloatArray) -> FloatArray:
        s = both.dot(y)
        return accelerations(y[:n], y[n : 2 * n], s[:n]) - s[n:]

    return LowRankArm(stepper, w, voltage_of_time)
