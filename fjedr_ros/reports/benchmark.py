"""What bench/benchmark.py writes: the spread table, the tiers, the figure and a JSON record (the
spreads are core/tuning_spread.py)."""

from pathlib import Path
from typing import Dict, List, Sequence, Tuple, Union

from ..core.tuning import TuningResult
from ..core.tuning_spread import BAND, SPREAD_INDEXES, Spread, tiers
from .tables import controller_label

PathLike = Union[str, Path]
INDEX_LABELS = {'max_abs_e': 'max |e| (rad)', 'rms_e': 'RMS e (rad)'}


def spread_markdown(found: Dict[Tuple[str, str], Spread], kinds: Sequence[str]) -> str:
    band = f'{100 - 2 * BAND[0]:g} % band'
    lines = [
        '| controller | '
        + ' | '.join(
            f"{INDEX_LABELS[i].replace('|', chr(92) + '|')}: median | {band}"
            for i in SPREAD_INDEXES
        )
        + ' |',
        '|---|' + '---:|---|' * len(SPREAD_INDEXES),
    ]
    for kind in kinds:
        cells = []
        for index in SPREAD_INDEXES:
            s = found[(kind, index)]
            cells += [f'{s.median:.4f}', f'{s.low:.4f} – {s.high:.4f}']
        lines.append(f'| {controller_label(kind)} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def tiers_markdown(found: Dict[Tuple[str, str], Spread], kinds: Sequence[str]) -> str:
    """Per index, the ranking where the bands separate: tiers joined by '<', a tier's
    controllers (bands that overlap) by '≈'."""
    lines = []
    for index in SPREAD_INDEXES:
        ranked = tiers([found[(k, index)] for k in kinds])
        text = ' < '.join(' ≈ '.join(controller_label(k) for k in tier) for tier in ranked)
        lines.append(f'- {INDEX_LABELS[index]}: {text}')
    return '\n'.join(lines)


def spread_figure(
    found: Dict[Tuple[str, str], Spread], kinds: Sequence[str], path: PathLike
) -> None:
    """Per index, each controller's band (a bar), its median (a dot) and every seed's median (a
    tick): where the bars of two controllers overlap, no ranking is stated."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    from .figures import controller_colour

    fig, axes = plt.subplots(
        1, len(SPREAD_INDEXES), figsize=(8, 0.6 * len(kinds) + 1.6), constrained_layout=True
    )
    for ax, index in zip(np.atleast_1d(axes), SPREAD_INDEXES):
        for row, kind in enumerate(kinds):
            s = found[(kind, index)]
            colour = controller_colour(kind, row)
            ax.plot([s.low, s.high], [row, row], color=colour, lw=6, alpha=0.45)
            ax.plot([s.median], [row], 'o', color=colour)
            seeds = np.median(s.values, axis=1)
            ax.plot(seeds, [row] * len(seeds), '|', color='k', ms=12)
        ax.set_yticks(range(len(kinds)), [controller_label(k) for k in kinds])
        ax.set_xscale('log')
        ax.set_xlabel(INDEX_LABELS[index])
        ax.invert_yaxis()
        ax.grid(alpha=0.3, which='both', axis='x')
    fig.suptitle(
        f'Tuned alike, over seeds and plants: median (dot), {100 - 2 * BAND[0]:g} % band (bar), '
        "each seed's median (tick)",
        fontsize=9,
    )
    fig.savefig(path, dpi=110)
    plt.close(fig)


def spread_record(
    found: Dict[Tuple[str, str], Spread],
    tuned: Dict[str, Sequence[TuningResult]],
    seeds: Sequence[int],
    population: int,
) -> Dict[str, object]:
    """The JSON record: every seed's tuned values and best costs by generation, every spread."""
    results: List[Dict[str, object]] = [
        {
            'kind': kind,
            'seed': seed,
            'tuned': r.tuned,
            'best_cost': r.best_cost,
            'best_by_generation': r.best_by_generation(population),
        }
        for kind, by_seed in tuned.items()
        for seed, r in zip(seeds, by_seed)
    ]
    return {
        'seeds': list(seeds),
        'results': results,
        'spreads': [
            {'kind': s.kind, 'index': s.index, 'median': s.median, 'low': s.low, 'high': s.high}
            for s in found.values()
        ],
    }
