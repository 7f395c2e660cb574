"""Table 1 of the paper beside ours: formatting shared by fjedr-sim --compare, the launcher and
the report."""

from pathlib import Path
from typing import Dict, List, Sequence, Union

Results = Dict[str, Dict[str, Dict[str, List[float]]]]  # {scenario: {controller: indexes}}

# Table 1 (15 <= t <= 30 s, with the 60 V step disturbance at t = 15 s)
PAPER_TABLE1 = {
    'dafc': {'max_abs_e': 2.9485, 'rms_e': 0.902},
    'fat': {'max_abs_e': 0.4089, 'rms_e': 0.09653},
}
INDEX_LABELS = {'max_abs_e': r'max \|e\| (rad)', 'rms_e': 'RMS e (rad)'}
CONTROLLER_LABELS = {'dafc': 'DAFC', 'fat': 'FAT (proposed)'}


def improvement(dafc: float, fat: float) -> float:
    """The paper's 'improvement concerning the DAFC', in per cent."""
    return 100.0 * (dafc - fat) / dafc


def table1_rows(results: Results, joint: int = 0) -> List[tuple]:
    """Rows (scenario, index, dafc, fat, improvement %, paper dafc, paper fat, paper improvement %).

    results: {scenario: {controller: indexes}}, indexes as from IndexAccumulator.result().
    """
    rows = []
    for scenario, by_controller in results.items():
        if not {'dafc', 'fat'} <= set(by_controller):
            continue  # Table 1 compares the two; a scenario with one of them has no row
        for index, label in INDEX_LABELS.items():
            dafc = by_controller['dafc'][index][joint]
            fat = by_controller['fat'][index][joint]
            paper = PAPER_TABLE1 if scenario == 'disturbance' else None
            rows.append(
                (
                    scenario,
                    label,
                    dafc,
                    fat,
                    improvement(dafc, fat),
                    paper['dafc'][index] if paper else None,
                    paper['fat'][index] if paper else None,
                    improvement(paper['dafc'][index], paper['fat'][index]) if paper else None,
                )
            )
    return rows


def _joint_count(results: Results) -> int:
    for by_controller in results.values():
        for indexes in by_controller.values():
            return len(indexes['max_abs_e'])
    return 1


def format_table1_markdown(results: Results, names: Sequence[str] = ()) -> str:
    """Table 1; for an arm, one table per joint, each under its joint's name."""
    def cell(x, fmt):
        return '—' if x is None else format(x, fmt)

    # no scenario with both controllers: the header alone, as for one joint
    n = _joint_count(results) if table1_rows(results) else 1
    blocks = []
    for joint in range(n):
        lines = [f'Joint {names[joint] if joint < len(names) else joint + 1}:', ''] if n > 1 else []
        lines += [
            '| scenario | index | DAFC | FAT | improvement | paper DAFC | paper FAT | '
            'paper improvement |',
            '|---|---|---:|---:|---:|---:|---:|---:|',
        ]
        for s, label, d, f, imp, pd, pf, pimp in table1_rows(results, joint):
            lines.append(
                f'| {s} | {label} | {d:.4f} | {f:.4f} | {imp:.1f} % | {cell(pd, ".4f")} | '
                f'{cell(pf, ".5g")} | {cell(pimp, ".1f")}{"" if pimp is None else " %"} |'
            )
        blocks.append('\n'.join(lines))
    return '\n\n'.join(blocks)


def write_table1(out_dir: Union[str, Path], results: Results, names: Sequence[str] = ()) -> None:
    """table1.md and table1.csv in out_dir (the CSV with a row per joint, scenario and index)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'table1.md').write_text(format_table1_markdown(results, names) + '\n', encoding='utf-8')
    header = (
        'joint,scenario,index,dafc,fat,improvement_percent,paper_dafc,paper_fat,'
        'paper_improvement_percent'
    )
    lines = [header]
    for joint in range(_joint_count(results)):
        name = names[joint] if joint < len(names) else str(joint + 1)
        lines += [
            ','.join(
                [name]
                + [
                    '' if x is None else (f'{x:.6g}' if isinstance(x, float) else x.replace('\\', ''))
                    for x in row
                ]
            )
            for row in table1_rows(results, joint)
        ]
    (out / 'table1.csv').write_text('\n'.join(lines) + '\n', encoding='utf-8')
