"""fjedr-bounds: the paper's stability bounds against simulated runs.

    fjedr-bounds                         # DAFC and FAT, without and with the disturbance
    fjedr-bounds --sigma 0.01 --figures DIR --markdown bounds.md

For each run it estimates what the bounds need from the run itself (delta, eps_c, eps_phi,
||W_phi||), evaluates beta (eq. 32) and eqs. (57)-(59), and says whether the run enters and stays
in the bound and how tight it is (bound / observed). Where a premise fails it says so.
"""

import argparse
import sys
from pathlib import Path
from typing import List, Optional

from ..reports.bounds import figures, markdown, runs
from ..reports.json_lines import strict_json
from ..core.errors import ParameterError
from ..core.output_paths import output_file, output_folder
from ..core.controllers.plugin import PAPER_KINDS
from ..studies.paper import SCENARIOS, default_params


def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(prog='fjedr-bounds', description=__doc__.split('\n\n')[0])
    p.add_argument('--params', action='append', metavar='FILE')
    # the paper's bounds, eqs. (32) and (57), are the DAFC's and the FAT's
    p.add_argument('--controller', choices=PAPER_KINDS + ('both',), default='both')
    p.add_argument('--scenario', choices=SCENARIOS + ('both',), default='both')
    p.add_argument(
        '--sigma', type=float, help="the FAT's sigma-modification (default: the parameter file's)"
    )
    p.add_argument('--duration', type=float, default=30.0)
    p.add_argument(
        '--figures', metavar='DIR', help='one figure per run: the norm against its bound'
    )
    p.add_argument('--markdown', metavar='FILE', help='also write the table as Markdown')
    args = p.parse_args(argv)
    controllers = PAPER_KINDS if args.controller == 'both' else (args.controller,)
    scenarios = SCENARIOS if args.scenario == 'both' else (args.scenario,)
    try:
        if args.figures:
            output_folder(args.figures, '--figures')
        if args.markdown:
            output_file(args.markdown, '--markdown')
        rows = list(
            runs(
                args.params or default_params(), controllers, scenarios, args.sigma, args.duration
            )
        )
    except ParameterError as exc:
        print(f'fjedr-bounds: error: {exc}', file=sys.stderr)
        return 2
    table = markdown(rows)
    print(table)
    if args.figures:
        figures(rows, args.figures)
    if args.markdown:
        Path(args.markdown).write_text(table + '\n', encoding='utf-8')
    lines = [strict_json({'scenario': s, **c.summary()})[0] for s, c in rows]
    print('[' + ', '.join(lines) + ']')
    return 0


if __name__ == '__main__':
    sys.exit(main())
