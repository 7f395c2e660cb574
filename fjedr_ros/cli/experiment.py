"""fjedr-experiment: the paper's experiment over real topics, each node its own OS process.

    fjedr-experiment                       # every controller, without and with the disturbance
    fjedr-experiment --controller fat --timing realtime --duration 20
    fjedr-experiment --controller fat,smc --params params/single_link.yaml --params smc.yaml
    fjedr-experiment --container           # every node in one process (nodes/container.py)
    fjedr-experiment --side rig --rig serial --domain-id 7 --peer control-pc      # two machines:
    fjedr-experiment --side control --rig serial --domain-id 7 --peer rig-pc      # one each

ROS `launch` is not available here, so this command does its job (fjedr_ros.launch): it validates
the parameters, starts every node with its parameter files in an isolated ROS_DOMAIN_ID (LOCALHOST
discovery), waits until every topic of the graph is matched, starts the plant, shows progress, and
at the end stops every process (SIGINT, then SIGTERM, then SIGKILL). If a node dies it names it,
shows the tail of its log and exits 1. Every run is recorded by the recorder node into a rosbag2
bag: <out>/bags/<scenario>_<controller> (out: results/<date-time> unless --out), which fjedr-report
reads. It prints Table 1 beside the paper's values and where the files are; --json adds every
index as one JSON line.

On two machines (docs/two_machines.md) each runs its half with --side: rig (the plant simulator
or the hardware bridge, and the device emulator) or control (trajectory, controller, metrics,
recorder: the bags are there). Both wait for the whole graph and for the other side to be at the
same run with the same parameters; the control side then starts the plant. Discovery: the other
machine by --peer (ROS_STATIC_PEERS), else multicast on the subnet. Each side exits 0 when its half
ran every run to its end, 1 when a node died, the graph did not connect or the other side left.
"""

import argparse
import signal
import sys
import time
from pathlib import Path
from typing import Any, List, Optional

from ..core.declarations.recorder import STORAGE_FORMATS
from ..core.errors import ParameterError
from ..core.output_paths import output_folder
from ..launch.experiment import ExperimentOutcome, run_experiments
from ..launch.plan import ExperimentOptions
from ..launch.run_plan import RIGS, TIMINGS
from ..launch.two_machines import SIDES
from ..launch.processes import LaunchError, stop_on_signals
from ..studies.paper import SCENARIOS, DisturbanceOptions
from .options import add_controller_arguments, controller_kinds, reference_kind
from ..reports.json_lines import strict_json
from ..reports.tables import DEGRADED_EXIT, degraded_status, format_table1_markdown


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='fjedr-experiment', description=__doc__.split('\n\n')[0])
    add_controller_arguments(p, 'every one the parameter files give a section', reference=True)
    _add_run_options(p.add_argument_group('the run'))
    _add_output_options(p.add_argument_group('what it leaves'))
    _add_machine_options(p.add_argument_group('the graph: its domain, one machine or two'))
    return p


def _add_run_options(p: Any) -> None:
    p.add_argument(
        '--params',
        action='append',
        metavar='FILE',
        help='ROS 2 parameter file (repeatable; later files override; '
        'default: params/single_link.yaml)',
    )
    p.add_argument(
        '--timing',
        choices=TIMINGS,
        help='lockstep (default with the simulator) or realtime (the only timing of a rig)',
    )
    p.add_argument(
        '--rig',
        choices=RIGS,
        default='simulator',
        help='simulator: plant_simulator; emulator: hardware_bridge to fjedr-rig-emulator; '
        'firmware: hardware_bridge to the reference firmware on simavr (docs/firmware.md); '
        'serial: hardware_bridge to the board on hardware_bridge.port (docs/hardware.md)',
    )
    p.add_argument(
        '--firmware',
        default='firmware/build',
        metavar='DIR',
        help='--rig firmware: the folder `make firmware` builds (default firmware/build)',
    )
    p.add_argument('--duration', type=float, default=30.0, metavar='S')
    p.add_argument(
        '--scenario',
        choices=SCENARIOS + ('both',),
        default='both',
        help='nominal (no disturbance), disturbance, or both',
    )
    p.add_argument(
        '--disturbance',
        type=float,
        metavar='VOLTS',
        help='step amplitude for the disturbance scenario',
    )
    p.add_argument('--disturbance-time', type=float, metavar='S')
    p.add_argument('--disturbance-entry', choices=('armature', 'command'))
    p.add_argument(
        '--container',
        action='store_true',
        help='run every node in one process, as a ROS 2 component container does: the fastest '
        'lock-step graph; a fault in one node then stops them all (docs/lockstep_graph.md)',
    )


def _add_output_options(p: Any) -> None:
    p.add_argument(
        '--out',
        metavar='DIR',
        help='folder for the bags and node logs (default: results/<date-time>)',
    )
    p.add_argument('--no-record', action='store_true', help='do not record bags')
    p.add_argument(
        '--live',
        type=int,
        nargs='?',
        const=8765,
        metavar='PORT',
        help='serve the run live to Foxglove (docs/live_view.md) on ws://127.0.0.1:PORT '
        '(default 8765)',
    )
    p.add_argument(
        '--storage', choices=STORAGE_FORMATS, default='mcap', help='bag storage (default: mcap)'
    )
    p.add_argument(
        '--json', action='store_true', help='also print every index and run as one JSON line'
    )
    p.add_argument(
        '--allow-degraded',
        action='store_true',
        help=f'exit 0 even when a run was degraded (default: exit {DEGRADED_EXIT}, a line per '
        'reason)',
    )


def _add_machine_options(p: Any) -> None:
    p.add_argument(
        '--domain-id',
        type=int,
        metavar='N',
        help='ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID if set, else a random one, 1-101)',
    )
    p.add_argument(
        '--side',
        choices=SIDES,
        default='all',
        help='all: every node here (default); rig or control: this machine\'s half of a '
        'two-machine run (docs/two_machines.md)',
    )
    p.add_argument(
        '--peer',
        action='append',
        metavar='HOST',
        help='with --side: the other machine\'s address or name (repeatable; ROS_STATIC_PEERS); '
        'without it, discovery by multicast on the subnet',
    )
    p.add_argument(
        '--graph-timeout',
        type=float,
        default=60.0,
        metavar='S',
        help='how long to wait for the whole graph, on two machines for the other side '
        '(default: 60 s)',
    )


def experiment_options(args: argparse.Namespace) -> ExperimentOptions:
    """The runs the options ask for (ParameterError naming a bad one)."""
    return ExperimentOptions(
        controllers=controller_kinds(args.controller),
        scenarios=SCENARIOS if args.scenario == 'both' else (args.scenario,),
        params=tuple(args.params or ()),
        timing=args.timing,
        rig=args.rig,
        firmware=args.firmware,
        duration=args.duration,
        disturbance=DisturbanceOptions(
            args.disturbance, args.disturbance_time, args.disturbance_entry
        ),
        record=not args.no_record,
        live=args.live,
        storage=args.storage,
        container=args.container,
        domain_id=args.domain_id,
        side=args.side,
        peers=tuple(args.peer or ()),
        graph_timeout=args.graph_timeout,
    )


def print_outcome(
    args: argparse.Namespace, outcome: ExperimentOutcome, out: Path, reference: str
) -> None:
    """Table 1, where the logs and bags are, and (--json) every index as one line."""
    results = outcome.results
    if results:
        print(f'Table 1 over the ROS graph ({outcome.timing}), indexes over the metrics window:')
        print(format_table1_markdown(results, outcome.joint_names, reference, outcome.degraded))
    print(
        f'node logs: {out / "logs"}'
        + (f'; bags: {out / "bags"}' if outcome.bags else '')
        + ('; the bags are on the control side' if args.side == 'rig' else '')
    )
    if args.json:
        print(
            strict_json(
                {
                    'timing': outcome.timing,
                    'side': args.side,
                    'domain_id': outcome.domain_id,
                    'bags': [str(b) for b in outcome.bags],
                    'results': results,
                    'runs': outcome.runs,
                }
            )[0]
        )


def main(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.live is not None and not 0 <= args.live <= 65535:
        parser.error(f'--live: the port is 0..65535 (0: any free one), not {args.live}')
    out = Path(args.out) if args.out else Path('results') / time.strftime('%Y%m%d-%H%M%S')
    stop_on_signals()
    try:
        options = experiment_options(args)
        reference = reference_kind(args.reference)
        outcome = run_experiments(options, output_folder(out, '--out'))
    except ParameterError as exc:
        print(f'fjedr-experiment: error: {exc}', file=sys.stderr)
        return 2
    except LaunchError as exc:
        print(f'\nfjedr-experiment: error: {exc}', file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:  # Ctrl-C, or Stopped by SIGTERM or SIGHUP
        signum = getattr(exc, 'signum', signal.SIGINT)
        print(
            f'\nfjedr-experiment: interrupted ({signal.Signals(signum).name}); every node stopped',
            file=sys.stderr,
        )
        return 128 + signum
    print_outcome(args, outcome, out, reference)
    return degraded_status('fjedr-experiment', outcome.degraded, args.allow_degraded)


if __name__ == '__main__':
    sys.exit(main())
