"""What the shipped Fast DDS profile (params/fastdds_profile.xml) does to a short run's wall time.

    python bench/dds_profile.py [--runs 5] [--write docs/dds_profile.md]

fjedr-experiment, one 1 s lock-step run of the FAT, recorded, over and over, alternating between
the shipped profile and Fast DDS's defaults (an empty profile, which the launcher keeps as the
user's own): the launcher's wall time, its start (the plant's "starting" after the launcher began)
and its stop (the launcher's end after the plant finished), side by side, medians and ratios.
"""

import argparse
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchlib import publish  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
EMPTY = (
    '<?xml version="1.0" encoding="UTF-8" ?>\n'
    '<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"/>\n'
)
STAMP = re.compile(r'\[(\d+\.\d+)\] \[plant_simulator\]: (starting|finished)')


def one_run(profile):
    """(wall, start, stop) seconds of one run with FASTRTPS_DEFAULT_PROFILES_FILE=profile."""
    out = Path(tempfile.mkdtemp(prefix='fjedr-bench-'))
    env = {**os.environ, 'FASTRTPS_DEFAULT_PROFILES_FILE': str(profile)}
    began = time.time()
    subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.experiment',
            '--controller',
            'fat',
            '--scenario',
            'nominal',
            '--duration',
            '1',
            '--out',
            str(out),
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        env=env,
        check=True,
    )
    ended = time.time()
    log = (out / 'logs' / 'nominal_fat' / 'plant_simulator.log').read_text()
    stamps = {what: float(t) for t, what in STAMP.findall(log)}
    return ended - began, stamps['starting'] - began, ended - stamps['finished']


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument('--runs', type=int, default=5, help='runs with each profile (default 5)')
    parser.add_argument('--write', help='also write the table to this file (docs/dds_profile.md)')
    args = parser.parse_args(argv)
    empty = Path(tempfile.mkdtemp(prefix='fjedr-bench-')) / 'defaults.xml'
    empty.write_text(EMPTY)
    shipped = REPO / 'params' / 'fastdds_profile.xml'
    times = {'shipped': [], 'defaults': []}
    for _ in range(args.runs):  # alternating: a machine that slows down slows both alike
        times['defaults'].append(one_run(empty))
        times['shipped'].append(one_run(shipped))
    med = {k: [statistics.median(col) for col in zip(*v)] for k, v in times.items()}
    lines = [
        f'{args.runs} runs of each, alternating, on {platform.node()} '
        f'({os.cpu_count()} CPUs), {time.strftime("%Y-%m-%d")}; a 1 s lock-step run of '
        'the FAT, recorded.',
        '',
        '| median, s | Fast DDS defaults | shipped profile | ratio |',
        '|---|---:|---:|---:|',
    ]
    rows = (
        'whole run (the launcher\'s wall time)',
        'start (launcher began -> plant starting)',
        'stop (plant finished -> launcher done)',
    )
    for i, what in enumerate(rows):
        d, s = med['defaults'][i], med['shipped'][i]
        lines.append(f'| {what} | {d:.2f} | {s:.2f} | {s / d:.2f} |')
    lines += [
        '',
        'Every run: '
        + '; '.join(
            f'{k} ' + ', '.join(f'{w:.2f}' for w, _, _ in v) + ' s' for k, v in times.items()
        ),
    ]
    publish(lines, args.write, 'The shipped Fast DDS profile and a short run', 'dds_profile.py')
    return 0


if __name__ == '__main__':
    sys.exit(main())
