"""fjedr-sim: the paper's experiment on the numerical core, without ROS.

    fjedr-sim --controller fat --disturbance 60 --csv run.csv
    fjedr-sim --compare            # both controllers, with and without the disturbance: Table 1

The indexes are printed as one JSON object on the last line of standard output. Invalid
parameters stop the run with a message naming the parameter and its file, exit status 2.
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np

from .core.config import PLANT_NODE, ExperimentConfig
from .core.errors import ParameterError, SimulationError
from .core.simulation import run_experiment
from .tables import format_table1_markdown, write_table1

CONTROLLERS = ('dafc', 'fat')
SCENARIOS = ('nominal', 'disturbance')


def params_dir():
    """The shipped params/: beside the package in a checkout, under share/fjedr_ros when installed."""
    here = Path(__file__).resolve().parent
    for candidate in (here.parent / 'params', Path(sys.prefix) / 'share' / 'fjedr_ros' / 'params'):
        if (candidate / 'single_link.yaml').is_file():
            return candidate
    raise FileNotFoundError('cannot find the fjedr_ros params/ folder; pass --params FILE')


def default_params():
    return [params_dir() / 'single_link.yaml']


def disturbance_overrides(n, volts=None, time=None, entry=None):
    """Plant parameter overrides from the command-line disturbance options."""
    out = {}
    if volts is not None:
        out['disturbance.kind'] = 'step' if volts != 0.0 else 'none'
        out['disturbance.amplitude'] = [float(volts)] * n
    if time is not None:
        out['disturbance.time'] = [float(time)] * n
    if entry is not None:
        out['disturbance.entry'] = entry
    return out


def load_config(paths, plant_overrides=None):
    base = ExperimentConfig.from_files(paths)
    if not plant_overrides:
        return base
    return ExperimentConfig.from_files(paths, {PLANT_NODE: plant_overrides})


def write_csv(path, result, joint_names):
    columns = ['t']
    data = [result.t[:, None]]
    for label, values in (('q_d', result.q_d), ('q', result.q), ('e', result.e), ('u', result.u),
                          ('v', result.v), ('phi_hat', result.estimate)):
        columns += [f'{label}_{j}' for j in joint_names]
        data.append(values)
    np.savetxt(path, np.hstack(data), delimiter=',', header=','.join(columns), comments='', fmt='%.10g')


def _scenario_overrides(config, scenario, args):
    """Nominal: no disturbance; disturbance: the configured one, or a 60 V step if none is."""
    n = config.n
    plant = config.nodes[PLANT_NODE]
    if scenario == 'nominal':
        return {'disturbance.kind': 'none'}
    volts = args.disturbance if args.disturbance is not None else (
        60.0 if plant['disturbance.kind'] == 'none' else None)
    over = disturbance_overrides(n, volts, args.disturbance_time, args.disturbance_entry)
    over.setdefault('disturbance.kind', plant['disturbance.kind'])
    return over


def compare(args, paths):
    base = load_config(paths)
    results, runs = {}, {}
    for scenario in SCENARIOS:
        config = load_config(paths, _scenario_overrides(base, scenario, args))
        results[scenario], runs[scenario] = {}, {}
        for controller in CONTROLLERS:
            result, indexes, window = run_experiment(config, controller, args.duration)
            results[scenario][controller] = indexes
            runs[scenario][controller] = vars(result)
            if args.csv:
                stem = Path(args.csv)
                write_csv(stem.with_name(f'{stem.stem}_{controller}_{scenario}{stem.suffix or ".csv"}'),
                          result, config.nodes[PLANT_NODE]['joint_names'])
    print(f'Table 1: indexes over {window[0]:g} <= t <= {window[1]:g} s (joint '
          f'{base.nodes[PLANT_NODE]["joint_names"][0]}); the paper reports the disturbance scenario')
    print(format_table1_markdown(results))
    if args.figures:
        from .figures import paper_figures
        out = Path(args.figures)
        plant = config.nodes[PLANT_NODE]
        paths = paper_figures(runs, out, plant['u_max'], plant['disturbance.time'][0],
                              joint_name=plant['joint_names'][0])
        write_table1(out, results)
        print(f'Table 1 and {len(paths)} figures written to {out}/')
    summary = {'window': list(window), 'joint_names': base.nodes[PLANT_NODE]['joint_names'],
               'results': results}
    print(json.dumps(summary))


def single(args, paths):
    base = load_config(paths)
    config = load_config(paths, disturbance_overrides(base.n, args.disturbance, args.disturbance_time,
                                                      args.disturbance_entry))
    result, indexes, window = run_experiment(config, args.controller, args.duration)
    names = config.nodes[PLANT_NODE]['joint_names']
    if args.csv:
        write_csv(args.csv, result, names)
    plant = config.nodes[PLANT_NODE]
    print(f'{args.controller}: {args.duration:g} s, disturbance {plant["disturbance.kind"]} '
          f'({plant["disturbance.entry"]} entry)', file=sys.stderr)
    print(json.dumps({'controller': args.controller, 'joint_names': names, 'window': list(window), **indexes}))


def build_parser():
    p = argparse.ArgumentParser(prog='fjedr-sim', description=__doc__.split('\n\n')[0])
    p.add_argument('--controller', choices=CONTROLLERS, default='fat')
    p.add_argument('--params', action='append', metavar='FILE',
                   help='ROS 2 parameter file (repeatable; later files override; '
                        'default: the shipped params/single_link.yaml)')
    p.add_argument('--duration', type=float, default=30.0, metavar='S')
    p.add_argument('--disturbance', type=float, metavar='VOLTS', help='step disturbance amplitude (0: none)')
    p.add_argument('--disturbance-time', type=float, metavar='S')
    p.add_argument('--disturbance-entry', choices=('armature', 'command'))
    p.add_argument('--csv', metavar='FILE', help='write one row per sample')
    p.add_argument('--compare', action='store_true',
                   help='both controllers, without and with the disturbance: Table 1')
    p.add_argument('--figures', metavar='DIR',
                   help='with --compare: write Table 1 (Markdown, CSV) and Figures 4-11 (PNG) into DIR')
    return p


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if not (args.duration > 0 and np.isfinite(args.duration)):
        parser.error('--duration must be a positive number of seconds')
    try:
        paths = args.params or default_params()
        (compare if args.compare else single)(args, paths)
    except ParameterError as exc:
        print(f'fjedr-sim: error: {exc}', file=sys.stderr)
        return 2
    except (SimulationError, FileNotFoundError) as exc:
        print(f'fjedr-sim: error: {exc}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
