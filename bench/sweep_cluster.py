"""Sweeps in chunks: the memory as the number of runs grows, and the throughput here and on a
local Dask cluster, side by side in one run.

    python bench/sweep_cluster.py [--write docs/sweep_cluster.md]

Memory: the peak resident memory (the process's own, from wait4) of `fjedr-sweep --out` computed
here in chunks of 1000 runs, for 10,000 and 100,000 runs, beside the same sweeps as one batch
(--chunk-runs = --runs), which is how fjedr-sweep held a sweep before it was chunked.
Throughput: the same 2,000-run sweep (the 30 s experiment, FAT) computed here in one process and
on a local cluster of 1 and 2 worker processes, in chunks of 250 and 1000 runs, best of 3 taking
turns; the extra time per chunk is one worker's time less the time here for the same chunks,
over their number. From the
per-worker throughput, the workers ten million runs in an hour need; the block between the
markers in docs/scaling_out.md is rewritten with it.
"""

import argparse
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchlib import publish  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
VARY = [
    '--vary',
    'plant_simulator.motor.resistance=1.6:2.4',
    '--vary',
    'plant_simulator.disturbance.amplitude=30:90',
]
THROUGHPUT_RUNS = 2000
REPEATS = 3
TARGET_RUNS, TARGET_SECONDS = 10_000_000, 3600.0
BEGIN, END = '<!-- bench/sweep_cluster.py: begin -->', '<!-- bench/sweep_cluster.py: end -->'


def peak_rss_mb(runs, chunk_runs, duration):
    """fjedr-sweep in a process of its own: (its peak resident memory in MB, wall seconds)."""
    with tempfile.TemporaryDirectory() as tmp:
        started = time.perf_counter()
        process = subprocess.Popen(
            [
                sys.executable,
                '-m',
                'fjedr_ros.cli.sweep',
                '--runs',
                str(runs),
                '--chunk-runs',
                str(chunk_runs),
                '--duration',
                str(duration),
                '--controller',
                'fat',
                '--disturbance',
                '60',
                *VARY,
                '--out',
                f'{tmp}/sweep',
                '--no-progress',
            ],
            cwd=REPO,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        _, status, usage = os.wait4(process.pid, 0)
        wall = time.perf_counter() - started
        if status != 0:
            raise SystemExit(
                f'fjedr-sweep --runs {runs} --chunk-runs {chunk_runs} failed: '
                f'{process.stderr.read().decode()}'
            )
        return usage.ru_maxrss / 1024, wall


def timed_fill(plan, workers):
    """(seconds to compute the plan's chunks, seconds to start the cluster) here or on a local
    cluster of `workers` processes."""
    from fjedr_ros.studies.cluster import dask_client
    from fjedr_ros.core.sweep_store import ResultFolder, fill

    with tempfile.TemporaryDirectory() as tmp:
        started = time.perf_counter()
        with dask_client(workers) as client:
            if client is not None:
                client.wait_for_workers(workers)
            up = time.perf_counter() - started
            folder = ResultFolder.create(f'{tmp}/sweep', plan, resume=False)
            started = time.perf_counter()
            fill(folder, plan, client)
            return time.perf_counter() - started, up


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--write', metavar='FILE')
    args = parser.parse_args()
    from fjedr_ros.core.config import PLANT_NODE, ExperimentConfig
    from fjedr_ros.core.sweep_plan import SweepPlan, Variation

    lines = [
        f'{platform.machine()}, Python {platform.python_version()}, {time.strftime("%Y-%m-%d")}, '
        f'{os.cpu_count()} cores',
        '',
        '## Memory: fjedr-sweep --out, FAT, 10 s runs',
        '',
        '| runs | chunk (runs) | peak resident memory (MB) | wall (s) |',
        '|---:|---:|---:|---:|',
    ]
    memory = {}
    for runs, chunk in ((10_000, 1000), (100_000, 1000), (10_000, 10_000), (30_000, 30_000)):
        mb, wall = peak_rss_mb(runs, chunk, 10.0)
        memory[(runs, chunk)] = mb
        lines.append(f'| {runs:,} | {chunk:,} | {mb:.0f} | {wall:.0f} |')
    chunked = memory[(100_000, 1000)] / memory[(10_000, 1000)]
    batch = memory[(30_000, 30_000)] / memory[(10_000, 10_000)]
    verdict = 'does not grow' if chunked < 1.2 else 'grows'
    lines += [
        '',
        f'In chunks of 1000 runs, 100,000 runs peak at {chunked:.2f}x the memory of 10,000: the '
        f'memory {verdict} with the number of runs. As one batch (the sweep before it was '
        f'chunked) 30,000 runs take {batch:.1f}x the memory of 10,000.',
        '',
    ]

    config = ExperimentConfig.from_files(
        [REPO / 'params' / 'single_link.yaml'], {PLANT_NODE: {'disturbance.kind': 'step'}}
    )
    variations = tuple(Variation.parse(v) for v in VARY[1::2])
    lines += [
        f'## Throughput: {THROUGHPUT_RUNS:,} runs of the 30 s experiment, FAT',
        '',
        '| where | chunk (runs) | chunks | cluster start (s) | wall (s) | runs/s '
        '| runs/s per worker | extra time per chunk (ms) |',
        '|---|---:|---:|---:|---:|---:|---:|---:|',
    ]
    # this VM's speed drifts by tens of percent within minutes: each configuration is timed
    # REPEATS times, the configurations taking turns, and the best of each is kept
    plans = {
        c: SweepPlan(config, ('fat',), variations, THROUGHPUT_RUNS, 0, 30.0, c)
        for c in (250, 1000)
    }
    best = {}
    ups = {}
    for _ in range(REPEATS):
        for chunk, plan in plans.items():
            for workers in (None, 1, 2):
                wall, up = timed_fill(plan, workers)
                key = (workers, chunk)
                best[key] = min(best.get(key, wall), wall)
                ups[key] = min(ups.get(key, up), up)
    per_worker = {}
    for chunk, plan in plans.items():
        here = best[(None, chunk)]
        lines.append(
            f'| here, one process | {chunk} | {plan.chunks} | - | {here:.1f} | '
            f'{THROUGHPUT_RUNS / here:.0f} | {THROUGHPUT_RUNS / here:.0f} | - |'
        )
        for workers in (1, 2):
            wall = best[(workers, chunk)]
            rate = THROUGHPUT_RUNS / wall
            per_worker[(workers, chunk)] = rate / workers
            extra = (wall - here) / plan.chunks * 1e3 if workers == 1 else None
            lines.append(
                f'| local cluster, {workers} worker(s) | {chunk} | {plan.chunks} '
                f'| {ups[(workers, chunk)]:.1f} | {wall:.1f} | {rate:.0f} '
                f'| {rate / workers:.0f} | '
                + (f'{extra:.0f}' if extra is not None else '-')
                + ' |'
            )
    slower = {c: best[(1, c)] / best[(None, c)] - 1 for c in plans}
    rate = per_worker[(2, 1000)]
    workers = -(-TARGET_RUNS // int(rate * TARGET_SECONDS))
    projection = (
        f'Measured here ({time.strftime("%Y-%m-%d")}, {os.cpu_count()} cores): a worker computes '
        f'{rate:.0f} runs/s of the 30 s experiment with one controller in chunks of 1000 runs '
        f'(two workers on two cores). Ten million runs in an hour need '
        f'{TARGET_RUNS / TARGET_SECONDS:.0f} runs/s, so about {workers} such workers (cores) '
        'per controller swept; k controllers take k times as many, and a longer experiment '
        'proportionally more.'
    )
    lines += [
        '',
        projection,
        '',
        f'The extra time per chunk is one worker\'s time less the time here for the same chunks, '
        f'over their number: it holds the scheduling and the result\'s way back, and also the '
        f'worker being slower at the same computation: one worker took {slower[250]:.0%} (chunks '
        f'of 250) and {slower[1000]:.0%} (chunks of 1000) longer than here. A chunk of 1000 '
        f'runs takes {best[(None, 1000)] / plans[1000].chunks:.1f} s here. Best of {REPEATS} '
        'runs each, taking turns.',
    ]
    publish(lines, args.write, 'Sweeps in chunks and on a Dask cluster', 'sweep_cluster.py')
    if args.write:
        guide = REPO / 'docs' / 'scaling_out.md'
        text = guide.read_text(encoding='utf-8')
        block = f'{BEGIN}\n{projection}\n{END}'
        guide.write_text(
            re.sub(re.escape(BEGIN) + '.*?' + re.escape(END), lambda _: block, text, flags=re.S),
            encoding='utf-8',
        )


if __name__ == '__main__':
    main()
