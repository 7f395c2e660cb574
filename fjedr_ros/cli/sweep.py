"""fjedr-sweep: many runs of the single-link experiment (Monte Carlo over parameters), here or on
a Dask cluster, streamed to a result folder.

    fjedr-sweep --runs 1000 --controller fat --disturbance 60 \\
        --vary plant_simulator.motor.resistance=1.8:2.2 --vary fat_controller.gamma_p=100:200 \\
        --csv sweep.csv --figure sweep.png
    fjedr-sweep --runs 100000 --controller dafc,fat --out study/ --workers 2 \\
        --vary plant_simulator.motor.resistance=1.6:2.4 \\
        --vary plant_simulator.motor.stiffness=1050:1950
    fjedr-sweep ... --out study/ --resume          # after Ctrl-C or a lost client: what is missing
    fjedr-sweep ... --out study/ --scheduler tcp://head:8786   # an existing cluster

Each --vary NODE.PARAMETER=LOW:HIGH draws the parameter uniformly per run (one value per joint
parameters only), from the master --seed and the run's index alone: a sweep's results do not
depend on --chunk-runs, --workers or --scheduler. With several controllers every one runs the
same draws of the plant. --out DIR keeps a Parquet file per chunk (a row per run) as chunks
finish; fjedr-report --sweep DIR draws its pictures. --csv writes a row per run and controller,
--figure how the indexes spread; the last line of standard output is a JSON summary.
"""

import argparse
import signal
import sys
import tempfile
import time
from contextlib import ExitStack
from pathlib import Path
from typing import Dict, List, Optional


from ..recording.packages import ament_share
from ..studies.cluster import add_cluster_arguments, dask_client
from ..core.config import PLANT_NODE, ExperimentConfig
from ..reports.json_lines import strict_json
from ..core.output_paths import output_file
from ..core.errors import ParameterError, SimulationError
from ..core.sweep_plan import SweepPlan, Variation
from ..core.sweep_store import ResultFolder, fill
from ..studies.paper import DisturbanceOptions, default_params, disturbance_overrides
from .options import add_controller_arguments, controller_kinds
from ..reports.sweep import histograms, summary, write_long_csv

DEFAULT_CHUNK_RUNS = 1000


def parse_arguments(argv: Optional[List[str]]) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog='fjedr-sweep',
        description=__doc__.split('\n\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split('\n\n', 1)[1],
    )
    p.add_argument('--runs', type=int, default=100)
    add_controller_arguments(p, 'fat')
    p.add_argument('--params', action='append', metavar='FILE')
    p.add_argument('--duration', type=float, default=30.0)
    p.add_argument('--disturbance', type=float, metavar='VOLTS')
    p.add_argument('--disturbance-time', type=float, metavar='S')
    p.add_argument('--vary', action='append', default=[], metavar='NODE.PARAMETER=LOW:HIGH')
    p.add_argument('--seed', type=int, default=0, help='the master seed (>= 0)')
    p.add_argument(
        '--chunk-runs',
        type=int,
        default=DEFAULT_CHUNK_RUNS,
        metavar='N',
        help=f'runs per chunk, one vectorized batch (default {DEFAULT_CHUNK_RUNS})',
    )
    p.add_argument('--out', metavar='DIR', help='the result folder: a Parquet file per chunk')
    p.add_argument(
        '--resume',
        action='store_true',
        help='finish the sweep that --out holds (same arguments): only missing chunks run',
    )
    p.add_argument('--no-progress', action='store_true', help='no progress bar on stderr')
    p.add_argument('--csv', metavar='FILE', help='a row per run and controller')
    p.add_argument('--figure', metavar='FILE', help='histograms of max |e| and RMS e')
    add_cluster_arguments(p)
    args = p.parse_args(argv)
    if args.resume and not args.out:
        p.error('--resume needs --out DIR, the folder to finish')
    return args


def make_plan(args: argparse.Namespace) -> SweepPlan:
    kinds = controller_kinds(args.controller, ('fat',)) or ()
    base = ExperimentConfig.from_files(args.params or default_params(), package_share=ament_share)
    options = DisturbanceOptions(args.disturbance, args.disturbance_time)
    config = base.with_overrides({PLANT_NODE: disturbance_overrides(base.n, options)})
    variations = tuple(Variation.parse(text) for text in args.vary)
    return SweepPlan(
        config, tuple(kinds), variations, args.runs, args.seed, args.duration, args.chunk_runs
    )


def _progress_bar(total: int, initial: int, disabled: bool):
    from tqdm import tqdm

    return tqdm(
        total=total,
        initial=initial,
        unit='run',
        desc='fjedr-sweep',
        file=sys.stderr,
        disable=disabled,
        mininterval=0.5,
        smoothing=0.1,
    )


def main(argv: Optional[List[str]] = None) -> int:
    args = parse_arguments(argv)
    # SIGINT stops a sweep resumably (below) even where it was started with SIGINT ignored, as a
    # non-interactive shell starts a command with `&` and Python then leaves it ignored: there a
    # `kill -INT` went unheard and the sweep ran to its end
    signal.signal(signal.SIGINT, signal.default_int_handler)
    folder: Optional[ResultFolder] = None
    with ExitStack() as stack:
        try:
            if args.csv:
                output_file(args.csv, '--csv')  # before the runs: they are not lost for it
            plan = make_plan(args)
            client = stack.enter_context(
                dask_client(args.workers, args.scheduler, args.connect_timeout)
            )
            path = args.out or stack.enter_context(tempfile.TemporaryDirectory()) + '/sweep'
            try:
                folder = ResultFolder.create(path, plan, args.resume)
            except OSError as exc:  # /proc, a read-only file system, a file on the way
                raise ParameterError(
                    '--out',
                    f'is {path}: the result folder cannot be made there '
                    f'({exc.strerror or exc}); choose another',
                ) from None
            missing = folder.missing()
            done_runs = plan.runs - sum(folder.chunk_rows(i) for i in missing)
            bar = stack.enter_context(_progress_bar(plan.runs, done_runs, args.no_progress))
            computed = []

            def finished(index: int, runs: int) -> None:
                computed.append(runs)
                bar.update(runs)

            started = time.perf_counter()
            fill(folder, plan, client, finished)
            wall = time.perf_counter() - started
            bar.close()
        except (ParameterError, SimulationError) as exc:
            print(f'fjedr-sweep: error: {exc}', file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            if args.out and folder is not None:
                left = len(folder.missing())
                print(
                    f'fjedr-sweep: interrupted: {folder.chunks - left} of {folder.chunks} chunks '
                    f'are in {args.out}; finish with the same command and --resume',
                    file=sys.stderr,
                )
            else:
                print('fjedr-sweep: interrupted: nothing written', file=sys.stderr)
            return 130
        if args.csv:
            write_long_csv(folder, args.csv)
        if args.figure:
            histograms(folder, args.figure)
        return print_summary(plan, folder, computed, wall, args)


def print_summary(
    plan: SweepPlan,
    folder: ResultFolder,
    computed: List[int],
    wall: float,
    args: argparse.Namespace,
) -> int:
    """The spread of the indexes over the whole folder, the share of its runs that failed and the
    time of what this call computed; the exit status: 1 if every run of a controller failed."""
    spread = summary(folder)
    simulations = sum(computed) * len(plan.kinds)
    out: Dict[str, object] = {
        'controller': plan.kinds[0] if len(plan.kinds) == 1 else list(plan.kinds),
        'runs': plan.runs,
        'chunks': plan.chunks,
        'chunks_computed': len(computed),
        'wall_s': wall,
        'window': list(plan.window),
        'out': str(Path(args.out).resolve()) if args.out else None,
        'workers': args.workers,
        'scheduler': args.scheduler,
    }
    if simulations:
        out['wall_per_run_ms'] = 1e3 * wall / simulations
    if len(plan.kinds) == 1:
        out.update(spread[plan.kinds[0]])
    else:
        out['controllers'] = spread
    failed = {kind: s['failed'] for kind, s in spread.items() if s['failed']}
    out['failed'] = failed
    out['failed_share'] = {kind: s['failed'] / s['runs'] for kind, s in spread.items()}
    print(
        f'{simulations} runs of {plan.duration:g} s: {len(computed)} of {plan.chunks} chunks '
        f'computed in {wall:.2f} s'
        + (f' ({out["wall_per_run_ms"]:.2f} ms per run)' if 'wall_per_run_ms' in out else '')
        + (
            '; runs that failed (plant non-finite, or controller fault): '
            + ', '.join(f'{k} {n} of {spread[k]["runs"]}' for k, n in failed.items())
            if failed
            else ''
        )
    )
    print(strict_json(out)[0])
    lost = [kind for kind, s in spread.items() if s['runs'] and s['failed'] == s['runs']]
    for kind in lost:
        print(
            f'fjedr-sweep: error: every run of {kind} failed (its plant went non-finite or its '
            'controller faulted): no index to report; fjedr-sim with the same parameter files '
            'names the cause of one; check the parameters and the --vary ranges',
            file=sys.stderr,
        )
    return 1 if lost else 0


if __name__ == '__main__':
    sys.exit(main())
