"""fjedr-tune: tune controllers alike (one optimizer, one budget), then judge them on held-out
scenarios.

    fjedr-tune                          # dafc, fat, pd, pid; population 64, 30 generations
    fjedr-tune --controller fat,pid --population 32 --generations 10 --out results/tune

Each controller's free parameters (its plug-in's `tunable`, with their bounds) are searched by
differential evolution (scipy, fixed seed, no early stop) on a set of scenarios (a 40 V step
at 10 s, a 6 V step at the armature, a 30 V step on 3 plants drawn), all seen through the rig's
sensor (counts, noise, the 20 Hz velocity filter); a member whose voltage jitters beyond a
tenth of u_max is out. Every generation is one vectorized batch of single-link runs per scenario
(with --workers or --scheduler, a batch per Dask worker, as fjedr-sweep's chunks). The tuned and
the shipped values are then run on held-out scenarios: the paper's 60 V step, no disturbance,
an 80 V step at 20 s, and 100 plants with their parameters spread. Writes tuned.yaml (a
parameter file every command accepts), tuning.md, held_out.csv, convergence.png and tuning.json
into --out; prints the tables and, on the last line, a JSON summary.
"""

import argparse
import sys
import time
from pathlib import Path
from typing import List, Optional

from ..studies.cluster import add_cluster_arguments, dask_client
from ..core.errors import ParameterError, SimulationError
from ..core.output_paths import output_folder
from ..reports.json_lines import strict_json
from ..core.tuning import Budget, held_out, jitter_limit, tune
from ..studies.paper import default_params, load_config
from .options import add_controller_arguments, controller_kinds
from ..reports.tuning import held_out_markdown, tuning_markdown, write_outputs

DEFAULT_CONTROLLERS = ('dafc', 'fat', 'pd', 'pid')


def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(prog='fjedr-tune', description=__doc__.split('\n\n')[0])
    add_controller_arguments(p, ','.join(DEFAULT_CONTROLLERS))
    p.add_argument('--params', action='append', metavar='FILE')
    p.add_argument('--population', type=int, default=Budget.population)
    p.add_argument('--generations', type=int, default=Budget.generations)
    p.add_argument('--seed', type=int, default=Budget.seed)
    p.add_argument(
        '--out', metavar='DIR', help='where to write (default: results/tune-<date-time>)'
    )
    add_cluster_arguments(p)
    args = p.parse_args(argv)
    out = Path(args.out) if args.out else Path('results') / time.strftime('tune-%Y%m%d-%H%M%S')
    try:
        output_folder(out, '--out')
        kinds = controller_kinds(args.controller, DEFAULT_CONTROLLERS) or ()
        budget = Budget(args.population, args.generations, args.seed)
        base = load_config(args.params or default_params())
        for kind in kinds:
            base.controller_params(kind)
        results, rows = [], []
        with dask_client(args.workers, args.scheduler, args.connect_timeout) as client:
            for kind in kinds:
                print(
                    f'{kind}: tuning, {budget.simulations()} simulations ...',
                    file=sys.stderr,
                    flush=True,
                )
                result = tune(base, kind, budget, clock=time.perf_counter, client=client)
                results.append(result)
                rows += held_out(base, result, client=client)
        files = write_outputs(out, results, rows, budget, base.n, jitter_limit(base))
    except (ParameterError, SimulationError) as exc:
        print(f'fjedr-tune: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('fjedr-tune: interrupted: nothing written', file=sys.stderr)
        return 130
    print(tuning_markdown(results, budget))
    print()
    print(held_out_markdown(rows))
    print(f'written to {out}/: ' + ', '.join(Path(f).name for f in files.values()))
    print(
        strict_json(
            {
                'out': str(out),
                'budget': vars(budget),
                'tuned': {r.kind: r.tuned for r in results},
                'cost': {
                    r.kind: {'tuned': r.best_cost, 'shipped': r.shipped_cost} for r in results
                },
                'simulations': {r.kind: r.simulations for r in results},
                'jitter': {
                    r.kind: {'tuned': r.tuned_jitter, 'shipped': r.shipped_jitter} for r in results
                },
                'seconds': {r.kind: r.seconds for r in results},
            }
        )[0]
    )
    return 0


if __name__ == '__main__':
    sys.exit(main())
