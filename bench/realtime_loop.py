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
missed period (one longer than 1.5 periods). At 100 Hz also the live view's cost (issue 33: no
more missed periods with it and a client connected than without): the single link from its URDF
(so that the live view computes the arm's frames), the disturbed FAT, without the live view and
with `--live` and the official Foxglove client (test/live_client, `npm ci` first) subscribed to
every topic it serves, alternated twice each; with --write, docs/figures/live_view.png from what
the client decoded in the last run with it (the arm's angle from its frames, q and q_d, e, v
within +-u_max, the estimate). Then the six-joint UR5e (params/ur5e.yaml) at 100 Hz, whose target
is no missed period beyond the bare loop's."""

import argparse
import json
import math
import os
import platform
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchlib import publish  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


SINGLE_LINK = REPO / 'params' / 'single_link.yaml'
UR5E = REPO / 'params' / 'ur5e.yaml'


def bare_loop_beside(rate_hz, seconds):
    """A bare loop in its own process over the same time as a graph run: communicate() gives its
    line."""
    return subprocess.Popen(
        [sys.executable, __file__, '--bare', str(rate_hz), '--seconds', str(seconds)],
        stdout=subprocess.PIPE,
        text=True,
    )


def experiment(scenario, seconds, out, params, *extra, env=None):
    """fjedr-experiment's real-time run of the FAT; its JSON line's runs (--json) and whether it
    said the run was degraded (exit 3: at 1 kHz, more than 5 % of the commands late)."""
    p = subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.experiment',
            '--json',
            '--controller',
            'fat',
            '--scenario',
            scenario,
            '--timing',
            'realtime',
            '--duration',
            str(seconds),
            '--no-record',
            '--out',
            str(out),
            *(arg for path in params for arg in ('--params', str(path))),
            *extra,
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        env=env,
    )
    if p.returncode not in (0, 3):
        sys.exit(f'fjedr-experiment exited {p.returncode}: {p.stderr[-2000:]}')
    return json.loads(p.stdout.strip().splitlines()[-1])['runs'], p.returncode == 3


def degraded_note(degraded):
    return '; the run was marked degraded (exit 3)' if degraded else ''


def run(rate_hz, seconds, executor, container=False, params=SINGLE_LINK):
    """The plant's timing line, and what a bare loop beside the graph, over the same minute,
    did."""
    beside = bare_loop_beside(rate_hz, seconds)
    out = Path(tempfile.mkdtemp(prefix='fjedr-rt-'))
    override = out / 'rate.yaml'
    override.write_text(
        f'plant_simulator:\n  ros__parameters:\n    sample_period: {1.0 / rate_hz!r}\n'
    )
    _, degraded = experiment(
        'nominal',
        seconds,
        out,
        [params, override],
        *(['--container'] if container else []),
        env={**os.environ, 'FJEDR_EXECUTOR': executor},
    )
    log = (
        out / 'logs' / 'nominal_fat' / ('container.log' if container else 'plant_simulator.log')
    ).read_text()
    bare = beside.communicate()[0].strip()
    timing = re.search(r'timing: (.*)', log).group(1)
    return f"{timing}; beside it, a bare loop: {bare.rsplit('; ', 1)[-1]}{degraded_note(degraded)}"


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


CLIENT = REPO / 'test' / 'live_client'
TOPICS = [
    '/robot_description',
    '/tf',
    '/fjedr/joint_states',
    '/fjedr/reference',
    '/fjedr/actuator',
    '/fat_controller/state',
    '/fjedr/indexes',
    '/diagnostics',
]


def free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def live_run(params, seconds, live, out, dump):
    """One run of the disturbed FAT with or without the live view and its client: the plant's
    timing line, the live view's CPU seconds, the bare loop's missed periods, what the client
    decoded (None without the live view)."""
    beside = bare_loop_beside(100, seconds)
    extra = []
    client = None
    if live:
        port = free_port()
        extra = ['--live', str(port)]
        client = subprocess.Popen(
            [
                'node',
                str(CLIENT / 'client.mjs'),
                f'ws://127.0.0.1:{port}',
                str(seconds + 120),
                *TOPICS,
            ],
            stdout=subprocess.PIPE,
            text=True,
            env={'PATH': '/usr/bin:/bin', 'FJEDR_LIVE_DUMP': str(dump)},
        )
    runs, degraded = experiment('disturbance', seconds, out, [params], *extra)
    seen = (
        json.loads(client.communicate(timeout=60)[0].strip().splitlines()[-1]) if client else None
    )
    bare = beside.communicate()[0].strip()
    log = (out / 'logs' / 'disturbance_fat' / 'plant_simulator.log').read_text()
    timing = re.search(r'timing: (latency [^\n]*?missed periods \d+)', log).group(1)
    cpu = runs[0]['cpu_seconds']
    bare_missed = re.search(r'missed periods \d+', bare).group(0)
    return timing + degraded_note(degraded), cpu.get('live_view'), bare_missed, seen


def live_picture(dump, path):
    """What the client decoded, drawn: the figure docs/live_view.md shows."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    series = {}
    for line in dump.read_text().splitlines():
        m = json.loads(line)
        stamp = m['msg'].get('header', {}).get('stamp')
        if m['topic'] == '/tf':
            frame = m['msg']['transforms'][0]
            r, stamp = frame['rotation'], frame['timestamp']  # google.protobuf.Timestamp
            t = int(stamp['seconds']) + int(stamp['nanos']) * 1e-9
            series.setdefault('frames', []).append((t, 2 * math.atan2(r['y'], r['w'])))
        elif stamp is not None:
            series.setdefault(m['topic'], []).append(
                (stamp['sec'] + stamp['nanosec'] * 1e-9, m['msg'])
            )
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    q = series['/fjedr/joint_states']
    ref = series['/fjedr/reference']
    axes[0].plot(
        [t for t, _ in ref], [m['position'][0] for _, m in ref], label='q_d (/fjedr/reference)'
    )
    axes[0].plot(
        [t for t, _ in q], [m['position'][0] for _, m in q], label='q (/fjedr/joint_states)'
    )
    axes[0].plot(
        *zip(*series['frames']), '.', markersize=2, label="the link's angle from its frame (/tf)"
    )
    axes[0].set_ylabel('rad')
    state = series['/fat_controller/state']
    axes[1].plot(
        [t for t, _ in state], [m['error'][0] for _, m in state], label='e (/fat_controller/state)'
    )
    axes[1].set_ylabel('rad')
    act = series['/fjedr/actuator']
    axes[2].plot(
        [t for t, _ in act], [m['applied'][0] for _, m in act], label='v applied (/fjedr/actuator)'
    )
    for sign in (1, -1):
        axes[2].plot(
            [t for t, _ in act], [sign * m['u_max'] for _, m in act], 'k--', linewidth=0.8
        )
    axes[2].set_ylabel('V')
    axes[3].plot(
        [t for t, _ in state], [m['estimate'][0] for _, m in state], label='the FAT estimate'
    )
    axes[3].set_ylabel('V')
    axes[3].set_xlabel('t (s), the messages\' stamps')
    for ax in axes:
        ax.legend(loc='upper right', fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(
        'What a Foxglove client decoded from the live view during a run (the disturbed FAT)',
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def live_rows(seconds, scratch):
    """The live view's cost: the disturbed FAT of the single link from its URDF without the live
    view and with it and the official client on every topic it serves, alternated twice each;
    and the file of what the client decoded in the last run with it."""
    if shutil.which('node') is None:
        sys.exit(
            'bench/realtime_loop.py needs node and npm for the live view: make system-packages'
        )
    subprocess.run(
        ['npm', 'ci', '--no-audit', '--no-fund'], cwd=CLIENT, check=True, capture_output=True
    )
    from fjedr_ros.studies.paper import single_link_from_urdf

    params = single_link_from_urdf(scratch, (REPO / 'urdf' / 'single_link.urdf').read_text())
    case = '- 100 Hz, the single link from its URDF, the disturbed FAT'
    lines, dump = [], scratch / 'client.jsonl'
    for k, live in enumerate((False, True, False, True)):
        timing, cpu, bare, seen = live_run(params, seconds, live, scratch / f'run{k}', dump)
        what = (
            'with --live and the official client on every topic it serves'
            if live
            else 'without the live view'
        )
        lines.append(
            f'{case}, {what}: {timing}; beside it, a bare loop: {bare}'
            + (f"; the live view's CPU {cpu:.1f} s" if cpu is not None else '')
        )
        if seen:
            counts = ', '.join(
                f'{t} {seen["topics"][t]["count"]}' for t in TOPICS if t in seen['topics']
            )
            lines.append(
                f'  - the client decoded: {counts} messages (errors: '
                f'{sum(s["errors"] for s in seen["topics"].values())})'
            )
    return lines, dump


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
    scratch = Path(tempfile.mkdtemp(prefix='fjedr-rt-live-'))
    for rate in (100, 1000):
        lines.append(f'- {rate} Hz, bare Python loop (no ROS): {bare_loop(rate, args.seconds)}')
        for executor in ('events', 'single'):
            lines.append(f'- {rate} Hz, {executor} executor: {run(rate, args.seconds, executor)}')
        lines.append(
            f'- {rate} Hz, container (events executor): '
            f'{run(rate, args.seconds, "events", container=True)}'
        )
        if rate == 100:  # what the live view and a client connected to it cost (issue 33)
            live, dump = live_rows(args.seconds, scratch)
            lines += live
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
        '',
        'With the live view (docs/live_view.md): the single link from its URDF, so that the live '
        "view also computes the arm's frames, with the disturbance step, run without the live "
        'view and with `--live` and the official Foxglove client (test/live_client) subscribed '
        'to every topic it serves, alternated twice. The latency is from the plant publishing a '
        'state to its having the command; the live view\'s CPU time is its process\'s.',
    ]
    publish(lines, args.write, 'The real-time loop', 'realtime_loop.py')
    if args.write:
        live_picture(dump, REPO / 'docs' / 'figures' / 'live_view.png')


if __name__ == '__main__':
    main()
