"""A sliding-mode voltage controller with a boundary layer, per joint:

    s = e_dot + lambda e
    u = q_d_ddot + lambda e_dot + k s + eta sat(s / boundary)

The first three terms are a PD law with a double pole at -lambda when k = lambda (the paper's
Gamma_p = 150, Gamma_d = 24.45 are lambda = k = 12.2); the switching term eta sat(s / boundary)
pushes the error onto the surface s = 0 against a bounded uncertainty of up to eta volts, and the
boundary layer keeps it from chattering.
"""

from typing import Any, Optional

import numpy as np

from fjedr_ros.core.controllers.base import ControllerState
from fjedr_ros.core.controllers.plugin import ControllerPlugin, Tunable, Values, per_joint
from fjedr_ros.core.parameters import Param, Validation
from fjedr_ros.core.shared_params import RATE_CEILING, positive_per_joint


class SlidingModeController:
    """Follows fjedr_ros's Controller protocol: reset(), step(t, dt, reference, measurement) -> u,
    its state after a step and its weights (none: it does not adapt)."""

    def __init__(self, n, lam, k, eta, boundary):
        self.n = n
        for name, value in (('lam', lam), ('k', k), ('eta', eta), ('boundary', boundary)):
            self.set_gain(name, value)
        self.weights = np.zeros((n, 0))
        self.reset()

    def set_gain(self, name, value):
        """Called by the node when a dynamic parameter changes."""
        setattr(self, name, np.broadcast_to(np.asarray(value, dtype=float), (self.n,)).copy())

    def reset(self):
        self.state = None

    def step(self, t, dt, reference, measurement):
        e = reference.q - measurement.q
        edot = reference.qd - measurement.qdot
        s = edot + self.lam * e
        switching = self.eta * np.clip(s / self.boundary, -1.0, 1.0)
        u = reference.qdd + self.lam * edot + self.k * s + switching
        # estimate: what the switching term supplies (the volts it holds against the uncertainty)
        self.state = ControllerState(e, edot, u, switching, self.weights)
        return u


PARAMS = (
    positive_per_joint(
        'lambda', 'Slope of the sliding surface s = e_dot + lambda e', '1/s', le=RATE_CEILING
    ),
    positive_per_joint('k', 'Proportional gain on s', '1/s', le=RATE_CEILING),
    Param(
        'eta',
        'double[]',
        'Switching gain: the uncertainty the switching term holds against',
        units='V',
        validation=Validation(ge=0.0, le=1.0e3, length='n'),
    ),
    positive_per_joint('boundary', 'Boundary-layer width of sat(s / boundary)', 'rad/s', le=1.0e3),
)


def build(p: Values, trajectory: Optional[Any] = None) -> SlidingModeController:
    return SlidingModeController(
        len(p['joint_names']),
        per_joint(p, 'lambda'),
        per_joint(p, 'k'),
        per_joint(p, 'eta'),
        per_joint(p, 'boundary'),
    )


PLUGIN = ControllerPlugin(
    'smc',
    'SMC (example plug-in)',
    PARAMS,
    build,
    description='Sliding-mode voltage controller with a boundary layer',
    dynamic=('k', 'eta', 'boundary'),
    # what fjedr-tune may choose, as for the shipped controllers
    tunable=(Tunable('lambda', 1.0, 100.0), Tunable('k', 1.0, 100.0), Tunable('eta', 0.1, 100.0)),
)
