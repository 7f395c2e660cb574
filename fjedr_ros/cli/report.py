"""fjedr-report: Table 1 and Figures 4-11 from recorded bags, not from an in-memory run.

    fjedr-report results/<run>/bags/*  [--out DIR] [--json]

Each bag is one run (one controller, one scenario), as fjedr-experiment records them; the
library (fjedr_ros.report) says how a bag is read. Table 1 has a column per controller found in
the bags; a controller's kind comes from its bag, so a plug-in's runs are reported whether or not
the plug-in is installed where the report is made.
"""

import argparse
import json
import sys
from pathlib import Path
from typing import List, Optional

from ..core.errors import ParameterError
from ..report import ReportError, report
from ..study import add_controller_arguments, reference_kind
from ..tables import format_table1_markdown


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog='fjedr-report', description=__doc__.split('\n\n')[0])
    parser.add_argument('bags', nargs='+', metavar='BAG', help='rosbag2 bag folders, one per run')
    parser.add_argument('--out', metavar='DIR', help='where to write (default: beside the bags)')
    parser.add_argument(
        '--json', action='store_true', help='also print every run and its indexes as one JSON line'
    )
    add_controller_arguments(parser, None, reference=True)
    args = parser.parse_args(argv)
    out = Path(args.out) if args.out else Path(args.bags[0]).resolve().parent.parent
    try:
        reference = reference_kind(args.reference)
        runs, results, figures = report(args.bags, out, reference)
    except (ReportError, ParameterError, FileNotFoundError) as exc:
        print(f'fjedr-report: error: {exc}', file=sys.stderr)
        return 2
    table = format_table1_markdown(results, runs[0].names, reference)
    if table.count('\n') > 1:
        print(table)
    print(f'Table 1 (table1.md, table1.csv) and {len(figures)} figures written to {out}/')
    if args.json:
        print(
            json.dumps(
                {
                    'out': str(out),
                    'runs': [
                        {
                            'bag': str(r.bag),
                            'controller': r.controller,
                            'scenario': r.scenario,
                            'indexes': results[r.scenario][r.controller],
                            'metrics_node': r.metrics,
                        }
                        for r in runs
                    ],
                }
            )
        )
    return 0


if __name__ == '__main__':
    sys.exit(main())
