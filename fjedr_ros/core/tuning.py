"""Tuning controllers alike: one optimizer, one budget, one scenario for every controller, and
held-out scenarios to judge the outcome (fjedr-tune's library).

Each controller's free parameters are the `tunables` of its plug-in (name, bounds, log scale).
scipy's differential evolution searches them with a fixed seed, a Latin-hypercube start of the
same size for every controller and a fixed number of generations (no early stop, no polishing:
the budget, population x (generations + 1) simulations, is the same whatever the controller).
A generation is one vectorized batch of the single-link simulator (sweep.py), every member one
run; given a distributed.Client, a batch per worker through chunks.completed, as a sweep's chunks.
The objective is the RMS error over the tuning scenario's window.
"""

from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
from scipy.optimize import differential_evolution
from scipy.stats import qmc

from .config import METRICS_NODE, PLANT_NODE, ExperimentConfig, controller_node
from .controllers.plugin import Tunable, controller_plugin
from .errors import ParameterError
from .chunks import completed
from .metrics import INDEX_NAMES
from .sweep import check_decoupled, run_batch
from .types import FloatArray

__all__ = [
    'AT_BOUND',
    'at_bounds',
    'Scenario',
    'TUNING_SCENARIO',
    'PLANT_SPREAD',
    'HELD_OUT',
    'Budget',
    'TuningResult',
    'tunables',
    'evaluate',
    'plant_draws',
    'tune',
    'held_out',
    'tuned_parameter_file',
]


@dataclass(frozen=True)
class Scenario:
    """A disturbance and a window: `volts` 0 is none. `plants`: that many plants with their
    parameters drawn (relative spread `spread` per varied parameter) from `seed`; 0: the file's."""

    name: str
    volts: float
    time: float
    duration: float
    window: Tuple[float, float]
    plants: int = 0
    spread: Tuple[Tuple[str, float], ...] = ()
    seed: int = 0


# tuned on a smaller step at another time than the paper's, so that the paper's is held out
TUNING_SCENARIO = Scenario('40 V step at 10 s', 40.0, 10.0, 25.0, (10.0, 25.0))
PLANT_SPREAD = (
    ('motor.resistance', 0.2),
    ('robot.link_inertia', 0.2),
    ('robot.link_mgl', 0.2),
    ('motor.stiffness', 0.3),
)
HELD_OUT = (
    Scenario("the paper's 60 V step at 15 s", 60.0, 15.0, 30.0, (15.0, 30.0)),
    Scenario('no disturbance', 0.0, 15.0, 30.0, (15.0, 30.0)),
    Scenario('80 V step at 20 s', 80.0, 20.0, 30.0, (20.0, 30.0)),
    Scenario(
        '60 V step, 100 plants (R, J_l, mgl +-20 %, K +-30 %)',
        60.0,
        15.0,
        30.0,
        (15.0, 30.0),
        plants=100,
        spread=PLANT_SPREAD,
        seed=1,
    ),
)


@dataclass(frozen=True)
class Budget:
    population: int = 64
    generations: int = 30
    seed: int = 0

    def __post_init__(self) -> None:
        if self.population < 5:
            raise ParameterError('--population', f'must be at least 5, not {self.population}')
        if self.generations < 0:
            raise ParameterError('--generations', f'must be >= 0, not {self.generations}')

    @property
    def simulations(self) -> int:
        return self.population * (self.generations + 1)


@dataclass
class TuningResult:
    kind: str
    names: Tuple[str, ...]
    tuned: Dict[str, float]  # the best member's values
    shipped: Dict[str, float]  # the files' values
    best_cost: float
    shipped_cost: float
    history: List[float] = field(default_factory=list)  # the best cost after each evaluation
    simulations: int = 0
    seconds: float = 0.0

    def best_by_generation(self, population: int) -> List[float]:
        """The best cost after the first population and after each generation: the same seed and
        population give the same first entries whatever the number of generations, so a short
        search can be held to a documented long one."""
        return self.history[population - 1 :: population]


def _scenario_config(base: ExperimentConfig, scenario: Scenario) -> ExperimentConfig:
    plant = {
        'disturbance.kind': 'step' if scenario.volts else 'none',
        'disturbance.amplitude': [float(scenario.volts)],
        'disturbance.time': [float(scenario.time)],
    }
    window = {'window_start': scenario.window[0], 'window_end': scenario.window[1]}
    return base.with_overrides({PLANT_NODE: plant, METRICS_NODE: window}, scenario.name)


def tunables(kind: str) -> Tuple[Tunable, ...]:
    plugin = controller_plugin(kind)
    if not plugin.tunable:
        raise ParameterError('--controller', f"'{kind}' declares no tunable parameters")
    return plugin.tunable


def _decode(kind: str, z: FloatArray) -> FloatArray:
    """Search coordinates (log10 for log-scale parameters) to values; z is (members, names)."""
    logs = np.array([t.log for t in tunables(kind)])
    return np.where(logs, 10.0**z, z)


def _search_bounds(kind: str) -> List[Tuple[float, float]]:
    return [
        (np.log10(t.low), np.log10(t.high)) if t.log else (t.low, t.high) for t in tunables(kind)
    ]


AT_BOUND = 0.01  # a tuned value within 1 % of its search span (log10 where log) of a bound


def at_bounds(result: 'TuningResult') -> Dict[str, str]:
    """{name: 'lower' or 'upper'} for each tuned value the search left at a bound of its range:
    the optimum may lie beyond it, which the tuning's report says."""
    found: Dict[str, str] = {}
    for t in tunables(result.kind):
        value = result.tuned[t.name]
        low, high, x = (
            (np.log10(t.low), np.log10(t.high), np.log10(value))
            if t.log
            else (t.low, t.high, value)
        )
        span = high - low
        if x - low <= AT_BOUND * span:
            found[t.name] = 'lower'
        elif high - x <= AT_BOUND * span:
            found[t.name] = 'upper'
    return found


def _first_joint_values(config: ExperimentConfig, kind: str) -> Dict[str, float]:
    p = config.controller_params(kind)
    return {t.name: float(np.asarray(p[t.name], dtype=float)[0]) for t in tunables(kind)}


def _batch_of(
    shared: Tuple[ExperimentConfig, str, Dict[str, Dict[str, FloatArray]], float],
    runs: Tuple[int, int],
) -> Dict[str, FloatArray]:
    """Runs [start, stop) of an evaluation, as one batch (a chunk for chunks.completed)."""
    config, kind, variations, duration = shared
    start, stop = runs
    part = {n: {k: v[start:stop] for k, v in vs.items()} for n, vs in variations.items()}
    return run_batch(config, kind, stop - start, part, duration)[0]


def evaluate(
    base: ExperimentConfig,
    kind: str,
    values: FloatArray,
    scenario: Scenario,
    plants: Optional[Dict[str, FloatArray]] = None,
    client: Optional[Any] = None,
) -> Dict[str, FloatArray]:
    """Every index of each member (rows of `values`, the tunables' values) on a scenario, as one
    batch (run_batch: a failed member's indexes infinite). `plants`: per-run plant parameters,
    the batch's runs (values is then one row, used for every run). client: a distributed.Client
    to split the batch over, a chunk per worker (chunks.completed, as a sweep's)."""
    config = _scenario_config(base, scenario)
    names = [t.name for t in tunables(kind)]
    values = np.atleast_2d(np.asarray(values, dtype=float))
    runs = len(next(iter(plants.values()))) if plants else len(values)
    rows = np.broadcast_to(values, (runs, len(names)))
    variations = {controller_node(kind): {n: rows[:, j].copy() for j, n in enumerate(names)}}
    if plants:
        variations[PLANT_NODE] = dict(plants)
    parts = 1 if client is None else max(1, len(client.scheduler_info()['workers']))
    edges = np.linspace(0, runs, min(parts, runs) + 1).round().astype(int)
    shared = (config, kind, variations, scenario.duration)
    indexes = {k: np.empty(runs) for k in INDEX_NAMES}
    for (start, stop), got in completed(_batch_of, shared, zip(edges[:-1], edges[1:]), client):
        for k in INDEX_NAMES:
            indexes[k][start:stop] = got[k]
    # a failed member costs infinity: the optimizer must never prefer it
    return {k: np.where(np.isnan(v), np.inf, v) for k, v in indexes.items()}


def plant_draws(base: ExperimentConfig, scenario: Scenario) -> Dict[str, FloatArray]:
    """The scenario's plants: each varied parameter uniform within +-spread of the file's."""
    rng = np.random.default_rng(scenario.seed)
    plant = base.nodes[PLANT_NODE]
    return {
        name: float(np.asarray(plant[name], dtype=float)[0])
        * rng.uniform(1.0 - spread, 1.0 + spread, scenario.plants)
        for name, spread in scenario.spread
    }


def tune(
    base: ExperimentConfig,
    kind: str,
    budget: Budget,
    scenario: Scenario = TUNING_SCENARIO,
    clock: Callable[[], float] = lambda: 0.0,
    client: Optional[Any] = None,
) -> TuningResult:
    """Differential evolution on the scenario's RMS error, within the budget; client: a
    distributed.Client that computes each generation (evaluate)."""
    started = clock()
    check_decoupled(kind)
    names = tuple(t.name for t in tunables(kind))
    bounds = _search_bounds(kind)
    low, high = np.array(bounds).T
    start = qmc.scale(
        qmc.LatinHypercube(d=len(names), seed=budget.seed).random(budget.population), low, high
    )
    history: List[float] = []

    def cost(z: FloatArray) -> FloatArray:  # z: (names, members), as vectorized DE passes it
        rms = evaluate(base, kind, _decode(kind, z.T), scenario, client=client)['rms_e']
        rms = np.where(np.isfinite(rms), rms, np.inf)
        for r in rms:
            history.append(min(r, history[-1]) if history else r)
        return rms

    found = differential_evolution(
        cost,
        bounds,
        init=start,
        maxiter=budget.generations,
        seed=budget.seed,
        vectorized=True,
        updating='deferred',
        polish=False,
        tol=0.0,
        atol=0.0,
    )
    shipped = _first_joint_values(base, kind)
    shipped_cost = float(
        evaluate(base, kind, np.array([list(shipped.values())]), scenario)['rms_e'][0]
    )
    tuned = dict(zip(names, (float(x) for x in _decode(kind, found.x[None, :])[0])))
    return TuningResult(
        kind,
        names,
        tuned,
        shipped,
        float(found.fun),
        shipped_cost,
        history,
        len(history),
        clock() - started,
    )


def held_out(
    base: ExperimentConfig,
    result: TuningResult,
    scenarios: Sequence[Scenario] = HELD_OUT,
    client: Optional[Any] = None,
) -> List[Dict[str, object]]:
    """The tuned and the shipped values on each held-out scenario: rows with the worst and
    median max|e| and RMS e over the scenario's plants (one plant: its indexes)."""
    rows = []
    for scenario in scenarios:
        plants = plant_draws(base, scenario) if scenario.plants else None
        for label, values in (('tuned', result.tuned), ('shipped', result.shipped)):
            got = evaluate(
                base, result.kind, np.array([list(values.values())]), scenario, plants, client
            )
            rows.append(
                {
                    'controller': result.kind,
                    'gains': label,
                    'scenario': scenario.name,
                    'runs': len(got['rms_e']),
                    'max_abs_e_worst': float(np.max(got['max_abs_e'])),
                    'max_abs_e_median': float(np.median(got['max_abs_e'])),
                    'rms_e_worst': float(np.max(got['rms_e'])),
                    'rms_e_median': float(np.median(got['rms_e'])),
                }
            )
    return rows


def tuned_parameter_file(results: Sequence[TuningResult], n: int) -> Dict[str, dict]:
    """The tuned values as ROS 2 parameter-file sections ({node: {'ros__parameters': ...}}),
    each value repeated for the n joints; pass the file after the robot's."""
    return {
        controller_node(r.kind): {
            'ros__parameters': {name: [float(v)] * n for name, v in r.tuned.items()}
        }
        for r in results
    }
