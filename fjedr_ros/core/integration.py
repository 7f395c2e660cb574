"""Exponential integration of x' = A x + N(t, x) with A constant over a step (ETDRK4).

The stiff modes of the FJEDR (armature L/R, the motor-side spring) are linear, so they go into A
and are integrated exactly; N carries what is left (gravity, Coriolis, the change of D(q)), which
is slow. Cox & Matthews' fourth-order scheme, with the phi-functions from one matrix exponential
of an augmented matrix (scipy.linalg.expm), which also copes with a singular A.
"""

import math
from typing import Callable, List, Optional

import numpy as np
from .types import FloatArray

__all__ = [
    'phi_functions',
    'EIGENVECTOR_CONDITION_LIMIT',
    'eigen_coefficients',
    'ETDRK4',
    'LowRankETDRK4',
    'zero_order_hold_reference',
]


def phi_functions(a: FloatArray, h: float, order: int = 3) -> List[FloatArray]:
    """[exp(hA), phi_1(hA), ..., phi_order(hA)] from one exponential of a block matrix.

    a may be a stack of matrices (..., m, m): each gets its own functions (independent systems)."""
    # here, not at the top: most plants take their coefficients from eigenvectors, and scipy.linalg
    # is a third of a node's start
    from scipy.linalg import expm

    m = a.shape[-1]
    big = np.zeros(a.shape[:-2] + ((order + 1) * m, (order + 1) * m))
    big[..., :m, :m] = a * h
    for k in range(order):
        big[..., k * m : (k + 1) * m, (k + 1) * m : (k + 2) * m] = np.eye(m)
    e = expm(big)
    return [e[..., :m, k * m : (k + 1) * m] for k in range(order + 1)]


# the largest condition number of A's eigenvectors for which the coefficients come from them
EIGENVECTOR_CONDITION_LIMIT = 1e6


_PHI3_SERIES = [1.0 / math.factorial(j + 3) for j in range(22)]


def _scalar_phi(z: np.ndarray) -> List[np.ndarray]:
    """exp(z), phi_1(z), phi_2(z), phi_3(z) of complex scalars, by their Taylor series where
    |z| < 1 (the closed forms lose digits there to cancellation)."""
    small = np.abs(z) < 1.0
    zs = np.where(small, 1.0, z)  # the closed forms, where they are used
    e = np.exp(zs)
    out = [
        np.exp(z),
        (e - 1.0) / zs,
        (e - 1.0 - zs) / zs**2,
        (e - 1.0 - zs - zs**2 / 2.0) / zs**3,
    ]
    if small.any():
        zk = z[small]
        # phi_3(z) = sum_j z^j / (j + 3)! by Horner (22 terms: double precision for |z| < 1), then
        # phi_k(z) = z phi_(k+1)(z) + 1/k! down to phi_0 = exp
        phi = np.full_like(zk, _PHI3_SERIES[-1])
        for c in _PHI3_SERIES[-2::-1]:
            phi = phi * zk + c
        for k in (3, 2, 1, 0):
            out[k][small] = phi
            phi = phi * zk + 1.0 / math.factorial(k - 1) if k else phi
    return out


def eigen_coefficients(a: FloatArray, h: float) -> Optional[List[FloatArray]]:
    """ETDRK4's six coefficient matrices from A's eigenvectors, or None where they are too badly
    conditioned (a nearly defective A) for the result to be trusted.

    A = V diag(lambda) V^-1 gives f(hA) = V diag(f(h lambda)) V^-1 for every phi-function: one
    eigendecomposition of the m x m matrix instead of an exponential of a 4m x 4m one, which is
    what makes remaking an arm's integrator, as D(q) changes, cheap enough for six joints."""
    lam, v = np.linalg.eig(a)
    try:
        v_inv = np.linalg.inv(v)
    except np.linalg.LinAlgError:
        return None
    # the 1-norm condition number: no SVD beside the eigendecomposition
    if np.abs(v).sum(axis=0).max() * np.abs(v_inv).sum(axis=0).max() > EIGENVECTOR_CONDITION_LIMIT:
        return None
    e_half, p1_half, _, _ = _scalar_phi(lam * (h / 2))
    e_full, p1, p2, p3 = _scalar_phi(lam * h)
    weights = [
        e_half,
        (h / 2) * p1_half,
        e_full,
        h * (p1 - 3 * p2 + 4 * p3),
        h * 2 * (p2 - 2 * p3),
        h * (4 * p3 - p2),
    ]
    m = len(lam)
    # the six V diag(w) V^-1 in one product: (6m x m) @ (m x m)
    scaled = (v[None, :, :] * np.stack(weights)[:, None, :]).reshape(6 * m, m)
    return list((scaled @ v_inv).real.reshape(6, m, m))


class ETDRK4:
    """Coefficients of one ETDRK4 step of length h for the matrix A."""

    def __init__(self, a: FloatArray, h: float, method: str = 'auto') -> None:
        """method: 'eigen' (A's eigenvectors, where well conditioned), 'expm' (the augmented
        exponential, always), or 'auto': eigen where it can, else expm."""
        self.h = h
        made = eigen_coefficients(a, h) if a.ndim == 2 and method != 'expm' else None
        if method == 'eigen' and made is None:
            raise ValueError('A has no well-conditioned eigenvectors (or is a stack)')
        if made is not None:
            self.e_half, self.half_phi1, self.e_full, self.f1, self.f2, self.f3 = made
            return
        # one exponential, at h/2; the full step's functions by the doubling formulas
        # phi_k(2z) = 2^-k (e^z phi_k(z) + sum_j phi_j(z) / (k - j)!)  (Skaflestad & Wright 2009)
        e_half, phi1_half, phi2_half, phi3_half = phi_functions(a, h / 2, order=3)
        e_full = e_half @ e_half
        phi1 = (e_half @ phi1_half + phi1_half) / 2
        phi2 = (e_half @ phi2_half + phi1_half + phi2_half) / 4
        phi3 = (e_half @ phi3_half + phi1_half / 2 + phi2_half + phi3_half) / 8
        self.e_half = e_half
        self.half_phi1 = (h / 2) * phi1_half
        self.e_full = e_full
        self.f1 = h * (phi1 - 3 * phi2 + 4 * phi3)
        self.f2 = h * 2 * (phi2 - 2 * phi3)
        self.f3 = h * (4 * phi3 - phi2)

    def coefficients(self) -> List[FloatArray]:
        """The six matrices of a step, in the order step() uses them (core/native takes them)."""
        return [self.e_half, self.half_phi1, self.e_full, self.f1, self.f2, self.f3]

    def step(
        self, t: float, x: FloatArray, nonlinear: Callable[[float, FloatArray], FloatArray]
    ) -> FloatArray:
        """x(t + h) for x' = A x + nonlinear(t, x); with stacked A, x is (systems, m)."""
        h = self.h
        mv = _matvec if self.e_full.ndim == 2 else _stacked_matvec
        nx = nonlinear(t, x)
        ex = mv(self.e_half, x)
        a = ex + mv(self.half_phi1, nx)
        na = nonlinear(t + h / 2, a)
        b = ex + mv(self.half_phi1, na)
        nb = nonlinear(t + h / 2, b)
        c = mv(self.e_half, a) + mv(self.half_phi1, 2 * nb - nx)
        nc = nonlinear(t + h, c)
        return mv(self.e_full, x) + mv(self.f1, nx) + mv(self.f2, na + nb) + mv(self.f3, nc)


def _matvec(m, x):
    return m.dot(x)  # as m @ x, at half the call overhead on small operands


def _stacked_matvec(m, x):
    return np.einsum('rij,rj->ri', m, x)


class LowRankETDRK4:
    """ETDRK4 for x' = A x + G w(t, x) + G_u u, where w has few entries (G is m x r, r < m) and
    u is held constant over the step (a zero-order-hold input).

    The same scheme as ETDRK4, with each phi-coefficient multiplied by G once, here: a step then
    costs three m x m products and a few m x r ones, and w is evaluated on what it depends on.
    The scheme is linear in its forcing and exact for a constant one, so u's part is one product
    per stage with coefficients folded in advance (at the end, f1 + 2 f2 + f3 = h phi_1).

    As ETDRK4, A may be a stack of independent systems (systems, m, m), with G (systems, m, r)
    and x, w and u then (systems, m), (systems, r) and (systems, r_u)."""

    def __init__(
        self, a: FloatArray, g: FloatArray, h: float, g_u: Optional[FloatArray] = None
    ) -> None:
        full = ETDRK4(a, h)
        self.h = h
        self.e_half, self.e_full = full.e_half, full.e_full
        self.half_phi1 = full.half_phi1 @ g
        self.f1, self.f2, self.f3 = full.f1 @ g, full.f2 @ g, full.f3 @ g
        if g_u is not None:
            self.u_stage = full.half_phi1 @ g_u  # in a, b and c alike
            self.u_end = (full.f1 + 2 * full.f2 + full.f3) @ g_u
        if a.ndim == 3:  # a stack: each coefficient multiplies its own system's vector
            for name in ('e_half', 'e_full', 'half_phi1', 'f1', 'f2', 'f3', 'u_stage', 'u_end'):
                if hasattr(self, name):
                    setattr(self, name, _Stacked(getattr(self, name)))

    def step(
        self,
        t: float,
        x: FloatArray,
        w: Callable[[float, FloatArray], FloatArray],
        u: Optional[FloatArray] = None,
    ) -> FloatArray:
        # ndarray.dot: the same product as @, at half its call overhead on these small operands
        # (a stack's coefficients are _Stacked, whose dot is the per-system product)
        h, e_half, half_phi1 = self.h, self.e_half, self.half_phi1
        ku = 0.0 if u is None else self.u_stage.dot(u)
        wx = w(t, x)
        ex = e_half.dot(x) + ku
        a = ex + half_phi1.dot(wx)
        wa = w(t + h / 2, a)
        b = ex + half_phi1.dot(wa)
        wb = w(t + h / 2, b)
        c = e_half.dot(a) + half_phi1.dot(2 * wb - wx) + ku
        wc = w(t + h, c)
        out = self.e_full.dot(x) + self.f1.dot(wx) + self.f2.dot(wa + wb) + self.f3.dot(wc)
        return out if u is None else out + self.u_end.dot(u)


class _Stacked:
    """A stack of matrices (systems, m, k) whose dot multiplies each system's vector by its own
    matrix: LowRankETDRK4's step is then the same code for one system and for a stack."""

    def __init__(self, m: FloatArray) -> None:
        self.m = m

    def dot(self, x: FloatArray) -> FloatArray:
        return _stacked_matvec(self.m, x)


def zero_order_hold_reference(
    rhs: Callable[[float, FloatArray, FloatArray], FloatArray],
    x0: FloatArray,
    voltages: FloatArray,
    h: float,
    method: str = 'LSODA',
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> FloatArray:
    """The states at every sample of x' = rhs(t, x, v_k), v_k held over [kh, (k+1)h], by scipy's
    solve_ivp restarted at every sample: the reference the exponential integrator is judged by."""
    from scipy.integrate import solve_ivp

    x = np.asarray(x0, dtype=float)
    out = [x]
    for k, v in enumerate(voltages):
        sol = solve_ivp(
            lambda t, y: rhs(t, y, v), (k * h, (k + 1) * h), x, method=method, rtol=rtol, atol=atol
        )
        if not sol.success:
            raise RuntimeError(f'the reference solution failed at sample {k}: {sol.message}')
        x = sol.y[:, -1]
        out.append(x)
    return np.array(out)
