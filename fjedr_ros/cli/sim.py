"""fjedr-sim: the paper's experiment on the numerical core, without ROS.

    fjedr-sim --controller fat --disturbance 60 --csv run.csv
    fjedr-sim --compare            # every controller, with and without the disturbance: Table 1
    fjedr-sim --compare --controller fat,pid --reference pid

The indexes are printed as one JSON object per controller, the last on the last line of
standard output. Invalid
parameters stop the run with a message naming the parameter and its file, exit status 2.
"""

import argparse
import sys
from typing import List, Optional

import numpy as np

from ..core.config import PLANT_NODE
from ..core.errors import ParameterError, SimulationError
from ..core.output_paths import output_file, output_folder
from ..studies.paper import DisturbanceOptions, compare, default_params, single
from .options import add_controller_arguments, controller_kinds, reference_kind
from ..reports.json_lines import strict_json
from ..reports.tables import format_table1_markdown


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='fjedr-sim', description=__doc__.split('\n\n')[0])
    add_controller_arguments(
        p, 'fat; with --compare, every one the parameter files give a section', reference=True
    )
    p.add_argument(
        '--params',
        action='append',
        metavar='FILE',
        help='ROS 2 parameter file (repeatable; later files override; '
        'default: the shipped params/single_link.yaml)',
    )
    p.add_argument('--duration', type=float, default=30.0, metavar='S')
    p.add_argument(
        '--disturbance', type=float, metavar='VOLTS', help='step disturbance amplitude (0: none)'
    )
    p.add_argument('--disturbance-time', type=float, metavar='S')
    p.add_argument('--disturbance-entry', choices=('armature', 'command'))
    p.add_argument('--csv', metavar='FILE', help='write one row per sample')
    p.add_argument(
        '--compare',
        action='store_true',
        help='the controllers without and with the disturbance: Table 1',
    )
    p.add_argument(
        '--figures',
        metavar='DIR',
        help='with --compare: write Table 1 (Markdown, CSV) and Figures 4-11 (PNG) into DIR',
    )
    return p


def _check_outputs(args: argparse.Namespace) -> None:
    """Where the run writes, before it is computed (core/output_paths.py)."""
    if args.figures and not args.compare:
        raise ParameterError('--figures', "draws Table 1's comparison: use it with --compare")
    if args.figures:
        output_folder(args.figures, '--figures')
    if args.csv:
        output_file(args.csv, '--csv')


def main(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not (args.duration > 0 and np.isfinite(args.duration)):
        parser.error('--duration must be a positive number of seconds')
    options = DisturbanceOptions(args.disturbance, args.disturbance_time, args.disturbance_entry)
    try:
        _check_outputs(args)
        paths = args.params or default_params()
        return _compare(args, paths, options) if args.compare else _runs(args, paths, options)
    except ParameterError as exc:
        print(f'fjedr-sim: error: {exc}', file=sys.stderr)
        return 2
    except (SimulationError, FileNotFoundError) as exc:
        print(f'fjedr-sim: error: {exc}', file=sys.stderr)
        return 1


def _compare(args: argparse.Namespace, paths, options: DisturbanceOptions) -> int:
    """--compare: Table 1 of the controllers, the figures; 1 if a run diverged."""
    kinds = controller_kinds(args.controller)
    reference = reference_kind(args.reference)
    table = compare(paths, args.duration, options, args.csv, args.figures, kinds, reference)
    print(
        f'Table 1: indexes over {table.window[0]:g} <= t <= {table.window[1]:g} s; the '
        'paper reports the disturbance scenario'
    )
    print(format_table1_markdown(table.results, table.joint_names, reference))
    if args.figures:
        print(f'Table 1 and {len(table.figures)} figures written to {args.figures}/')
    line, diverged = strict_json(
        {'window': list(table.window), 'joint_names': table.joint_names, 'results': table.results}
    )
    print(line)
    return _diverged(diverged)


def _runs(args: argparse.Namespace, paths, options: DisturbanceOptions) -> int:
    """One run per controller, its indexes a JSON line each; 1 if one diverged."""
    kinds = controller_kinds(args.controller, ('fat',)) or ()
    if args.csv and len(kinds) > 1:
        raise ParameterError('--csv', 'takes one controller\'s run; use --compare --csv')
    status = 0
    for kind in kinds:
        run = single(paths, kind, args.duration, options, args.csv)
        plant = run.config.nodes[PLANT_NODE]
        print(
            f'{kind}: {args.duration:g} s, disturbance {plant["disturbance.kind"]} '
            f'({plant["disturbance.entry"]} entry)',
            file=sys.stderr,
        )
        line, diverged = strict_json(
            {
                'controller': kind,
                'joint_names': plant['joint_names'],
                'window': list(run.window),
                **run.indexes,
            }
        )
        print(line)
        status = _diverged(diverged, kind) or status
    return status


def _diverged(places: List[str], kind: Optional[str] = None) -> int:
    """1, said on standard error, if a run's indexes were not finite (it diverged); else 0."""
    if not places:
        return 0
    who = f'the {kind} run' if kind else 'a run'
    print(
        f'fjedr-sim: error: {who} diverged: its indexes are not finite '
        f'({", ".join(places)}; null in the JSON line)',
        file=sys.stderr,
    )
    return 1


if __name__ == '__main__':
    sys.exit(main())
