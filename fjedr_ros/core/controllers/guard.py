"""A plug-in's step, not trusted: it may raise, return something that is not n finite volts, or
take longer than the deadline. The controller node sends no command for such a sample
(nodes/controller.py); here is the check, testable without ROS."""

import time
from dataclasses import dataclass
from typing import Callable, Optional, Tuple

import numpy as np

from ..sensing import Measurement
from ..trajectory import Reference
from ..types import FloatArray
from .base import Controller, state_problem

__all__ = [
    'FAULT_KINDS',
    'StepFault',
    'guarded_step',
]

FAULT_KINDS = ('raised', 'shape', 'non_finite', 'late', 'no_state', 'state')


@dataclass(frozen=True)
class StepFault:
    kind: str  # one of FAULT_KINDS
    text: str  # what went wrong, for the log and /diagnostics


def guarded_step(
    controller: Controller,
    n: int,
    deadline: float,
    t: float,
    dt: float,
    reference: Reference,
    measurement: Measurement,
    clock: Callable[[], float] = time.perf_counter,
) -> Tuple[Optional[FloatArray], Optional[StepFault]]:
    """(u, None), or (None, the fault); a step past its deadline gives (u, the fault): its
    command, computed and not to be sent, is still the controller's record of the step.
    deadline: the longest the step may take on `clock` (0: none)."""
    started = clock()
    try:
        u = np.asarray(controller.step(t, dt, reference, measurement), dtype=float)
    except Exception as exc:  # whatever a plug-in raises, the node goes on without its command
        return None, StepFault('raised', f'the step raised {type(exc).__name__}: {exc}')
    took = clock() - started
    if u.shape != (n,):
        return None, StepFault(
            'shape', f'the step returned a command of shape {u.shape}, not ({n},)'
        )
    if not np.all(np.isfinite(u)):
        return None, StepFault(
            'non_finite', f'the step returned a non-finite command {[float(x) for x in u]}'
        )
    problem = state_problem(controller.state, n)
    if problem is not None:
        return None, StepFault('no_state' if controller.state is None else 'state', problem)
    if deadline > 0.0 and took > deadline:
        return u, StepFault(
            'late',
            f'the step took {took * 1e3:.1f} ms, longer than step_deadline '
            f'({deadline * 1e3:g} ms): its command is late',
        )
    return u, None
