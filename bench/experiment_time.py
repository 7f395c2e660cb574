"""How long `make experiment` takes, the venv made: the paper's experiment over the ROS graph with
every controller, recorded, and its Table 1 and Figures 4-11 from the bags.

    python bench/experiment_time.py [--repeat 2] [--write docs/experiment_time.md]

`make venv` first (not timed: a fresh clone makes its venv once). Then, side by side in one run:
`make experiment` as a user types it (its nodes as processes, the default), `repeat` times; and
the same two commands it runs with `fjedr-experiment --container` (every node in one process).
Per way: the whole wall time, and each run's rate from its last progress line. Issue 34's target:
`make experiment` in 2 minutes or less, with all four controllers.
"""

import argparse
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchlib import publish

REPO = Path(__file__).resolve().parent.parent
VENV_BIN = REPO / '.venv' / 'bin'
RATE = re.compile(r'^(\S+): t = +[0-9.]+ / ([0-9.]+) s \( *([0-9.e+]+)x real time\)$', re.M)


def timed(commands):
    """Wall seconds of the commands run one after another, and their standard error."""
    started, errors = time.perf_counter(), ''
    for command in commands:
        p = subprocess.run(command, cwd=REPO, capture_output=True, text=True)
        errors += p.stderr
        if p.returncode not in (0, 3):
            sys.exit(f'{" ".join(map(str, command))} exited {p.returncode}: {p.stderr[-2000:]}')
    return time.perf_counter() - started, errors


def rates(stderr):
    """Each run's rate (x real time) from its last progress line, in the order they ran."""
    last = {}
    for label, _, rate in RATE.findall(stderr):
        last[label] = float(rate)
    return last


def describe(label, wall, stderr):
    runs = rates(stderr)
    each = ', '.join(f'{name} {rate:.1f}x' for name, rate in runs.items())
    return f'- {label}: {wall:.0f} s for {len(runs)} runs and the report (runs: {each})'


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeat', type=int, default=2)
    parser.add_argument('--write', metavar='FILE')
    args = parser.parse_args()
    subprocess.run(['make', 'venv'], cwd=REPO, check=True, capture_output=True)
    scratch = Path(tempfile.mkdtemp(prefix='fjedr-experiment-time-'))
    lines = [
        f'{platform.machine()}, Python {platform.python_version()}, {time.strftime("%Y-%m-%d")}, '
        '2 cores; the venv made; every controller the shipped file gives a section (dafc, fat, '
        'pd, pid), with and without the disturbance: 8 lock-step runs of 30 s, recorded',
        '',
    ]
    walls = []
    for k in range(args.repeat):
        results = scratch / f'make{k}'
        wall, stderr = timed([['make', 'experiment', f'RESULTS={results}']])
        walls.append(wall)
        lines.append(describe('`make experiment` (nodes as processes)', wall, stderr))
    results = scratch / 'container'
    run_wall, stderr = timed([[VENV_BIN / 'fjedr-experiment', '--container', '--out', results]])
    report_wall, _ = timed(
        [[VENV_BIN / 'fjedr-report', *sorted((results / 'bags').iterdir()), '--out', results]]
    )
    lines.append(
        describe('the same with `fjedr-experiment --container`', run_wall + report_wall, stderr)
    )
    verdict = 'within' if max(walls) <= 120 else 'beyond'
    lines += [
        '',
        f'`make experiment` took {min(walls):.0f}-{max(walls):.0f} s here, {verdict} the 2 '
        'minutes of issue 34. The container carries the same messages in one process '
        '(docs/lockstep_graph.md) and gives the same Table 1 (test_container.py); the default '
        'stays one process per node, as the package is meant to be run and recorded.',
    ]
    publish(lines, args.write, 'How long `make experiment` takes', 'experiment_time.py')


if __name__ == '__main__':
    main()
