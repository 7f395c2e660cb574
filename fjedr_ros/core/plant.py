"""The n-link flexible-joint electrically driven robot, eqs. (1)-(3).

State x = [q, q_dot, theta_m, theta_m_dot, I_a] (five blocks of n). Input: the command u, held
over a control period (zero-order hold). The amplifier applies v(t) = sat(u - phi_command(t)) at
every instant (`actuate`: the one limiter); a disturbance that enters the armature circuit,
eq. (3), is part of `rhs`. Both follow eq. (3)'s sign. A period is integrated in pieces split at
every start of a disturbance inside it, so that no integration step crosses a discontinuity.
An arm's held-voltage pieces are stepped in one compiled call where it can be had (core/native).
"""

import math
from bisect import bisect_right
from dataclasses import dataclass, fields

from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np

from .actuator import Actuator, saturate
from .disturbance import NO_DISTURBANCE, TIME_TOL, starts_inside
from .errors import SimulationError
from .disturbance import Disturbance
from .integration import ETDRK4, LowRankETDRK4
from .native import CompiledPeriod, compiled_period
from .robot import RigidBody
from .types import FloatArray, NetVoltage, Vector

__all__ = [
    'MotorParameters',
    'MOTOR_FIELDS',
    'FJEDRPlant',
]


@dataclass(frozen=True)
class MotorParameters:
    """Per-joint actuator and coupling constants of eqs. (1)-(3), each an array of n."""

    stiffness: np.ndarray  # K, N*m/rad
    gear_ratio: np.ndarray  # r, joint angle = r * motor angle
    rotor_inertia: np.ndarray  # J, kg*m^2
    rotor_damping: np.ndarray  # B, N*m*s/rad
    torque_constant: np.ndarray  # Km, N*m/A
    back_emf_constant: np.ndarray  # Kb, V*s/rad
    resistance: np.ndarray  # R, ohm
    inductance: np.ndarray  # L, H


# the motor constants in the order of MotorParameters (each a parameter motor.<name>)
MOTOR_FIELDS = tuple(f.name for f in fields(MotorParameters))


class FJEDRPlant:
    """Link, motor and armature dynamics with a saturating voltage actuator."""

    def __init__(
        self,
        robot: RigidBody,
        motors: MotorParameters,
        link_friction: Vector,
        u_max: float,
        armature_disturbance: Disturbance = NO_DISTURBANCE,
        command_disturbance: Disturbance = NO_DISTURBANCE,
        substeps: int = 1,
        low_rank: bool = True,
        stiffness_left: float = 0.001,
        refresh_limit: float = 0.1,
        compiled: Optional[bool] = None,
    ) -> None:
        self.robot = robot
        self.n = robot.n
        self.motors = motors
        self.link_friction = np.asarray(link_friction, dtype=float)
        self.u_max = float(u_max)
        self.armature_disturbance = armature_disturbance
        self.command_disturbance = command_disturbance
        self.actuate_command = Actuator(u_max, command_disturbance)
        self._smooth = command_disturbance.kind == 'none' and armature_disturbance.kind == 'none'
        self._starts = sorted(set(command_disturbance.starts + armature_disturbance.starts))
        self._constant_phi = (
            command_disturbance.piecewise_constant and armature_disturbance.piecewise_constant
        )
        self._phi_between_starts: Dict[
            int, Tuple[Optional[FloatArray], Optional[FloatArray]]
        ] = {}  # for a piecewise-constant phi: (command, armature) phi, None if 0
        self.substeps = int(substeps)
        self.low_rank = bool(low_rank)  # False: the general path, for a test to compare
        # how much of the springs' stiffness an arm's integrator may leave to its explicit stages
        # once D(q) has moved: (relative change of D) * max(K / D_ii) * (h / substeps)^2
        self.stiffness_left = float(stiffness_left)
        self.refresh_limit = float(refresh_limit)  # and D(q) by at most this share
        self._steppers: Dict[Any, Any] = {}
        # an arm's period in one compiled call (core/native; None: where it can be had)
        self.compiled = compiled
        self._compiled: Optional[CompiledPeriod] = None
        self._integrator: Optional[str] = None
        self.refreshes = 0  # how many times the integrator was made (for the benchmarks)
        self._motor_side: Optional[FloatArray] = None  # linear_part's rows without D(q)
        j, coil = motors.rotor_inertia, motors.inductance
        self._per_rotor_and_coil = (
            motors.torque_constant / j,
            motors.rotor_damping / j,
            motors.gear_ratio / j,
            1.0 / coil,
            motors.resistance / coil,
            motors.back_emf_constant / coil,
        )

    # -- the model ---------------------------------------------------------------------------
    def split(self, x: Vector) -> FloatArray:
        """(q, q_dot, theta_m, theta_m_dot, I_a) views of a state vector."""
        return np.asarray(x, dtype=float).reshape(5, self.n)

    def rhs(self, t: float, x: Vector, v: FloatArray) -> FloatArray:
        """dx/dt for the applied voltage v (already through the actuator)."""
        return self.rhs_net(x, v - self.armature_disturbance(t))

    def rhs_net(self, x: Vector, net_voltage: Vector) -> FloatArray:
        """dx/dt for the net armature voltage v - phi_armature, eq. (3)."""
        m = self.motors
        q, qd, th, thd, ia = self.split(x)
        coupling = m.stiffness * (m.gear_ratio * th - q)
        qdd = self.robot.accelerations(q, qd, coupling - self.link_friction * qd)
        # eq. (2) and (3) divided through by J and L, with the quotients made once (__init__)
        km_j, b_j, r_j, inv_l, r_l, kb_l = self._per_rotor_and_coil
        thdd = km_j * ia - b_j * thd - r_j * coupling
        iad = np.asarray(net_voltage) * inv_l - r_l * ia - kb_l * thd
        return np.concatenate([qd, qdd, thd, thdd, iad])

    def linear_part(self, q: Vector, inertia: Optional[FloatArray] = None) -> FloatArray:
        """The Jacobian of rhs without gravity and Coriolis, with D frozen at D(q) (`inertia`: D(q)
        when the caller has it)."""
        m, n = self.motors, self.n
        if self._motor_side is None:  # the rows that do not depend on q, made once
            a = np.zeros((5 * n, 5 * n))
            k, r = m.stiffness, m.gear_ratio
            a[:n, n : 2 * n] = np.eye(n)
            a[2 * n : 3 * n, 3 * n : 4 * n] = np.eye(n)
            rows = slice(3 * n, 4 * n)
            a[rows, :n] = np.diag(r * k / m.rotor_inertia)
            a[rows, 2 * n : 3 * n] = np.diag(-r * r * k / m.rotor_inertia)
            a[rows, 3 * n : 4 * n] = np.diag(-m.rotor_damping / m.rotor_inertia)
            a[rows, 4 * n :] = np.diag(m.torque_constant / m.rotor_inertia)
            a[4 * n :, 3 * n : 4 * n] = np.diag(-m.back_emf_constant / m.inductance)
            a[4 * n :, 4 * n :] = np.diag(-m.resistance / m.inductance)
            self._motor_side = a
        a = self._motor_side.copy()
        d_inv = np.linalg.inv(self.robot.inertia(q) if inertia is None else inertia)
        # D^-1 times a diagonal matrix: its columns scaled
        a[n : 2 * n, :n] = -d_inv * m.stiffness
        a[n : 2 * n, n : 2 * n] = -d_inv * self.link_friction
        a[n : 2 * n, 2 * n : 3 * n] = d_inv * (m.stiffness * m.gear_ratio)
        return a

    # -- actuator and time stepping ----------------------------------------------------------
    def actuate(self, t: float, u: Vector) -> FloatArray:
        """The voltage the amplifier applies at the instant t for command u: sat(u - phi(t)),
        eq. (10) with eq. (3)'s sign of phi."""
        return self.actuate_command(t, u)

    def breakpoints(self, start: float, end: float) -> List[float]:
        """The instants inside (start, end) where a disturbance starts, in order."""
        return starts_inside(self._starts, start, end)

    def _constant_inputs(self, start: float, u: FloatArray) -> Tuple[FloatArray, FloatArray]:
        """For a piecewise-constant phi, on a piece from `start` without breakpoints: the applied
        voltage sat(u - phi_command) and the net armature voltage, that minus phi_armature."""
        if self._smooth:
            v = saturate(u, self.u_max)
            return v, v
        # phi changes only at its starts: one pair of values per stretch between them
        stretch = bisect_right(self._starts, start + TIME_TOL)
        phi = self._phi_between_starts.get(stretch)
        if phi is None:
            on_command = self.command_disturbance.constant_on_segment(start)
            on_armature = self.armature_disturbance.constant_on_segment(start)
            phi = (
                on_command if np.any(on_command) else None,
                on_armature if np.any(on_armature) else None,
            )
            self._phi_between_starts[stretch] = phi
        v = saturate(u if phi[0] is None else u - phi[0], self.u_max)
        return v, (v if phi[1] is None else v - phi[1])

    def net_armature_voltage(self, start: float, u: FloatArray) -> NetVoltage:
        """v - phi_armature on a piece of time from `start` without breakpoints, with u held:
        an array where it is constant there, else a function of time."""
        if self._constant_phi:
            return self._constant_inputs(start, u)[1]
        command, armature = self.command_disturbance, self.armature_disturbance
        phi_command, phi_armature = command.on_segment(start), armature.on_segment(start)
        u_max = self.u_max
        return lambda tau: saturate(u - phi_command(tau), u_max) - phi_armature(tau)

    def input_matrix(self) -> FloatArray:
        """G with rhs = A x + G w for a robot of constant inertia (so C = 0, eq. (1)):
        w = [g(q), v - phi_armature(t)], entering q_ddot through -D^-1 and I_a_dot through 1/L."""
        n = self.n
        g = np.zeros((5 * n, 2 * n))
        g[n : 2 * n, :n] = -np.linalg.inv(self.robot.inertia(np.zeros(n)))
        g[4 * n :, n:] = np.diag(1.0 / self.motors.inductance)
        return g

    def _low_rank_stepper(self, h, constant_input):
        key = ('low_rank', h, constant_input)
        if key not in self._steppers:
            n, g = self.n, self.input_matrix()
            a = self.linear_part(np.zeros(n))
            if constant_input:  # the net voltage is a constant input over the step
                made = LowRankETDRK4(a, g[:, :n], h / self.substeps, g_u=g[:, n:])
            else:
                made = LowRankETDRK4(a, g, h / self.substeps)
            self._steppers[key] = made
        return self._steppers[key]

    def _gravity_of_state(self, t, x):
        return self.robot.gravity(x[: self.n])

    def _advance_low_rank(self, t, x, net, h):
        """A piece for a robot of constant inertia: the same ETDRK4, with only gravity (and a
        time-varying net armature voltage) as its nonlinear part."""
        n, gravity = self.n, self.robot.gravity
        if callable(net):
            stepper = self._low_rank_stepper(h, False)

            def w(tau, y):
                return np.concatenate([gravity(y[:n]), net(tau)])

            u = None
        else:
            stepper = self._low_rank_stepper(h, True)
            w, u = self._gravity_of_state, net
        hs = h / self.substeps
        for i in range(self.substeps):
            x = stepper.step(t + i * hs, x, w, u)
        return x

    def _stepper(self, x, h):
        """The ETDRK4 coefficients and the A they were made for: A at D(q) of a period's start,
        made again once an entry D_ij has moved by more than sqrt(D_ii D_jj) stiffness_left /
        (max(K / D_ii) (h / substeps)^2), at most refresh_limit: N = rhs - A x is exact for any
        A, so a slightly stale A leaves the explicit stages a small stiff remainder."""
        if self.robot.constant_inertia and h in self._steppers:
            return self._steppers[h][:2]
        q = self.split(x)[0]
        d = self.robot.inertia(q)
        made = self._steppers.get(h)
        if made is not None and (np.abs(d - made[2]) <= made[3]).all():
            return made[:2]
        a = self.linear_part(q, d)
        # each entry D_ij against sqrt(D_ii D_jj), so that a wrist's small inertias count as much
        # as a shoulder's large ones; the stiffer the springs for the step, the smaller the change
        diagonal = np.diag(d)
        hs = h / self.substeps
        stiffness = float(np.max(self.motors.stiffness / diagonal)) * hs * hs
        allowed = min(self.stiffness_left / stiffness, self.refresh_limit) * np.sqrt(
            np.outer(diagonal, diagonal)
        )
        made = (ETDRK4(a, hs), a, d, allowed)
        self._steppers[h] = made
        self.refreshes += 1
        return made[:2]

    def advance(self, t: float, x: Vector, u: Vector, h: float) -> FloatArray:
        """The state after h seconds with the command u held (zero-order hold); the amplifier
        applies sat(u - phi_command) at every instant, so an already saturated voltage may be
        given for u when no disturbance enters at the command."""
        x = np.asarray(x, dtype=float)
        u = self._command(u)
        cuts = self.breakpoints(t, t + h) if self._starts else None
        if not cuts:
            x = self.advance_piece(t, x, u, h)
        else:
            edges = [t] + cuts + [t + h]
            for start, end in zip(edges[:-1], edges[1:]):
                x = self.advance_piece(start, x, u, end - start)
        return self._finite(x, t + h)

    def advance_at_zero_volts(self, t: float, x: Vector, h: float) -> FloatArray:
        """The state after h seconds with the amplifier at 0 V: a safety hold (a stale command,
        strangers on the command topic) cuts the command path, a disturbance entering at the
        command with it; one entering at the armature still acts."""
        x = np.asarray(x, dtype=float)
        cuts = self.breakpoints(t, t + h) if self._starts else []
        edges = [t] + cuts + [t + h]
        phi = self.armature_disturbance
        for start, end in zip(edges[:-1], edges[1:]):
            if phi.piecewise_constant:
                net: NetVoltage = -phi.constant_on_segment(start)
            else:
                on = phi.on_segment(start)
                net = lambda tau, on=on: -on(tau)  # noqa: E731
            x = self._integrate(start, x, net, end - start)
        return self._finite(x, t + h)

    def actuate_and_advance(
        self, t: float, x: Vector, u: Vector, h: float
    ) -> Tuple[FloatArray, FloatArray]:
        """actuate(t, u) and advance(t, x, u, h) at once: the voltage applied at t, and the state
        after h; the limiter is evaluated once where the input is constant over the period."""
        u = self._command(u)
        if not self._constant_phi or (self._starts and self.breakpoints(t, t + h)):
            return self.actuate(t, u), self.advance(t, x, u, h)
        v, net = self._constant_inputs(t, u)
        return v, self._finite(self._integrate(t, np.asarray(x, dtype=float), net, h), t + h)

    def _command(self, u: Vector) -> FloatArray:
        u = np.asarray(u, dtype=float)
        return u if u.shape == (self.n,) else np.full(self.n, u)

    @staticmethod
    def _finite(x: FloatArray, t: float) -> FloatArray:
        if not math.isfinite(x.sum()) and not np.isfinite(x).all():  # the cheap test first
            raise SimulationError(f'the plant state became non-finite at t = {t:.6g} s')
        return x

    def advance_piece(self, t: float, x: FloatArray, u: FloatArray, h: float) -> FloatArray:
        """advance() over a piece of time that holds no breakpoint."""
        return self._integrate(t, x, self.net_armature_voltage(t, u), h)

    def _nonlinear_part(
        self, a: FloatArray, net: NetVoltage
    ) -> Callable[[float, FloatArray], FloatArray]:
        """N(tau, y) = rhs - A y for the A of linear_part: only the link's accelerations are
        nonlinear (gravity, Coriolis, D(q) away from the D that A was made at); the other rows of
        rhs are A's own, so that their N is the armature's input alone, net / L. The same as
        rhs_net(y, net) - a @ y, in a fraction of its operations (an arm's step is mostly
        these)."""
        n, m = self.n, self.motors
        link = a[n : 2 * n]
        accelerations = self.robot.accelerations
        k, r, friction, inv_l = m.stiffness, m.gear_ratio, self.link_friction, 1.0 / m.inductance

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

    def _integrate(self, t: float, x: FloatArray, net: NetVoltage, h: float) -> FloatArray:
        """x after h for the net armature voltage `net` (constant, or a function of time)."""
        if self.robot.constant_inertia and self.low_rank:
            return self._advance_low_rank(t, x, net, h)
        if not callable(net) and self.integrator == 'compiled':
            assert self._compiled is not None
            made = self._steppers.get(h)
            if made is not None and not self.robot.constant_inertia:
                # _stepper's test of D(q) in the library's call: None where D has moved
                x_next = self._compiled.advance_within(made, net, self.substeps, x)
                if x_next is not None:
                    return x_next
            self._stepper(x, h)
            return self._compiled.advance(self._steppers[h], net, self.substeps, x)
        stepper, a = self._stepper(x, h)
        nonlinear = self._nonlinear_part(a, net)
        hs = h / self.substeps
        for i in range(self.substeps):
            x = stepper.step(t + i * hs, x, nonlinear)
        return x

    @property
    def integrator(self) -> str:
        """'compiled' where an arm's periods go through core/native, else 'Python' and why."""
        if self._integrator is None:
            self._compiled, self._integrator = compiled_period(
                self.robot, self.motors, self.link_friction, self.compiled
            )
        return self._integrator

    # -- equilibria and initial states ---------------------------------------------------------
    def rest_state(self, q: Vector, hold_current: bool = True) -> Tuple[FloatArray, FloatArray]:
        """The state at rest at q with the coupling deflected to hold gravity, and the voltage
        that keeps it there. With hold_current=False the armature current starts at zero."""
        m = self.motors
        q = np.asarray(q, dtype=float)
        coupling = self.robot.gravity(q)  # K (r theta_m - q) = g(q)
        theta_m = (q + coupling / m.stiffness) / m.gear_ratio
        current = m.gear_ratio * coupling / m.torque_constant  # Km I_a = r K (r theta_m - q)
        v_hold = m.resistance * current
        if not hold_current:
            current = np.zeros_like(current)
        zeros = np.zeros(self.n)
        return np.concatenate([q, zeros, theta_m, zeros, current]), v_hold
