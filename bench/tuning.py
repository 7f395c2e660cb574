"""fjedr-tune's documented run: the DAFC, the FAT, the PD and the PID tuned alike, its time and
its number of simulations on this machine.

    python bench/tuning.py [--write docs/tuning.md]

With --write it also keeps docs/tuning.json (the record test_tuning.py pins fjedr-tune to: every
documented cost and held-out row from the documented values, and a short search's first
generations against the documented ones) and docs/figures/tuning_convergence.png. Issue 18's
target: the four within 10 minutes here.
"""

import argparse
import os
import platform
import sys
import time
from pathlib import Path

from benchlib import publish  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from fjedr_ros.core.config import ExperimentConfig  # noqa: E402
from fjedr_ros.core.tuning import HELD_OUT, Budget, held_out, jitter_limit, tune  # noqa: E402
from fjedr_ros.reports.tuning import (  # noqa: E402
    held_out_markdown,
    tuning_markdown,
    tuning_set_markdown,
    write_outputs,
)

KINDS = ('dafc', 'fat', 'pd', 'pid')


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('--write', metavar='FILE')
    args = parser.parse_args()
    base = ExperimentConfig.from_files([REPO / 'params' / 'single_link.yaml'])
    budget = Budget()
    started = time.perf_counter()
    results, rows = [], []
    for kind in KINDS:
        results.append(tune(base, kind, budget, clock=time.perf_counter))
        rows += held_out(base, results[-1])
    wall = time.perf_counter() - started
    rate = sum(r.simulations for r in results) / sum(r.seconds for r in results)
    out = Path('/tmp/fjedr_bench_tuning')
    limit = jitter_limit(base)
    files = write_outputs(out, results, rows, budget, base.n, limit)
    lines = [
        f'{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python '
        f'{platform.python_version()}. The command: `fjedr-tune` (its defaults are this run\'s).',
        '',
        tuning_set_markdown(limit),
        '',
        'Held out (through the same sensor): ' + '; '.join(s.name for s in HELD_OUT) + '.',
        '',
        f'**The four controllers in {wall:.0f} s** ({wall / 60:.1f} min, including the held-out '
        f'runs), {len(KINDS) * budget.simulations()} tuning simulations, {rate:.0f} simulations '
        'per second in batches of one generation and scenario.',
        '',
        tuning_markdown(results, budget),
        '',
        '## Held out',
        '',
        held_out_markdown(rows),
        '',
        'Convergence: `figures/tuning_convergence.png`.',
    ]
    publish(lines, args.write, 'Tuning controllers alike', 'tuning.py')
    if args.write:
        docs = Path(args.write).resolve().parent
        (docs / 'tuning.json').write_text(Path(files['json']).read_text(), encoding='utf-8')
        figure = docs / 'figures' / 'tuning_convergence.png'
        figure.write_bytes(Path(files['figure']).read_bytes())


if __name__ == '__main__':
    main()
