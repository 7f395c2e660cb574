"""fjedr-sim as a user runs it: the installed console script and python -m."""

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO, SINGLE_LINK, TWO_LINK

SIM = shutil.which('fjedr-sim', path=str(Path(sys.executable).parent))


def run(*args, module=False):
    cmd = [sys.executable, '-m', 'fjedr_ros.cli.sim', *args] if module else [SIM, *args]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=300)


def test_console_script_is_installed():
    assert SIM, 'fjedr-sim is not installed beside this Python (run make test)'


@pytest.mark.parametrize('module', [False, True])
def test_single_run_prints_indexes_as_json_on_the_last_line(tmp_path, module):
    out = tmp_path / 'run.csv'
    p = run('--controller', 'fat', '--duration', '3', '--csv', str(out), module=module)
    assert p.returncode == 0, p.stderr
    last = json.loads(p.stdout.strip().splitlines()[-1])
    assert last['controller'] == 'fat' and last['joint_names'] == ['joint1']
    assert {'max_abs_e', 'rms_e', 'iae', 'peak_abs_v', 'rms_v', 'saturation_fraction'} <= set(last)
    rows = list(csv.reader(out.open()))
    assert rows[0] == [
        't',
        'q_d_joint1',
        'q_joint1',
        'e_joint1',
        'u_joint1',
        'v_joint1',
        'phi_hat_joint1',
    ]
    assert len(rows) == 1 + 301
    t, qd, q, e = (float(x) for x in rows[-1][:4])
    assert t == pytest.approx(3.0) and e == pytest.approx(qd - q, abs=1e-9)


def test_two_link_run_has_columns_per_joint(tmp_path):
    out = tmp_path / 'arm.csv'
    p = run(
        '--params', str(TWO_LINK), '--controller', 'dafc', '--duration', '2', '--csv', str(out)
    )
    assert p.returncode == 0, p.stderr
    header = next(csv.reader(out.open()))
    assert header[:5] == ['t', 'q_d_shoulder', 'q_d_elbow', 'q_shoulder', 'q_elbow']
    assert len(json.loads(p.stdout.splitlines()[-1])['rms_e']) == 2


def test_disturbance_options_reach_the_plant():
    """A 60 V step on the armature (eq. 3) cannot be rejected with |v| <= 12 V; the same step on
    the command before the limiter can."""
    common = (
        '--controller',
        'fat',
        '--duration',
        '20',
        '--disturbance',
        '60',
        '--disturbance-time',
        '10',
    )
    armature = json.loads(run(*common, '--disturbance-entry', 'armature').stdout.splitlines()[-1])
    command = json.loads(run(*common, '--disturbance-entry', 'command').stdout.splitlines()[-1])
    assert armature['max_abs_e'][0] > 3.0
    assert command['max_abs_e'][0] < 0.1  # measured 0.0571 rad, a deterministic run


def test_compare_prints_table_1_beside_the_paper(tmp_path):
    p = run('--compare', '--figures', str(tmp_path))
    assert p.returncode == 0, p.stderr
    assert '2.9485' in p.stdout and '0.4089' in p.stdout
    results = json.loads(p.stdout.strip().splitlines()[-1])['results']
    dist = results['disturbance']
    # the paper's finding: under the disturbance the FAT tracks far better than the DAFC
    assert dist['fat']['max_abs_e'][0] < 0.5 * dist['dafc']['max_abs_e'][0]
    assert dist['fat']['rms_e'][0] < 0.5 * dist['dafc']['rms_e'][0]
    table = (tmp_path / 'table1.md').read_text()
    rows = [line for line in table.splitlines() if line.startswith('|')]
    assert len(rows) == 6  # header, rule, two scenarios of two indexes
    # a column per controller of the files, the baselines labelled as such
    assert rows[0].startswith(
        '| scenario | index | DAFC | FAT (proposed) | PD (baseline) | PID (baseline) |'
    )
    assert 'Baselines the paper does not have: PD (baseline), PID (baseline).' in table
    assert len(list(tmp_path.glob('fig*.png'))) == 8


@pytest.mark.parametrize(
    'override, name',
    [
        (
            'plant_simulator:\n  ros__parameters:\n    motor:\n      resistance: [0.0]\n',
            'plant_simulator.motor.resistance[0]',
        ),
        ('plant_simulator:\n  ros__parameters:\n    u_max: -1.0\n', 'plant_simulator.u_max'),
        ('fat_controller:\n  ros__parameters:\n    gama_p: [1.0]\n', 'fat_controller.gama_p'),
    ],
)
def test_invalid_parameters_exit_2_naming_parameter_and_file(tmp_path, override, name):
    path = tmp_path / 'bad.yaml'
    path.write_text(override)
    p = run('--params', str(SINGLE_LINK), '--params', str(path))
    assert p.returncode == 2
    assert name in p.stderr and str(path) in p.stderr
    assert 'Traceback' not in p.stderr


def test_unreadable_parameter_file_exits_2(tmp_path):
    p = run('--params', str(tmp_path / 'missing.yaml'))
    assert p.returncode == 2 and 'missing.yaml' in p.stderr


def test_compare_prints_the_pinned_table_1():
    """The project's own Table 1: every index of `fjedr-sim --compare` (both scenarios and both
    controllers) equals docs/table1.json at rel 1e-6. make docs regenerates that file, so a
    change of the results is a change a reviewer sees in the diff."""
    p = run('--compare')
    assert p.returncode == 0, p.stderr
    got = json.loads(p.stdout.strip().splitlines()[-1])
    pinned = json.loads((REPO / 'docs' / 'table1.json').read_text())
    assert got['window'] == pinned['window'] == [15.0, 30.0]
    assert set(got['results']) == {'nominal', 'disturbance'}
    for scenario, controllers in pinned['results'].items():
        assert set(got['results'][scenario]) == set(controllers) == {'dafc', 'fat', 'pd', 'pid'}
        for controller, indexes in controllers.items():
            for name, values in indexes.items():
                got_values = got['results'][scenario][controller][name]
                assert got_values == pytest.approx(values, rel=1e-6), (scenario, controller, name)


def _command(module, *args, timeout=120):
    return subprocess.run(
        [sys.executable, '-m', f'fjedr_ros.cli.{module}', *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=REPO,
    )


@pytest.mark.parametrize(
    'module, args, expected',
    [
        # once 745 GiB asked of numpy and an ArrayMemoryError traceback
        ('sim', ['--duration', '1e9'], 'GiB, more than 50% of this machine'),
        (
            'sweep',
            ['--duration', '-1'],
            "parameter '--duration' must be a positive number of seconds",
        ),  # "negative dimensions"
        (
            'sweep',
            # a sweep is held a chunk at a time: a chunk that cannot be held is refused
            ['--runs', '10000000', '--chunk-runs', '10000000'],
            'for 10000000 joint(s) or runs the records need about 1.57e+03 GiB',
        ),
    ],
)
def test_a_run_too_big_or_of_no_length_is_refused_before_it_starts(module, args, expected):
    p = _command(module, *args)
    assert p.returncode == 2, p.stderr[-2000:]
    assert expected in p.stderr and 'Traceback' not in p.stderr


def test_ctrl_c_during_a_sweep_says_so_and_writes_nothing(tmp_path):
    import signal
    import time

    out = tmp_path / 'sweep.csv'
    proc = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.sweep',
            '--runs',
            '2000',
            '--duration',
            '300',
            '--csv',
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )
    time.sleep(3.0)  # inside the sweep's loop (the imports and the set-up take about a second)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr[-2000:]
    assert 'fjedr-sweep: interrupted: nothing written' in stderr and 'Traceback' not in stderr
    assert not out.exists()


@pytest.mark.slow
@pytest.mark.parametrize('damage', ['truncated', 'corrupted'])
def test_a_damaged_bag_is_reported_naming_it(tmp_path, damage):
    """#15: fjedr-report on a truncated or corrupted MCAP once ended in AnyReaderError or
    OverflowError tracebacks."""
    sim = _command(
        'experiment',
        '--controller',
        'fat',
        '--scenario',
        'nominal',
        '--duration',
        '1',
        '--out',
        str(tmp_path / 'run'),
        timeout=300,
    )
    assert sim.returncode == 0, sim.stderr[-2000:]
    recorded = tmp_path / 'run' / 'bags' / 'nominal_fat'
    mcap = next(recorded.glob('*.mcap'))
    data = mcap.read_bytes()
    if damage == 'truncated':
        mcap.write_bytes(data[: len(data) // 2])
    else:
        middle = len(data) // 2
        mcap.write_bytes(
            data[:middle]
            + bytes(b ^ 0xFF for b in data[middle : middle + 400])
            + data[middle + 400 :]
        )
    p = _command('report', str(recorded), '--out', str(tmp_path / 'report'))
    assert p.returncode == 2, p.stderr[-2000:]
    assert f'{recorded} cannot be read' in p.stderr and 'Traceback' not in p.stderr


def test_bag_recover_on_a_path_that_does_not_exist_says_so(tmp_path):
    p = _command('bag_recover', str(tmp_path / 'nowhere'))
    assert p.returncode == 2
    assert f'{tmp_path / "nowhere"} does not exist' in p.stderr


def test_a_json_line_is_strict_json_and_a_non_finite_index_is_null_and_named():
    """Standard JSON only: json.dumps would write NaN and Infinity, which strict readers refuse,
    and a diverged run's Infinity would pass for a number; here it is null, its place named."""
    from fjedr_ros.reports.json_lines import NON_FINITE, strict_json

    record = {
        'controller': 'fat',
        'max_abs_e': np.array([0.02, np.inf]),
        'rms_e': [float('nan')],
        'window': (15.0, 30.0),
        'sample': np.int64(3),
    }
    line, places = strict_json(record)
    assert places == ['max_abs_e[1]', 'rms_e[0]']

    def refuse(constant):
        raise ValueError(f'not standard JSON: {constant}')

    parsed = json.loads(line, parse_constant=refuse)
    assert parsed['max_abs_e'] == [0.02, None] and parsed['rms_e'] == [None]
    assert parsed[NON_FINITE] == places and parsed['sample'] == 3
    assert parsed['window'] == [15.0, 30.0]
    clean, places = strict_json({'a': 1.0})
    assert places == [] and NON_FINITE not in json.loads(clean)


def test_table1_says_why_it_has_no_improvement_column():
    """--compare with a reference not among the runs: the improvement column is not there, and
    the table says why (it was dropped without a word)."""
    from fjedr_ros.core.metrics import INDEX_NAMES
    from fjedr_ros.reports.tables import format_table1_markdown

    run = {name: [0.01] for name in INDEX_NAMES}
    results = {'nominal': {'fat': dict(run), 'pd': dict(run)}}
    table = format_table1_markdown(results, ['joint1'], reference='dafc')
    assert 'No improvement column: the reference, DAFC, is not among these runs' in table
    assert 'vs' not in table.splitlines()[0]
    with_ref = format_table1_markdown(results, ['joint1'], reference='fat')
    assert 'No improvement column' not in with_ref and 'vs FAT' in with_ref


UNUSABLE = '/proc/fjedr-nowhere'  # no folder can be made under /proc, even by root


@pytest.mark.parametrize(
    'module, args, option',
    [
        ('experiment', ['--controller', 'fat', '--duration', '1', '--out', UNUSABLE], '--out'),
        ('sweep', ['--runs', '2', '--no-progress', '--out', UNUSABLE], '--out'),
        ('sweep', ['--runs', '2', '--no-progress', '--csv', f'{UNUSABLE}/a.csv'], '--csv'),
        ('tune', ['--out', UNUSABLE], '--out'),
        ('sim', ['--compare', '--duration', '1', '--figures', UNUSABLE], '--figures'),
        ('sim', ['--duration', '1', '--csv', '/tmp'], '--csv'),
        ('sim', ['--duration', '1', '--figures', '/tmp/figures'], '--figures'),
        ('bounds', ['--figures', UNUSABLE], '--figures'),
        ('bounds', ['--markdown', f'{UNUSABLE}/b.md'], '--markdown'),
        ('report', ['--out', UNUSABLE, 'docs'], '--out'),
        ('calibrate', ['--port', '/dev/null', '--out', f'{UNUSABLE}/c.yaml'], '--out'),
        (
            'rig_emulator',
            ['--params', str(SINGLE_LINK), '--port', '/tmp/p', '--log', UNUSABLE + '/l'],
            '--log',
        ),
    ],
)
def test_an_output_path_that_cannot_be_used_is_refused_before_anything_runs(
    tmp_path, module, args, option
):
    """Once, --out /proc/x ended a command in a traceback (fjedr-experiment, fjedr-sweep,
    fjedr-tune), and a sweep's --csv failed after every run was computed: each command checks
    where it writes first (core/output_paths.py), and says which option, exit 2, no traceback."""
    p = subprocess.run(
        [sys.executable, '-m', f'fjedr_ros.cli.{module}', *args],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert p.returncode == 2, (p.returncode, p.stderr[-2000:])
    assert 'Traceback' not in p.stderr, p.stderr
    assert f"parameter '{option}'" in p.stderr, p.stderr


def test_a_parameter_file_without_the_controllers_section_is_named_first(tmp_path):
    """The user's file lacks fat_controller: the error names that file (once the shipped
    single_link.yaml was named first, as if it were the one to fix)."""
    import yaml

    params = yaml.safe_load(SINGLE_LINK.read_text())
    del params['fat_controller']
    mine = tmp_path / 'mine.yaml'
    mine.write_text(yaml.safe_dump(params))
    p = run('--controller', 'fat', '--duration', '1', '--params', str(mine))
    assert p.returncode == 2, p.stderr
    assert p.stderr.startswith(
        f"fjedr-sim: error: {mine}: parameter 'fat_controller' has no section"
    ), p.stderr
