"""Faults put in on purpose, one at a time, and the tests that catch them (issue 28, item 5).

    python bench/mutations.py                      # every fault; prints the table
    python bench/mutations.py --only fat_gain      # one (or several: --only a --only b)
    python bench/mutations.py --write docs/mutations.md

Each fault is one change of one line of one file, made in a copy of this tree (the files git
tracks); the tests named beside it then run in that copy with PYTHONPATH at it, so the tests, the
nodes and commands they start (sys.executable -m, or the venv's console scripts, which import
fjedr_ros by sys.path) all run the faulty code. FJEDR_ALLOW_STALE_INSTALL=1 lets the suite run
beside an installed copy that differs (test/conftest.py). First the same tests run on the copy
without a fault: a fault counts as caught only by tests that pass without it. Every fault is in
the code, none in params/: the launcher reads its parameter files from the installed share.
"""

import argparse
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import List, Sequence, Tuple

from benchlib import publish

REPO = Path(__file__).resolve().parent.parent

PINNED_TABLE = 'test/test_sim_cli.py::test_compare_prints_the_pinned_table_1'


@dataclass(frozen=True)
class Fault:
    name: str
    what: str
    path: str
    old: str
    new: str
    tests: Tuple[str, ...]


FAULTS = (
    Fault(
        'fat_gain',
        "the FAT's Gamma_p 5 % high in its law, eq. (36)",
        'fjedr_ros/core/controllers/fat.py',
        'self.gamma_d * edot + self.gamma_p * e + estimate',
        'self.gamma_d * edot + 1.05 * self.gamma_p * e + estimate',
        ('test/test_controllers.py', PINNED_TABLE),
    ),
    Fault(
        'fat_update_sign',
        "the FAT's weight update with the wrong sign, eq. (46)",
        'fjedr_ros/core/controllers/fat.py',
        'z * s[:, None] - self.sigma[:, None] * self.weights',
        '-z * s[:, None] - self.sigma[:, None] * self.weights',
        ('test/test_controllers.py', PINNED_TABLE),
    ),
    Fault(
        'dafc_normalisation',
        "the DAFC's memberships not normalised, eq. (20)",
        'fjedr_ros/core/controllers/dafc.py',
        'm = m / np.add.reduce(m, axis=2, keepdims=True)',
        'm = m',
        ('test/test_controllers.py', PINNED_TABLE),
    ),
    Fault(
        'dafc_k1_dropped',
        "the DAFC's k1 dropped from x2 = e_dot + k1 e, eq. (17)",
        'fjedr_ros/core/controllers/dafc.py',
        'x2 = edot + self.k1 * e',
        'x2 = edot + e',
        ('test/test_controllers.py', PINNED_TABLE),
    ),
    Fault(
        'coil_resistance',
        "R/L 5 % high in the plant's eq. (3)",
        'fjedr_ros/core/plant.py',
        '            motors.resistance / coil,',
        '            1.05 * motors.resistance / coil,',
        ('test/test_plant.py', PINNED_TABLE),
    ),
    Fault(
        'back_emf',
        "the back-EMF Kb/L 5 % low in the plant's eq. (3)",
        'fjedr_ros/core/plant.py',
        '            motors.back_emf_constant / coil,',
        '            0.95 * motors.back_emf_constant / coil,',
        ('test/test_plant.py', PINNED_TABLE),
    ),
    Fault(
        'clip_at_13_v',
        'the limiter clips at u_max + 1 V (13 V on the rig), eq. (10)',
        'fjedr_ros/core/actuator.py',
        '        return np.minimum(np.maximum(u, -u_max), u_max)\n',
        '        return np.minimum(np.maximum(u, -u_max - 1.0), u_max + 1.0)\n',
        ('test/test_actuator.py', 'test/test_command_path.py', PINNED_TABLE),
    ),
    Fault(
        'rms_over_n_minus_1',
        'RMS e over N - 1 samples, eq. (62)',
        'fjedr_ros/core/metrics.py',
        "'rms_e': np.sqrt(self._sum_e2 / self._time),",
        "'rms_e': np.sqrt(self._sum_e2 / (self._time - self.h)),",
        ('test/test_metrics.py',),
    ),
    Fault(
        'max_e_without_a_blocks_last_sample',
        "max |e| leaves out each block's last sample, eq. (61)",
        'fjedr_ros/core/metrics.py',
        'self._max_e = np.maximum(self._max_e, np.max(np.abs(e), axis=0))',
        'self._max_e = np.maximum(self._max_e, np.max(np.abs(e[:-1] if len(e) > 1 else e), '
        'axis=0))',
        ('test/test_metrics.py', PINNED_TABLE),
    ),
    Fault(
        'urdf_gravity_sign',
        "the URDF model's gravity with the wrong sign",
        'fjedr_ros/core/urdf_robot.py',
        'model.gravity.linear = np.asarray(gravity, dtype=float)',
        'model.gravity.linear = -np.asarray(gravity, dtype=float)',
        (
            'test/test_urdf.py::test_the_single_link_urdf_is_the_analytic_single_link',
            'test/test_urdf.py::test_the_two_link_urdf_is_the_analytic_planar_arm',
            'test/test_urdf.py::test_gravity_comes_from_the_parameter',
        ),
    ),
    Fault(
        'command_sources_open',
        'command_sources taken as not set: any node drives the actuator',
        'fjedr_ros/core/command_sources.py',
        'return bool(self.allowed)',
        'return False',
        (
            'test/test_command_path.py',
            'test/test_safety.py::test_only_the_named_command_source_drives_the_actuator',
        ),
    ),
    Fault(
        'stamp_tolerance_off',
        'a stamp 2000 s ahead is taken (the tolerance 1000x too wide)',
        'fjedr_ros/core/stamps.py',
        'AHEAD_TOLERANCE_NS = 2_000_000_000',
        'AHEAD_TOLERANCE_NS = 2_000_000_000_000',
        (
            'test/test_command_path.py',
            'test/test_safety.py::test_a_forged_future_stamp_neither_drives_nor_disables_the_'
            'controller_or_the_metrics',
        ),
    ),
    Fault(
        'sweep_draws_of_the_next_run',
        "a sweep's run i takes the draws of run i + 1 (SeedSequence's spawn key)",
        'fjedr_ros/core/sweep_plan.py',
        'spawn_key=(run,)',
        'spawn_key=(run + 1,)',
        (
            'test/test_sweep_cluster.py::test_a_runs_draws_come_from_the_master_seed_and_its_'
            'index_alone',
            'test/test_sweep.py',
        ),
    ),
    Fault(
        'dask_results_mislabelled',
        "results from the cluster filed under the next item's label",
        'fjedr_ros/core/chunks.py',
        '    futures = {client.submit(function, held, item, pure=False): item for item in items}',
        '    items = list(items)\n'
        '    futures = {client.submit(function, held, item, pure=False): label '
        'for item, label in zip(items, items[1:] + items[:1])}',
        (
            'test/test_sweep_cluster.py::test_a_sweeps_runs_do_not_depend_on_the_chunking_nor_'
            'on_the_workers',
        ),
    ),
    Fault(
        'joint_zero_30_counts_off',
        "the bridge's joint zero 30 counts off",
        'fjedr_ros/rig/calibration.py',
        'self.joint_gain * (j - self.joint_zero)',
        'self.joint_gain * (j - self.joint_zero - 30)',
        (
            'test/test_rig.py',
            'test/test_bridge.py::test_the_papers_experiment_through_the_bridge_equals_its_replay',
        ),
    ),
    Fault(
        'recorder_drops_one_in_a_thousand',
        'the recorder drops every 1000th message of a topic',
        'fjedr_ros/nodes/recorder.py',
        '        self.writer.write(entry[0], stamp, data)\n        entry[1] += 1\n',
        '        if entry[1] % 1000 != 999:\n'
        '            self.writer.write(entry[0], stamp, data)\n'
        '        entry[1] += 1\n',
        ('test/test_recording.py::test_a_bag_read_back_equals_what_was_published',),
    ),
    Fault(
        'skipped_periods_off_by_one',
        "a real-time node counts a tick's skipped periods one too many",
        'fjedr_ros/core/streaming.py',
        'return max(0, round((due_ns - previous_due_ns) / h_ns) - 1)',
        'return max(0, round((due_ns - previous_due_ns) / h_ns))',
        ('test/test_command_path.py',),
    ),
)


def copy_tree(into: Path) -> Path:
    """The files git tracks, copied into `into`."""
    files = subprocess.run(
        ['git', 'ls-files', '-z'], cwd=REPO, capture_output=True, check=True
    ).stdout.split(b'\0')
    for name in filter(None, files):
        source = REPO / name.decode()
        if source.is_file():
            target = into / name.decode()
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target)
    return into


def put_in(tree: Path, fault: Fault) -> None:
    path = tree / fault.path
    text = path.read_text()
    if text.count(fault.old) != 1:
        raise SystemExit(
            f'{fault.name}: {fault.path} holds {text.count(fault.old)} copies of the line to '
            'change, not one: update the fault to the code'
        )
    path.write_text(text.replace(fault.old, fault.new))


def run_tests(
    tree: Path, tests: Sequence[str], report: Path
) -> Tuple[List[str], List[str], float]:
    """(failed tests, passed tests, seconds) of pytest on `tests` in `tree`."""
    env = {**os.environ, 'PYTHONPATH': str(tree), 'FJEDR_ALLOW_STALE_INSTALL': '1'}
    started = time.monotonic()
    subprocess.run(
        [
            sys.executable,
            '-m',
            'pytest',
            '-q',
            '-p',
            'no:cacheprovider',
            '-p',
            'no:randomly',
            f'--junitxml={report}',
            *tests,
        ],
        cwd=tree,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        timeout=1800,
    )
    seconds = time.monotonic() - started
    failed, passed = [], []
    for case in ET.parse(report).getroot().iter('testcase'):
        name = f"{case.get('classname', '').split('.')[-1]}::{case.get('name')}"
        bad = case.find('failure') is not None or case.find('error') is not None
        (failed if bad else passed).append(name)
    return failed, passed, seconds


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--only', action='append', help='a fault by name (repeatable)')
    parser.add_argument('--write', help='write the table to this Markdown file')
    args = parser.parse_args(argv)
    faults = [f for f in FAULTS if not args.only or f.name in args.only]
    unknown = set(args.only or ()) - {f.name for f in FAULTS}
    if unknown:
        parser.error(f'--only: no fault named {", ".join(sorted(unknown))}')
    rows, all_caught = [], True
    with tempfile.TemporaryDirectory(prefix='fjedr-mutations-') as scratch:
        clean = copy_tree(Path(scratch) / 'clean')
        tests = sorted({t for f in faults for t in f.tests})
        failed, passed, seconds = run_tests(clean, tests, Path(scratch) / 'clean.xml')
        if failed or not passed:
            print(f'without a fault, these tests fail: {failed}', file=sys.stderr)
            return 1
        baseline = f'Without a fault, the {len(passed)} tests named below pass ({seconds:.0f} s).'
        for fault in faults:
            tree = copy_tree(Path(scratch) / fault.name)
            put_in(tree, fault)
            failed, passed, seconds = run_tests(tree, fault.tests, Path(scratch) / 'f.xml')
            all_caught &= bool(failed)
            caught = '<br>'.join(f'`{t}`' for t in failed[:3]) if failed else '**not caught**'
            if len(failed) > 3:
                caught += f'<br>and {len(failed) - 3} more'
            where = f'`{fault.path}`'
            what = fault.what.replace('|', '\\|')  # a cell of a Markdown table
            run = ', '.join(f'`{t.replace("test/", "")}`' for t in fault.tests)
            rows.append(
                f'| {fault.name} | {what} | {where} | {run} | {caught} | '
                f'{len(failed)} of {len(failed) + len(passed)} | {seconds:.0f} |'
            )
            print(rows[-1], flush=True)
            shutil.rmtree(tree)
    lines = [
        f'{platform.machine()}, Python {platform.python_version()}, {time.strftime("%Y-%m-%d")}. '
        'Each fault is one change made in a copy of the tree; the tests beside it run there '
        '(bench/mutations.py says how). ' + baseline,
        '',
        '| fault | what | file | tests run | caught by | failed | seconds |',
        '|---|---|---|---|---|---:|---:|',
        *rows,
    ]
    publish(
        lines,
        args.write,
        'Faults put in on purpose, and the tests that catch them',
        'mutations.py',
    )
    return 0 if all_caught else 1


if __name__ == '__main__':
    sys.exit(main())
