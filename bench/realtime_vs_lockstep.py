"""How far a real-time run through the ROS graph is from the lock-step one and the batch simulator.

    python bench/realtime_vs_lockstep.py [--write docs/realtime_deviation.md]

Runs the disturbed experiment (30 s) for each controller three ways, side by side in one run:
the core alone (fjedr-sim), the graph in lock-step, the graph in real time (wall clock, h = 10 ms),
and prints the indexes and the real-time run's deviation from the lock-step one.
"""

import argparse
import json
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchlib import publish  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


def launcher(controller, timing):
    """(indexes, wall time, late steps) of one graph run; late: samples whose commands came after
    the next tick (the plant's log says)."""
    out = Path(tempfile.mkdtemp(prefix='fjedr-bench-'))
    started = time.monotonic()
    p = subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.experiment',
            '--json',
            '--controller',
            controller,
            '--scenario',
            'disturbance',
            '--timing',
            timing,
            '--out',
            str(out),
            '--no-record',
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        check=True,
    )
    wall = time.monotonic() - started
    log = (out / 'logs' / f'disturbance_{controller}' / 'plant_simulator.log').read_text()
    late = re.search(r'(\d+) late', log)
    indexes = json.loads(p.stdout.strip().splitlines()[-1])['results']['disturbance'][controller]
    return indexes, wall, int(late.group(1)) if late else None


def batch(controller):
    p = subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.sim',
            '--controller',
            controller,
            '--disturbance',
            '60',
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        check=True,
    )
    return json.loads(p.stdout.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--write', metavar='FILE', help='also write the table as Markdown')
    args = parser.parse_args()
    lines = [
        f'Machine: {platform.machine()}, {platform.processor() or "?"}, Python '
        f'{platform.python_version()}, '
        f'{time.strftime("%Y-%m-%d")}',
        '',
        '| controller | run | max \\|e\\| (rad) | RMS e (rad) | peak \\|v\\| (V) | wall time (s) '
        '| late samples |',
        '|---|---|---:|---:|---:|---:|---:|',
    ]
    deviations = []
    for controller in ('dafc', 'fat'):
        rows = {'batch (fjedr-sim)': (batch(controller), None, None)}
        rows['graph, lock-step'] = launcher(controller, 'lockstep')
        rows['graph, real time'] = launcher(controller, 'realtime')
        for name, (idx, wall, late) in rows.items():
            lines.append(
                f'| {controller} | {name} | {idx["max_abs_e"][0]:.6f} | {idx["rms_e"][0]:.6f} | '
                f'{idx["peak_abs_v"][0]:.2f} | {"—" if wall is None else f"{wall:.1f}"} | '
                f'{"—" if late is None else late} |'
            )
        lock, real = rows['graph, lock-step'][0], rows['graph, real time'][0]
        for key in ('max_abs_e', 'rms_e'):
            deviations.append(
                f'{controller} {key}: real time minus lock-step = '
                f'{real[key][0] - lock[key][0]:.3g} rad'
            )
    lines += [''] + [f'- {d}' for d in deviations]
    publish(lines, args.write, 'Real-time runs against lock-step', 'realtime_vs_lockstep.py')


if __name__ == '__main__':
    main()
