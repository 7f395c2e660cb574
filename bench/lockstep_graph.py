"""The lock-step graph's speed, and what each hop costs.

    python bench/lockstep_graph.py [--write docs/lockstep_graph.md]

Side by side in one run: the 30 s disturbed experiment (FAT) through the full graph in lock-step
(plant, trajectory, controller, metrics, recorder), each node its own process with rclpy's
SingleThreadedExecutor and with its EventsExecutor, and every node in one process (the
container, `fjedr-experiment --container`), with and without the recorder; and the same run on
the core alone. The cost of each hop is the CPU time its node spent per sample (from /proc, over
the run only: fjedr-experiment reports it), the critical path being the plant's and the
controller's; a container's nodes share one process, so it has one figure. Issue 6's target: at
least 10x real time for the single-link experiment.
"""

import argparse
import json
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchlib import publish  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
DURATION = 30.0
SAMPLES = 3001
ORDER = (
    'plant_simulator',
    'trajectory_generator',
    'fat_controller',
    'metrics',
    'recorder',
    'container',
)
LAYOUTS = (('processes', 'single'), ('processes', 'events'), ('container', 'events'))


def graph(layout, executor, record):
    out = Path(tempfile.mkdtemp(prefix='fjedr-bench-'))
    cmd = (
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.experiment',
            '--json',
            '--controller',
            'fat',
            '--scenario',
            'disturbance',
            '--out',
            str(out),
        ]
        + ([] if record else ['--no-record'])
        + (['--container'] if layout == 'container' else [])
    )
    env = {**__import__('os').environ, 'FJEDR_EXECUTOR': executor}
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, check=True, env=env)
    doc = json.loads(p.stdout.strip().splitlines()[-1])
    return doc['runs'][0], doc['results']['disturbance']['fat']


def core():
    from fjedr_ros.core.config import PLANT_NODE, ExperimentConfig
    from fjedr_ros.core.simulation import run_experiment

    config = ExperimentConfig.from_files(
        [REPO / 'params' / 'single_link.yaml'], {PLANT_NODE: {'disturbance.kind': 'step'}}
    )
    best = None
    for _ in range(3):
        start = time.perf_counter()
        _, indexes, _ = run_experiment(config, 'fat', DURATION)
        wall = time.perf_counter() - start
        best = wall if best is None else min(best, wall)
    return best, indexes


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--write', metavar='FILE', help='also write the lines as Markdown')
    args = parser.parse_args()
    lines = [
        f'{platform.machine()}, {platform.python_version()}, {time.strftime("%Y-%m-%d")}, 2 '
        'cores; '
        f'{DURATION:g} s disturbed experiment, FAT, {SAMPLES} samples',
        '',
    ]
    core_wall, core_indexes = core()
    lines += [
        f'- core alone: {DURATION / core_wall:.0f}x real time',
        '',
        '| nodes | executor | recorder | x real time | graph / core time | '
        + ' | '.join(f'{n} (ms/sample)' for n in ORDER)
        + ' | CPU total (s) |',
        '|---|---|---|---:|---:|' + '---:|' * len(ORDER) + '---:|',
    ]
    for layout, executor in LAYOUTS:
        for record in (True, False):
            run, indexes = graph(layout, executor, record)
            assert (
                abs(indexes['max_abs_e'][0] - core_indexes['max_abs_e'][0]) < 1e-9
            )  # the same run
            cpu = run['cpu_seconds']
            cells = [f'{1e3 * cpu[n] / SAMPLES:.2f}' if n in cpu else '—' for n in ORDER]
            lines.append(
                f'| {layout} | {executor} | {"yes" if record else "no"} | '
                f'{DURATION / run["wall_seconds"]:.1f} | '
                f'{run["wall_seconds"] / core_wall:.0f} | '
                + ' | '.join(cells)
                + f' | {sum(cpu.values()):.2f} |'
            )
    lines += [
        '',
        'Critical path per sample: the plant (take the commands, step, publish the joint state) '
        'and the controller (take the state, compute, publish the command); the trajectory '
        'publishes '
        'each reference a sample ahead, so it is off that path. As processes, the nodes share the '
        'two '
        'cores, and most of their CPU is the middleware carrying messages between processes: the '
        'container sends the same messages, with the same node code, for about a third of the CPU '
        '(the CPU total column), all on one interpreter.',
    ]
    publish(
        lines, args.write, 'Lock-step graph speed and the cost of each hop', 'lockstep_graph.py'
    )


if __name__ == '__main__':
    main()
