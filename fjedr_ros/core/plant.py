"""The n-link flexible-joint electrically driven robot, eqs. (1)-(3).

State x = [q, q_dot, theta_m, theta_m_dot, I_a] (five blocks of n). Input: the applied armature
voltage v, held constant over a control period (zero-order hold). The actuator (`actuate`) turns a
command u into v through the one limiter, adding a disturbance that enters before it if configured;
a disturbance that enters the armature circuit, eq. (3), is part of `rhs`.
"""
from dataclasses import dataclass

import numpy as np

from .actuator import Actuator
from .disturbance import NO_DISTURBANCE
from .errors import SimulationError
from .integration import ETDRK4, LowRankETDRK4


@dataclass(frozen=True)
class MotorParameters:
    """Per-joint actuator and coupling constants of eqs. (1)-(3), each an array of n."""

    stiffness: np.ndarray          # K, N*m/rad
    gear_ratio: np.ndarray         # r, joint angle = r * motor angle
    rotor_inertia: np.ndarray      # J, kg*m^2
    rotor_damping: np.ndarray      # B, N*m*s/rad
    torque_constant: np.ndarray    # Km, N*m/A
    back_emf_constant: np.ndarray  # Kb, V*s/rad
    resistance: np.ndarray         # R, ohm
    inductance: np.ndarray         # L, H


class FJEDRPlant:
    """Link, motor and armature dynamics with a saturating voltage actuator."""

    INERTIA_REFRESH = 1e-3   # relative change of D(q) that makes an arm's integrator anew

    def __init__(self, robot, motors, link_friction, u_max,
                 armature_disturbance=NO_DISTURBANCE, command_disturbance=NO_DISTURBANCE,
                 substeps=1, low_rank=True):
        self.robot = robot
        self.n = robot.n
        self.motors = motors
        self.link_friction = np.asarray(link_friction, dtype=float)
        self.u_max = float(u_max)
        self.armature_disturbance = armature_disturbance
        self.command_disturbance = command_disturbance
        self.actuate_command = Actuator(u_max, command_disturbance)
        self.substeps = int(substeps)
        self.low_rank = bool(low_rank)   # False: the general path, for a test to compare
        self._steppers = {}
        self.refreshes = 0               # how many times the integrator was made (for the benchmarks)

    # -- the model ---------------------------------------------------------------------------
    def split(self, x):
        """(q, q_dot, theta_m, theta_m_dot, I_a) views of a state vector."""
        return np.asarray(x, dtype=float).reshape(5, self.n)

    def rhs(self, t, x, v):
        """dx/dt for the applied voltage v (already through the actuator)."""
        m = self.motors
        q, qd, th, thd, ia = self.split(x)
        coupling = m.stiffness * (m.gear_ratio * th - q)
        link_torque = (coupling - self.link_friction * qd
                       - self.robot.coriolis(q, qd) @ qd - self.robot.gravity(q))
        qdd = np.linalg.solve(self.robot.inertia(q), link_torque)
        thdd = (m.torque_constant * ia - m.rotor_damping * thd - m.gear_ratio * coupling) / m.rotor_inertia
        iad = (v - self.armature_disturbance(t) - m.resistance * ia
               - m.back_emf_constant * thd) / m.inductance
        return np.concatenate([qd, qdd, thd, thdd, iad])

    def linear_part(self, q):
        """The Jacobian of rhs without gravity and Coriolis, with D frozen at D(q)."""
        m, n = self.motors, self.n
        d_inv = np.linalg.inv(self.robot.inertia(q))
        k, r = np.diag(m.stiffness), np.diag(m.gear_ratio)
        eye, zero = np.eye(n), np.zeros((n, n))
        j_inv = np.diag(1.0 / m.rotor_inertia)
        l_inv = np.diag(1.0 / m.inductance)
        return np.block([
            [zero, eye, zero, zero, zero],
            [-d_inv @ k, -d_inv @ np.diag(self.link_friction), d_inv @ k @ r, zero, zero],
            [zero, zero, zero, eye, zero],
            [j_inv @ r @ k, zero, -j_inv @ r @ r @ k, -j_inv @ np.diag(m.rotor_damping),
             j_inv @ np.diag(m.torque_constant)],
            [zero, zero, zero, -l_inv @ np.diag(m.back_emf_constant), -l_inv @ np.diag(m.resistance)],
        ])

    # -- actuator and time stepping ----------------------------------------------------------
    def actuate(self, t, u):
        """The voltage the amplifier applies for command u: sat(u + phi_command(t)), eq. (10)."""
        return self.actuate_command(t, u)

    def input_matrix(self):
        """G with rhs = A x + G w for a robot of constant inertia (so C = 0, eq. (1)):
        w = [g(q), v - phi_armature(t)], entering q_ddot through -D^-1 and I_a_dot through 1/L."""
        n = self.n
        g = np.zeros((5 * n, 2 * n))
        g[n:2 * n, :n] = -np.linalg.inv(self.robot.inertia(np.zeros(n)))
        g[4 * n:, n:] = np.diag(1.0 / self.motors.inductance)
        return g

    def _low_rank_stepper(self, h):
        key = ('low_rank', h)
        if key not in self._steppers:
            n, g = self.n, self.input_matrix()
            a = self.linear_part(np.zeros(n))
            if self.armature_disturbance.kind == 'none':   # v is then a constant input over the step
                made = LowRankETDRK4(a, g[:, :n], h / self.substeps, g_u=g[:, n:])
            else:
                made = LowRankETDRK4(a, g, h / self.substeps)
            self._steppers[key] = made
        return self._steppers[key]

    def _gravity_of_state(self, t, x):
        return self.robot.gravity(x[:self.n])

    def _advance_low_rank(self, t, x, v, h):
        """advance() for a robot of constant inertia: the same ETDRK4, with only gravity (and a
        time-varying armature disturbance) as its nonlinear part."""
        stepper = self._low_rank_stepper(h)
        n, gravity = self.n, self.robot.gravity
        if self.armature_disturbance.kind == 'none':
            w, u = self._gravity_of_state, v
        else:
            def w(tau, y):
                return np.concatenate([gravity(y[:n]), v - self.armature_disturbance(tau)])
            u = None
        hs = h / self.substeps
        for i in range(self.substeps):
            x = stepper.step(t + i * hs, x, w, u)
        return x

    def _stepper(self, x, h):
        """The ETDRK4 coefficients and the matrix A they were made for.

        D(q) changes with the configuration: A is frozen at D(q) of the start of a control period
        and made again only once D has moved by more than INERTIA_REFRESH (relative, Frobenius)
        from the D it was made for. N = rhs - A x is exact for any A, so a slightly stale A only
        leaves a small stiff remainder to the explicit stages; the exponential of a 20n x 20n
        matrix each period is what made an arm's step cost grow with n^3."""
        if self.robot.constant_inertia and h in self._steppers:
            return self._steppers[h][:2]
        q = self.split(x)[0]
        d = self.robot.inertia(q)
        made = self._steppers.get(h)
        if made is not None and np.linalg.norm(d - made[2]) <= self.INERTIA_REFRESH * np.linalg.norm(made[2]):
            return made[:2]
        a = self.linear_part(q)
        made = (ETDRK4(a, h / self.substeps), a, d)
        self._steppers[h] = made
        self.refreshes += 1
        return made[:2]

    def advance(self, t, x, v, h):
        """The state after h seconds with v held (zero-order hold)."""
        x = np.asarray(x, dtype=float)
        v = np.asarray(v, dtype=float)
        if v.shape != (self.n,):
            v = np.full(self.n, v)
        if self.robot.constant_inertia and self.low_rank:
            x = self._advance_low_rank(t, x, v, h)
        else:
            stepper, a = self._stepper(x, h)

            def nonlinear(tau, y):
                return self.rhs(tau, y, v) - a @ y

            hs = h / self.substeps
            for i in range(self.substeps):
                x = stepper.step(t + i * hs, x, nonlinear)
        if not np.isfinite(x).all():
            raise SimulationError(f'the plant state became non-finite at t = {t + h:.6g} s')
        return x

    # -- equilibria and initial states ---------------------------------------------------------
    def rest_state(self, q, hold_current=True):
        """The state at rest at q with the coupling deflected to hold gravity, and the voltage
        that keeps it there. With hold_current=False the armature current starts at zero."""
        m = self.motors
        q = np.asarray(q, dtype=float)
        coupling = self.robot.gravity(q)            # K (r theta_m - q) = g(q)
        theta_m = (q + coupling / m.stiffness) / m.gear_ratio
        current = m.gear_ratio * coupling / m.torque_constant  # Km I_a = r K (r theta_m - q)
        v_hold = m.resistance * current
        if not hold_current:
            current = np.zeros_like(current)
        zeros = np.zeros(self.n)
        return np.concatenate([q, zeros, theta_m, zeros, current]), v_hold
