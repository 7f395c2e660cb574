"""The decentralized direct adaptive fuzzy controller (DAFC), eqs. (14)-(17), (21), (27), (29).

u = y^T Psi(z1, z2)                                                        (14)
x1 = e + k1 int(e),  x2 = e_dot + k1 e                                     (16), (17)
dy/dt = alpha Psi B^T P X - leakage y,  X = [x1, x2]                       (29)
P from A^T P + P A = -Q with A = [[0, 1], [-kp, -kd]]                      (21), (27)

Psi: three Gaussian memberships per input, mu(z) = exp(-((z - c) / width)^2 / 2), nine rules with
product inference, centre-average defuzzification (Psi sums to one). The fuzzy inputs (z1, z2) are
(x1, x2) as in eq. (14) (`inputs='errors'`) or (q, q_dot) as Section 5 names them
(`inputs='states'`).
"""

from typing import Any, Dict, Optional

import numpy as np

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
from ..trajectory import Reference
from ..types import FloatArray, Vector
from .base import AdaptiveController, GainSetter, per_joint_array
from .plugin import ControllerPlugin, Tunable, Values, per_joint

__all__ = [
    'FUZZY_INPUTS',
    'DAFCController',
    'DAFC_PARAMS',
    'build',
    'PLUGIN',
]

FUZZY_INPUTS = ('errors', 'states')


class DAFCController(AdaptiveController):
    run_time_gains = ('alpha', 'leakage')

    def __init__(
        self,
        n: int,
        *,
        k1: Vector,
        kp: Vector,
        kd: Vector,
        alpha: Vector,
        centres_1: Vector,
        centres_2: Vector,
        width: float = 0.5,
        inputs: str = 'errors',
        lyapunov_q: Vector = (1.0, 1.0),
        leakage: Vector = 0.0,
        adapt: bool = True,
        initial_weight: Vector = 0.0,
    ) -> None:
        if inputs not in FUZZY_INPUTS:
            raise ValueError(f'fuzzy inputs {inputs!r} are not one of {FUZZY_INPUTS}')
        self.k1 = per_joint_array(k1, n)
        self.alpha = per_joint_array(alpha, n)
        self.leakage = per_joint_array(leakage, n)
        self.centres_1 = np.asarray(centres_1, dtype=float).reshape(n, -1)
        self.centres_2 = np.asarray(centres_2, dtype=float).reshape(n, -1)
        self.width = float(width)
        self.inputs = inputs
        if self.centres_1.shape != self.centres_2.shape:
            raise ValueError(
                f'centres_1 {self.centres_1.shape} and centres_2 {self.centres_2.shape} must give '
                'each input the same number of memberships'
            )
        # -((z - c) / width)^2 / 2 = z c / width^2 - c^2 / (2 width^2) - z^2 / (2 width^2):
        # the last term is common to an input's memberships and cancels when they are
        # normalized, so each membership's exponent is linear in z, slope * z + offset,
        # with shape (n, 2, memberships)
        centres = np.stack([self.centres_1, self.centres_2], axis=1)
        self._slope = centres / self.width**2
        self._offset = -0.5 * (centres / self.width) ** 2
        self._z = np.empty((n, 2, 1))
        rules = self.centres_1.shape[1] * self.centres_2.shape[1]
        super().__init__(n, rules, (kp, kd), lyapunov_q, adapt, initial_weight)

    def run_time_setters(self) -> Dict[str, GainSetter]:
        return {'alpha': self._set_alpha, 'leakage': self._set_leakage}

    def _set_alpha(self, value: FloatArray) -> None:
        self.alpha = value

    def _set_leakage(self, value: FloatArray) -> None:
        self.leakage = value

    def _reset_extra(self):
        self.error_integral = np.zeros(self.n)
        self._last_error = np.zeros(self.n)

    def _carry(self, dt):
        super()._carry(dt)
        self.error_integral = self.error_integral + dt * self._last_error

    def basis(self, z1: Vector, z2: Vector) -> FloatArray:
        """Psi per joint: normalized rule strengths, shape (n, rules). With product inference the
        sum over the rules of mu1 * mu2 is (sum mu1)(sum mu2), so Psi is the outer product of
        the two inputs' memberships, each normalized to sum to one. They are normalized in the log
        domain (the largest exponent is 0), as a softmax: far from every centre they would
        underflow, and the linear exponents could overflow."""
        z = self._z
        z[:, 0, 0], z[:, 1, 0] = z1, z2
        s = z * self._slope + self._offset
        m = np.exp(s - np.maximum.reduce(s, axis=2, keepdims=True))
        m = m / np.add.reduce(m, axis=2, keepdims=True)
        return (m[:, 0, :, None] * m[:, 1, None, :]).reshape(self.n, -1)

    def step(
        self, t: float, dt: float, reference: Reference, measurement: Measurement
    ) -> FloatArray:
        self._advance(dt)
        e = reference.q - measurement.q
        edot = reference.qd - measurement.qdot
        x1 = e + self.k1 * self.error_integral
        x2 = edot + self.k1 * e
        if self.inputs == 'errors':
            psi = self.basis(x1, x2)
        else:
            psi = self.basis(measurement.q, measurement.qdot)
        u = np.add.reduce(self.weights * psi, axis=1)  # .sum(axis=1), without its Python layer
        self._last_error = e
        if self.adapt:
            s = self._error_gradient(x1, x2)
            self._weight_rate = (
                psi * (self.alpha * s)[:, None] - self.leakage[:, None] * self.weights
            )
        self._record(e, edot, u, u)
        return u


DAFC_PARAMS = (
    LYAPUNOV_Q,
    ADAPT,
    positive_per_joint(
        'k1',
        'Integral weight k1 in x1 = e + k1*int(e), x2 = e_dot + k1*e, eqs. (16)-(17)',
        '1/s',
        le=RATE_CEILING,
    ),
    positive_per_joint('kp', 'kp of A, eq. (21)', '1/s^2', le=GAIN_CEILING),
    positive_per_joint('kd', 'kd of A, eq. (21)', '1/s', le=RATE_CEILING),
    positive_per_joint('alpha', 'Adaptation rate alpha, eq. (29)', '', le=GAIN_CEILING),
    nonnegative_per_joint(
        'leakage', 'Leakage (sigma-modification) of the fuzzy weights', '1/s', le=1.0e3
    ),
    Param(
        'fuzzy_inputs',
        'string',
        'Fuzzy inputs: (x1, x2) as eq. (14) or (q, q_dot) as Section 5',
        validation=Validation(one_of=FUZZY_INPUTS),
    ),
    Param(
        'membership_width',
        'double',
        'Gaussian membership width sigma',
        validation=Validation(gt=0.0, le=1.0e3),
    ),
    Param(
        'centres_1',
        'double[]',
        'Centres of the three memberships of the first input, per joint',
        validation=Validation(ge=-1.0e3, le=1.0e3, length='3n'),
    ),
    Param(
        'centres_2',
        'double[]',
        'Centres of the three memberships of the second input, per joint',
        validation=Validation(ge=-1.0e3, le=1.0e3, length='3n'),
    ),
    volts_per_joint('initial_weight', 'Initial value of every fuzzy weight'),
)


def build(p: Values, trajectory: Optional[Any] = None) -> DAFCController:
    return DAFCController(
        len(p['joint_names']),
        **{name: per_joint(p, name) for name in ('k1', 'kp', 'kd', 'alpha', 'leakage')},
        centres_1=per_joint(p, 'centres_1'),
        centres_2=per_joint(p, 'centres_2'),
        width=p['membership_width'],
        inputs=p['fuzzy_inputs'],
        lyapunov_q=p['lyapunov_q'],
        adapt=p['adapt'],
        initial_weight=per_joint(p, 'initial_weight'),
    )


PLUGIN = ControllerPlugin(
    'dafc',
    'DAFC',
    DAFC_PARAMS,
    build,
    description='Decentralized direct adaptive fuzzy controller, eqs. (14)-(29)',
    dynamic=DAFCController.run_time_gains,
    colour='tab:red',
    tunable=(
        Tunable('kp', 10.0, 1000.0),
        Tunable('kd', 2.0, 100.0),
        Tunable('alpha', 0.01, 100.0),
        Tunable('k1', 0.1, 10.0),
    ),
)
