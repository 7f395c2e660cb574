"""A PD controller that, from `fault_from` seconds on, faults as `fault` says: raises, returns a
non-finite or wrongly shaped command, sleeps past any deadline ('slow') or 60 ms, within a
100 ms deadline but beyond a 30 ms arrival_limit ('sluggish'), or writes the measured angle into
its reference (so that the error it is judged by would read 0), or leaves a 0-d estimate. For
test_plugins.py."""

import dataclasses
import time

import numpy as np

from fjedr_ros.core.controllers.baselines import PDController, PD_PARAMS
from fjedr_ros.core.controllers.plugin import ControllerPlugin
from fjedr_ros.core.parameters import Param, Validation

FAULTS = (
    'none',
    'raise',
    'non_finite',
    'shape',
    'slow',
    'sluggish',
    'write_reference',
    'scalar_estimate',
)


class FaultyController(PDController):
    def __init__(self, n, fault, fault_from, **gains):
        self.fault, self.fault_from = fault, fault_from
        super().__init__(n, **gains)

    def step(self, t, dt, reference, measurement):
        u = super().step(t, dt, reference, measurement)
        if t < self.fault_from or self.fault == 'none':
            return u
        if self.fault == 'raise':
            raise RuntimeError('injected fault')
        if self.fault == 'non_finite':
            return u * np.nan
        if self.fault == 'shape':
            return np.concatenate([u, u])
        if self.fault == 'scalar_estimate':  # a 0-d estimate once killed the controller node
            self.state = dataclasses.replace(self.state, estimate=np.float64(0.0))
            return u
        if self.fault == 'write_reference':
            reference.q[:] = measurement.q
            return u
        time.sleep(0.06 if self.fault == 'sluggish' else 0.3)  # 'slow'
        return u


def build(p, trajectory=None):
    gains = {k: np.asarray(p[k], dtype=float) for k in ('gamma_p', 'gamma_d')}
    return FaultyController(len(p['joint_names']), p['fault'], p['fault_from'], **gains)


PLUGIN = ControllerPlugin(
    'faulty',
    'Faulty (test)',
    PD_PARAMS
    + (
        Param('fault', 'string', 'The fault to inject', validation=Validation(one_of=FAULTS)),
        Param('fault_from', 'double', 'When the faults begin', units='s'),
    ),
    build,
)
