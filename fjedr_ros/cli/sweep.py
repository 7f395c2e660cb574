"""fjedr-sweep: many runs of the single-link experiment at once (Monte Carlo over parameters).

    fjedr-sweep --runs 1000 --controller fat --disturbance 60 \\
        --vary plant_simulator.motor.resistance=1.8:2.2 --vary fat_controller.gamma_p=100:200 \\
        --csv sweep.csv --figure sweep.png
    fjedr-sweep --runs 1000 --controller fat,pid --vary plant_simulator.motor.resistance=1.8:2.2

Each --vary NODE.PARAMETER=LOW:HIGH draws the parameter uniformly per run (one value per joint
parameters only); with several controllers every one runs the same draws of the plant. Writes
one row of indexes per run and controller (CSV) and a figure of how they spread; the last line of
standard output is a JSON summary with the wall time per run.
"""

import argparse
import json
import sys
import time
from typing import Dict, List, Optional, Tuple

import numpy as np

from ..core.config import PLANT_NODE, ExperimentConfig, controller_node
from ..core.errors import ParameterError, SimulationError
from ..core.metrics import INDEX_NAMES
from ..core.sweep import run_sweep
from ..study import (
    add_controller_arguments,
    controller_kinds,
    DisturbanceOptions,
    default_params,
    disturbance_overrides,
)
from ..tables import controller_label


def parse_variation(text: str) -> Tuple[str, str, float, float]:
    try:
        name, bounds = text.split('=', 1)
        node, parameter = name.split('.', 1)
        low, high = (float(x) for x in bounds.split(':'))
    except ValueError:
        raise ParameterError('--vary', f'{text!r} is not NODE.PARAMETER=LOW:HIGH') from None
    if not (np.isfinite(low) and np.isfinite(high) and low <= high):
        raise ParameterError('--vary', f'{text!r}: LOW and HIGH must be finite with LOW <= HIGH')
    return node, parameter, low, high


def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(prog='fjedr-sweep', description=__doc__.split('\n\n')[0])
    p.add_argument('--runs', type=int, default=100)
    add_controller_arguments(p, 'fat')
    p.add_argument('--params', action='append', metavar='FILE')
    p.add_argument('--duration', type=float, default=30.0)
    p.add_argument('--disturbance', type=float, metavar='VOLTS')
    p.add_argument('--disturbance-time', type=float, metavar='S')
    p.add_argument('--vary', action='append', default=[], metavar='NODE.PARAMETER=LOW:HIGH')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--csv', metavar='FILE')
    p.add_argument('--figure', metavar='FILE')
    args = p.parse_args(argv)
    if args.runs < 1:
        p.error('--runs must be at least 1')
    if not (args.duration > 0 and np.isfinite(args.duration)):
        p.error('--duration must be a positive number of seconds')
    try:
        kinds = controller_kinds(args.controller, ('fat',)) or ()
        paths = args.params or default_params()
        base = ExperimentConfig.from_files(paths)
        options = DisturbanceOptions(args.disturbance, args.disturbance_time)
        config = base.with_overrides({PLANT_NODE: disturbance_overrides(base.n, options)})
        rng = np.random.default_rng(args.seed)
        variations: Dict[str, Dict[str, np.ndarray]] = {}
        columns: List[Tuple[str, np.ndarray]] = []
        for text in args.vary:
            node, parameter, low, high = parse_variation(text)
            variations.setdefault(node, {})[parameter] = rng.uniform(low, high, args.runs)
            columns.append((f'{node}.{parameter}', variations[node][parameter]))
        nodes = {PLANT_NODE} | {controller_node(k) for k in kinds}
        for node in variations:
            if node not in nodes:
                raise ParameterError(
                    f'--vary {node}',
                    f'is not the plant nor a controller of this sweep ({", ".join(kinds)})',
                )
        started = time.perf_counter()
        by_kind = {}
        for kind in kinds:
            by_kind[kind], window, _ = run_sweep(
                config, kind, args.runs, variations, args.duration
            )
        wall = time.perf_counter() - started
    except (ParameterError, SimulationError) as exc:
        print(f'fjedr-sweep: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('fjedr-sweep: interrupted: nothing written', file=sys.stderr)
        return 130
    if args.csv:
        header = ['run', 'controller'] + [c for c, _ in columns] + list(INDEX_NAMES)
        lines = [','.join(header)]
        for kind, indexes in by_kind.items():
            for i in range(args.runs):
                numbers = [v[i] for _, v in columns] + [indexes[k][i] for k in INDEX_NAMES]
                lines.append(','.join([str(i), kind] + [f'{x:.10g}' for x in numbers]))
        with open(args.csv, 'w', encoding='utf-8') as f:
            f.write('\n'.join(lines) + '\n')
    if args.figure:
        import matplotlib

        matplotlib.use('Agg')
        import matplotlib.pyplot as plt

        from ..figures import controller_colour

        fig, axes = plt.subplots(1, 2, figsize=(9, 3.4), constrained_layout=True)
        for ax, key, label in zip(axes, ('max_abs_e', 'rms_e'), ('max |e| (rad)', 'RMS e (rad)')):
            for position, (kind, indexes) in enumerate(by_kind.items()):
                ax.hist(
                    indexes[key],
                    bins=min(50, max(5, args.runs // 10)),
                    color=controller_colour(kind, position),
                    alpha=0.8 if len(by_kind) == 1 else 0.5,
                    label=controller_label(kind),
                )
            if len(by_kind) > 1:
                ax.legend(fontsize=8)
            ax.set_xlabel(f'{label}, {window[0]:g} ≤ t ≤ {window[1]:g} s')
            ax.set_ylabel('runs')
            ax.grid(alpha=0.3)
        fig.suptitle(
            f'{", ".join(map(controller_label, kinds))}: {args.runs} runs, varied: '
            + (', '.join(c for c, _ in columns) or 'nothing'),
            fontsize=9,
        )
        fig.savefig(args.figure, dpi=110)
        plt.close(fig)
    runs = args.runs * len(kinds)
    summary = {
        'controller': kinds[0] if len(kinds) == 1 else list(kinds),
        'runs': args.runs,
        'wall_s': wall,
        'wall_per_run_ms': 1e3 * wall / runs,
        'window': list(window),
    }

    def spread(indexes):
        return {
            key: {
                'min': float(indexes[key].min()),
                'median': float(np.median(indexes[key])),
                'max': float(indexes[key].max()),
            }
            for key in ('max_abs_e', 'rms_e')
        }

    if len(kinds) == 1:
        summary.update(spread(by_kind[kinds[0]]))
    else:
        summary['controllers'] = {kind: spread(indexes) for kind, indexes in by_kind.items()}
    print(
        f'{runs} runs of {args.duration:g} s in {wall:.2f} s '
        f'({summary["wall_per_run_ms"]:.2f} ms per run)'
    )
    print(json.dumps(summary))
    return 0


if __name__ == '__main__':
    sys.exit(main())
