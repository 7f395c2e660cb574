"""Table 1 of the paper beside ours, a column per controller: formatting shared by fjedr-sim
--compare, the launcher and the report.

The paper's values stand beside its two controllers (the disturbance scenario); a controller the
paper does not have shows none. Each controller other than the reference gets an improvement
column: 100 (reference - controller) / reference, the paper's "improvement concerning the DAFC".
"""

from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple, Union

from ..core.metrics import RunHealth

Results = Dict[str, Dict[str, Dict[str, List[float]]]]  # {scenario: {controller: indexes}}

# Table 1 (15 <= t <= 30 s, with the 60 V step disturbance at t = 15 s)
PAPER_TABLE1 = {
    'dafc': {'max_abs_e': 2.9485, 'rms_e': 0.902},
    'fat': {'max_abs_e': 0.4089, 'rms_e': 0.09653},
}
PAPER_SCENARIO = 'disturbance'
INDEX_LABELS = {'max_abs_e': r'max \|e\| (rad)', 'rms_e': 'RMS e (rad)'}


def controller_label(kind: str) -> str:
    """How tables and figures name a controller: its plug-in's label, else its kind."""
    from ..core.controllers.plugin import registry

    plugin = registry().plugins.get(kind)
    return plugin.label if plugin is not None else kind


def improvement(reference: float, other: float) -> float:
    """The paper's 'improvement concerning the DAFC', in per cent, against any reference."""
    return 100.0 * (reference - other) / reference


def controllers_in(results: Results) -> List[str]:
    """Every controller of the results, in the order they were run."""
    kinds: List[str] = []
    for by_controller in results.values():
        kinds += [k for k in by_controller if k not in kinds]
    return kinds


def _joint_count(results: Results) -> int:
    for by_controller in results.values():
        for indexes in by_controller.values():
            return len(indexes['max_abs_e'])
    return 1


def _reference_of(kinds: Sequence[str], reference: str) -> Optional[str]:
    return reference if reference in kinds and len(kinds) > 1 else None


def table1_rows(results: Results, joint: int = 0, reference: str = 'dafc') -> List[dict]:
    """One row per scenario and index: {'scenario', 'index', 'label', 'values': {kind: value},
    'improvement': {kind: %} against `reference`, 'paper': {kind: value}, 'paper_improvement'}."""
    kinds = controllers_in(results)
    ref = _reference_of(kinds, reference)
    rows = []
    for scenario, by_controller in results.items():
        for index, label in INDEX_LABELS.items():
            values = {k: by_controller[k][index][joint] for k in kinds if k in by_controller}
            paper = (
                {k: PAPER_TABLE1[k][index] for k in kinds if k in PAPER_TABLE1}
                if scenario == PAPER_SCENARIO
                else {}
            )
            rows.append(
                {
                    'scenario': scenario,
                    'index': index,
                    'label': label,
                    'values': values,
                    'improvement': {
                        k: improvement(values[ref], v)
                        for k, v in values.items()
                        if ref in values and k != ref
                    },
                    'paper': paper,
                    'paper_improvement': (
                        improvement(paper['dafc'], paper['fat']) if len(paper) == 2 else None
                    ),
                }
            )
    return rows


# {(scenario, controller): what, beside the controller, acted on the run} (core/metrics.RunHealth)
Degraded = Dict[Tuple[str, str], RunHealth]


def degraded_lines(degraded: Optional[Degraded]) -> List[str]:
    """One line per reason per degraded run, for a command to print (and exit 3 on)."""
    return [
        f'{controller_label(kind)}, {scenario}: {reason}'
        for (scenario, kind), health in sorted((degraded or {}).items())
        for reason in health.reasons()
    ]


DEGRADED_EXIT = 3  # the exit status of a command whose runs were not all the controllers' alone


def degraded_status(command: str, degraded: Optional[Degraded], allow: bool = False) -> int:
    """Say each reason a run was degraded on standard error, one line each; the exit status:
    DEGRADED_EXIT if any (0 with `allow`: --allow-degraded), else 0."""
    import sys

    lines = degraded_lines(degraded)
    for line in lines:
        print(f'{command}: degraded: {line}', file=sys.stderr)
    return DEGRADED_EXIT if lines and not allow else 0


def degraded_note(degraded: Optional[Degraded]) -> str:
    """What Table 1 says under it of the runs that were not the controllers' alone ('' if none)."""
    lines = degraded_lines(degraded)
    if not lines:
        return ''
    return 'Not the controller alone: ' + '; '.join(lines) + '. These indexes are marked *.'


def format_table1_markdown(
    results: Results,
    names: Sequence[str] = (),
    reference: str = 'dafc',
    degraded: Optional[Degraded] = None,
) -> str:
    """Table 1: a column per controller, an improvement column per controller against
    `reference`, the paper's values; for an arm, one table per joint under its joint's name.
    `degraded`: what acted on each run beside its controller (RunHealth): a degraded run's cells
    are marked * and a note under the table gives the reasons."""
    marked = {key for key, value in (degraded or {}).items() if value.degraded}

    def cell(x, fmt, suffix=''):
        return '—' if x is None else format(x, fmt) + suffix

    kinds = controllers_in(results)
    ref = _reference_of(kinds, reference)
    others = [k for k in kinds if ref is not None and k != ref]
    paper = [k for k in kinds if k in PAPER_TABLE1]
    header = (
        ['scenario', 'index']
        + [controller_label(k) for k in kinds]
        + [f'{controller_label(k)} vs {controller_label(ref)}' for k in others if ref]
        + [f'paper {controller_label(k)}' for k in paper]
        + (['paper improvement'] if len(paper) == 2 else [])
    )
    n = _joint_count(results)
    blocks = []
    for joint in range(n):
        lines = (
            [f'Joint {names[joint] if joint < len(names) else joint + 1}:', ''] if n > 1 else []
        )
        lines += [
            '| ' + ' | '.join(header) + ' |',
            '|---|---|' + '---:|' * (len(header) - 2),
        ]
        for row in table1_rows(results, joint, reference):
            cells = [row['scenario'], row['label']]
            cells += [
                cell(row['values'].get(k), '.4f', ' *' if (row['scenario'], k) in marked else '')
                for k in kinds
            ]
            cells += [cell(row['improvement'].get(k), '.1f', ' %') for k in others]
            cells += [cell(row['paper'].get(k), '.5g') for k in paper]
            if len(paper) == 2:
                cells.append(cell(row['paper_improvement'], '.1f', ' %'))
            lines.append('| ' + ' | '.join(cells) + ' |')
        blocks.append('\n'.join(lines))
    return '\n\n'.join(blocks + _notes(kinds, ref, reference, degraded))


def _notes(
    kinds: Sequence[str], ref: Optional[str], reference: str, degraded: Optional[Degraded]
) -> List[str]:
    """What Table 1 says under it: why it has no improvement column, the baselines, and what
    acted on its degraded runs."""
    notes = []
    if ref is None and len(kinds) > 1:
        notes.append(
            f'No improvement column: the reference, {controller_label(reference)}, is not among '
            'these runs (give --reference one of them).'
        )
    baselines = [k for k in kinds if _is_baseline(k)]
    if baselines:
        notes.append(
            'Baselines the paper does not have: '
            + ', '.join(controller_label(k) for k in baselines)
            + '.'
        )
    note = degraded_note(degraded)
    return notes + ([note] if note else [])


def _is_baseline(kind: str) -> bool:
    from ..core.controllers.plugin import registry

    plugin = registry().plugins.get(kind)
    return plugin is not None and plugin.baseline


def write_table1(
    out_dir: Union[str, Path],
    results: Results,
    names: Sequence[str] = (),
    reference: str = 'dafc',
    degraded: Optional[Degraded] = None,
) -> None:
    """table1.md and table1.csv in out_dir (the CSV with a row per joint, scenario and index, a
    column per controller, `improvement_<kind>_percent` against the reference, `paper_<kind>`)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'table1.md').write_text(
        format_table1_markdown(results, names, reference, degraded) + '\n', encoding='utf-8'
    )
    kinds = controllers_in(results)
    ref = _reference_of(kinds, reference)
    others = [k for k in kinds if ref is not None and k != ref]
    paper = [k for k in kinds if k in PAPER_TABLE1]
    header = (
        ['joint', 'scenario', 'index']
        + kinds
        + [f'improvement_{k}_percent' for k in others]
        + [f'paper_{k}' for k in paper]
        + (['paper_improvement_percent'] if len(paper) == 2 else [])
    )

    def cell(x):
        return '' if x is None else f'{x:.6g}'

    lines = [','.join(header)]
    for joint in range(_joint_count(results)):
        name = names[joint] if joint < len(names) else str(joint + 1)
        for row in table1_rows(results, joint, reference):
            cells = [name, row['scenario'], row['index']]
            cells += [cell(row['values'].get(k)) for k in kinds]
            cells += [cell(row['improvement'].get(k)) for k in others]
            cells += [cell(row['paper'].get(k)) for k in paper]
            if len(paper) == 2:
                cells.append(cell(row['paper_improvement']))
            lines.append(','.join(cells))
    (out / 'table1.csv').write_text('\n'.join(lines) + '\n', encoding='utf-8')
