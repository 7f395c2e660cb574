"""How often the recorder's bag is whole, with and without the nodes' acknowledgement wait at stop.

    python bench/whole_bags.py [--runs 40] [--write docs/whole_bags.md]

Side by side, interleaved in one run: the launcher's 4 s disturbed DAFC experiment (lock-step,
process per node, recorded) with FJEDR_DELIVERY_TIMEOUT=0 (a stopping node does not wait for its
readers) and with the default wait, while one core is kept busy by a spinning process (CI's
load: the machine has two). A bag is whole when the report reads every one of the run's 401
samples from it (the plant's, the controller's and the trajectory's topics all complete).
"""

import argparse
import multiprocessing
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchlib import publish  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
SAMPLES = 401
SETTINGS = (('no wait (FJEDR_DELIVERY_TIMEOUT=0)', '0'), ('default wait (3 s at most)', ''))


def _spin():
    while True:
        pass


def one_run(timeout):
    from fjedr_ros.reports.experiment import read_run

    out = Path(tempfile.mkdtemp(prefix='fjedr-bench-bags-'))
    env = {**os.environ, 'FJEDR_DELIVERY_TIMEOUT': timeout}
    subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.experiment',
            '--controller',
            'dafc',
            '--scenario',
            'disturbance',
            '--duration',
            '4',
            '--disturbance-time',
            '2',
            '--out',
            str(out),
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        check=True,
        env=env,
    )
    return len(read_run(out / 'bags' / 'disturbance_dafc').t)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=int, default=40, help='runs per setting')
    parser.add_argument('--write', metavar='FILE', help='also write the table there (markdown)')
    args = parser.parse_args()
    busy = multiprocessing.Process(target=_spin, daemon=True)
    busy.start()
    samples = {label: [] for label, _ in SETTINGS}
    started = time.monotonic()
    try:
        for k in range(args.runs):
            for label, timeout in SETTINGS:
                samples[label].append(one_run(timeout))
            print(
                f'round {k + 1}/{args.runs}: '
                + ', '.join(f'{label}: {v[-1]}' for label, v in samples.items()),
                file=sys.stderr,
                flush=True,
            )
    finally:
        busy.terminate()
    lines = [
        f'Machine: {platform.machine()}, {os.cpu_count()} cores, Python '
        f'{platform.python_version()}, '
        f'{time.strftime("%Y-%m-%d")}; {args.runs} runs per setting, interleaved, one core kept '
        'busy '
        f'({time.monotonic() - started:.0f} s in all)',
        '',
        '| stopping nodes | runs | whole bags | short bags (samples read) |',
        '|---|---:|---:|---|',
    ]
    for label, got in samples.items():
        short = sorted(n for n in got if n != SAMPLES)
        lines.append(
            f'| {label} | {len(got)} | {len(got) - len(short)} | '
            f'{", ".join(map(str, short)) or "—"} |'
        )
    lines += [
        '',
        f'A whole bag has all {SAMPLES} samples of the 4 s run. A short one ends early: the nodes '
        'stopped '
        'before the recorder had acknowledged their last messages, which a writer can send again '
        'only '
        'while it lives.',
    ]
    publish(lines, args.write, 'Whole bags and the acknowledgement wait', 'whole_bags.py')


if __name__ == '__main__':
    main()
