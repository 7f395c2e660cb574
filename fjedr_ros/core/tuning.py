"""Tuning controllers alike: one optimizer, one budget, one set of scenarios for every
controller, and held-out scenarios to judge the outcome (fjedr-tune's library).

Each controller's free parameters are the `tunables` of its plug-in (name, bounds, log scale).
scipy's differential evolution searches them with a fixed seed, a Latin-hypercube start of the
same size for every controller and a fixed number of generations (no early stop, no polishing:
the budget, population x (generations + 1) evaluations, is the same whatever the controller).
A generation is one vectorized batch of the single-link simulator per scenario (sweep.py), every
member and plant one run; given a distributed.Client, a batch per worker through
chunks.completed, as a sweep's chunks.

Every scenario, tuned on or held out, is seen through the rig's sensor (RIG_SENSOR: the
potentiometer's counts, their noise, the bridge's 20 Hz filtered differentiation), with the same
noise for every member (common random numbers: members differ by their gains only). The cost is
the mean over TUNING_SET of each scenario's RMS error (a scenario of several plants: their
mean), and a member whose applied voltage jitters (`jitter`) over the quiet
interval before the first scenario's step is out (cost infinite) when it exceeds JITTER_SHARE of
u_max: gains that turn the sensor's noise into voltage are not gains a rig can use.
"""

from dataclasses import dataclass, field
from functools import partial
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
from scipy.optimize import differential_evolution
from scipy.stats import qmc

from .config import PLANT_NODE, ExperimentConfig, controller_node
from .controllers.plugin import Tunable, controller_plugin
from .errors import ParameterError
from .chunks import completed
from .metrics import INDEX_NAMES
from .sweep import check_decoupled, run_batch
from .tuning_scenarios import (
    HELD_OUT,
    JITTER,
    JITTER_SHARE,
    PLANT_SPREAD,
    RIG_SENSOR,
    TUNING_SET,
    Scenario,
    jitter,
    plant_draws,
    scenario_config,
)
from .types import FloatArray

__all__ = [
    'AT_BOUND',
    'at_bounds',
    'Scenario',
    'TUNING_SET',
    'RIG_SENSOR',
    'JITTER_SHARE',
    'PLANT_SPREAD',
    'HELD_OUT',
    'Budget',
    'TuningResult',
    'tunables',
    'evaluate',
    'costs',
    'Costs',
    'jitter_limit',
    'jitter',
    'plant_draws',
    'tune',
    'held_out',
    'tuned_parameter_file',
]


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
    def evaluations(self) -> int:
        """Members whose cost is computed: the first population and one per generation."""
        return self.population * (self.generations + 1)

    def simulations(self, scenarios: Sequence[Scenario] = TUNING_SET) -> int:
        """Runs of the simulator: a member's cost is one run per scenario and plant."""
        return self.evaluations * sum(s.runs for s in scenarios)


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
    # V: the applied voltage's jitter over the quiet interval (`jitter`), tuned and shipped
    tuned_jitter: float = float('nan')
    shipped_jitter: float = float('nan')

    def best_by_generation(self, population: int) -> List[float]:
        """The best cost after the first population and after each generation: the same seed and
        population give the same first entries whatever the number of generations, so a short
        search can be held to a documented long one."""
        return self.history[population - 1 :: population]


def _with_jitter(
    interval: Tuple[float, float], indexes: Dict[str, FloatArray], result: Any
) -> Dict[str, FloatArray]:
    """A batch's indexes and its runs' jitter over `interval` (sweep.run_batch's measure)."""
    return {**indexes, JITTER: jitter(result.v, result.t, interval)}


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
    shared: Tuple[ExperimentConfig, str, Dict[str, Dict[str, FloatArray]], Any, Scenario],
    runs: Tuple[int, int],
) -> Dict[str, FloatArray]:
    """Runs [start, stop) of an evaluation, as one batch (a chunk for chunks.completed)."""
    config, kind, variations, seeds, scenario = shared
    start, stop = runs
    part = {n: {k: v[start:stop] for k, v in vs.items()} for n, vs in variations.items()}
    measure = names = None
    if scenario.quiet is not None:
        measure, names = partial(_with_jitter, scenario.quiet), (*INDEX_NAMES, JITTER)
    return run_batch(
        config,
        kind,
        stop - start,
        part,
        scenario.duration,
        seeds[start:stop],
        measure,
        names or INDEX_NAMES,
    )[0]


def evaluate(
    base: ExperimentConfig,
    kind: str,
    values: FloatArray,
    scenario: Scenario,
    plants: Optional[Dict[str, FloatArray]] = None,
    client: Optional[Any] = None,
) -> Dict[str, FloatArray]:
    """Every index of each member (rows of `values`, the tunables' values) on a scenario and each
    of its plants, as one batch (run_batch: a failed run's indexes infinite): run r is member
    r // P on plant r % P, for `plants` of P runs each (per-run plant parameters; none: one run
    a member, the file's plant). A scenario with a quiet interval also gives each run's JITTER.
    Every member sees the same sensor noise on the same plant (its seed: the file's sensor.seed
    plus the plant's number). client: a distributed.Client to split the batch over, a chunk per
    worker (chunks.completed, as a sweep's)."""
    config = scenario_config(base, scenario)
    names = [t.name for t in tunables(kind)]
    values = np.atleast_2d(np.asarray(values, dtype=float))
    per_member = len(next(iter(plants.values()))) if plants else 1
    runs = len(values) * per_member
    rows = np.repeat(values, per_member, axis=0)
    variations = {controller_node(kind): {n: rows[:, j].copy() for j, n in enumerate(names)}}
    if plants:
        variations[PLANT_NODE] = {k: np.tile(v, len(values)) for k, v in plants.items()}
    seed = int(config.nodes[PLANT_NODE]['sensor.seed'])
    seeds = seed + np.tile(np.arange(per_member), len(values))
    parts = 1 if client is None else max(1, len(client.scheduler_info()['workers']))
    edges = np.linspace(0, runs, min(parts, runs) + 1).round().astype(int)
    shared = (config, kind, variations, seeds, scenario)
    keys = (*INDEX_NAMES, JITTER) if scenario.quiet is not None else INDEX_NAMES
    indexes = {k: np.empty(runs) for k in keys}
    for (start, stop), got in completed(_batch_of, shared, zip(edges[:-1], edges[1:]), client):
        for k in keys:
            indexes[k][start:stop] = got[k]
    # a failed run costs infinity: the optimizer must never prefer it
    return {k: np.where(np.isnan(v), np.inf, v) for k, v in indexes.items()}


@dataclass
class Costs:
    """Of each member: `cost`, the tuning's (the mean over the scenarios of each one's RMS e, over
    its plants their mean; infinite beyond the jitter limit); `rms_e`, that mean whatever the
    jitter; `jitter` (V), the largest over the scenarios with a quiet interval (0 without one)."""

    cost: FloatArray
    rms_e: FloatArray
    jitter: FloatArray


def jitter_limit(base: ExperimentConfig) -> float:
    """V: JITTER_SHARE of the plant's u_max."""
    return JITTER_SHARE * float(base.nodes[PLANT_NODE]['u_max'])


def costs(
    base: ExperimentConfig,
    kind: str,
    values: FloatArray,
    scenarios: Sequence[Scenario] = TUNING_SET,
    client: Optional[Any] = None,
) -> Costs:
    """The tuning's cost of each member (rows of `values`) on the scenarios."""
    values = np.atleast_2d(np.asarray(values, dtype=float))
    total, worst = np.zeros(len(values)), np.zeros(len(values))
    for scenario in scenarios:
        plants = plant_draws(base, scenario) if scenario.plants else None
        got = evaluate(base, kind, values, scenario, plants, client)
        total += got['rms_e'].reshape(len(values), scenario.runs).mean(axis=1)
        if JITTER in got:
            worst = np.maximum(worst, got[JITTER].reshape(len(values), scenario.runs).max(axis=1))
    rms_e = total / len(scenarios)
    feasible = np.isfinite(rms_e) & (worst <= jitter_limit(base))
    return Costs(np.where(feasible, rms_e, np.inf), rms_e, worst)


def _check_budget_kept(base: ExperimentConfig, kind: str, budget: Budget, evaluated: int) -> None:
    """scipy takes an infinite energy for one not computed yet: a first population of none but
    infinite costs is evaluated again, and the budget is no longer every controller's."""
    if evaluated != budget.evaluations:
        raise ParameterError(
            '--population',
            f'{kind}: no member of the first {budget.population} was within the jitter limit '
            f'({jitter_limit(base):g} V) and ran to its end, so the search did not start as '
            'budgeted: give a larger population',
        )


def tune(
    base: ExperimentConfig,
    kind: str,
    budget: Budget,
    scenarios: Sequence[Scenario] = TUNING_SET,
    clock: Callable[[], float] = lambda: 0.0,
    client: Optional[Any] = None,
) -> TuningResult:
    """Differential evolution on the cost over the scenarios (`costs`), within the budget;
    client: a distributed.Client that computes each generation (evaluate)."""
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
        member_costs = costs(base, kind, _decode(kind, z.T), scenarios, client).cost
        for c in member_costs:
            history.append(min(c, history[-1]) if history else c)
        return member_costs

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
    _check_budget_kept(base, kind, budget, len(history))
    shipped = _first_joint_values(base, kind)
    tuned = dict(zip(names, (float(x) for x in _decode(kind, found.x[None, :])[0])))
    judged = costs(base, kind, np.array([list(tuned.values()), list(shipped.values())]), scenarios)
    return TuningResult(
        kind,
        names,
        tuned,
        shipped,
        float(found.fun),
        float(judged.rms_e[1]),  # what the shipped values cost, even beyond the jitter limit
        history,
        len(history) * sum(s.runs for s in scenarios),
        clock() - started,
        float(judged.jitter[0]),
        float(judged.jitter[1]),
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
