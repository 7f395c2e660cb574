"""What a sweep's result folder says: the summary, the long CSV, and its pictures.

Every function reads the folder (core/sweep_store.py) chunk by chunk or a few columns at a time:
- `summary`: per controller, the runs, the failed ones, min / median / max of max|e| and RMS e;
- `write_long_csv`: a row per run and controller (fjedr-sweep --csv);
- `histograms`: how max|e| and RMS e spread (fjedr-sweep --figure);
- `distributions`: a box per controller for each index (whiskers at min and max), and its CSV;
- `robustness_map`: over two varied parameters, a grid of cells with, per controller, the worst
  and the median max|e| of the runs in the cell and the share of them below a threshold.
"""

import csv
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from ..core.errors import ParameterError
from ..core.metrics import INDEX_NAMES
from ..core.sweep_store import ResultFolder
from .tables import controller_label

INDEX_LABELS = {
    'max_abs_e': 'max |e| (rad)',
    'rms_e': 'RMS e (rad)',
    'iae': 'IAE (rad s)',
    'peak_abs_v': 'peak |v| (V)',
    'rms_v': 'RMS v (V)',
    'saturation_fraction': 'time saturated (share)',
}
WORST_LABEL = 'worst max |e| (rad); red: a run failed'
DEFAULT_THRESHOLD = 0.5  # rad: a max|e| below which a run is said to still track
QUANTILES = (0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0)


def _column(folder: ResultFolder, kind: str, index: str) -> str:
    joint = folder.manifest['joint']
    return f'{kind}.{joint}.{index}'


def summary(folder: ResultFolder) -> Dict[str, Dict[str, Any]]:
    out: Dict[str, Dict[str, Any]] = {}
    for kind in folder.controllers:
        failed = folder.column(f'{kind}.failed')
        entry: Dict[str, Any] = {'runs': int(failed.size), 'failed': int(failed.sum())}
        for index in ('max_abs_e', 'rms_e'):
            values = folder.column(_column(folder, kind, index))
            values = values[np.isfinite(values)]
            entry[index] = (
                {
                    'min': float(values.min()),
                    'median': float(np.median(values)),
                    'max': float(values.max()),
                }
                if values.size
                else None
            )
        out[kind] = entry
    return out


def write_long_csv(folder: ResultFolder, path: Union[str, Path]) -> None:
    """run,controller,<varied>,<indexes>: a row per run and controller, chunk by chunk."""
    varied = folder.varied
    with open(path, 'w', encoding='utf-8', newline='') as f:
        f.write(','.join(['run', 'controller'] + varied + list(INDEX_NAMES)) + '\n')
        for kind in folder.controllers:
            columns = ['run'] + varied + [_column(folder, kind, k) for k in INDEX_NAMES]
            for table in folder.tables(columns):
                data = [table.column(c).to_numpy() for c in columns]
                for row in range(table.num_rows):
                    numbers = [f'{d[row]:.10g}' for d in data[1:]]
                    f.write(','.join([str(data[0][row]), kind] + numbers) + '\n')


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


def _window_text(folder: ResultFolder) -> str:
    start, end = folder.manifest['window']
    return f'{start:g} ≤ t ≤ {end:g} s'


def _title(folder: ResultFolder) -> str:
    return (
        f'{", ".join(map(controller_label, folder.controllers))}: {folder.runs} runs, varied: '
        + (', '.join(folder.varied) or 'nothing')
    )


def histograms(folder: ResultFolder, path: Union[str, Path]) -> None:
    from .figures import controller_colour

    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4), constrained_layout=True)
    kinds = folder.controllers
    for ax, key in zip(axes, ('max_abs_e', 'rms_e')):
        for position, kind in enumerate(kinds):
            values = folder.column(_column(folder, kind, key))
            ax.hist(
                values[np.isfinite(values)],
                bins=min(50, max(5, folder.runs // 10)),
                color=controller_colour(kind, position),
                alpha=0.8 if len(kinds) == 1 else 0.5,
                label=controller_label(kind),
            )
        if len(kinds) > 1:
            ax.legend(fontsize=8)
        ax.set_xlabel(f'{INDEX_LABELS[key]}, {_window_text(folder)}')
        ax.set_ylabel('runs')
        ax.grid(alpha=0.3)
    fig.suptitle(_title(folder), fontsize=9)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def distributions(
    folder: ResultFolder, figure: Union[str, Path], table: Union[str, Path]
) -> List[Dict[str, Any]]:
    """A box per controller for every index (box: quartiles; whiskers: min and max; failed runs
    left out and counted), and the quantiles as CSV rows."""
    from .figures import controller_colour

    plt = _pyplot()
    kinds = folder.controllers
    fig, axes = plt.subplots(2, 3, figsize=(11, 6), constrained_layout=True)
    rows = []
    for ax, index in zip(axes.flat, INDEX_NAMES):
        data = []
        for kind in kinds:
            values = folder.column(_column(folder, kind, index))
            finite = values[np.isfinite(values)]
            data.append(finite)
            quantiles = (
                np.quantile(finite, QUANTILES) if finite.size else [np.nan] * len(QUANTILES)
            )
            rows.append(
                {
                    'controller': kind,
                    'index': index,
                    'runs': int(values.size),
                    'failed': int(values.size - finite.size),
                    **{
                        f'q{int(round(100 * q)):02d}': float(v)
                        for q, v in zip(QUANTILES, quantiles)
                    },
                }
            )
        boxes = ax.boxplot(data, whis=(0, 100), patch_artist=True, widths=0.6)
        for position, (box, kind) in enumerate(zip(boxes['boxes'], kinds)):
            box.set_facecolor(controller_colour(kind, position))
            box.set_alpha(0.6)
        ax.set_xticks(range(1, len(kinds) + 1), [controller_label(k) for k in kinds], fontsize=8)
        ax.set_ylabel(INDEX_LABELS[index], fontsize=9)
        ax.grid(alpha=0.3, axis='y')
    fig.suptitle(f'{_title(folder)}; {_window_text(folder)}', fontsize=9)
    fig.savefig(figure, dpi=110)
    plt.close(fig)
    _write_rows(table, rows)
    return rows


def _write_rows(path: Union[str, Path], rows: Sequence[Dict[str, Any]]) -> None:
    with open(path, 'w', encoding='utf-8', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow(
                {k: f'{v:.10g}' if isinstance(v, float) else v for k, v in row.items()}
            )


def _bounds(folder: ResultFolder, name: str) -> Tuple[float, float]:
    for column, low, high in folder.manifest['plan']['vary']:
        if column == name:
            return float(low), float(high)
    raise ParameterError(
        '--map', f'{name!r} was not varied in this sweep: choose two of {", ".join(folder.varied)}'
    )


def robustness_map(
    folder: ResultFolder,
    figure: Union[str, Path],
    table: Union[str, Path],
    axes_names: Optional[Tuple[str, str]] = None,
    threshold: float = DEFAULT_THRESHOLD,
    cells: int = 10,
) -> List[Dict[str, Any]]:
    """Over two varied parameters (default: the first two), cells x cells cells; per controller
    and cell the worst and the median max|e| and the share of runs with max|e| < threshold (a
    failed run counts as not below). Cells without a run are left blank."""
    axes_names = _map_axes(folder, axes_names, threshold)
    (xl, xh), (yl, yh) = (_bounds(folder, n) for n in axes_names)
    x, y = (folder.column(n) for n in axes_names)
    flat = _cell_of(y, yl, yh, cells) * cells + _cell_of(x, xl, xh, cells)
    edges = (np.linspace(xl, xh, cells + 1), np.linspace(yl, yh, cells + 1))
    plt = _pyplot()
    kinds = folder.controllers
    fig, axes = plt.subplots(
        len(kinds), 2, figsize=(9, 3.4 * len(kinds)), constrained_layout=True, squeeze=False
    )
    rows = []
    for row_axes, kind in zip(axes, kinds):
        e = folder.column(_column(folder, kind, 'max_abs_e'))
        stats = cell_statistics(flat, e, cells * cells, threshold)
        rows += _map_rows(kind, axes_names, edges, stats, threshold)
        _draw_map(plt, fig, row_axes, kind, axes_names, edges, stats, threshold)
    fig.suptitle(f'{_title(folder)}; {_window_text(folder)}', fontsize=9)
    fig.savefig(figure, dpi=110)
    plt.close(fig)
    _write_rows(table, rows)
    return rows


def _map_axes(
    folder: ResultFolder, axes_names: Optional[Tuple[str, str]], threshold: float
) -> Tuple[str, str]:
    """The map's two parameters (default: the first two varied); ParameterError naming the
    option otherwise, or for a threshold that is not a positive number."""
    if not (np.isfinite(threshold) and threshold > 0):
        raise ParameterError(
            '--threshold', f'must be a positive number of radians, not {threshold:g}'
        )
    if axes_names is not None:
        return axes_names
    if len(folder.varied) < 2:
        raise ParameterError(
            '--map',
            'a robustness map needs two varied parameters; this sweep varied '
            f'{len(folder.varied)}',
        )
    return (folder.varied[0], folder.varied[1])


def _cell_of(values: np.ndarray, low: float, high: float, cells: int) -> np.ndarray:
    if high == low:
        return np.zeros(values.size, dtype=int)
    return np.clip(((values - low) / (high - low) * cells).astype(int), 0, cells - 1)


def cell_statistics(
    flat: np.ndarray, e: np.ndarray, size: int, threshold: float
) -> Dict[str, np.ndarray]:
    """Per cell (flat index into `size` cells) of runs with max|e| `e`: the run count, the worst
    and the median max|e| (a failed run, NaN, is the worst: inf) and the share below
    `threshold`; NaN where a cell has no run."""
    worst, median, share = (np.full(size, np.nan) for _ in range(3))
    order = np.argsort(flat, kind='stable')
    starts = np.flatnonzero(np.diff(flat[order])) + 1
    for members in np.split(order, starts) if order.size else []:
        cell = flat[members[0]]
        values = e[members]
        ok = np.isfinite(values)
        worst[cell] = values[ok].max() if ok.all() else np.inf
        median[cell] = np.median(np.where(ok, values, np.inf))
        share[cell] = np.mean(ok & (values < threshold))
    count = np.bincount(flat, minlength=size)
    return {'count': count, 'worst': worst, 'median': median, 'share': share}


def _map_rows(kind, axes_names, edges, stats, threshold):
    """The table's rows of one controller: one per cell with a run."""
    (xe, ye), cells = edges, edges[0].size - 1
    return [
        {
            'controller': kind,
            f'{axes_names[0]}_low': float(xe[cell % cells]),
            f'{axes_names[0]}_high': float(xe[cell % cells + 1]),
            f'{axes_names[1]}_low': float(ye[cell // cells]),
            f'{axes_names[1]}_high': float(ye[cell // cells + 1]),
            'runs': int(stats['count'][cell]),
            'worst_max_abs_e': float(stats['worst'][cell]),
            'median_max_abs_e': float(stats['median'][cell]),
            f'share_below_{threshold:g}': float(stats['share'][cell]),
        }
        for cell in np.flatnonzero(stats['count'])
    ]


def _draw_map(plt, fig, row_axes, kind, axes_names, edges, stats, threshold):
    """One controller's row of the figure: the worst max|e| and the share below the threshold
    (a cell with a failed run in red, an empty one white)."""
    (xe, ye), cells = edges, edges[0].size - 1
    worst = stats['worst']
    finite_worst = worst[np.isfinite(worst)]
    top = float(finite_worst.max()) if finite_worst.size else 1.0
    bottom = float(finite_worst.min()) if finite_worst.size else 0.0
    share_label = f'share of runs with max |e| < {threshold:g} rad'
    for ax, values, label, cmap, limits in (
        (row_axes[0], worst, WORST_LABEL, 'viridis', (bottom, top)),
        (row_axes[1], stats['share'], share_label, 'RdYlGn', (0.0, 1.0)),
    ):
        colours = plt.get_cmap(cmap).with_extremes(over='red', bad='white')
        shown = np.ma.masked_invalid(np.where(np.isinf(values), 2 * top + 1, values))
        mesh = ax.pcolormesh(
            xe, ye, shown.reshape(cells, cells), cmap=colours, vmin=limits[0], vmax=limits[1]
        )
        fig.colorbar(mesh, ax=ax, label=label)
        ax.set_xlabel(axes_names[0], fontsize=8)
        ax.set_ylabel(axes_names[1], fontsize=8)
        ax.set_title(controller_label(kind), fontsize=9)
