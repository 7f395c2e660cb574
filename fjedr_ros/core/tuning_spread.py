"""Rankings with their uncertainty: the tuned comparison over several tuning seeds and held-out
plant draws (bench/benchmark.py's library; the tuning is tuning.py).

Each controller is tuned once per seed (the same budget and scenarios, another seed of the
differential evolution); every tuned value is then run on the held-out plants (SPREAD_SCENARIO:
the paper's 60 V step on plants drawn with their parameters spread). An index's spread is over
every (seed, plant) pair: its median and a 90 % band (the 5th and 95th percentiles). Controllers
are ranked only where the bands separate (`tiers`): one ranks ahead of another only if its whole
band lies below the other's.
"""

from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from .config import ExperimentConfig
from .tuning import TuningResult, evaluate
from .tuning_scenarios import HELD_OUT, Scenario, plant_draws
from .types import FloatArray

__all__ = ['BAND', 'SPREAD_SCENARIO', 'SPREAD_INDEXES', 'Spread', 'spreads', 'tiers']

BAND = (5.0, 95.0)  # percentiles: a 90 % band
SPREAD_SCENARIO = HELD_OUT[3]  # the paper's 60 V step on 100 drawn plants
SPREAD_INDEXES = ('max_abs_e', 'rms_e')


@dataclass
class Spread:
    """One controller's index over every seed and plant: median, the band, and the values
    (rows: seeds, in the order given; columns: plants)."""

    kind: str
    index: str
    median: float
    low: float
    high: float
    values: FloatArray

    @classmethod
    def of(cls, kind: str, index: str, values: FloatArray) -> 'Spread':
        low, median, high = np.percentile(values, [BAND[0], 50.0, BAND[1]])
        return cls(kind, index, float(median), float(low), float(high), np.asarray(values))


def spreads(
    base: ExperimentConfig,
    tuned: Dict[str, Sequence[TuningResult]],
    scenario: Scenario = SPREAD_SCENARIO,
    client: Optional[Any] = None,
) -> Dict[Tuple[str, str], Spread]:
    """{(kind, index): Spread} of each controller's tuned values (`tuned[kind]`: one result a
    seed) on the scenario's plants, for SPREAD_INDEXES."""
    plants = plant_draws(base, scenario) if scenario.plants else None
    found: Dict[Tuple[str, str], Spread] = {}
    for kind, results in tuned.items():
        values = np.array([list(r.tuned.values()) for r in results])
        got = evaluate(base, kind, values, scenario, plants, client)
        for index in SPREAD_INDEXES:
            per_seed = got[index].reshape(len(results), scenario.runs)
            found[(kind, index)] = Spread.of(kind, index, per_seed)
    return found


def tiers(bands: Sequence[Spread]) -> List[List[str]]:
    """The controllers in tiers, best (lowest) first: a tier ends where every band in it and
    before it lies wholly below every band after it; within a tier the bands overlap and no
    ranking is stated. In a tier, by median."""
    ordered = sorted(bands, key=lambda s: s.median)
    found: List[List[str]] = []
    for i, spread in enumerate(ordered):
        before = max(s.high for s in ordered[:i]) if i else -np.inf
        after = min(s.low for s in ordered[i:])
        if not found or before < after:
            found.append([])
        found[-1].append(spread.kind)
    return found
