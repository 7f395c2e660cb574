"""The benchmark with its uncertainty (bench/benchmark.py, docs/benchmark.md): tiers rank only
where bands separate, a spread is its seeds' runs, and the documented record is what the
protocol gives."""

import json
from dataclasses import replace

import numpy as np
import pytest

from conftest import REPO, SINGLE_LINK

from fjedr_ros.core.config import ExperimentConfig
from fjedr_ros.core.tuning import Budget, evaluate, plant_draws, tune
from fjedr_ros.core.tuning_spread import SPREAD_SCENARIO, Spread, spreads, tiers

DOCUMENTED = json.loads((REPO / 'docs' / 'benchmark.json').read_text())
TUNING = json.loads((REPO / 'docs' / 'tuning.json').read_text())


@pytest.fixture(scope='module')
def base():
    return ExperimentConfig.from_files([SINGLE_LINK])


def _band(kind, low, high):
    return Spread(kind, 'rms_e', (low + high) / 2, low, high, np.array([[low, high]]))


def test_a_ranking_is_stated_only_where_the_bands_separate():
    apart = [_band('c', 4, 5), _band('a', 1, 2), _band('b', 2.5, 3)]
    assert tiers(apart) == [['a'], ['b'], ['c']]
    assert tiers([_band('a', 1, 2), _band('b', 1.5, 3), _band('c', 4, 5)]) == [['a', 'b'], ['c']]
    # a chain of overlaps is one tier: a and c do not overlap, yet b joins them
    assert tiers([_band('a', 1, 2), _band('b', 1.9, 3), _band('c', 2.9, 4)]) == [['a', 'b', 'c']]
    # a wide band overlapping both others keeps them in its tier
    assert tiers([_band('a', 1, 2), _band('w', 0.5, 10), _band('c', 4, 5)]) == [['a', 'c', 'w']]


def test_a_spread_is_the_median_and_the_90_percent_band_of_every_seed_and_plant():
    s = Spread.of('fat', 'rms_e', np.arange(101.0).reshape(1, 101))
    assert (s.median, s.low, s.high) == pytest.approx((50.0, 5.0, 95.0), rel=1e-12)


@pytest.mark.slow
def test_a_spread_pools_each_seeds_tuned_values_run_alone_on_the_plants(base):
    """The known result a spread rests on: its row s is seed s's tuned values run alone on the
    held-out plants (one batch of seeds x plants equals one batch a seed, to 1e-9)."""
    from fjedr_ros.core.tuning import TuningResult

    scenario = replace(SPREAD_SCENARIO, plants=5)
    shipped = {n: base.controller_params('pd')[n][0] for n in ('gamma_p', 'gamma_d')}
    by_seed = [
        TuningResult('pd', tuple(shipped), {n: v * f for n, v in shipped.items()}, shipped, 0, 0)
        for f in (1.0, 0.8)
    ]
    found = spreads(base, {'pd': by_seed}, scenario)
    plants = plant_draws(base, scenario)
    for s, r in enumerate(by_seed):
        alone = evaluate(base, 'pd', np.array([list(r.tuned.values())]), scenario, plants)
        for index in ('rms_e', 'max_abs_e'):
            np.testing.assert_allclose(found[('pd', index)].values[s], alone[index], rtol=1e-9)
    assert not np.allclose(found[('pd', 'rms_e')].values[0], found[('pd', 'rms_e')].values[1])


@pytest.mark.slow
def test_the_documented_tuned_values_give_the_documented_spreads(base):
    """Nothing in docs/benchmark.json is taken on trust: every seed's documented tuned values,
    run on the held-out plants, give every documented median and band (rel 1e-9); seed 0's are
    docs/tuning.json's (the same protocol)."""
    from fjedr_ros.core.tuning import TuningResult

    results = DOCUMENTED['results']
    tuned = {}
    for r in results:
        one = TuningResult(r['kind'], tuple(r['tuned']), r['tuned'], {}, r['best_cost'], 0.0)
        tuned.setdefault(r['kind'], []).append(one)
    assert {len(v) for v in tuned.values()} == {len(DOCUMENTED['seeds'])}
    found = spreads(base, tuned)
    assert len(DOCUMENTED['spreads']) == len(found)
    for doc in DOCUMENTED['spreads']:
        got = found[(doc['kind'], doc['index'])]
        for column in ('median', 'low', 'high'):
            assert getattr(got, column) == pytest.approx(doc[column], rel=1e-9), (doc, column)
    first = {r['kind']: r['tuned'] for r in results if r['seed'] == DOCUMENTED['seeds'][0]}
    for r in TUNING['results']:
        assert first[r['kind']] == pytest.approx(r['tuned'], rel=1e-12), r['kind']


@pytest.mark.slow
def test_each_documented_seed_begins_its_search_as_documented(base):
    """The seeds beyond tuning.json's: the FAT's search with the documented population but one
    generation gives each seed's documented best costs after the first population and after that
    generation (rel 1e-6, as test_tuning's short search)."""
    population = Budget().population
    for doc in DOCUMENTED['results']:
        if doc['kind'] != 'fat' or doc['seed'] == DOCUMENTED['seeds'][0]:
            continue
        got = tune(base, 'fat', Budget(population, 1, doc['seed']))
        np.testing.assert_allclose(
            got.best_by_generation(population), doc['best_by_generation'][:2], rtol=1e-6
        )
