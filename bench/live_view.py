"""What the live view costs the real-time loop, and a picture of what a client gets from it.

    python bench/live_view.py [--seconds 60] [--write docs/live_view_load.md]

The single link from its URDF (so that the live view also computes the arm's frames) at 100 Hz
in real time, run by fjedr-experiment: without the live view, then with `--live` and the official
Foxglove client (test/live_client, `npm ci` first) subscribed to every topic it serves, alternated
twice each, a bare Python loop beside every run (a pause of the virtual machine misses periods in
any program). From the plant's own timing line: latency from a state to its command, the timer's
period error and missed periods (one longer than 1.5 periods); the live view's CPU time. With
--write it also draws docs/figures/live_view.png from what the client decoded in the last run
with the live view: the arm's angle from its frames, q and q_d, e, v within +-u_max, the estimate.
"""

import argparse
import json
import math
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


def run(params, seconds, live, out, dump):
    """The plant's timing line, the live view's CPU seconds, the bare loop's missed periods."""
    beside = subprocess.Popen(
        [
            sys.executable,
            str(REPO / 'bench' / 'realtime_loop.py'),
            '--bare',
            '100',
            '--seconds',
            str(seconds),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    command = [
        sys.executable,
        '-m',
        'fjedr_ros.cli.experiment',
        '--json',
        '--controller',
        'fat',
        '--scenario',
        'disturbance',
        '--timing',
        'realtime',
        '--duration',
        str(seconds),
        '--no-record',
        '--out',
        str(out),
        '--params',
        str(params),
    ]
    client = None
    if live:
        port = free_port()
        command += ['--live', str(port)]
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
    p = subprocess.run(command, capture_output=True, text=True, cwd=REPO)
    if p.returncode not in (0, 3):
        sys.exit(f'fjedr-experiment exited {p.returncode}: {p.stderr[-2000:]}')
    seen = (
        json.loads(client.communicate(timeout=60)[0].strip().splitlines()[-1]) if client else None
    )
    bare = beside.communicate()[0].strip()
    log = (out / 'logs' / 'disturbance_fat' / 'plant_simulator.log').read_text()
    timing = re.search(r'timing: (latency [^\n]*?missed periods \d+)', log).group(1)
    cpu = json.loads(p.stdout.strip().splitlines()[-1])['runs'][0]['cpu_seconds']
    return timing, cpu.get('live_view'), re.search(r'missed periods \d+', bare).group(0), seen


def picture(dump, path):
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


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=60.0)
    parser.add_argument('--write', metavar='FILE')
    args = parser.parse_args()
    if shutil.which('node') is None:
        sys.exit('bench/live_view.py needs node and npm (make system-packages)')
    subprocess.run(
        ['npm', 'ci', '--no-audit', '--no-fund'], cwd=CLIENT, check=True, capture_output=True
    )
    scratch = Path(tempfile.mkdtemp(prefix='fjedr-live-'))
    from fjedr_ros.studies.paper import single_link_from_urdf

    params = single_link_from_urdf(scratch, (REPO / 'urdf' / 'single_link.urdf').read_text())
    lines = [
        f'{platform.machine()}, Python {platform.python_version()}, '
        f'{time.strftime("%Y-%m-%d")}, 2 cores; the single link from its URDF, the disturbed FAT, '
        f'100 Hz real time, {args.seconds:g} s a run, alternated',
        '',
    ]
    dump = scratch / 'client.jsonl'
    for k, live in enumerate((False, True, False, True)):
        timing, cpu, bare, seen = run(params, args.seconds, live, scratch / f'run{k}', dump)
        what = (
            'with --live and the official client on every topic it serves'
            if live
            else 'without the live view'
        )
        lines.append(
            f'- {what}: {timing}; beside it, a bare loop: {bare}'
            + (f'; the live view\'s CPU {cpu:.1f} s' if cpu is not None else '')
        )
        if seen:
            counts = ', '.join(
                f'{t} {seen["topics"][t]["count"]}' for t in TOPICS if t in seen['topics']
            )
            lines.append(
                f'  - the client decoded: {counts} messages (errors: '
                f'{sum(s["errors"] for s in seen["topics"].values())})'
            )
    lines += [
        '',
        'A missed period is one longer than 1.5 periods; the bare loop\'s are the machine\'s own. '
        'The latency is from the plant publishing a state to its having the command.',
    ]
    publish(lines, args.write, 'What the live view costs the real-time loop', 'live_view.py')
    if args.write:
        picture(dump, REPO / 'docs' / 'figures' / 'live_view.png')


if __name__ == '__main__':
    main()
