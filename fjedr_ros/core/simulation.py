"""The closed loop, sample by sample: measure, control, actuate (zero-order hold), integrate.

At sample k (t_k = k h): the sensor reads x_k, the controller computes u_k, the actuator applies
v_k = sat(u_k [- phi(t_k)]), and the plant advances to x_(k+1) with u_k held (the amplifier
applies sat(u_k - phi(t)) throughout the period). The ROS graph runs the same
sequence over topics in lock-step mode.
"""

import math
import os
from dataclasses import dataclass

from contextlib import nullcontext
from typing import Dict, List, Optional, Tuple

import numpy as np

from .config import METRICS_NODE, PLANT_NODE, TRAJECTORY_NODE, ExperimentConfig
from .threads import one_blas_thread
from .builders import build_controller, build_plant, build_sensor, build_trajectory
from .metrics import compute_indexes
from .controllers.base import Controller, state_problem, uses_applied
from .errors import ParameterError, SimulationError
from .plant import FJEDRPlant
from .sensing import Sensor
from .trajectory import Reference, Trajectory
from .types import Vector, read_only

__all__ = [
    'Indexes',
    'SimulationResult',
    'MEMORY_SHARE',
    'checked_step',
    'check_memory',
    'simulate',
    'effective_window',
    'run_experiment',
]

Indexes = Dict[str, List[float]]


@dataclass
class SimulationResult:
    t: np.ndarray  # (k,)
    q_d: np.ndarray  # (k, n)
    q: np.ndarray  # (k, n) true joint positions
    e: np.ndarray  # (k, n) q_d - q
    u: np.ndarray  # (k, n) controller command
    v: np.ndarray  # (k, n) applied voltage
    estimate: np.ndarray  # (k, n) FAT: uncertainty estimate; DAFC: fuzzy output
    weight_norm: np.ndarray  # (k, n)
    states: Optional[np.ndarray]  # (k, 5n) plant state at each sample (None when not kept)
    controller_e: np.ndarray  # (k, n) e and e_dot as the controller saw them (measured)
    controller_edot: np.ndarray
    weights: Optional[
        np.ndarray
    ]  # (k, n, Y) the adaptive weights at each sample (None when not kept)

    def indexes(self, u_max: float, sample_period: float, window: Tuple[float, float]) -> Indexes:
        return compute_indexes(self.t, self.e, self.v, u_max, sample_period, window)


MEMORY_SHARE = 0.5  # of the machine's memory, the most one run's records may take


def check_memory(n: int, duration: float, h: float, per_joint_sample: int) -> None:
    """Refuse, before allocating, records that would not fit (`per_joint_sample` floats per joint
    and sample): once `--duration 1e9` asked numpy for 745 GiB and died of it. In a sweep, n
    counts the runs."""
    if not (np.isfinite(duration) and duration > 0):
        raise ParameterError(
            '--duration', f'must be a positive number of seconds, not {duration:g}'
        )
    needed = (int(round(duration / h)) + 1) * n * per_joint_sample * 8
    total = os.sysconf('SC_PAGE_SIZE') * os.sysconf('SC_PHYS_PAGES')
    if needed > MEMORY_SHARE * total:
        raise ParameterError(
            '--duration',
            f'is {duration:g} s: at h = {h:g} s for {n} joint(s) or runs the records need about '
            f'{needed / 2**30:.3g} GiB, more than {MEMORY_SHARE:.0%} of this machine\'s '
            f'{total / 2**30:.3g} GiB; shorten the duration (or the number of runs)',
        )


def checked_step(controller, n, t, dt, reference, measurement):
    """A controller's command, or SimulationError naming the controller, the time and what went
    wrong: it raised (also by writing into its read-only inputs), or returned other than n finite
    volts. A command that is not finite is never turned into 0 V here: the run stops."""
    name = type(controller).__name__
    try:
        u = np.asarray(controller.step(t, dt, reference, measurement), dtype=float)
    except Exception as exc:  # whatever a plug-in raises: named, not a traceback
        hint = (
            ' (a controller may not write into its reference or measurement: they are the '
            "run's record)"
            if isinstance(exc, ValueError) and 'read-only' in str(exc)
            else ''
        )
        raise SimulationError(
            f'the controller {name} raised {type(exc).__name__} at t = {t:.3f} s: {exc}{hint}'
        ) from None
    if u.shape != (n,):
        raise SimulationError(
            f'the controller {name} returned a command of shape {u.shape} at t = {t:.3f} s, '
            f'not ({n},)'
        )
    # one sum is finite only if every term is (or a finite sum overflowed: then look closer)
    if not math.isfinite(float(np.add.reduce(u))) and not np.all(np.isfinite(u)):
        raise SimulationError(
            f'the controller {name} returned the non-finite command '
            f'{[float(x) for x in u]} at t = {t:.3f} s'
        )
    problem = state_problem(controller.state, n)
    if problem is not None:
        raise SimulationError(
            f'the controller {name} {problem[len("the step ") :]} at t = {t:.3f} s'
        )
    return u


def _run_loop(
    plant, controller, sensor, steps, t, h, x, reference, rec, states, weights, keep_states
):
    """The closed loop, sample by sample, into the arrays of simulate()."""
    n = plant.n
    q_d, qd_d, qdd_d = reference
    us, vs, estimates, es, edots = (rec[k] for k in ('u', 'v', 'estimate', 'e', 'edot'))
    given_applied = uses_applied(controller)
    for k in range(steps + 1):
        tk = float(t[k])  # a Python float: cheaper than a numpy scalar in every use below
        dt = h if k else 0.0
        meas = sensor.measure(x, dt)
        if given_applied and k:  # the voltage of the interval just passed, as a node is given it
            meas.applied = read_only(vs[k - 1])
        u = checked_step(controller, n, tk, dt, Reference(q_d[k], qd_d[k], qdd_d[k]), meas)
        if k < steps:  # the applied voltage and the next state at once (one limiter call)
            v, x_next = plant.actuate_and_advance(tk, x, u, h)
        else:
            v, x_next = plant.actuate(tk, u), x
        state = controller.state  # checked_step saw it is there, shaped per joint
        us[k], vs[k], estimates[k], es[k], edots[k] = u, v, state.estimate, state.e, state.edot
        if keep_states:
            weights[k], states[k] = controller.weights, x
        else:
            weights[k], states[k] = state.weight_norm, x[:n]
        x = x_next


def simulate(
    plant: FJEDRPlant,
    controller: Controller,
    trajectory: Trajectory,
    sensor: Sensor,
    duration: float,
    h: float,
    initial_positions: Vector,
    hold_current: bool = False,
    keep_states: bool = True,
) -> SimulationResult:
    """keep_states=False keeps q rather than the whole state, and the weights' norms rather than
    the weights: what a sweep of many runs needs, in a third of the memory."""
    n = plant.n
    weights_per_joint = controller.weights.size // n if keep_states else 1
    check_memory(n, duration, h, 5 + (5 if keep_states else 1) + weights_per_joint)
    steps = int(round(duration / h))
    x, _ = plant.rest_state(initial_positions, hold_current=hold_current)
    rec = {k: np.empty((steps + 1, n)) for k in ('u', 'v', 'estimate', 'e', 'edot')}
    states = np.empty((steps + 1, 5 * n if keep_states else n))
    weights = np.empty((steps + 1,) + (controller.weights.shape if keep_states else (n,)))
    t = np.arange(steps + 1) * h
    sensor.reset()
    controller.reset()
    q_d, qd_d, qdd_d = trajectory.sample(t)
    us, vs, estimates, es, edots = (rec[k] for k in ('u', 'v', 'estimate', 'e', 'edot'))
    # an arm's 5n x 5n matrices on one BLAS thread (threads.py); the single link's are 5 x 5,
    # below any BLAS threading, and it is spared threadpoolctl's look at the loaded libraries
    with nullcontext() if plant.robot.constant_inertia else one_blas_thread():
        _run_loop(
            plant,
            controller,
            sensor,
            steps,
            t,
            h,
            x,
            (q_d, qd_d, qdd_d),
            rec,
            states,
            weights,
            keep_states,
        )
    q = states[:, :n]
    return SimulationResult(
        t=t,
        q_d=q_d,
        q=q,
        e=q_d - q,
        u=rec['u'],
        v=rec['v'],
        estimate=rec['estimate'],
        weight_norm=np.linalg.norm(weights, axis=2) if keep_states else weights,
        states=states if keep_states else None,
        controller_e=rec['e'],
        controller_edot=rec['edot'],
        weights=weights if keep_states else None,
    )


def effective_window(window: Tuple[float, float], duration: float) -> Tuple[float, float]:
    """The index window within a run of `duration` s: clipped at its end, or the whole run when the
    run ends before the window starts."""
    start, end = window
    if duration <= start:
        return (0.0, float(duration))
    return (start, min(end, float(duration)))


def run_experiment(
    config: ExperimentConfig,
    controller_kind: str,
    duration: float,
    plant: Optional[FJEDRPlant] = None,
) -> Tuple[SimulationResult, Indexes, Tuple[float, float]]:
    """One run from validated parameters; returns (result, indexes, window used). `plant`: another
    integration of the same plant (a benchmark's reference), instead of the one built from them."""
    plant_p = config.nodes[PLANT_NODE]
    trajectory = build_trajectory(config.nodes[TRAJECTORY_NODE])
    controller = build_controller(
        controller_kind, config.controller_params(controller_kind), trajectory
    )
    h = plant_p['sample_period']
    result = simulate(
        plant or build_plant(plant_p),
        controller,
        trajectory,
        build_sensor(plant_p),
        duration,
        h,
        np.asarray(plant_p['initial.positions'], dtype=float),
        plant_p['initial.hold_current'],
    )
    m = config.nodes[METRICS_NODE]
    window = effective_window((m['window_start'], m['window_end']), duration)
    return result, result.indexes(plant_p['u_max'], h, window), window
