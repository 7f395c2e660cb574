"""A sweep as a plan of chunks that any machine can compute on its own.

A plan is the experiment's parameters, the controllers, the varied parameters with their ranges,
the number of runs, a master seed and a chunk size. Chunk k is runs [k c, (k + 1) c), computed as
one vectorized batch (sweep.run_batch) per controller. Every random number of run i comes from
the master seed and i alone (numpy's SeedSequence with spawn key (i,)), never from a stream
shared with other runs, so a run's parameters, its noise and therefore its indexes are the same
whatever the chunk size, the number of workers or where they run. A chunk's result is a table of
columns, one row per run: `run`, `seed`, `noise_seed`, the varied parameters, and
`<controller>.<joint>.<index>` for every index, with `<controller>.failed` for runs whose plant
went non-finite (their indexes NaN).
"""

import hashlib
import json
from dataclasses import dataclass
from typing import Any, Dict, List, Tuple

import numpy as np

from .config import METRICS_NODE, PLANT_NODE, ExperimentConfig, controller_node, node_specs
from .errors import ParameterError
from .metrics import INDEX_NAMES
from .parameters import check_value
from .simulation import check_memory, effective_window
from .sweep import check_decoupled, check_sweepable, run_batch, widen
from .types import FloatArray

__all__ = [
    'Columns',
    'Variation',
    'SweepPlan',
    'SEED_LIMIT',
    'draws',
    'columns_of',
    'chunk_count',
    'plan_id',
    'run_chunk',
]

Columns = Dict[str, np.ndarray]


@dataclass(frozen=True)
class Variation:
    """A parameter of a node drawn uniformly in [low, high] for every run."""

    node: str
    parameter: str
    low: float
    high: float

    @property
    def column(self) -> str:
        return f'{self.node}.{self.parameter}'

    @classmethod
    def parse(cls, text: str) -> 'Variation':
        """NODE.PARAMETER=LOW:HIGH, as fjedr-sweep's --vary takes it."""
        try:
            name, bounds = text.split('=', 1)
            node, parameter = name.split('.', 1)
            low, high = (float(x) for x in bounds.split(':'))
        except ValueError:
            raise ParameterError('--vary', f'{text!r} is not NODE.PARAMETER=LOW:HIGH') from None
        if not (node and parameter):
            raise ParameterError('--vary', f'{text!r} is not NODE.PARAMETER=LOW:HIGH')
        if not (np.isfinite(low) and np.isfinite(high)):
            raise ParameterError('--vary', f'{text!r}: LOW and HIGH must be finite numbers')
        if low > high:
            raise ParameterError(
                '--vary', f'{text!r}: the range is empty (LOW {low:g} > HIGH {high:g})'
            )
        return cls(node, parameter, low, high)


def _within_declared_range(v: Variation, values: Dict[str, Any]) -> None:
    """Both ends of a varied range obey the parameter's own declaration (its ceiling, its sign),
    as a value in a parameter file does."""
    spec = next(p for p in node_specs(v.node, values) if p.name == v.parameter)
    for end in (v.low, v.high):
        check_value(spec, [end] if spec.is_array else end, 1, f'--vary {v.column}')


def _positive_int(value: Any, field: str, least: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
        raise ParameterError(field, f'must be a whole number of at least {least}, not {value!r}')
    return int(value)


@dataclass(frozen=True)
class SweepPlan:
    config: ExperimentConfig
    kinds: Tuple[str, ...]
    variations: Tuple[Variation, ...]
    runs: int
    seed: int = 0
    duration: float = 30.0
    chunk_runs: int = 1000

    def __post_init__(self) -> None:
        _positive_int(self.runs, '--runs', 1)
        _positive_int(self.chunk_runs, '--chunk-runs', 1)
        _positive_int(self.seed, '--seed', 0)
        check_sweepable(self.config)
        if not self.kinds:
            raise ParameterError('--controller', 'names no controller')
        for kind in self.kinds:
            check_decoupled(kind)
        nodes = {PLANT_NODE: self.config.nodes[PLANT_NODE]}
        for kind in self.kinds:
            nodes[controller_node(kind)] = self.config.controller_params(kind)
        seen = set()
        for v in self.variations:
            if v.node not in nodes:
                raise ParameterError(
                    f'--vary {v.node}',
                    f'is not the plant nor a controller of this sweep ({", ".join(self.kinds)})',
                )
            if v.column in seen:
                raise ParameterError(f'--vary {v.column}', 'is varied twice')
            seen.add(v.column)
            # the same check run_sweep makes, here before anything runs anywhere
            widen(v.node, nodes[v.node], 1, {v.node: {v.parameter: np.array([v.low])}})
            _within_declared_range(v, nodes[v.node])
        check_memory(
            min(self.runs, self.chunk_runs),
            self.duration,
            self.config.nodes[PLANT_NODE]['sample_period'],
            7,
        )

    @property
    def joint(self) -> str:
        return str(self.config.nodes[PLANT_NODE]['joint_names'][0])

    @property
    def window(self) -> Tuple[float, float]:
        m = self.config.nodes[METRICS_NODE]
        return effective_window((m['window_start'], m['window_end']), self.duration)

    @property
    def chunks(self) -> int:
        return -(-self.runs // self.chunk_runs)

    def chunk_range(self, index: int) -> Tuple[int, int]:
        if not 0 <= index < self.chunks:
            raise IndexError(f'chunk {index} of a plan of {self.chunks}')
        start = index * self.chunk_runs
        return start, min(self.runs, start + self.chunk_runs)

    def index_column(self, kind: str, index: str) -> str:
        return f'{kind}.{self.joint}.{index}'

    def column_names(self) -> List[str]:
        return columns_of(self.fingerprint(), self.joint)

    def fingerprint(self) -> Dict[str, Any]:
        """What makes the results what they are (JSON): a result folder holds one plan's runs."""
        return {
            'parameters': _plain(self.config.nodes),
            'controllers': list(self.kinds),
            'vary': [[v.column, v.low, v.high] for v in self.variations],
            'runs': self.runs,
            'seed': self.seed,
            'duration': self.duration,
            'chunk_runs': self.chunk_runs,
        }


def columns_of(fingerprint: Dict[str, Any], joint: str) -> List[str]:
    """The columns of a plan's chunks, from its fingerprint: run, seeds, the varied parameters,
    then each controller's indexes and its `failed`."""
    names = ['run', 'seed', 'noise_seed'] + [v[0] for v in fingerprint['vary']]
    for kind in fingerprint['controllers']:
        names += [f'{kind}.{joint}.{k}' for k in INDEX_NAMES] + [f'{kind}.failed']
    return names


def chunk_count(fingerprint: Dict[str, Any]) -> int:
    """How many chunks a plan has, from its fingerprint."""
    return -(-int(fingerprint['runs']) // int(fingerprint['chunk_runs']))


def plan_id(fingerprint: Dict[str, Any]) -> str:
    """A plan's identity: the SHA-256 of its fingerprint (canonical JSON), which each of its
    chunk files carries, so that a file of another plan is known by its own content."""
    text = json.dumps(fingerprint, sort_keys=True, separators=(',', ':'), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in sorted(value.items())}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


SEED_LIMIT = 2**63  # a run's seeds fit a ROS integer parameter (int64), e.g. sensor.seed


def draws(plan: SweepPlan, start: int, stop: int) -> Tuple[np.ndarray, np.ndarray, Columns]:
    """Runs [start, stop): each run's seed, its noise seed and its varied parameters' values.

    Run i's generator is seeded from SeedSequence(master, spawn_key=(i,)); it draws the noise
    seed first, then one uniform number per variation in the plan's order."""
    seeds = np.empty(stop - start, dtype=np.int64)
    noise = np.empty(stop - start, dtype=np.int64)
    unit = np.empty((stop - start, len(plan.variations)))
    for row, run in enumerate(range(start, stop)):
        state = np.random.SeedSequence(plan.seed, spawn_key=(run,)).generate_state(1, np.uint64)
        seeds[row] = int(state[0]) % SEED_LIMIT
        rng = np.random.default_rng(int(seeds[row]))
        noise[row] = rng.integers(0, SEED_LIMIT)
        unit[row] = rng.random(len(plan.variations))
    values = {
        v.column: v.low + (v.high - v.low) * unit[:, j] for j, v in enumerate(plan.variations)
    }
    return seeds, noise, values


def run_chunk(plan: SweepPlan, index: int) -> Columns:
    """Chunk `index` of the plan, every controller on the same draws: its table of columns."""
    start, stop = plan.chunk_range(index)
    seeds, noise, values = draws(plan, start, stop)
    columns: Columns = {'run': np.arange(start, stop, dtype=np.int64), 'seed': seeds}
    columns['noise_seed'] = noise
    columns.update(values)
    for kind in plan.kinds:
        nodes = (PLANT_NODE, controller_node(kind))
        variations: Dict[str, Dict[str, FloatArray]] = {}
        for v in plan.variations:
            if v.node in nodes:
                variations.setdefault(v.node, {})[v.parameter] = values[v.column]
        indexes, failed = run_batch(
            plan.config, kind, stop - start, variations, plan.duration, noise_seeds=noise
        )
        for name in INDEX_NAMES:
            columns[plan.index_column(kind, name)] = indexes[name]
        columns[f'{kind}.failed'] = failed
    return columns
