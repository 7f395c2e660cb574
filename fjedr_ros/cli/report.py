"""fjedr-report: Table 1 and Figures 4-11 from recorded bags, not from an in-memory run.

    fjedr-report results/<run>/bags/*  [--out DIR] [--json]
    fjedr-report --sweep study/ [--out DIR] [--map X,Y] [--threshold RAD]

Each bag is one run (one controller, one scenario), as fjedr-experiment records them; the
library (fjedr_ros.reports.experiment) says how a bag is read. Table 1 has a column per
controller found in the bags; a controller's kind comes from its bag, so a plug-in's runs are
reported whether or not the plug-in is installed where the report is made.

With --sweep, the pictures of a sweep's result folder (fjedr-sweep --out) instead: the
distribution of each index per controller (distribution.png, .csv) and a robustness map over two
varied parameters (robustness_map.png, .csv: per cell the worst and the median max|e| and the
share of runs below --threshold); the library is fjedr_ros.reports.sweep.
"""

import argparse
import sys
from pathlib import Path
from typing import List, Optional

from ..core.output_paths import output_folder
from ..core.errors import ParameterError
from ..core.sweep_store import ResultFolder
from ..reports.experiment import ReportError, report
from .options import add_controller_arguments, reference_kind
from ..reports.sweep import DEFAULT_THRESHOLD, distributions, robustness_map
from ..reports.json_lines import strict_json
from ..reports.tables import DEGRADED_EXIT, degraded_status, format_table1_markdown


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='fjedr-report', description=__doc__.split('\n\n')[0])
    parser.add_argument('bags', nargs='*', metavar='BAG', help='rosbag2 bag folders, one per run')
    parser.add_argument(
        '--sweep', metavar='DIR', help="a sweep's result folder (fjedr-sweep --out)"
    )
    parser.add_argument(
        '--map',
        metavar='X,Y',
        help='the two varied parameters of the robustness map (default: the first two)',
    )
    parser.add_argument(
        '--threshold',
        type=float,
        default=DEFAULT_THRESHOLD,
        metavar='RAD',
        help=f'the max |e| a run must stay below, for the map (default {DEFAULT_THRESHOLD:g})',
    )
    parser.add_argument('--out', metavar='DIR', help='where to write (default: beside the bags)')
    parser.add_argument(
        '--json', action='store_true', help='also print every run and its indexes as one JSON line'
    )
    parser.add_argument(
        '--allow-degraded',
        action='store_true',
        help=f'exit 0 even when a run was degraded (default: exit {DEGRADED_EXIT})',
    )
    add_controller_arguments(parser, None, reference=True)
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.sweep:
        if args.bags:
            parser.error('give bags or --sweep DIR, not both')
        return sweep_pictures(args)
    if not args.bags:
        parser.error('give the bags to report on (or --sweep DIR)')
    out = Path(args.out) if args.out else Path(args.bags[0]).resolve().parent.parent
    try:
        reference = reference_kind(args.reference)
        runs, results, figures = report(args.bags, output_folder(out, '--out'), reference)
    except (ReportError, ParameterError, FileNotFoundError) as exc:
        print(f'fjedr-report: error: {exc}', file=sys.stderr)
        return 2
    degraded = {(r.scenario, r.controller): r.health for r in runs}
    table = format_table1_markdown(results, runs[0].names, reference, degraded)
    if table.count('\n') > 1:
        print(table)
    print(f'Table 1 (table1.md, table1.csv) and {len(figures)} figures written to {out}/')
    if args.json:
        print(
            strict_json(
                {
                    'out': str(out),
                    'runs': [
                        {
                            'bag': str(r.bag),
                            'controller': r.controller,
                            'scenario': r.scenario,
                            'indexes': results[r.scenario][r.controller],
                            'metrics_node': r.metrics,
                            'stale_command_episodes': r.health.stale_episodes,
                            'stale_command_seconds': r.health.stale_seconds,
                            'degraded': r.health.reasons(),
                        }
                        for r in runs
                    ],
                }
            )[0]
        )
    return degraded_status('fjedr-report', degraded, args.allow_degraded)


def sweep_pictures(args: argparse.Namespace) -> int:
    out = Path(args.out) if args.out else Path(args.sweep)
    try:
        folder = ResultFolder.open(args.sweep)
        missing = folder.missing()
        if len(missing) == folder.chunks:
            raise ParameterError(args.sweep, 'holds no finished chunk yet')
        axes = None
        if args.map:
            names = args.map.split(',')
            if len(names) != 2:
                raise ParameterError('--map', f'{args.map!r} is not two parameters X,Y')
            axes = (names[0], names[1])
        output_folder(out, '--out')
        distributions(folder, out / 'distribution.png', out / 'distribution.csv')
        written = ['distribution.png', 'distribution.csv']
        if axes or len(folder.varied) >= 2:
            robustness_map(
                folder,
                out / 'robustness_map.png',
                out / 'robustness_map.csv',
                axes,
                args.threshold,
            )
            written += ['robustness_map.png', 'robustness_map.csv']
    except ParameterError as exc:
        print(f'fjedr-report: error: {exc}', file=sys.stderr)
        return 2
    if missing:
        print(
            f'fjedr-report: {len(missing)} of {folder.chunks} chunks are not in {args.sweep} yet: '
            'these pictures are of the finished ones (fjedr-sweep --resume finishes it)',
            file=sys.stderr,
        )
    print(f'{", ".join(written)} written to {out}/')
    return 0


if __name__ == '__main__':
    sys.exit(main())
