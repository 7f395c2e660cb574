"""Rigid-body link dynamics of eq. (1): D(q), C(q, q_dot) and g(q).

Angles are measured from the downward vertical (q = 0: the link hangs down), so that the single
link's gravity torque is mgl*sin(q).
"""

from typing import Protocol

import numpy as np
from .types import FloatArray, Vector

__all__ = [
    'GRAVITY',
    'RigidBody',
    'accelerations_from_terms',
    'SingleLink',
    'PlanarArm',
]

GRAVITY = 9.81  # m/s^2


class RigidBody(Protocol):
    """What the plant needs of a robot model: eq. (1)'s D(q), C(q, q_dot) and g(q)."""

    n: int
    constant_inertia: bool

    def inertia(self, q: Vector) -> FloatArray: ...

    def coriolis(self, q: Vector, qdot: Vector) -> FloatArray: ...

    def gravity(self, q: Vector) -> FloatArray: ...

    def accelerations(self, q: Vector, qdot: Vector, torque: Vector) -> FloatArray:
        """q_ddot of eq. (1)'s link side: D(q)^-1 (torque - C(q, q_dot) q_dot - g(q))."""
        ...


def accelerations_from_terms(
    robot: RigidBody, q: Vector, qdot: Vector, torque: Vector
) -> FloatArray:
    """q_ddot from D, C and g: what an analytic model does (a URDF model runs ABA instead)."""
    qdot = np.asarray(qdot, dtype=float)
    bias = robot.coriolis(q, qdot) @ qdot + robot.gravity(q)
    return np.asarray(
        np.linalg.solve(robot.inertia(q), np.asarray(torque, dtype=float) - bias), dtype=float
    )


class SingleLink:
    """One rigid link on a horizontal axis: D = inertia, C = 0, g(q) = mgl*sin(q)."""

    constant_inertia = True

    def __init__(self, inertia: float, mgl: float) -> None:
        self.n = 1
        self._inertia = np.array([[float(inertia)]])
        self._mgl = float(mgl)

    def inertia(self, q: Vector) -> FloatArray:
        return self._inertia

    def coriolis(self, q: Vector, qdot: Vector) -> FloatArray:
        return np.zeros((1, 1))

    def gravity(self, q: Vector) -> FloatArray:
        return self._mgl * np.sin(np.asarray(q, dtype=float))

    def accelerations(self, q: Vector, qdot: Vector, torque: Vector) -> FloatArray:
        return (np.asarray(torque) - self.gravity(q)) / self._inertia[0]


class PlanarArm:
    """An n-link serial arm moving in a vertical plane, revolute joints, relative joint angles.

    Link i has length lengths[i], mass masses[i], its centre of mass com[i] from joint i along
    the link, and inertia com_inertias[i] about that centre. C comes from the Christoffel symbols
    of D, so that D_dot - 2C is skew-symmetric.
    """

    constant_inertia = False

    def __init__(self, lengths: Vector, masses: Vector, com: Vector, com_inertias: Vector) -> None:
        self.lengths = np.asarray(lengths, dtype=float)
        self.masses = np.asarray(masses, dtype=float)
        self.com = np.asarray(com, dtype=float)
        self.com_inertias = np.asarray(com_inertias, dtype=float)
        self.n = len(self.lengths)
        n = self.n
        # lever[i, a]: the length from joint a towards the centre of link i (a <= i)
        self._lever = np.zeros((n, n))
        for i in range(n):
            self._lever[i, :i] = self.lengths[:i]
            self._lever[i, i] = self.com[i]
        # below[a, k] = 1 when joint k moves link a's absolute angle (k <= a)
        self._below = np.tril(np.ones((n, n)))
        # the rotational part of D: link i turns with every joint k <= i (constant)
        self._rotational = np.einsum('i,ik,ij->kj', self.com_inertias, self._below, self._below)
        # [m, i, k, a] = lever[i, a] below[a, m] below[a, k]: dJ[i, k]/dq_m is this against the
        # derivative of (cos phi_a, sin phi_a) by phi_a
        self._lever_below = np.einsum('ia,am,ak->mika', self._lever, self._below, self._below)

    def _jacobians(self, q):
        """Position Jacobians of every centre of mass, Jx[i, k], Jy[i, k], and absolute angles."""
        phi = self._below @ np.asarray(q, dtype=float)
        # dp_i/dphi_a = lever[i, a] * (cos phi_a, sin phi_a); dphi_a/dq_k = below[a, k]
        jx = (self._lever * np.cos(phi)) @ self._below
        jy = (self._lever * np.sin(phi)) @ self._below
        return phi, jx, jy

    def inertia(self, q: Vector) -> FloatArray:
        _, jx, jy = self._jacobians(q)
        # sum_i m_i (Jx_i^T Jx_i + Jy_i^T Jy_i) and the rotational part
        return (jx.T * self.masses) @ jx + (jy.T * self.masses) @ jy + self._rotational

    def inertia_derivatives(self, q: Vector) -> FloatArray:
        """dD/dq_m for every m, as an array [m, k, j]."""
        phi, jx, jy = self._jacobians(q)
        # d(cos phi_a)/dq_m = -sin(phi_a) below[a, m], d(sin phi_a)/dq_m = cos(phi_a) below[a, m]
        djx = self._lever_below.dot(-np.sin(phi))  # [m, i, k]
        djy = self._lever_below.dot(np.cos(phi))
        # dD_kj/dq_m = sum_i m_i (dJx[m, i, k] Jx[i, j] + dJy[m, i, k] Jy[i, j]) + its transpose
        half = np.einsum('mik,i,ij->mkj', djx, self.masses, jx) + np.einsum(
            'mik,i,ij->mkj', djy, self.masses, jy
        )
        return half + half.transpose(0, 2, 1)

    def coriolis(self, q: Vector, qdot: Vector) -> FloatArray:
        dd = self.inertia_derivatives(q)  # [m, k, j] = dD_kj/dq_m
        qdot = np.asarray(qdot, dtype=float)
        # c_kj = sum_m 1/2 (dD_kj/dq_m + dD_km/dq_j - dD_mj/dq_k) qdot_m
        term = dd + dd.transpose(2, 1, 0) - dd.transpose(1, 0, 2)
        # term[m, k, j] = dD_kj/dq_m + dD_km/dq_j - dD_mj/dq_k
        return 0.5 * np.einsum('mkj,m->kj', term, qdot)

    def gravity(self, q: Vector) -> FloatArray:
        # U = -sum_i m_i g y_i with y_i the height below the pivot; dU/dq_k = sum_i m_i g Jx... :
        # the centre of link i is at x = sum lever*sin(phi), y = -sum lever*cos(phi),
        # so dU/dq_k = sum_i m_i g dy_i/dq_k = sum_i m_i g jy[i, k]
        _, _, jy = self._jacobians(q)
        return GRAVITY * (self.masses @ jy)

    def accelerations(self, q: Vector, qdot: Vector, torque: Vector) -> FloatArray:
        """accelerations_from_terms' q_ddot from the same model in another form: with each centre's
        Jacobian as one complex row, J_i = d(x_i + 1j y_i)/dq = sum_a lever[i, a] exp(1j phi_a)
        below[a, :], D = sum_i m_i Re(J_i^H J_i) + the rotational part and C(q, q_dot) q_dot =
        sum_i m_i Re(J_i^H dJ_i/dt q_dot), where dJ_i/dt q_dot = 1j sum_a lever[i, a]
        exp(1j phi_a) phi_dot_a^2 (the rotational part's Jacobian is constant). Neither C nor
        dD/dq is made, as the plant calls this at every stage of every integrator step."""
        turn = np.exp(1j * np.cumsum(q))  # exp(1j phi_a), phi = below @ q
        levers = self._lever * turn
        jacobian = levers @ self._below
        weighted = jacobian.conj().T * self.masses
        inertia = (weighted @ jacobian).real + self._rotational
        centripetal = 1j * levers.dot(np.cumsum(qdot) ** 2)
        bias = (weighted @ centripetal).real + GRAVITY * (self.masses @ jacobian.imag)
        return np.linalg.solve(inertia, np.asarray(torque, dtype=float) - bias)
