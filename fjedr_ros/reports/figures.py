"""Figures like the paper's 4-11 from recorded signals (arrays), whatever recorded them.

runs[scenario][controller] is a mapping with arrays t, q_d, q, e, v, estimate (columns per joint).
"""

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import matplotlib
import numpy as np

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402

from .tables import controller_label  # noqa: E402


def controller_colour(kind: str, position: int) -> str:
    """A controller's colour: its plug-in's, else the next of a palette the shipped ones do not
    use (a line per controller, each its own colour)."""
    from ..core.controllers.plugin import registry

    plugin = registry().plugins.get(kind)
    if plugin is not None and plugin.colour:
        return plugin.colour
    palette = ('tab:orange', 'tab:purple', 'tab:brown', 'tab:pink', 'tab:olive', 'tab:cyan')
    return palette[position % len(palette)]


# (figure number, scenario, what, title)
PAPER_FIGURES = (
    (4, 'nominal', 'tracking', 'Output tracking performance'),
    (5, 'nominal', 'error', 'Joint position errors'),
    (6, 'nominal', 'voltage', 'Control signal (applied voltage)'),
    (7, 'nominal', 'estimate', 'Approximation of the uncertainty (FAT)'),
    (8, 'disturbance', 'tracking', 'Output tracking performance, 60 V step disturbance'),
    (9, 'disturbance', 'abs_error', 'Absolute joint position errors, 60 V step disturbance'),
    (10, 'disturbance', 'voltage', 'Control signal (applied voltage), 60 V step disturbance'),
    (
        11,
        'disturbance',
        'estimate',
        'Approximation of the uncertainty (FAT), 60 V step disturbance',
    ),
)


def _draw(ax, what, runs, joint, u_max):
    first = next(iter(runs.values()))
    if what == 'tracking':
        ax.plot(first['t'], first['q_d'][:, joint], 'k--', lw=1.2, label='desired $q_d$')
    for position, (controller, r) in enumerate(runs.items()):
        style = dict(
            color=controller_colour(controller, position),
            lw=1.0,
            label=controller_label(controller),
        )
        if what == 'tracking':
            ax.plot(r['t'], r['q'][:, joint], **style)
        elif what == 'error':
            ax.plot(r['t'], r['e'][:, joint], **style)
        elif what == 'abs_error':
            ax.plot(r['t'], abs(r['e'][:, joint]), **style)
        elif what == 'voltage':
            ax.plot(r['t'], r['v'][:, joint], **style)
        elif what == 'estimate' and controller == 'fat':
            ax.plot(r['t'], r['estimate'][:, joint], **style)
    if what in ('tracking', 'error', 'abs_error'):
        _keep_in_scale(ax, what, runs, joint)
    if what == 'voltage':
        for sign in (1, -1):
            ax.axhline(sign * u_max, color='grey', ls=':', lw=1.0)
        ax.text(
            first['t'][0], u_max, f' ±u_max = {u_max:g} V', va='bottom', fontsize=8, color='grey'
        )
    ax.set_ylabel(
        {
            'tracking': 'joint position q (rad)',
            'error': 'error e = q_d − q (rad)',
            'abs_error': '|e| (rad)',
            'voltage': 'applied voltage v (V)',
            'estimate': 'estimate ℘̂ (V)',
        }[what]
    )


# a run whose error grows beyond this many times the reference's span has left the experiment
# (a baseline that cannot hold the link): the axes keep the others readable and say so
OFF_SCALE = 5.0


def _keep_in_scale(ax, what, runs, joint):
    first = next(iter(runs.values()))
    span = max(float(np.ptp(first['q_d'][:, joint])), 0.1)
    off = [c for c, r in runs.items() if np.max(np.abs(r['e'][:, joint])) > OFF_SCALE * span]
    kept = [r for c, r in runs.items() if c not in off]
    if not off or not kept:
        return
    key = {'tracking': 'q', 'error': 'e', 'abs_error': 'e'}[what]
    values = [abs(r[key][:, joint]) if what == 'abs_error' else r[key][:, joint] for r in kept]
    if what == 'tracking':
        values.append(first['q_d'][:, joint])
    low, high = min(float(np.min(v)) for v in values), max(float(np.max(v)) for v in values)
    margin = 0.1 * max(high - low, 1e-3)
    ax.set_ylim(low - margin, high + margin)
    ax.annotate(
        'off scale: ' + ', '.join(controller_label(c) for c in off),
        (0.99, 0.02),
        xycoords='axes fraction',
        fontsize=8,
        ha='right',
        va='bottom',
        color='grey',
    )


@dataclass
class Figure:
    """A written figure and the data of its curves, {label: (x, y)}, as plotted."""

    path: Path
    lines: dict


def _finish_panel(
    ax: Any, disturbance_time: Optional[float], joint: Optional[str], first: bool
) -> Dict[str, Tuple[Any, Any]]:
    """A panel's grid, the disturbance's instant, its joint's title and legend; returns its
    lines {label: (x, y)} (labelled 'joint: curve' where a figure has several joints)."""
    if disturbance_time is not None:
        ax.axvline(disturbance_time, color='k', lw=0.8, alpha=0.6)
        ax.annotate(
            'disturbance',
            (disturbance_time, 1.0),
            xycoords=('data', 'axes fraction'),
            fontsize=8,
            ha='left',
            va='top',
        )
    ax.grid(alpha=0.3)
    if joint is not None:
        ax.set_title(joint, fontsize=9, loc='left')
    drawn = [ln for ln in ax.get_lines() if not str(ln.get_label()).startswith('_')]
    if drawn and first:
        ax.legend(fontsize=8, loc='best')
    elif not drawn:
        ax.text(
            0.5,
            0.5,
            'no FAT run in this scenario',
            transform=ax.transAxes,
            ha='center',
            color='grey',
        )
    prefix = f'{joint}: ' if joint is not None else ''
    return {f'{prefix}{ln.get_label()}': (ln.get_xdata(), ln.get_ydata()) for ln in drawn}


def paper_figures(
    runs: Dict[str, Dict[str, Dict[str, Any]]],
    out_dir: Union[str, Path],
    u_max: float,
    disturbance_time: Optional[float] = None,
    joint_names: Sequence[str] = (),
) -> List['Figure']:
    """Write fig04.png ... fig11.png into out_dir, a panel per joint; returns a Figure for each
    (its lines labelled 'joint: curve' where there are several joints)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    n = next(iter(next(iter(runs.values())).values()))['q'].shape[1] if runs else 1
    names = list(joint_names) or [f'joint {j + 1}' for j in range(n)]
    figures = []
    for number, scenario, what, title in PAPER_FIGURES:
        if scenario not in runs:
            continue
        fig, axes = plt.subplots(
            n,
            1,
            figsize=(7.5, 3.6 if n == 1 else 1.2 + 2.0 * n),
            sharex=True,
            constrained_layout=True,
            squeeze=False,
        )
        lines = {}
        for j, ax in enumerate(axes[:, 0]):
            _draw(ax, what, runs[scenario], j, u_max)
            marked = disturbance_time if scenario == 'disturbance' else None
            label = names[j] if n > 1 else None
            lines.update(_finish_panel(ax, marked, label, first=j == 0))
        axes[-1, 0].set_xlabel('time t (s)')
        heading = f'Fig. {number}. {title}' + (f' — {names[0]}' if n == 1 and joint_names else '')
        if n == 1:
            axes[0, 0].set_title(heading, fontsize=10)
        else:
            fig.suptitle(heading, fontsize=10)
        path = out / f'fig{number:02d}_{scenario}_{what}.png'
        fig.savefig(path, dpi=110)
        plt.close(fig)
        figures.append(Figure(path, lines))
    return figures
