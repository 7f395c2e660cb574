"""Sweeps: the cost per run of the 30 s experiment as the batch grows, side by side in one run.

    python bench/sweep_scaling.py [--write docs/sweep_scaling.md]

Also draws docs/figures/sweep_fat.png (1000 runs, plant and disturbance drawn at random) with
fjedr-sweep, and measures the memory a 1000-run sweep holds (tracemalloc's peak, which numpy's
arrays report to) with and without every sample's states and weights kept.
Issue 6's target: 1,000 runs in under a minute.
"""

import argparse
import json
import platform
import subprocess
import sys
import time
from pathlib import Path

from benchlib import publish  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
VARY = [
    '--vary',
    'plant_simulator.motor.resistance=1.6:2.4',
    '--vary',
    'plant_simulator.robot.link_mgl=2.0:4.0',
    '--vary',
    'plant_simulator.disturbance.amplitude=30:90',
]


def sweep(runs, controller, extra=()):
    p = subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.sweep',
            '--runs',
            str(runs),
            '--controller',
            controller,
            '--disturbance',
            '60',
            *VARY,
            *extra,
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        check=True,
    )
    return json.loads(p.stdout.strip().splitlines()[-1])


def peak_memory_mb(runs, controller, keep_states):
    import tracemalloc

    import numpy as np

    from fjedr_ros.core.config import PLANT_NODE, ExperimentConfig
    from fjedr_ros.core.sweep import run_sweep

    config = ExperimentConfig.from_files(
        [REPO / 'params' / 'single_link.yaml'], {PLANT_NODE: {'disturbance.kind': 'step'}}
    )
    rng = np.random.default_rng(0)
    variations = {PLANT_NODE: {'motor.resistance': rng.uniform(1.6, 2.4, runs)}}
    tracemalloc.start()
    run_sweep(config, controller, runs, variations, 30.0, keep_states=keep_states)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak / 1e6


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--write', metavar='FILE')
    args = parser.parse_args()
    lines = [
        f'{platform.machine()}, Python {platform.python_version()}, {time.strftime("%Y-%m-%d")}, '
        '2 cores',
        '',
        '| controller | runs | wall (s) | per run (ms) | real time per run |',
        '|---|---:|---:|---:|---:|',
    ]
    for controller in ('fat', 'dafc'):
        for runs in (1, 10, 100, 1000):
            s = sweep(runs, controller)
            lines.append(
                f'| {controller} | {runs} | {s["wall_s"]:.2f} | {s["wall_per_run_ms"]:.2f} | '
                f'{30.0 / (s["wall_per_run_ms"] * 1e-3):.0f}x |'
            )
    sweep(1000, 'fat', ['--figure', str(REPO / 'docs' / 'figures' / 'sweep_fat.png')])
    lines += ['', '| 1000 runs, DAFC | peak memory (MB) |', '|---|---:|']
    for keep in (True, False):
        lines.append(
            f'| {"every state and weight kept" if keep else "indexes only (fjedr-sweep)"} | '
            f'{peak_memory_mb(1000, "dafc", keep):.0f} |'
        )
    lines += [
        '',
        'Varied per run: R in [1.6, 2.4] ohm, mgl in [2.0, 4.0] N*m, the disturbance step in [30, '
        '90] V. '
        'The spread of the FAT indexes over 1000 such runs: figures/sweep_fat.png.',
    ]
    publish(lines, args.write, 'Sweep cost per run', 'sweep_scaling.py')


if __name__ == '__main__':
    main()
