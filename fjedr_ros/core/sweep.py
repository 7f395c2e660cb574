"""Many runs of the single-link experiment at once, vectorized across runs.

Run i is joint i of a decoupled system: the controllers are decentralized and the links
independent, so R runs are one R-joint simulation whose joints do not interact. The plant's
linear part is then block-diagonal, one 5x5 block per run, and the integrator works on the stack
of blocks (one batched matrix exponential), so the cost per run falls as the batch grows.
"""

from typing import Any, Callable, Dict, Optional, Sequence, Set, Tuple, Union

import numpy as np

from .config import (
    METRICS_NODE,
    PLANT_NODE,
    TRAJECTORY_NODE,
    ExperimentConfig,
    controller_node,
    node_specs,
)
from .builders import (
    build_controller,
    build_disturbance,
    build_plant,
    build_sensor,
    build_trajectory,
)
from .controllers.plugin import controller_plugin
from .errors import ParameterError, SimulationError
from .integration import LowRankETDRK4
from .metrics import INDEX_NAMES, compute_indexes
from .plant import MOTOR_FIELDS, FJEDRPlant, MotorParameters
from .robot import SingleLink
from .simulation import SimulationResult, check_memory, effective_window, simulate
from .trajectory import Trajectory
from .types import FloatArray, NetVoltage, Vector

__all__ = [
    'IndependentLinks',
    'SweepPlant',
    'variable_parameters',
    'widen',
    'check_sweepable',
    'check_decoupled',
    'run_sweep',
    'run_batch',
]


class IndependentLinks:
    """R single links that do not interact: D = diag(inertias), C = 0, g_i = mgl_i sin(q_i)."""

    constant_inertia = True

    def __init__(self, inertias: Vector, mgls: Vector) -> None:
        self.inertias = np.asarray(inertias, dtype=float)
        self.mgls = np.asarray(mgls, dtype=float)
        self.n = len(self.inertias)

    def inertia(self, q: Vector) -> FloatArray:
        return np.diag(self.inertias)

    def coriolis(self, q: Vector, qdot: Vector) -> FloatArray:
        return np.zeros((self.n, self.n))

    def gravity(self, q: Vector) -> FloatArray:
        return self.mgls * np.sin(np.asarray(q, dtype=float))

    def accelerations(self, q: Vector, qdot: Vector, torque: Vector) -> FloatArray:
        return (np.asarray(torque) - self.gravity(q)) / self.inertias


class SweepPlant(FJEDRPlant):
    """The FJEDR plant of independent links, integrated block by block."""

    robot: IndependentLinks

    def linear_blocks(self) -> FloatArray:
        """Each run's 5x5 linear part: the single-link plant's, with that run's parameters."""
        m = self.motors
        return np.array(
            [
                FJEDRPlant(
                    SingleLink(self.robot.inertias[i], self.robot.mgls[i]),
                    MotorParameters(*(getattr(m, f)[i : i + 1] for f in MOTOR_FIELDS)),
                    self.link_friction[i : i + 1],
                    self.u_max,
                ).linear_part(np.zeros(1))
                for i in range(self.n)
            ]
        )

    def _block_stepper(self, h: float, constant_input: bool) -> LowRankETDRK4:
        """Each run's single-link low-rank ETDRK4 (FJEDRPlant._advance_low_rank), on the stack
        of runs: N of a run is its gravity torque through -1/D, and its net armature voltage
        through 1/L, a constant input over the step where it is held."""
        key = ('blocks', h, constant_input)
        if key not in self._steppers:
            blocks = self.linear_blocks()
            g = np.zeros((self.n, 5, 2))
            g[:, 1, 0] = -1.0 / self.robot.inertias
            g[:, 4, 1] = 1.0 / self.motors.inductance
            hs = h / self.substeps
            if constant_input:
                made = LowRankETDRK4(blocks, g[:, :, :1], hs, g_u=g[:, :, 1:])
            else:
                made = LowRankETDRK4(blocks, g, hs)
            self._steppers[key] = made
        return self._steppers[key]

    def _integrate(self, t: float, x: FloatArray, net: NetVoltage, h: float) -> FloatArray:
        gravity = self.robot.gravity
        if callable(net):
            stepper = self._block_stepper(h, False)

            def w(tau: float, y: FloatArray) -> FloatArray:
                return np.stack([gravity(y[:, 0]), net(tau)], axis=1)

            u = None
        else:
            stepper = self._block_stepper(h, True)

            def w(tau: float, y: FloatArray) -> FloatArray:
                return gravity(y[:, 0])[:, None]

            u = np.asarray(net, dtype=float)[:, None]
        y = np.asarray(x, dtype=float).reshape(5, self.n).T
        hs = h / self.substeps
        for i in range(self.substeps):
            y = stepper.step(t + i * hs, y, w, u)
        return y.T.reshape(-1)


def variable_parameters(node: str, values: Dict[str, Any]) -> Set[str]:
    """The parameters of a node that a sweep may vary: one value per joint (= per run)."""
    return {
        p.name
        for p in node_specs(node, values)
        if p.kind == 'double[]'
        and (p.length == 'n' or p.name in ('robot.link_inertia', 'robot.link_mgl'))
    }


def widen(node, values, runs, variations):
    """A single-link node's parameters for `runs` runs: per-joint values repeated, then varied."""
    out = dict(values)
    out['joint_names'] = [f'run{i}' for i in range(runs)]
    for p in node_specs(node, values):
        if p.name not in values or p.kind != 'double[]':
            continue
        if p.length == 'n' or p.name in ('robot.link_inertia', 'robot.link_mgl'):
            out[p.name] = np.repeat(np.asarray(values[p.name], dtype=float), runs)
        elif p.length == '3n':
            out[p.name] = np.tile(np.asarray(values[p.name], dtype=float), runs)
    allowed = variable_parameters(node, values)
    for name, samples in variations.get(node, {}).items():
        if name not in allowed:
            raise ParameterError(
                f'{node}.{name}', f'cannot be varied in a sweep: choose one of {sorted(allowed)}'
            )
        out[name] = np.asarray(samples, dtype=float)
    return out


def check_sweepable(config: ExperimentConfig) -> None:
    if config.n != 1 or config.nodes[PLANT_NODE]['robot.model'] != 'single_link':
        raise ParameterError(
            f'{PLANT_NODE}.robot.model', 'must be single_link for a sweep (one run per joint)'
        )


def check_decoupled(kind: str, where: str = '--controller') -> None:
    """A batch runs many runs as the joints of one controller: refuse a law that couples its
    joints (its plug-in says so), whose runs would then act on each other."""
    if controller_plugin(kind).couples_joints:
        raise ParameterError(
            where,
            f"'{kind}' couples its joints (its plug-in says so): a sweep or tuning runs its runs "
            'as the joints of one controller, which would mix them; run it run by run with '
            'fjedr-sim instead',
        )


def run_sweep(
    config: ExperimentConfig,
    kind: str,
    runs: int,
    variations: Dict[str, Dict[str, FloatArray]],
    duration: float,
    keep_states: bool = False,
    noise_seeds: Optional[Union[Sequence[int], np.ndarray]] = None,
) -> Tuple[Dict[str, FloatArray], Tuple[float, float], SimulationResult]:
    """`runs` single-link experiments at once; variations: {node: {parameter: array of runs}}.

    Returns {index name: array of runs}, the window used, and the simulation result (without the
    states and weights of every sample unless keep_states: a sweep needs the indexes).
    noise_seeds: each run's own position-noise seed (the sensor's one seed otherwise).
    """
    check_sweepable(config)
    check_decoupled(kind)
    # before a single per-run array is made (ten million runs once took minutes to refuse)
    check_memory(
        runs, duration, config.nodes[PLANT_NODE]['sample_period'], 7 if not keep_states else 25
    )
    plant_p = widen(PLANT_NODE, config.nodes[PLANT_NODE], runs, variations)
    ctrl_p = widen(controller_node(kind), config.controller_params(kind), runs, variations)
    single = build_plant(config.nodes[PLANT_NODE])
    motors = MotorParameters(*(plant_p[f'motor.{f}'] for f in MOTOR_FIELDS))
    plant = SweepPlant(
        IndependentLinks(plant_p['robot.link_inertia'], plant_p['robot.link_mgl']),
        motors,
        plant_p['link_friction'],
        single.u_max,
        build_disturbance(plant_p, 'armature'),
        build_disturbance(plant_p, 'command'),
        plant_p['integration_substeps'],
    )
    trajectory = Trajectory(build_trajectory(config.nodes[TRAJECTORY_NODE]).joints * runs)
    controller = build_controller(kind, ctrl_p, trajectory)
    h = plant_p['sample_period']
    result = simulate(
        plant,
        controller,
        trajectory,
        build_sensor(plant_p, noise_seeds),
        duration,
        h,
        plant_p['initial.positions'],
        plant_p['initial.hold_current'],
        keep_states=keep_states,
    )
    m = config.nodes[METRICS_NODE]
    window = effective_window((m['window_start'], m['window_end']), duration)
    indexes = compute_indexes(result.t, result.e, result.v, single.u_max, h, window)
    return {k: np.asarray(v) for k, v in indexes.items()}, window, result


Measure = Callable[[Dict[str, FloatArray], SimulationResult], Dict[str, FloatArray]]


def run_batch(
    config: ExperimentConfig,
    kind: str,
    runs: int,
    variations: Dict[str, Dict[str, FloatArray]],
    duration: float,
    noise_seeds: Optional[Union[Sequence[int], np.ndarray]] = None,
    measure: Optional[Measure] = None,
    names: Sequence[str] = INDEX_NAMES,
) -> Tuple[Dict[str, FloatArray], FloatArray]:
    """run_sweep's indexes, and which runs failed: a batch whose plant went non-finite is run
    again run by run, so that one diverging run costs only itself; a failed run's indexes are NaN.
    measure: what to keep of a batch instead of its indexes (given them and the simulation
    result), one value per run under each of `names`.
    """
    try:
        indexes, _, result = run_sweep(
            config, kind, runs, variations, duration, False, noise_seeds
        )
        return (
            indexes if measure is None else measure(indexes, result),
            np.zeros(runs, dtype=bool),
        )
    except SimulationError:
        if runs == 1:
            return {k: np.array([np.nan]) for k in names}, np.ones(1, dtype=bool)
    single = [
        run_batch(
            config,
            kind,
            1,
            {node: {k: v[i : i + 1] for k, v in vs.items()} for node, vs in variations.items()},
            duration,
            None if noise_seeds is None else noise_seeds[i : i + 1],
            measure,
            names,
        )
        for i in range(runs)
    ]
    return (
        {k: np.concatenate([one[0][k] for one in single]) for k in names},
        np.concatenate([one[1] for one in single]),
    )
