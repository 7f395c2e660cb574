"""The real-time loop at 100 Hz and 1 kHz: latency and period jitter over 60 s each.

    python bench/realtime_loop.py [--seconds 60] [--write docs/realtime_loop.md]

Runs plant (real time), trajectory generator, FAT controller and metrics with fjedr-experiment;
reads the plant's own measurements: latency from publishing a state to having every joint's command
(the controller's hop: the trajectory publishes each reference a sample ahead), and the error of
the timer's period. Side by side, each rate with rclpy's EventsExecutor (the nodes' default), with
its SingleThreadedExecutor, and with every node in one process (`--container`, EventsExecutor),
where the plant's timer shares the interpreter with the other nodes. Before them, at each rate, a
bare Python loop sleeping to the same period (no ROS) measures what the machine itself does to a
periodic wake-up over the same time, and another runs beside each graph run: a pause of the virtual
machine misses periods in any program. Issue 6's targets at 100 Hz: p99 latency under 2 ms and no
missed period (one longer than 1.5 periods). Then the six-joint UR5e (params/ur5e.yaml) at 100 Hz,
whose target is no missed period beyond the bare loop's."""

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


SINGLE_LINK = REPO / 'params' / 'single_link.yaml'
UR5E = REPO / 'params' / 'ur5e.yaml'


def run(rate_hz, seconds, executor, container=False, params=SINGLE_LINK):
    """The plant's timing line, and what a bare loop beside the graph, over the same minute,
    did."""
    beside = subprocess.Popen(
        [sys.executable, __file__, '--bare', str(rate_hz), '--seconds', str(seconds)],
        stdout=subprocess.PIPE,
        text=True,
    )
    out = Path(tempfile.mkdtemp(prefix='fjedr-rt-'))
    override = out / 'rate.yaml'
    override.write_text(
        f'plant_simulator:\n  ros__parameters:\n    sample_period: {1.0 / rate_hz!r}\n'
    )
    subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.experiment',
            '--controller',
            'fat',
            '--scenario',
            'nominal',
            '--timing',
            'realtime',
            '--duration',
            str(seconds),
            '--no-record',
            '--out',
            str(out),
            '--params',
            str(params),
            '--params',
            str(override),
        ]
        + (['--container'] if container else []),
        capture_output=True,
        text=True,
        cwd=REPO,
        check=True,
        env={**os.environ, 'FJEDR_EXECUTOR': executor},
    )
    log = (
        out / 'logs' / 'nominal_fat' / ('container.log' if container else 'plant_simulator.log')
    ).read_text()
    bare = beside.communicate()[0].strip()
    timing = re.search(r'timing: (.*)', log).group(1)
    return f"{timing}; beside it, a bare loop: {bare.rsplit('; ', 1)[-1]}"


def bare_loop(rate_hz, seconds):
    """The machine's own wake-up jitter: sleep to each period's start, as the plant's timer
    does."""
    period = 1.0 / rate_hz
    periods, next_wake = [], time.perf_counter()
    last = next_wake
    for _ in range(int(seconds * rate_hz)):
        next_wake += period
        delay = next_wake - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        now = time.perf_counter()
        periods.append(now - last)
        last = now
    err = sorted(abs(x - period) * 1e6 for x in periods)
    missed = sum(x > 1.5 * period for x in periods)
    return (
        f'period error median {err[len(err) // 2]:.0f} us, p99 {err[int(0.99 * len(err))]:.0f} '
        'us, '
        f'max {err[-1]:.0f} us; missed periods {missed}'
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=60.0)
    parser.add_argument('--write', metavar='FILE')
    parser.add_argument(
        '--bare', type=float, metavar='HZ', help='only run the bare loop at HZ and print it'
    )
    args = parser.parse_args()
    if args.bare:
        return print(bare_loop(args.bare, args.seconds))
    lines = [
        f'{platform.machine()}, Python {platform.python_version()}, {time.strftime("%Y-%m-%d")}, '
        '2 cores, '
        f'{args.seconds:g} s per rate, plant, trajectory generator, FAT controller and metrics',
        '',
    ]
    for rate in (100, 1000):
        lines.append(f'- {rate} Hz, bare Python loop (no ROS): {bare_loop(rate, args.seconds)}')
        for executor in ('events', 'single'):
            lines.append(f'- {rate} Hz, {executor} executor: {run(rate, args.seconds, executor)}')
        lines.append(
            f'- {rate} Hz, container (events executor): '
            f'{run(rate, args.seconds, "events", container=True)}'
        )
    # the six-joint arm (params/ur5e.yaml, a URDF robot): six commands per sample, a heavier plant
    arm = '- UR5e (6 joints), 100 Hz'
    lines.append(f'{arm}, bare Python loop (no ROS): {bare_loop(100, args.seconds)}')
    lines.append(f'{arm}, events executor: {run(100, args.seconds, "events", params=UR5E)}')
    lines.append(
        f'{arm}, container (events executor): '
        f'{run(100, args.seconds, "events", container=True, params=UR5E)}'
    )
    lines += [
        '',
        'A missed period is one longer than 1.5 periods. The bare loop\'s are the machine\'s own '
        '(a '
        'pause of the virtual machine holds every process), alone and beside each graph run over '
        'the same '
        'minute (started with the launcher, a few seconds before the plant); the graph\'s beyond '
        'them are '
        'its work. At 1 kHz the bare loop beside the graph also waits for a core.',
    ]
    publish(lines, args.write, 'The real-time loop', 'realtime_loop.py')


if __name__ == '__main__':
    main()
