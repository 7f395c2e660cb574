"""A sweep is many single runs at once: each of its runs equals the single run with its
parameters."""

import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO, SINGLE_LINK
from fjedr_ros.core.config import PLANT_NODE, ExperimentConfig, controller_node
from fjedr_ros.core.errors import ParameterError
from fjedr_ros.core.simulation import run_experiment
from fjedr_ros.core.sweep import run_sweep


@pytest.mark.parametrize('kind, gain', [('fat', 'gamma_p'), ('dafc', 'alpha')])
def test_each_run_of_a_sweep_equals_its_single_run(kind, gain):
    config = ExperimentConfig.from_files([SINGLE_LINK], {PLANT_NODE: {'disturbance.kind': 'step'}})
    node = controller_node(kind)
    variations = {
        PLANT_NODE: {
            'motor.resistance': np.array([1.8, 2.0, 2.2]),
            'disturbance.amplitude': np.array([30.0, 60.0, 90.0]),
            'robot.link_mgl': np.array([2.5, 2.962, 3.4]),
        },
        node: {
            gain: np.array([1.5, 2.0, 3.0]) if kind == 'dafc' else np.array([100.0, 150.0, 200.0])
        },
    }
    indexes, window, _ = run_sweep(config, kind, 3, variations, 20.0)
    assert window == (15.0, 20.0)
    for i in range(3):
        single = ExperimentConfig.from_files(
            [SINGLE_LINK],
            {
                PLANT_NODE: {
                    'disturbance.kind': 'step',
                    'motor.resistance': [variations[PLANT_NODE]['motor.resistance'][i]],
                    'disturbance.amplitude': [variations[PLANT_NODE]['disturbance.amplitude'][i]],
                    'robot.link_mgl': [variations[PLANT_NODE]['robot.link_mgl'][i]],
                },
                node: {gain: [variations[node][gain][i]]},
            },
        )
        _, expected, _ = run_experiment(single, kind, 20.0)
        for key, value in expected.items():
            assert indexes[key][i] == pytest.approx(value[0], rel=1e-9, abs=1e-12), (i, key)


@pytest.mark.parametrize('entry', ['armature', 'command'])
def test_a_sweep_splits_its_periods_at_each_runs_disturbance_start(entry):
    """Runs whose steps start at different instants, between samples and at one: the batch splits a
    period at every run's start and each run still equals its single run."""
    amplitude = 3.0 if entry == 'armature' else 60.0
    plant = {
        'disturbance.kind': 'step',
        'disturbance.entry': entry,
        'disturbance.amplitude': [amplitude],
    }
    config = ExperimentConfig.from_files([SINGLE_LINK], {PLANT_NODE: plant})
    starts = np.array([12.345, 15.0, 16.0071])
    indexes, _, _ = run_sweep(config, 'fat', 3, {PLANT_NODE: {'disturbance.time': starts}}, 20.0)
    for i, start in enumerate(starts):
        single = ExperimentConfig.from_files(
            [SINGLE_LINK], {PLANT_NODE: {**plant, 'disturbance.time': [start]}}
        )
        _, expected, _ = run_experiment(single, 'fat', 20.0)
        for key, value in expected.items():
            assert indexes[key][i] == pytest.approx(value[0], rel=1e-9, abs=1e-12), (i, key)


def test_a_sweep_refuses_what_it_cannot_vary():
    config = ExperimentConfig.from_files([SINGLE_LINK])
    with pytest.raises(ParameterError, match="'plant_simulator.u_max' cannot be varied"):
        run_sweep(config, 'fat', 2, {PLANT_NODE: {'u_max': np.array([10.0, 12.0])}}, 1.0)


def test_fjedr_sweep_writes_a_row_per_run_and_a_figure(tmp_path):
    csv, png = tmp_path / 'sweep.csv', tmp_path / 'sweep.png'
    p = subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.sweep',
            '--runs',
            '20',
            '--duration',
            '20',
            '--disturbance',
            '60',
            '--vary',
            'plant_simulator.motor.resistance=1.8:2.2',
            '--csv',
            str(csv),
            '--figure',
            str(png),
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout.strip().splitlines()[-1])
    # columns: run, controller, the varied resistance, then the indexes
    assert {line.split(',')[1] for line in csv.read_text().splitlines()[1:]} == {'fat'}
    rows = np.loadtxt(csv, delimiter=',', skiprows=1, usecols=[0] + list(range(2, 9)))
    assert summary['runs'] == 20 and rows.shape == (20, 2 + 6)
    # the summary is of the runs in the CSV (columns: run, the varied resistance, then the indexes)
    for key, column in (('max_abs_e', 2), ('rms_e', 3)):
        assert summary[key]['min'] == pytest.approx(rows[:, column].min(), rel=1e-9)
        assert summary[key]['max'] == pytest.approx(rows[:, column].max(), rel=1e-9)
        assert summary[key]['median'] == pytest.approx(np.median(rows[:, column]), rel=1e-9)
    assert rows[:, 2].max() > rows[:, 2].min()  # the varied resistance spreads the runs
    assert np.all((rows[:, 1] >= 1.8) & (rows[:, 1] <= 2.2))
    assert png.stat().st_size > 10_000
    bad = subprocess.run(
        [sys.executable, '-m', 'fjedr_ros.cli.sweep', '--vary', 'plant_simulator.u_max=1:2'],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )
    assert bad.returncode == 2 and 'plant_simulator.u_max' in bad.stderr


def _sweep(*args, timeout=300):
    return subprocess.run(
        [sys.executable, '-m', 'fjedr_ros.cli.sweep', *args],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=timeout,
    )


def test_fjedr_sweep_runs_several_controllers_on_the_same_draws(tmp_path):
    csv = tmp_path / 'sweep.csv'
    p = _sweep(
        '--runs',
        '4',
        '--duration',
        '16',
        '--controller',
        'fat,pd',
        '--disturbance',
        '60',
        '--vary',
        'plant_simulator.motor.resistance=1.8:2.2',
        '--vary',
        'pd_controller.gamma_p=100:200',
        '--csv',
        str(csv),
    )
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout.strip().splitlines()[-1])
    assert summary['controller'] == ['fat', 'pd'] and set(summary['controllers']) == {'fat', 'pd'}
    rows = [line.split(',') for line in csv.read_text().splitlines()]
    assert rows[0][:4] == [
        'run',
        'controller',
        'plant_simulator.motor.resistance',
        'pd_controller.gamma_p',
    ]
    fat = [r for r in rows[1:] if r[1] == 'fat']
    pd = [r for r in rows[1:] if r[1] == 'pd']
    assert len(fat) == len(pd) == 4
    assert [r[2] for r in fat] == [r[2] for r in pd]  # the same plants for both
    bad = _sweep(
        '--controller',
        'fat',
        '--runs',
        '2',
        '--vary',
        'pd_controller.gamma_p=100:200',
        timeout=120,
    )
    assert bad.returncode == 2
    assert "'--vary pd_controller' is not the plant nor a controller" in bad.stderr


def test_a_law_that_couples_its_joints_is_refused_by_sweeps_and_the_tuner(monkeypatch):
    """A sweep or tuning runs its runs as the joints of one controller: a plug-in that says its law
    couples the joints is refused by both, naming it, rather than run with its runs mixed."""
    import dataclasses

    from fjedr_ros.core.controllers import plugin as plugins
    from fjedr_ros.core.sweep_plan import SweepPlan
    from fjedr_ros.core.tuning import Budget, tune

    shipped = plugins.registry()
    coupled = dataclasses.replace(shipped.plugins['pd'], couples_joints=True)
    registry = plugins.Registry({**shipped.plugins, 'pd': coupled}, shipped.broken)
    monkeypatch.setattr(plugins, 'registry', lambda: registry)
    config = ExperimentConfig.from_files([SINGLE_LINK])
    said = r"'pd' couples its joints \(its plug-in says so\)"
    with pytest.raises(ParameterError, match=said):
        SweepPlan(config, ('fat', 'pd'), (), 4)
    with pytest.raises(ParameterError, match=said):
        run_sweep(config, 'pd', 2, {}, 1.0)
    with pytest.raises(ParameterError, match=said):
        tune(config, 'pd', Budget(population=8, generations=1))
    SweepPlan(config, ('fat',), (), 4)  # a decentralized law is swept as before
