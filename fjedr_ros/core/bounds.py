"""The paper's stability bounds, evaluated on a run, and compared with what the run did.

FAT, Theorem 1 and Section 4.1: with mu <= min(lmin(Q) / (2 lmax(P)), sigma / lmax(Q_phi)),
    ||x(t)|| <= sqrt(V(t0)/lmin(P)) e^(-mu (t - t0)/2) + c_eps sup|eps_phi| + c_W ||W_phi||    (57)
    c_eps = sqrt(2 lmax(P)^2 / (mu lmin(P) lmin(Q))),  c_W = sqrt(sigma / (mu lmin(P)))
and the limits (58) for ||x|| and (59) for ||W~||. W_phi and eps_phi come from the least-squares
fit of the Fourier basis to the lumped uncertainty p(t) = u(t) - q_ddot(t) (eqs. 34-35) over the
analysis interval, q_ddot from the plant's true state.

DAFC, eq. (32): ||X|| is ultimately in Omega_X of radius
    beta = 2 ||P_2|| K_v / lmin(Q) * (eps_c + delta u_max / (1 - delta))
with K_v of eq. (8), delta of Lemma 1 from the limiter's input, and eps_c the largest error of the
least-squares fit of the nine-rule fuzzy system to the ideal control of eq. (15),
u* = K_v^-1 (x2_dot + kd x2 + kp x1) + v (eqs. 6, 15, 19).

Where a premise fails the result says so instead of giving a number.
"""

from dataclasses import dataclass, field

from typing import TYPE_CHECKING, Any, Dict, List, Optional, Tuple

import numpy as np

from .builders import build_controller, build_plant, build_trajectory
from .config import PLANT_NODE, TRAJECTORY_NODE
from .types import FloatArray

__all__ = [
    'extremes',
    'BoundCheck',
    'least_squares',
    'fat_bounds',
    'dafc_bounds',
    'analyse_run',
]

if TYPE_CHECKING:
    from .config import ExperimentConfig
    from .simulation import SimulationResult


def extremes(matrix: FloatArray) -> Tuple[float, float]:
    """(smallest, largest) eigenvalue of a symmetric matrix."""
    w = np.linalg.eigvalsh(matrix)
    return float(w[0]), float(w[-1])


@dataclass
class BoundCheck:
    controller: str
    joint: int
    interval: tuple
    holds: Optional[bool] = None  # the run stays inside the bound (None: no bound)
    premise: str = ''  # why there is no bound, if there is none
    quantities: dict = field(default_factory=dict)
    bound: Optional[float] = None  # the ultimate bound (eq. 58 or beta)
    observed: Optional[float] = None  # the largest ||x|| (||X||) after the run entered the bound
    entered_at: Optional[float] = None
    envelope: Optional[np.ndarray] = None  # the bound over time (FAT: eq. 57; DAFC: beta)
    norm: Optional[np.ndarray] = None  # ||x(t)|| or ||X(t)|| over the interval
    t: Optional[np.ndarray] = None

    @property
    def ratio(self) -> Optional[float]:
        return None if self.bound is None or not self.observed else self.bound / self.observed

    def summary(self) -> Dict[str, Any]:
        out = {
            'controller': self.controller,
            'joint': self.joint,
            'interval': list(self.interval),
            'holds': self.holds,
            'premise': self.premise or None,
            'bound': self.bound,
            'observed': self.observed,
            'ratio': self.ratio,
            'entered_at': self.entered_at,
        }
        out.update({k: float(v) for k, v in self.quantities.items()})
        return out


def least_squares(basis: FloatArray, target: FloatArray) -> Tuple[FloatArray, FloatArray]:
    """Best weights and the residual of target ~ basis @ w."""
    w = np.asarray(np.linalg.lstsq(basis, target, rcond=None)[0], dtype=float)
    return w, target - basis @ w


def _enter_and_stay(t, norm, radius):
    """(first time after which norm stays <= radius, the largest norm from then on)."""
    outside = np.nonzero(norm > radius)[0]
    if len(outside) == 0:
        return float(t[0]), float(norm.max())
    last = outside[-1]
    if last == len(t) - 1:
        return None, None
    return float(t[last + 1]), float(norm[last + 1 :].max())


def fat_bounds(
    t: FloatArray,
    x: FloatArray,
    uncertainty: FloatArray,
    basis: FloatArray,
    p: FloatArray,
    q: FloatArray,
    q_phi: FloatArray,
    sigma: float,
    w_hat0: FloatArray,
    joint: int = 0,
) -> BoundCheck:
    """Eqs. (54)-(59) on one joint over the samples given (t0 = t[0]).

    x: (k, 2) the error state [e, e_dot]; uncertainty: (k,) p(t); basis: (k, Y) Z(t);
    p, q: P and Q of eq. (46); q_phi: Q_phi (Y x Y); w_hat0: the estimate at t0.
    """
    check = BoundCheck('fat', joint, (float(t[0]), float(t[-1])), t=t)
    w_star, eps = least_squares(basis, uncertainty)
    lmin_p, lmax_p = extremes(p)
    lmin_q, _ = extremes(q)
    lmin_qphi, lmax_qphi = extremes(q_phi)
    eps_sup = float(np.max(np.abs(eps)))
    check.norm = np.linalg.norm(x, axis=1)
    check.quantities = {
        'eps_phi_sup': eps_sup,
        'W_phi_norm': float(np.linalg.norm(w_star)),
        'uncertainty_sup': float(np.max(np.abs(uncertainty))),
        'lambda_min_P': lmin_p,
        'lambda_max_P': lmax_p,
        'lambda_min_Q': lmin_q,
        'sigma': float(sigma),
    }
    mu = min(lmin_q / (2 * lmax_p), sigma / lmax_qphi)
    check.quantities['mu'] = mu
    if mu <= 0:
        check.premise = (
            f'sigma_phi = {sigma:g}: mu = 0 and eqs. (57)-(59) give no finite bound '
            f'(Result 1 needs eps_phi = 0; the fit leaves sup|eps_phi| = {eps_sup:.3g})'
        )
        return check
    w_tilde0 = w_star - w_hat0
    v0 = float(x[0] @ p @ x[0] + w_tilde0 @ q_phi @ w_tilde0)
    c_eps = np.sqrt(2 * lmax_p**2 / (mu * lmin_p * lmin_q))
    c_w = np.sqrt(sigma / (mu * lmin_p))
    ultimate = c_eps * eps_sup + c_w * np.linalg.norm(w_star)  # (58)
    check.quantities['W_tilde_limit'] = float(
        np.sqrt(2 * lmax_p**2 / (mu * lmin_qphi * lmin_q)) * eps_sup
        + np.sqrt(sigma / (mu * lmin_qphi)) * np.linalg.norm(w_star)
    )  # (59)
    check.envelope = np.sqrt(v0 / lmin_p) * np.exp(-mu * (t - t[0]) / 2) + ultimate  # (57)
    check.bound = float(ultimate)
    check.holds = bool(np.all(check.norm <= check.envelope * (1 + 1e-9)))
    check.entered_at, check.observed = _enter_and_stay(t, check.norm, ultimate)
    return check


def dafc_bounds(
    t: FloatArray,
    big_x: FloatArray,
    ideal_control: FloatArray,
    basis: FloatArray,
    p: FloatArray,
    q: FloatArray,
    k_v: float,
    limiter_input: FloatArray,
    u_max: float,
    joint: int = 0,
) -> BoundCheck:
    """Eq. (32) on one joint: big_x (k, 2) = [x1, x2]; ideal_control (k,) u*; basis (k, rules)."""
    check = BoundCheck('dafc', joint, (float(t[0]), float(t[-1])), t=t)
    y_star, eps = least_squares(basis, ideal_control)
    eps_c = float(np.max(np.abs(eps)))
    over = np.abs(limiter_input) > u_max
    delta = float(np.max(1 - u_max / np.abs(limiter_input[over]))) if np.any(over) else 0.0
    lmin_q, _ = extremes(q)
    p2 = float(np.linalg.norm(p[:, 1]))
    check.norm = np.linalg.norm(big_x, axis=1)
    check.quantities = {
        'eps_c': eps_c,
        'delta': delta,
        'K_v': float(k_v),
        'P2_norm': p2,
        'lambda_min_Q': lmin_q,
        'saturated_fraction': float(np.mean(over)),
    }
    if delta >= 1:
        check.premise = 'delta >= 1: Lemma 1 gives no bound on the dead zone'
        return check
    beta = 2 * p2 * k_v / lmin_q * (eps_c + delta * u_max / (1 - delta))
    check.bound = float(beta)
    check.envelope = np.full_like(t, beta)
    check.entered_at, check.observed = _enter_and_stay(t, check.norm, beta)
    check.holds = check.entered_at is not None  # ultimately in Omega_X: enters and stays
    return check


def analyse_run(
    config: 'ExperimentConfig', kind: str, result: 'SimulationResult', t0: Optional[float] = None
) -> List[BoundCheck]:
    """The bound checks (one per joint) of a simulated run from `simulate`, over t >= t0
    (default: the disturbance's start if there is one, else 0)."""
    if result.states is None or result.weights is None:
        raise ValueError(
            'analyse_run needs the states and weights of every sample (keep_states=True)'
        )
    plant_p = config.nodes[PLANT_NODE]
    plant = build_plant(plant_p)
    # Any: the DAFC's or the FAT's own gains are read below
    controller: Any = build_controller(
        kind, config.controller_params(kind), build_trajectory(config.nodes[TRAJECTORY_NODE])
    )
    n = plant.n
    if t0 is None:
        t0 = plant_p['disturbance.time'][0] if plant_p['disturbance.kind'] != 'none' else 0.0
    run = _Run(
        result=result,
        keep=result.t >= t0 - 1e-9,
        qdd=np.array(
            [plant.rhs(tk, x, v)[n : 2 * n] for tk, x, v in zip(result.t, result.states, result.v)]
        ),
        q_lyap=np.diag(np.asarray(config.controller_params(kind)['lyapunov_q'], dtype=float)),
        h=plant_p['sample_period'],
        states=result.states,
        weights=result.weights,
    )
    check = _fat_joint if kind == 'fat' else _dafc_joint
    return [check(run, plant, controller, j) for j in range(n)]


@dataclass
class _Run:
    """What every joint's check reads of one simulated run."""

    result: 'SimulationResult'
    keep: np.ndarray  # the samples at and after t0
    qdd: np.ndarray  # the link accelerations the plant computed at each sample
    q_lyap: np.ndarray
    h: float
    states: np.ndarray  # the result's, known to be there
    weights: np.ndarray


def _fat_joint(run: _Run, plant: Any, controller: Any, j: int) -> BoundCheck:
    r, keep = run.result, run.keep
    e, edot = r.controller_e[:, j], r.controller_edot[:, j]
    z = np.array([controller.basis(tk)[j] for tk in r.t])
    return fat_bounds(
        r.t[keep],
        np.stack([e, edot], axis=1)[keep],
        (r.u[:, j] - run.qdd[:, j])[keep],
        z[keep],
        controller.lyapunov_p[j],
        run.q_lyap,
        controller.adaptation_gain[j] * np.eye(z.shape[1]),
        controller.sigma[j],
        run.weights[keep][0, j],
        joint=j,
    )


def _dafc_joint(run: _Run, plant: Any, controller: Any, j: int) -> BoundCheck:
    r, keep, n = run.result, run.keep, plant.n
    e, edot = r.controller_e[:, j], r.controller_edot[:, j]
    m = plant.motors
    k_v = m.gear_ratio[j] * m.torque_constant[j] / (m.rotor_inertia[j] * m.resistance[j])  # (8)
    k1, kp, kd = controller.k1[j], controller.lyapunov_gains[0][j], controller.lyapunov_gains[1][j]
    integral = np.concatenate([[0.0], np.cumsum(e[:-1]) * run.h])  # as the controller integrates
    x1, x2 = e + k1 * integral, edot + k1 * e
    x2_dot = np.gradient(x2, r.t)
    ideal = (x2_dot + kd * x2 + kp * x1) / k_v + r.v[:, j]  # eq. (15)
    if controller.inputs == 'errors':
        inputs = zip(x1, x2)
    else:
        inputs = zip(run.states[:, j], run.states[:, n + j])
    psi = np.array([controller.basis(np.full(n, a), np.full(n, b))[j] for a, b in inputs])
    limiter_input = r.u[:, j] - np.array([plant.command_disturbance(tk)[j] for tk in r.t])
    return dafc_bounds(
        r.t[keep],
        np.stack([x1, x2], axis=1)[keep],
        ideal[keep],
        psi[keep],
        controller.lyapunov_p[j],
        run.q_lyap,
        k_v,
        limiter_input[keep],
        plant.u_max,
        joint=j,
    )
