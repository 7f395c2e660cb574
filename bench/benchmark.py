"""The benchmark with its uncertainty: every controller tuned alike once per seed (fjedr-tune's
protocol and budget), each seed's tuned values run on the held-out plants, each index with its
median and 90 % band over seeds and plants, ranked only where the bands separate.

    python bench/benchmark.py [--write docs/benchmark.md] [--seeds 0,1,2]

With --write it also keeps docs/benchmark.json (the record test_benchmark.py recomputes: every
seed's tuned values give the documented spreads; a short search per seed begins as documented)
and docs/figures/benchmark_spread.png.
"""

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

from benchlib import publish  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from fjedr_ros.core.config import ExperimentConfig  # noqa: E402
from fjedr_ros.core.tuning import HELD_OUT, Budget, jitter_limit, tune  # noqa: E402
from fjedr_ros.core.tuning_spread import SPREAD_INDEXES, SPREAD_SCENARIO, spreads, tiers  # noqa: E402
from fjedr_ros.reports.benchmark import (  # noqa: E402
    INDEX_LABELS,
    spread_figure,
    spread_markdown,
    spread_record,
    tiers_markdown,
)
from fjedr_ros.reports.tuning import tuning_set_markdown  # noqa: E402

KINDS = ('dafc', 'fat', 'pd', 'pid')


def claim(found, index):
    """What the tiers say of the paper's claim (the FAT tracks better than the DAFC)."""
    ranked = tiers([found[(k, index)] for k in ('dafc', 'fat')])
    if len(ranked) == 1:
        return f'on {INDEX_LABELS[index]} their bands overlap: no ranking'
    better = 'the FAT' if ranked[0] == ['fat'] else 'the DAFC'
    return f'on {INDEX_LABELS[index]} {better} is better, the bands apart'


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('--write', metavar='FILE')
    parser.add_argument('--seeds', default='0,1,2')
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(',')]
    base = ExperimentConfig.from_files([REPO / 'params' / 'single_link.yaml'])
    started = time.perf_counter()
    tuned = {kind: [tune(base, kind, Budget(seed=seed)) for seed in seeds] for kind in KINDS}
    found = spreads(base, tuned)
    wall = time.perf_counter() - started
    budget = Budget()
    lines = [
        f'{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python '
        f'{platform.python_version()}; {wall / 60:.1f} min.',
        '',
        '## Protocol',
        '',
        tuning_set_markdown(jitter_limit(base)),
        '',
        f'Differential evolution, population {budget.population}, {budget.generations} '
        f'generations ({budget.simulations()} simulations per controller and seed), seeds '
        + ', '.join(str(s) for s in seeds)
        + ': each controller tuned once per seed. Held out from the tuning: '
        + '; '.join(s.name for s in HELD_OUT)
        + f' ([tuning.md](tuning.md): seed {seeds[0]}). The spread is over every seed and '
        f'every plant of the {SPREAD_SCENARIO.name} ({len(seeds)} x {SPREAD_SCENARIO.runs} '
        'runs a controller), through the same sensor.',
        '',
        '## Result',
        '',
        spread_markdown(found, KINDS),
        '',
        'Ranked only where the bands separate (`<`: every band before lies below every band '
        'after; `≈`: overlapping bands, no ranking):',
        '',
        tiers_markdown(found, KINDS),
        '',
        '![benchmark_spread](figures/benchmark_spread.png)',
        '',
        '## The paper\'s claim',
        '',
        'The paper ranks the FAT ahead of the DAFC. Tuned alike through the rig\'s sensor, '
        + '; '.join(claim(found, i) for i in SPREAD_INDEXES)
        + '. That is the statement these runs support, for this plant, sensor and budget; '
        'the shipped gains of the paper\'s Table 1 are another comparison (results.md).',
    ]
    publish(lines, args.write, 'The benchmark, with its uncertainty', 'benchmark.py')
    if args.write:
        docs = Path(args.write).resolve().parent
        record = spread_record(found, tuned, seeds, budget.population)
        (docs / 'benchmark.json').write_text(json.dumps(record, indent=1) + '\n', 'utf-8')
        spread_figure(found, KINDS, docs / 'figures' / 'benchmark_spread.png')


if __name__ == '__main__':
    main()
