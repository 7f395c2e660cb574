"""fjedr-tune: the batch objective equals single runs, the budget is the same for every
controller, a seed reproduces its result, and the documented run is what the command gives."""

import json
from dataclasses import replace
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO, SINGLE_LINK

from fjedr_ros.core.config import ExperimentConfig
from fjedr_ros.core.errors import ParameterError
from fjedr_ros.core.simulation import run_experiment
from fjedr_ros.core.tuning import HELD_OUT, TUNING_SET, Budget, costs, evaluate, tune

BIN = Path(sys.executable).parent
DOCUMENTED = json.loads((REPO / 'docs' / 'tuning.json').read_text())


@pytest.fixture(scope='module')
def base():
    return ExperimentConfig.from_files([SINGLE_LINK])


@pytest.mark.parametrize('kind', ['dafc', 'fat', 'pd', 'pid'])
def test_a_population_in_one_batch_equals_its_members_run_one_by_one(base, kind):
    """The known result the tuner rests on: run r of the vectorized batch is the single run with
    member r // P's gains on plant r % P, its sensor noise seeded sensor.seed + r % P (every
    member sees the same noise: the scenarios with one plant and with three, each index to
    1e-9)."""
    from fjedr_ros.core.config import PLANT_NODE
    from fjedr_ros.core.tuning import plant_draws, scenario_config, tunables

    names = [t.name for t in tunables(kind)]
    # near the shipped values, where the runs track: a run that saturates and falls away
    # amplifies round-off (the batch sums in another order) far beyond 1e-9
    shipped = np.array([base.controller_params(kind)[n][0] for n in names])
    values = shipped * np.random.default_rng(3).uniform(0.8, 1.25, (2, len(names)))
    seed = base.nodes[PLANT_NODE]['sensor.seed']
    for scenario in (TUNING_SET[0], TUNING_SET[2]):
        plants = plant_draws(base, scenario) if scenario.plants else {}
        batch = evaluate(base, kind, values, scenario, plants or None)
        config = scenario_config(base, scenario)
        assert config.nodes[PLANT_NODE]['sensor.position_noise'] > 0
        for r in range(len(values) * scenario.runs):
            member, plant = divmod(r, scenario.runs)
            node = f'{kind}_controller'
            own = {k: [float(v[plant])] for k, v in plants.items()}
            one = config.with_overrides(
                {
                    node: {n: [float(v)] for n, v in zip(names, values[member])},
                    PLANT_NODE: {**own, 'sensor.seed': seed + plant},
                }
            )
            _, single, _ = run_experiment(one, kind, scenario.duration)
            for index in ('rms_e', 'max_abs_e'):
                assert batch[index][r] == pytest.approx(single[index][0], rel=1e-9), (r, index)


def test_jitter_is_the_rms_change_from_sample_to_sample_over_its_interval():
    from fjedr_ros.core.tuning import jitter

    t = np.arange(0, 1001) * 0.01
    v = np.column_stack([np.where(np.arange(1001) % 2 == 0, 1.0, -1.0), 0.3 * t])
    v[1000] = 100.0  # a step at the interval's end is not in it
    got = jitter(v, t, (2.0, 10.0))
    assert got == pytest.approx([2.0, 0.003], rel=1e-12)  # +-1 V alternating; a 0.3 V/s ramp


def test_gains_that_turn_the_sensors_noise_into_volts_are_out(base):
    """The shipped FAT gains (gamma_d = 24.45 on a velocity differentiated from half a count of
    noise at 100 Hz) put more than a tenth of u_max of jitter on the motor through the rig's
    sensor: their cost is infinite, their RMS e is not. Through an ideal sensor the same gains
    jitter by what tracking the sine needs (under 0.05 V), and a tenth of their gamma_d by less
    than the limit."""
    from fjedr_ros.core.tuning import jitter_limit

    assert jitter_limit(base) == pytest.approx(1.2)
    shipped = np.array([base.controller_params('fat')[n][0] for n in ('gamma_p', 'gamma_d')])
    values = np.array([[*shipped, 50.0], [shipped[0], shipped[1] / 10, 50.0]])
    got = costs(base, 'fat', values, TUNING_SET[:1])
    assert got.jitter[0] > 2 * jitter_limit(base) and got.cost[0] == np.inf
    assert np.isfinite(got.rms_e[0])
    assert got.jitter[1] < jitter_limit(base) and got.cost[1] == got.rms_e[1]
    ideal = replace(TUNING_SET[0], sensor=())  # the file's: no noise, no counts
    assert costs(base, 'fat', values[:1], [ideal]).jitter[0] < 0.05


def test_the_tuning_sensor_is_the_emulated_rigs():
    """RIG_SENSOR is the rig's calibration (params/rig.yaml) and the emulated board's ADC noise
    (params/rig_emulator.yaml), in rad, and params/rig_sensor.yaml gives it to any command."""
    import yaml

    from fjedr_ros.core.config import PLANT_NODE
    from fjedr_ros.core.tuning import RIG_SENSOR

    rig = yaml.safe_load((REPO / 'params' / 'rig.yaml').read_text())['hardware_bridge']
    board = yaml.safe_load((REPO / 'params' / 'rig_emulator.yaml').read_text())
    count = rig['ros__parameters']['calibration']['joint_gain'][0]
    noise = next(iter(board.values()))['ros__parameters']['adc_noise']
    assert RIG_SENSOR['sensor.position_resolution'] == count
    assert RIG_SENSOR['sensor.position_noise'] == pytest.approx(noise * count, rel=1e-12)
    assert (
        RIG_SENSOR['sensor.velocity_cutoff'] == rig['ros__parameters']['sensor']['velocity_cutoff']
    )
    files = ExperimentConfig.from_files([SINGLE_LINK, REPO / 'params' / 'rig_sensor.yaml'])
    assert {k: files.nodes[PLANT_NODE][k] for k in RIG_SENSOR} == pytest.approx(RIG_SENSOR)


@pytest.mark.slow
def test_every_controller_gets_the_same_budget_and_a_seed_reproduces_its_result(base):
    budget = Budget(population=8, generations=1, seed=5)
    first = {k: tune(base, k, budget) for k in ('fat', 'pd')}
    runs = sum(s.runs for s in TUNING_SET)  # a member: one run a scenario and plant
    assert {r.simulations for r in first.values()} == {budget.simulations()} == {8 * 2 * runs}
    again = tune(base, 'pd', budget)
    assert again.tuned == first['pd'].tuned and again.history == first['pd'].history
    other = tune(base, 'pd', Budget(population=8, generations=1, seed=6))
    assert other.tuned != first['pd'].tuned
    for r in first.values():
        # the tuned values, run again by name, give the cost the search reported for them
        again = costs(base, r.kind, np.array([list(r.tuned.values())]))
        assert again.cost[0] == pytest.approx(r.best_cost, rel=1e-12)
        assert again.jitter[0] == pytest.approx(r.tuned_jitter, rel=1e-12)
        assert r.best_cost == min(r.history)  # scipy keeps the best it evaluated


@pytest.mark.slow
def test_a_first_population_beyond_the_jitter_limit_is_refused_not_searched_again(base):
    """Every one of these 6 FAT members jitters beyond the limit (measured), which scipy would
    take for costs not yet computed and evaluate again: fjedr-tune says so and what to do."""
    with pytest.raises(ParameterError, match='--population.*no member of the first 6'):
        tune(base, 'fat', Budget(population=6, generations=1, seed=5))


def test_bad_budgets_and_untunable_controllers_are_refused(base):
    with pytest.raises(ParameterError, match='--population'):
        Budget(population=2)
    with pytest.raises(ParameterError, match='--generations'):
        Budget(generations=-1)
    p = subprocess.run(
        [str(BIN / 'fjedr-tune'), '--controller', 'nope'],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2 and 'not a registered controller' in p.stderr


# The documented search's first generations: the same seed and population give the same first
# generations whatever their number (scipy's differential evolution draws nothing ahead), so a
# short search is held to the documented long one, entry by entry. The whole search is
# bench/tuning.py's (4-8 minutes here), which regenerates docs/tuning.md and docs/tuning.json.
SHORT_GENERATIONS = 2  # the start, then two generations (the FAT improves in the second)


@pytest.fixture(scope='module')
def short_run(tmp_path_factory):
    """The documented tuning's budget but for its number of generations, run as a user runs it."""
    out = tmp_path_factory.mktemp('tune')
    budget = DOCUMENTED['budget']
    p = subprocess.run(
        [
            str(BIN / 'fjedr-tune'),
            '--population',
            str(budget['population']),
            '--generations',
            str(SHORT_GENERATIONS),
            '--seed',
            str(budget['seed']),
            '--out',
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=1800,
        cwd=REPO,
    )
    assert p.returncode == 0, p.stderr
    return out, json.loads(p.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_the_documented_gains_give_the_documented_costs_and_held_out_table(base):
    """Nothing in docs/tuning.json is taken on trust: each controller's documented tuned and
    shipped values give its documented tuning cost, and every row of the held-out table, to
    round-off (the objective and the scenarios are the same code)."""
    from fjedr_ros.core.tuning import TuningResult, held_out

    documented_rows = {
        (r['controller'], r['gains'], r['scenario']): r for r in DOCUMENTED['held_out']
    }
    assert len(documented_rows) == 4 * 2 * len(HELD_OUT)
    for doc in DOCUMENTED['results']:
        kind = doc['kind']
        both = np.array([list(doc['tuned'].values()), list(doc['shipped'].values())])
        got = costs(base, kind, both)
        assert got.cost[0] == pytest.approx(doc['best_cost'], rel=1e-9), kind
        assert got.rms_e[1] == pytest.approx(doc['shipped_cost'], rel=1e-9), kind
        assert got.jitter[0] == pytest.approx(doc['tuned_jitter'], rel=1e-9), kind
        assert got.jitter[1] == pytest.approx(doc['shipped_jitter'], rel=1e-9), kind
        assert doc['best_cost'] == min(doc['best_by_generation']) == doc['best_by_generation'][-1]
        names = tuple(doc['tuned'])
        result = TuningResult(kind, names, doc['tuned'], doc['shipped'], 0.0, 0.0)
        for row in held_out(base, result):
            want = documented_rows[(row['controller'], row['gains'], row['scenario'])]
            assert row['runs'] == want['runs']
            for column in ('max_abs_e_worst', 'max_abs_e_median', 'rms_e_worst', 'rms_e_median'):
                assert row[column] == pytest.approx(want[column], rel=1e-9), (row, column)


@pytest.mark.slow
def test_fjedr_tune_begins_the_documented_search_as_documented(short_run):
    """fjedr-tune with the documented seed and population: after the first population and each
    of its generations, every controller's best cost is the documented search's at that point
    (rel 1e-6: a CPU with other BLAS kernels rounds differently in the 12th digit; that can turn
    a comparison of two members' costs into another choice, and so another search, once members
    are close, which the first generations' are not)."""
    out, summary = short_run
    documented = {r['kind']: r for r in DOCUMENTED['results']}
    assert set(summary['tuned']) == set(documented) == {'dafc', 'fat', 'pd', 'pid'}
    record = json.loads((out / 'tuning.json').read_text())
    population = DOCUMENTED['budget']['population']
    for got in record['results']:
        doc = documented[got['kind']]
        runs = sum(s.runs for s in TUNING_SET)
        assert got['simulations'] == population * (SHORT_GENERATIONS + 1) * runs
        assert len(got['best_by_generation']) == SHORT_GENERATIONS + 1
        np.testing.assert_allclose(
            got['best_by_generation'],
            doc['best_by_generation'][: SHORT_GENERATIONS + 1],
            rtol=1e-6,
            err_msg=got['kind'],
        )
        assert summary['cost'][got['kind']]['tuned'] == got['best_cost']
    for name in ('tuned.yaml', 'tuning.md', 'held_out.csv', 'convergence.png', 'tuning.json'):
        assert (out / name).is_file(), name


@pytest.mark.slow
def test_the_tuned_parameter_file_is_accepted_and_gives_the_held_out_indexes(short_run):
    """tuned.yaml after the robot's file and the rig's sensor: fjedr-sim on the paper's 60 V step
    gives the held-out row of the tuned FAT."""
    out, _ = short_run
    record = json.loads((out / 'tuning.json').read_text())
    paper = HELD_OUT[0]
    row = next(
        r
        for r in record['held_out']
        if r['controller'] == 'fat' and r['gains'] == 'tuned' and r['scenario'] == paper.name
    )
    p = subprocess.run(
        [
            str(BIN / 'fjedr-sim'),
            '--controller',
            'fat',
            '--params',
            str(SINGLE_LINK),
            '--params',
            str(REPO / 'params' / 'rig_sensor.yaml'),
            '--params',
            str(out / 'tuned.yaml'),
            '--disturbance',
            str(paper.volts),
            '--disturbance-time',
            str(paper.time),
            '--duration',
            str(paper.duration),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    run = json.loads(p.stdout.strip().splitlines()[-1])
    assert run['max_abs_e'][0] == pytest.approx(row['max_abs_e_worst'], rel=1e-9)
    assert run['rms_e'][0] == pytest.approx(row['rms_e_worst'], rel=1e-9)
    assert shutil.which('fjedr-tune', path=str(BIN))


def test_a_value_the_search_leaves_at_a_bound_is_named_in_the_report():
    """Within 1 % of its search span (log10 for a log-scale one) of a bound, a tuned value is
    named with that bound: the optimum may lie beyond the range."""
    from fjedr_ros.core.tuning import TuningResult, at_bounds
    from fjedr_ros.reports.tuning import tuning_markdown

    tuned = {'gamma_p': 999.0, 'gamma_d': 2.01, 'adaptation_gain': 20.0}
    result = TuningResult('fat', tuple(tuned), tuned, dict(tuned), 0.01, 0.02)
    assert at_bounds(result) == {'gamma_p': 'upper', 'gamma_d': 'lower'}
    text = tuning_markdown([result], Budget(population=8, generations=2, seed=5))
    assert 'At a bound of its search range (the optimum may lie beyond it): ' in text
    assert (
        'gamma_p = 999 (its upper bound, 1000); FAT (proposed) gamma_d = 2.01 (its lower' in text
    )
    inside = TuningResult(
        'fat', tuple(tuned), {**tuned, 'gamma_p': 500.0, 'gamma_d': 10.0}, {}, 0, 0
    )
    assert at_bounds(inside) == {}
    assert 'No tuned value is at a bound' in tuning_markdown([inside], Budget())
