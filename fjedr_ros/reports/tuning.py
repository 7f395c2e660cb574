"""What fjedr-tune writes: the tuned parameter file, the held-out table (Markdown, CSV), the
convergence figure and a JSON record (the library of the command; the tuning is core/tuning.py)."""

import json
from pathlib import Path
from typing import Dict, List, Sequence, Union

import yaml

from ..core.tuning import Budget, TuningResult, at_bounds, tunables, tuned_parameter_file
from ..core.tuning_scenarios import JITTER_SHARE, RIG_SENSOR, TUNING_SET
from .tables import controller_label

PathLike = Union[str, Path]
COLUMNS = ('max_abs_e_worst', 'max_abs_e_median', 'rms_e_worst', 'rms_e_median')


def tuning_set_markdown(limit: float) -> str:
    """The protocol: the scenarios tuned on, the sensor, the cost and its jitter limit (V)."""
    sensor = (
        f'{RIG_SENSOR["sensor.position_resolution"]:g} rad a count, noise '
        f'{RIG_SENSOR["sensor.position_noise"]:.3g} rad (standard deviation), velocity '
        f'{RIG_SENSOR["sensor.velocity"]} at {RIG_SENSOR["sensor.velocity_cutoff"]:g} Hz'
    )
    quiet = next(s for s in TUNING_SET if s.quiet is not None)
    start, end = quiet.quiet or (0.0, 0.0)
    scenarios = '; '.join(
        f'{s.name} (RMS e over {s.window[0]:g} ≤ t ≤ {s.window[1]:g} s)' for s in TUNING_SET
    )
    return ' '.join(
        (
            f'Tuned on: {scenarios}.',
            f"Every scenario, tuned on and held out, through the rig's sensor ({sensor}), each",
            'member with the same noise. The cost is the mean over these scenarios of their RMS e',
            "(a scenario's plants: their mean); a member is out (cost infinite) when its applied",
            "voltage's sample-to-sample change has an RMS above",
            f'{limit:g} V ({JITTER_SHARE:g} of u_max) over {start:g} ≤ t < {end:g} s of the',
            f'{quiet.name}, before the step: its *jitter*. Why a share of u_max: the noise the',
            'gains turn into voltage then takes a small part of the ±u_max range and leaves the',
            'rest to tracking and rejecting; why the change from sample to sample: tracking the',
            "sine needs a few hundredths of a volt of it (test_tuning: under 0.05 V through an",
            'ideal sensor), the noise volts. The sensor is params/rig_sensor.yaml: pass it after',
            "the robot's file to run a row below with fjedr-sim.",
        )
    )


def tuning_markdown(results: Sequence[TuningResult], budget: Budget) -> str:
    lines = [
        f'Differential evolution, seed {budget.seed}: population {budget.population}, '
        f'{budget.generations} generations, {budget.evaluations} members evaluated, '
        f'{budget.simulations()} simulations per controller.',
        '',
        '| controller | tuned | shipped | tuning cost, tuned (rad) | shipped (rad) | jitter, '
        'tuned (V) | shipped (V) | simulations | seconds |',
        '|---|---|---|---:|---:|---:|---:|---:|---:|',
    ]
    for r in results:
        tuned = ', '.join(f'{k} = {v:.4g}' for k, v in r.tuned.items())
        shipped = ', '.join(f'{k} = {v:.4g}' for k, v in r.shipped.items())
        lines.append(
            f'| {controller_label(r.kind)} | {tuned} | {shipped} | {r.best_cost:.4f} | '
            f'{r.shipped_cost:.4f} | {r.tuned_jitter:.2f} | {r.shipped_jitter:.2f} | '
            f'{r.simulations} | {r.seconds:.1f} |'
        )
    left = [
        f'{controller_label(r.kind)} {name} = {r.tuned[name]:.4g} (its {side} bound, '
        f'{_bound(r.kind, name, side):g})'
        for r in results
        for name, side in at_bounds(r).items()
    ]
    lines += [
        '',
        'At a bound of its search range (the optimum may lie beyond it): ' + '; '.join(left) + '.'
        if left
        else 'No tuned value is at a bound of its search range.',
    ]
    return '\n'.join(lines)


def _bound(kind: str, name: str, side: str) -> float:
    t = next(t for t in tunables(kind) if t.name == name)
    return t.low if side == 'lower' else t.high


def held_out_markdown(rows: Sequence[Dict[str, object]]) -> str:
    lines = [
        '| scenario | controller | gains | runs | max \\|e\\| worst (rad) | max \\|e\\| median | '
        'RMS e worst (rad) | RMS e median |',
        '|---|---|---|---:|---:|---:|---:|---:|',
    ]
    order = list(dict.fromkeys(str(r['scenario']) for r in rows))  # as held_out ran them
    for row in sorted(rows, key=lambda r: order.index(str(r['scenario']))):
        cells = [f'{row[c]:.4f}' for c in COLUMNS]
        lines.append(
            f"| {row['scenario']} | {controller_label(str(row['controller']))} | {row['gains']} | "
            f"{row['runs']} | " + ' | '.join(cells) + ' |'
        )
    return '\n'.join(lines)


def convergence_figure(results: Sequence[TuningResult], path: PathLike) -> None:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from .figures import controller_colour

    fig, ax = plt.subplots(figsize=(7, 3.8), constrained_layout=True)
    for position, r in enumerate(results):
        colour = controller_colour(r.kind, position)
        ax.plot(
            range(1, len(r.history) + 1),
            r.history,
            color=colour,
            lw=1.2,
            label=f'{controller_label(r.kind)}',
        )
        ax.axhline(r.shipped_cost, color=colour, ls=':', lw=1.0)
    ax.set_yscale('log')
    ax.set_xlabel('members evaluated')
    ax.set_ylabel('best tuning cost (rad)')
    ax.set_title('Convergence (dotted: the shipped gains)', fontsize=10)
    ax.grid(alpha=0.3, which='both')
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_outputs(
    out: PathLike,
    results: Sequence[TuningResult],
    rows: List[Dict[str, object]],
    budget: Budget,
    n: int,
    limit: float,
) -> Dict[str, str]:
    """Every file of a tuning run into `out` (limit: the jitter limit, V); returns {what: path}."""
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    files = {
        'parameters': folder / 'tuned.yaml',
        'table': folder / 'tuning.md',
        'held_out_csv': folder / 'held_out.csv',
        'figure': folder / 'convergence.png',
        'json': folder / 'tuning.json',
    }
    header = (
        '# Tuned by fjedr-tune (docs/results.md, "Tuned alike"): pass after the robot\'s file,\n'
        '#   fjedr-sim --compare --params params/single_link.yaml --params tuned.yaml\n'
    )
    files['parameters'].write_text(
        header + yaml.safe_dump(tuned_parameter_file(results, n), default_flow_style=None),
        encoding='utf-8',
    )
    files['table'].write_text(
        tuning_set_markdown(limit)
        + '\n\n'
        + tuning_markdown(results, budget)
        + '\n\nHeld out:\n\n'
        + held_out_markdown(rows)
        + '\n',
        encoding='utf-8',
    )
    csv = [','.join(('scenario', 'controller', 'gains', 'runs') + COLUMNS)]
    csv += [
        ','.join(
            [f'"{r["scenario"]}"', str(r['controller']), str(r['gains']), str(r['runs'])]
            + [f'{r[c]:.6g}' for c in COLUMNS]
        )
        for r in rows
    ]
    files['held_out_csv'].write_text('\n'.join(csv) + '\n', encoding='utf-8')
    convergence_figure(results, files['figure'])
    record = {
        'budget': vars(budget),
        'jitter_limit': limit,
        'results': [
            {k: v for k, v in vars(r).items() if k not in ('history', 'names')}
            | {'best_by_generation': r.best_by_generation(budget.population)}
            for r in results
        ],
        'held_out': rows,
    }
    files['json'].write_text(json.dumps(record, indent=1) + '\n', encoding='utf-8')
    return {k: str(v) for k, v in files.items()}
