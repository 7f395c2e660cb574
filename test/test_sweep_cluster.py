"""A sweep split into chunks, here or on a Dask cluster: the same runs whatever the chunking and
the workers, every run exactly once after a killed worker or a killed client, and bad input
refused before anything is written."""

import json
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from distributed import Client, LocalCluster

from conftest import REPO, SINGLE_LINK
from fjedr_ros.core.config import METRICS_NODE, PLANT_NODE, ExperimentConfig
from fjedr_ros.core.errors import ParameterError
from fjedr_ros.core.metrics import INDEX_NAMES
from fjedr_ros.core.simulation import run_experiment
from fjedr_ros.core.sweep_plan import SweepPlan, Variation, draws, run_chunk
from fjedr_ros.core.sweep_store import ResultFolder, fill

DURATION = 6.0
# a short experiment with the step inside it, and position noise, so that every kind of per-run
# randomness (parameters and noise) is exercised
SHORT = {
    PLANT_NODE: {
        'disturbance.kind': 'step',
        'disturbance.amplitude': [60.0],
        'disturbance.time': [3.0],
        'sensor.position_noise': 1e-3,
    },
    METRICS_NODE: {'window_start': 3.0, 'window_end': 6.0},
}
VARY = (
    'plant_simulator.motor.resistance=1.6:2.4',
    'fat_controller.gamma_p=100:200',
    'plant_simulator.disturbance.amplitude=0:90',
)


def _config():
    return ExperimentConfig.from_files([SINGLE_LINK], SHORT)


def _plan(runs=40, chunk_runs=40, kinds=('fat', 'pd'), seed=11):
    return SweepPlan(
        _config(), kinds, tuple(Variation.parse(v) for v in VARY), runs, seed, DURATION, chunk_runs
    )


def _table(folder):
    return {name: folder.column(name) for name in folder.manifest['columns']}


def _assert_same_runs(got, expected):
    """Every column: integers and flags equal, floats to 1e-12 relative (the issue's bound where
    float summation order may differ with the batch size: chunks of 7, 9 and 40 runs have come out
    equal here, a batch of one run not always)."""
    assert got.keys() == expected.keys()
    for name in expected:
        if got[name].dtype.kind == 'f':
            np.testing.assert_allclose(got[name], expected[name], rtol=1e-12, atol=0, err_msg=name)
        else:
            assert np.array_equal(got[name], expected[name]), name


@pytest.fixture(scope='module')
def reference(tmp_path_factory):
    """The plan in one chunk, here: what every other way of computing it must give."""
    plan = _plan()
    folder = ResultFolder.create(tmp_path_factory.mktemp('sweep') / 'one', plan, resume=False)
    assert fill(folder, plan) == 1
    return _table(folder)


@pytest.fixture(scope='module')
def cluster():
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as c:
        yield c


@pytest.mark.slow  # the fast tier's sweeps: the existing cluster's and the resumed one
def test_a_sweeps_runs_do_not_depend_on_the_chunking_nor_on_the_workers(
    reference, cluster, tmp_path
):
    """Bit for bit: the same draws, the same noise and the same indexes in one chunk, in chunks of
    7 runs here, and in chunks of 9 runs on a two-worker cluster."""
    assert reference['run'].tolist() == list(range(40))
    assert (
        len(set(reference['seed'].tolist())) == 40
        and len(set(reference['noise_seed'].tolist())) == 40
    )
    assert not reference['fat.failed'].any() and not reference['pd.failed'].any()
    plan = _plan(chunk_runs=7)
    here = ResultFolder.create(tmp_path / 'here', plan, resume=False)
    assert fill(here, plan) == 6
    _assert_same_runs(_table(here), reference)
    plan = _plan(chunk_runs=9)
    there = ResultFolder.create(tmp_path / 'there', plan, resume=False)
    with Client(cluster) as client:
        assert fill(there, plan, client) == 5
    _assert_same_runs(_table(there), reference)


def test_a_runs_draws_come_from_the_master_seed_and_its_index_alone():
    plan = _plan(runs=1000, chunk_runs=1000)
    seeds, noise, values = draws(plan, 0, 1000)
    seeds_b, noise_b, values_b = draws(plan, 400, 410)
    assert np.array_equal(seeds[400:410], seeds_b) and np.array_equal(noise[400:410], noise_b)
    for column, low, high in ((v.column, v.low, v.high) for v in plan.variations):
        assert np.array_equal(values[column][400:410], values_b[column])
        assert low <= values[column].min() and values[column].max() <= high
        # uniform over the range: the mean of 1000 draws within 4 standard errors of the middle
        assert abs(values[column].mean() - (low + high) / 2) < 4 * (high - low) / np.sqrt(
            12 * 1000
        )
    other, _, _ = draws(_plan(runs=1000, seed=12), 0, 1000)
    assert len(set(seeds.tolist()) & set(other.tolist())) == 0
    # the documented formula, recomputed here: run i's generator is seeded from
    # SeedSequence(master, spawn_key=(i,)); it draws the noise seed, then one uniform per variation
    for i in (0, 1, 401, 999):
        seed = int(np.random.SeedSequence(11, spawn_key=(i,)).generate_state(1, np.uint64)[0])
        rng = np.random.default_rng(seed % 2**63)
        assert seeds[i] == seed % 2**63 and noise[i] == rng.integers(0, 2**63)
        unit = rng.random(len(plan.variations))
        for j, v in enumerate(plan.variations):
            assert values[v.column][i] == v.low + (v.high - v.low) * unit[j]


def test_each_run_of_a_chunk_is_the_single_run_with_its_rows_parameters_and_noise_seed(reference):
    """A row is enough to run that experiment again by itself (fjedr-sim's path, its noise seed
    as sensor.seed): the same indexes."""
    for run in (3, 31):
        row = {name: values[run] for name, values in reference.items()}
        config = ExperimentConfig.from_files(
            [SINGLE_LINK],
            {
                PLANT_NODE: {
                    **SHORT[PLANT_NODE],
                    'sensor.seed': int(row['noise_seed']),
                    'motor.resistance': [row['plant_simulator.motor.resistance']],
                    'disturbance.amplitude': [row['plant_simulator.disturbance.amplitude']],
                },
                METRICS_NODE: SHORT[METRICS_NODE],
                'fat_controller': {'gamma_p': [row['fat_controller.gamma_p']]},
            },
        )
        for kind in ('fat', 'pd'):
            _, indexes, _ = run_experiment(config, kind, DURATION)
            for name in INDEX_NAMES:
                assert row[f'{kind}.joint1.{name}'] == pytest.approx(
                    indexes[name][0], rel=1e-9, abs=1e-12
                ), (run, kind, name)


@pytest.mark.slow  # a fault path of the sweep: the whole suite's
def test_a_run_whose_plant_fails_is_marked_and_costs_only_itself(monkeypatch, reference):
    """The shipped plant does not diverge within the parameter ranges (a 1e306 V step is clipped),
    so the failure is made: a batch holding a run with R > 2.2 ohm raises as a non-finite plant
    does. Those runs are marked failed with NaN indexes; the others keep their values."""
    from fjedr_ros.core import sweep
    from fjedr_ros.core.errors import SimulationError

    real = sweep.run_sweep

    def diverging(config, kind, runs, variations, duration, *args):
        if (variations[PLANT_NODE]['motor.resistance'] > 2.2).any():
            raise SimulationError('the plant state is not finite at t = 1 s')
        return real(config, kind, runs, variations, duration, *args)

    monkeypatch.setattr(sweep, 'run_sweep', diverging)
    table = run_chunk(_plan(), 0)
    bad = reference['plant_simulator.motor.resistance'] > 2.2
    assert 0 < bad.sum() < 40
    for kind in ('fat', 'pd'):
        assert np.array_equal(table[f'{kind}.failed'], bad)
        for name in INDEX_NAMES:
            column = f'{kind}.joint1.{name}'
            assert np.isnan(table[column][bad]).all()
            # the good runs ran as smaller batches: equal up to summation order
            np.testing.assert_allclose(
                table[column][~bad], reference[column][~bad], rtol=1e-12, atol=0
            )


@pytest.mark.slow  # a fault path of the sweep: the whole suite's
def test_a_killed_worker_loses_no_run_and_repeats_none(reference, tmp_path):
    """One worker process of two is killed after the first chunk arrives: Dask runs its chunks
    again (on the other, or on the worker its nanny restarts), and the folder has every run
    exactly once, equal to the reference."""
    plan = _plan(chunk_runs=4)
    folder = ResultFolder.create(tmp_path / 'killed', plan, resume=False)
    arrived = []
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as c,
        Client(c) as client,
    ):
        pids = client.run(os.getpid)
        victim = sorted(pids.values())[0]

        def on_chunk(index, runs):
            arrived.append(index)
            if len(arrived) == 1:
                os.kill(victim, signal.SIGKILL)

        assert fill(folder, plan, client, on_chunk) == plan.chunks
        after = client.run(os.getpid)
    assert victim not in after.values()  # it did die (its nanny started another)
    assert sorted(arrived) == list(range(plan.chunks))  # each chunk written once
    table = _table(folder)
    assert sorted(table['run'].tolist()) == list(range(40))
    _assert_same_runs(table, reference)


def _sweep_command(out, *extra):
    return [
        sys.executable,
        '-m',
        'fjedr_ros.cli.sweep',
        '--params',
        str(SINGLE_LINK),
        '--runs',
        '40',
        '--duration',
        str(DURATION),
        '--controller',
        'fat,pd',
        '--disturbance',
        '60',
        '--disturbance-time',
        '3',
        '--seed',
        '11',
        '--out',
        str(out),
        *[a for v in VARY for a in ('--vary', v)],
        *extra,
    ]


def _run_sweep(out, *extra, timeout=600):
    return subprocess.run(
        _sweep_command(out, *extra), cwd=REPO, capture_output=True, text=True, timeout=timeout
    )


def _expected_table(tmp_path):
    """The table the CLI's sweep must give, computed here in one chunk."""
    plan = _reference_via_cli_options(40)
    expected = ResultFolder.create(tmp_path / 'expected', plan, resume=False)
    fill(expected, plan)
    return _table(expected)


def _reference_via_cli_options(chunk_runs):
    """The CLI's plan (its disturbance options instead of SHORT's, no noise) in one chunk here."""
    base = ExperimentConfig.from_files([SINGLE_LINK])
    config = base.with_overrides(
        {
            PLANT_NODE: {
                'disturbance.kind': 'step',
                'disturbance.amplitude': [60.0],
                'disturbance.time': [3.0],
            }
        }
    )
    plan = SweepPlan(
        config,
        ('fat', 'pd'),
        tuple(Variation.parse(v) for v in VARY),
        40,
        11,
        DURATION,
        chunk_runs,
    )
    return plan


def _signal_after_chunks(folder, count, process, signum, limit=300):
    """Send `signum` once `count` chunks are written, while the sweep is held (SIGSTOP) between
    the look and the signal: however late this process gets the CPU, the sweep has not run on
    (once, loaded, it finished all 20 chunks before a signal sent on seeing 3)."""
    stop = time.monotonic() + limit
    while time.monotonic() < stop:
        process.send_signal(signal.SIGSTOP)
        try:
            if len(list(folder.glob('chunk-*.parquet'))) >= count:
                process.send_signal(signum)
                return
            assert process.poll() is None, process.communicate()
        finally:
            if process.poll() is None:
                process.send_signal(signal.SIGCONT)
        time.sleep(0.02)
    pytest.fail(f'{count} chunks not written in {limit} s')


# the fast tier: SIGINT's; SIGKILL's in the whole suite
@pytest.mark.parametrize('how', [pytest.param('SIGKILL', marks=pytest.mark.slow), 'SIGINT'])
def test_a_sweep_stopped_midway_resumes_and_computes_only_what_is_missing(how, tmp_path):
    """A killed client (SIGKILL) or Ctrl-C (SIGINT) leaves whole chunks only; --resume with the
    same command computes the others, and the folder equals an uninterrupted sweep's."""
    out = tmp_path / 'study'
    first = subprocess.Popen(
        _sweep_command(out, '--chunk-runs', '2', '--no-progress'),
        cwd=REPO,
        # as a shell's `cmd &` starts it: SIGINT ignored, which the sweep must undo to be stopped
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    _signal_after_chunks(out, 3, first, getattr(signal, how))
    _, stderr = first.communicate(timeout=120)
    if how == 'SIGINT':
        assert first.returncode == 130, stderr
        assert (
            'of 20 chunks are in' in stderr and '--resume' in stderr and 'Traceback' not in stderr
        )
    else:
        assert first.returncode == -signal.SIGKILL
    folder = ResultFolder.open(out)
    before = folder.done()
    assert 3 <= len(before) < 20, 'stopped too late to test resuming'
    again = _run_sweep(out, '--chunk-runs', '2', '--resume')
    assert again.returncode == 0, again.stderr
    summary = json.loads(again.stdout.strip().splitlines()[-1])
    assert summary['chunks_computed'] == 20 - len(before)
    assert '100%' in again.stderr and 'run/s' in again.stderr  # the progress bar
    _assert_same_runs(_table(ResultFolder.open(out)), _expected_table(tmp_path))


def test_resuming_refuses_another_sweeps_folder_and_a_new_sweep_refuses_a_full_one(tmp_path):
    out = tmp_path / 'study'
    done = _run_sweep(out, '--runs', '4', '--no-progress', timeout=300)
    assert done.returncode == 0, done.stderr
    listing = sorted(p.name for p in out.iterdir())
    other = _run_sweep(out, '--runs', '4', '--seed', '12', '--resume', timeout=300)
    assert other.returncode == 2
    assert 'holds another sweep (seed is 11 there, 12 here)' in other.stderr, other.stderr
    fresh = _run_sweep(out, '--runs', '4', timeout=300)
    assert fresh.returncode == 2 and 'already holds a sweep: pass --resume' in fresh.stderr
    assert sorted(p.name for p in out.iterdir()) == listing


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def test_an_unreachable_scheduler_is_an_error_within_the_timeout_and_nothing_is_written(tmp_path):
    out = tmp_path / 'study'
    address = f'tcp://127.0.0.1:{_free_port()}'
    p = _run_sweep(out, '--scheduler', address, '--connect-timeout', '2', timeout=120)
    assert p.returncode == 2, p.stderr
    assert "fjedr-sweep: error: parameter '--scheduler' tcp://127.0.0.1:" in p.stderr
    assert 'could not be reached within 2 s' in p.stderr and 'Traceback' not in p.stderr
    assert not out.exists()


class _Server:
    """A TCP server on a free port that is not a Dask scheduler: it greets every connection with
    `greeting` (an SSH server's) or, with None, accepts and says nothing."""

    def __init__(self, greeting):
        import threading

        self.listener = socket.create_server(('127.0.0.1', 0))
        self.address = f'tcp://127.0.0.1:{self.listener.getsockname()[1]}'
        self.greeting, self.held = greeting, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.listener.accept()
            except OSError:
                return
            self.held.append(conn)  # kept open: a silent server never closes on its client
            if self.greeting is not None:
                conn.sendall(self.greeting)

    def close(self):
        self.listener.close()
        for conn in self.held:
            conn.close()


@pytest.mark.parametrize(
    'greeting, said',
    [
        (b'SSH-2.0-OpenSSH_9.6\r\n', 'is not a Dask scheduler: it speaks another protocol'),
        (None, 'accepted the connection but did not answer as a Dask scheduler within 2 s'),
    ],
    ids=['talks', 'silent'],
)
def test_a_server_that_is_not_a_scheduler_is_named_within_the_timeout(greeting, said, tmp_path):
    """A server that talks first (an SSH one: Dask would take its first bytes as a 3 EiB frame)
    or says nothing (the Client waited past its timeout, once 594 s): one line, exit 2, nothing
    written, the silent one named by the probe that waits --connect-timeout for its handshake."""
    server = _Server(greeting)
    try:
        out = tmp_path / 'study'
        p = _run_sweep(out, '--scheduler', server.address, '--connect-timeout', '2', timeout=120)
    finally:
        server.close()
    assert p.returncode == 2, p.stderr
    assert said in p.stderr and 'Traceback' not in p.stderr, p.stderr
    assert p.stderr.count('\n') == 1 and not out.exists()


@pytest.mark.parametrize(
    'address, said',
    [
        ('tls://127.0.0.1:8786', 'tls:// needs certificates'),
        ('ucx://127.0.0.1:8786', 'ucx:// is not a transport this command uses (tcp://)'),
        ('tcp://127.0.0.1:99999', 'the port 99999 is not in 1..65535'),
        ('tcp://127.0.0.1:eighty', 'is not tcp://HOST:PORT'),
        ('tcp://127.0.0.1', 'is not tcp://HOST:PORT'),
    ],
)
def test_a_scheduler_address_this_command_cannot_use_is_named_plainly(address, said, tmp_path):
    out = tmp_path / 'study'
    p = _run_sweep(out, '--scheduler', address, '--connect-timeout', '2', timeout=120)
    assert p.returncode == 2 and said in p.stderr and 'Traceback' not in p.stderr, p.stderr
    assert 'could not be reached' not in p.stderr and not out.exists()


def test_a_sweep_on_an_existing_cluster_by_its_address_equals_the_one_here(cluster, tmp_path):
    out = tmp_path / 'study'
    p = _run_sweep(
        out, '--scheduler', cluster.scheduler_address, '--chunk-runs', '16', timeout=600
    )
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout.strip().splitlines()[-1])
    assert summary['scheduler'] == cluster.scheduler_address and summary['chunks_computed'] == 3
    _assert_same_runs(_table(ResultFolder.open(out)), _expected_table(tmp_path))


@pytest.mark.parametrize(
    'args, field',
    [
        (
            ('--vary', 'plant_simulator.motor.resistance'),
            "parameter '--vary' 'plant_simulator.motor.resistance' is not NODE.PARAMETER=LOW:HIGH",
        ),
        (
            ('--vary', 'plant_simulator.motor.resistance=2:1'),
            'the range is empty (LOW 2 > HIGH 1)',
        ),
        (('--vary', 'plant_simulator.motor.resistence=1:2'), 'plant_simulator.motor.resistence'),
        (('--vary', 'plant_simulator.u_max=1:2'), 'cannot be varied in a sweep'),
        (
            ('--vary', 'trajectory_generator.joint1.offset=1:2'),
            'is not the plant nor a controller of this sweep',
        ),
        (
            ('--vary', 'fat_controller.gamma_d=1e300:1e301'),
            "parameter '--vary fat_controller.gamma_d[0]' must be > 0 and <= 10000, not 1e+300",
        ),
        (
            ('--vary', 'plant_simulator.motor.inductance=-1:2'),
            "'--vary plant_simulator.motor.inductance[0]' must be > 0 and <= 10, not -1",
        ),
        (('--runs', '0'), "parameter '--runs' must be a whole number of at least 1, not 0"),
        (
            ('--chunk-runs', '0'),
            "parameter '--chunk-runs' must be a whole number of at least 1, not 0",
        ),
        (('--seed', '-1'), "parameter '--seed' must be a whole number of at least 0, not -1"),
        (('--workers', '0'), "parameter '--workers' must be at least 1, not 0"),
        (
            ('--workers', '2', '--scheduler', 'tcp://127.0.0.1:1'),
            "parameter '--workers' and --scheduler exclude each other",
        ),
    ],
)
def test_bad_input_is_refused_naming_the_field_and_nothing_is_written(args, field, tmp_path):
    out = tmp_path / 'study'
    p = _run_sweep(out, *args, timeout=120)
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert field in p.stderr and 'Traceback' not in p.stderr, p.stderr
    assert not out.exists()


def test_a_folder_takes_only_its_own_plans_chunks_and_a_manifest_that_agrees_with_its_plan(
    tmp_path,
):
    """A chunk file copied from another sweep (another seed), or renamed to another chunk's
    place, is refused by name, not counted; so is a manifest whose chunk count was edited, or
    one that is not a manifest: never a short summary."""
    import shutil

    def filled(name, seed):
        plan = _plan(runs=4, chunk_runs=2, kinds=('fat',), seed=seed)
        folder = ResultFolder.create(tmp_path / name, plan, resume=False)
        assert fill(folder, plan) == 2
        return plan, folder

    plan, ours = filled('ours', 11)
    _, theirs = filled('theirs', 12)
    assert ours.done() == {0, 1}
    # another sweep's chunk 0 in our chunk 0's place
    shutil.copy(theirs.chunk_path(0), ours.chunk_path(0))
    with pytest.raises(ParameterError, match=r"chunk-000000\.parquet.*copied from another sweep"):
        ours.done()
    with pytest.raises(ParameterError, match='copied from another sweep'):
        ResultFolder.create(tmp_path / 'ours', plan, resume=True).missing()
    # our own chunk 1 renamed to chunk 0
    shutil.copy(ours.chunk_path(1), ours.chunk_path(0))
    with pytest.raises(ParameterError, match=r'holds chunk 1 of this sweep, not chunk 0'):
        ours.done()
    # the manifest's chunk count edited from 2 to 1
    manifest = json.loads((tmp_path / 'theirs' / 'manifest.json').read_text())
    manifest['chunks'] = 1
    (tmp_path / 'theirs' / 'manifest.json').write_text(json.dumps(manifest))
    with pytest.raises(
        ParameterError, match=r'no longer agrees with the plan.*chunks is 1, its plan gives 2'
    ):
        ResultFolder.open(tmp_path / 'theirs')
    (tmp_path / 'theirs' / 'manifest.json').write_text('[1, 2]')
    with pytest.raises(ParameterError, match='is a JSON list, not a sweep manifest'):
        ResultFolder.open(tmp_path / 'theirs')


def test_a_plan_refuses_what_it_cannot_sweep():
    with pytest.raises(ParameterError, match='is varied twice'):
        SweepPlan(
            _config(), ('fat',), (Variation.parse('plant_simulator.motor.resistance=1:2'),) * 2, 4
        )
    with pytest.raises(ParameterError, match='--controller'):
        SweepPlan(_config(), (), (), 4)


@pytest.mark.slow
def test_the_example_study_runs_on_two_workers_and_draws_its_pictures(tmp_path):
    """examples/robustness_study.sh as a user runs it (the installed commands): 2 x 2000 runs on
    a local two-worker cluster, then fjedr-report --sweep. The pictures' numbers are checked
    against the folder, and against Table 1 near its 60 V step (R within +-20 % of the rig's):
    the shipped DAFC about 2.14 rad, the FAT about 0.30 rad."""
    out = tmp_path / 'study'
    env = dict(
        os.environ, PATH=f'{os.path.dirname(sys.executable)}{os.pathsep}{os.environ["PATH"]}'
    )
    p = subprocess.run(
        [str(REPO / 'examples' / 'robustness_study.sh'), str(out)],
        capture_output=True,
        text=True,
        timeout=1200,
        env=env,
        cwd=tmp_path,
    )
    assert p.returncode == 0, p.stderr
    assert 'robustness_map.png' in p.stdout and '"workers": 2' in p.stdout
    folder = ResultFolder.open(out)
    assert not folder.missing() and folder.controllers == ['dafc', 'fat'] and folder.runs == 2000
    for name in ('distribution.png', 'robustness_map.png'):
        assert (out / name).stat().st_size > 10_000
    import csv

    quantiles = {
        (r['controller'], r['index']): r for r in csv.DictReader(open(out / 'distribution.csv'))
    }
    assert len(quantiles) == 2 * len(INDEX_NAMES)
    for kind in ('dafc', 'fat'):
        e = folder.column(f'{kind}.joint1.max_abs_e')
        row = quantiles[(kind, 'max_abs_e')]
        assert float(row['q50']) == pytest.approx(np.median(e), rel=1e-9)
        assert float(row['q00']) == pytest.approx(e.min(), rel=1e-9) and float(
            row['q100']
        ) == pytest.approx(e.max(), rel=1e-9)
    cells = list(csv.DictReader(open(out / 'robustness_map.csv')))
    amplitude = folder.column('plant_simulator.disturbance.amplitude')
    resistance = folder.column('plant_simulator.motor.resistance')
    for kind in ('dafc', 'fat'):
        mine = [c for c in cells if c['controller'] == kind]
        assert sum(int(c['runs']) for c in mine) == 2000
        e = folder.column(f'{kind}.joint1.max_abs_e')
        for c in mine:
            inside = (
                (amplitude >= float(c['plant_simulator.disturbance.amplitude_low']))
                & (amplitude < float(c['plant_simulator.disturbance.amplitude_high']))
                & (resistance >= float(c['plant_simulator.motor.resistance_low']))
                & (resistance < float(c['plant_simulator.motor.resistance_high']))
            )
            assert int(c['runs']) == inside.sum()
            assert float(c['worst_max_abs_e']) == pytest.approx(e[inside].max(), rel=1e-9)
            share = np.mean(e[inside] < 0.5)
            assert float(c['share_below_0.5']) == pytest.approx(share, abs=1e-9)  # 10 digits
    dafc = folder.column('dafc.joint1.max_abs_e')
    fat = folder.column('fat.joint1.max_abs_e')
    near_paper = np.abs(amplitude - 60.0) < 2.0  # Table 1's step, R within +-20 %
    assert near_paper.sum() > 20
    assert (dafc[near_paper] > 1.5).all() and (fat[near_paper] < 0.4).all()


@pytest.mark.slow
def test_fjedr_tune_on_two_workers_finds_what_it_finds_here(tmp_path):
    """A generation split over a local cluster is the same batch of runs: the same costs, so the
    same search and the same tuned gains."""
    from fjedr_ros.core.tuning import Budget, tune

    p = subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.tune',
            '--controller',
            'pd',
            '--population',
            '6',
            '--generations',
            '2',
            '--workers',
            '2',
            '--out',
            str(tmp_path / 'tune'),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert p.returncode == 0, p.stderr
    got = json.loads(p.stdout.strip().splitlines()[-1])
    here = tune(ExperimentConfig.from_files([SINGLE_LINK]), 'pd', Budget(6, 2, 0))
    assert got['simulations']['pd'] == here.simulations == 6 * 3 * 5  # 5 runs a member
    assert got['cost']['pd']['tuned'] == pytest.approx(here.best_cost, rel=1e-12)
    for name, value in here.tuned.items():
        assert got['tuned']['pd'][name] == pytest.approx(value, rel=1e-12)
