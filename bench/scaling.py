"""Scaling with the number of joints: cost per control step of the core and of the graph.

    python bench/scaling.py [--write docs/scaling.md]

n-link planar arms (n = 1, 2, 6, 12) of light links with the 2-link example's motors, FAT on every
joint, 10 s lock-step runs; the core's cost per step from fjedr's simulate, the graph's from the
launcher's own simulated-time rate.
"""
import argparse
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from fjedr_ros.core.config import ExperimentConfig
from fjedr_ros.core.plant import FJEDRPlant
from fjedr_ros.core.simulation import run_experiment

from benchlib import publish  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
TWO_LINK = REPO / 'params' / 'two_link.yaml'
SECONDS = 10.0


def arm_params(n, folder):
    """params for an n-link arm, from the 2-link file with every per-joint list resized."""
    doc = yaml.safe_load(TWO_LINK.read_text())
    names = [f'j{i + 1}' for i in range(n)]
    doc['/**']['ros__parameters']['joint_names'] = names
    plant = doc['plant_simulator']['ros__parameters']

    def resize(section):
        for key, value in list(section.items()):
            if isinstance(value, dict):
                resize(value)
            elif isinstance(value, list) and len(value) == 2 and key != 'lyapunov_q':
                section[key] = [value[0]] * n
            elif isinstance(value, list) and len(value) == 6:
                section[key] = value[:3] * n
    for node in ('plant_simulator', 'fat_controller', 'dafc_controller'):
        resize(doc[node]['ros__parameters'])
    plant['robot'] = {'model': 'planar_arm', 'lengths': [0.2] * n, 'masses': [0.2] * n, 'com': [0.1] * n,
                      'com_inertias': [0.0007] * n}

    plant['initial']['positions'] = [0.3] * n
    traj = {'publish_period': 0.01}
    for name in names:
        traj[name] = {'offset': 0.3, 'sine_amplitudes': [0.1], 'sine_periods': [5.0], 'sine_phases': [0.0],
                      'step_size': 0.0, 'step_time': 0.0}
    doc['trajectory_generator']['ros__parameters'] = traj
    path = Path(folder) / f'arm_{n}.yaml'
    path.write_text(yaml.safe_dump(doc, default_flow_style=None))
    return path


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--write', metavar='FILE')
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix='fjedr-scaling-'))
    lines = [f'{platform.machine()}, Python {platform.python_version()}, {time.strftime("%Y-%m-%d")}, 2 cores, '
             f'{SECONDS:g} s lock-step runs, FAT', '',
             '| joints | core per step, integrator made every period (us) | core per step (us) | '
             'max difference of q (rad) | graph per step (us) | graph / core |',
             '|---:|---:|---:|---:|---:|---:|']
    for n in (1, 2, 6, 12):
        path = arm_params(n, folder)
        config = ExperimentConfig.from_files([path])
        runs = {}
        for refresh in (0.0, FJEDRPlant.INERTIA_REFRESH):
            saved, FJEDRPlant.INERTIA_REFRESH = FJEDRPlant.INERTIA_REFRESH, refresh
            started = time.perf_counter()
            result, _, _ = run_experiment(config, 'fat', SECONDS)
            runs[refresh] = ((time.perf_counter() - started) / (SECONDS / 0.01 + 1) * 1e6, result.q)
            FJEDRPlant.INERTIA_REFRESH = saved
        (every, q_every), (core, q) = runs[0.0], runs[FJEDRPlant.INERTIA_REFRESH]
        p = subprocess.run([sys.executable, '-m', 'fjedr_ros.cli.experiment', '--json', '--params', str(path), '--controller', 'fat',
                            '--scenario', 'nominal', '--duration', str(SECONDS), '--no-record',
                            '--out', str(folder / f'out_{n}')], capture_output=True, text=True, cwd=REPO, check=True)
        rate = float(re.findall(r'\(\s*([0-9.]+)x real time\)', p.stderr)[-1])
        graph = 0.01 / rate * 1e6
        lines.append(f'| {n} | {every:.0f} | {core:.0f} | {abs(q - q_every).max():.1e} | {graph:.0f} | '
                     f'{graph / core:.1f} |')
        print(lines[-1], flush=True)
    lines += ['', f'The integrator of an arm is made again when D(q) has moved by more than '
              f'{FJEDRPlant.INERTIA_REFRESH:g} (relative) since it was made (docs/design.md); the first '
              'columns compare that with making it every period, on the same run.']
    publish(lines, args.write, 'Scaling with the number of joints', 'scaling.py')


if __name__ == '__main__':
    main()
