"""The paper's stability bounds against simulated runs (the library of fjedr-bounds).

For each run it estimates what the bounds need from the run itself (delta, eps_c, eps_phi,
||W_phi||), evaluates beta (eq. 32) and eqs. (57)-(59), and says whether the run enters and stays
in the bound and how tight it is (bound / observed). Where a premise fails it says so.
"""

from pathlib import Path
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple, Union

from ..recording.packages import ament_share
from ..core.bounds import BoundCheck, analyse_run
from ..core.config import PLANT_NODE, ExperimentConfig, controller_node
from ..core.simulation import run_experiment


def runs(
    paths: Sequence[Any],
    controllers: Sequence[str],
    scenarios: Sequence[str],
    sigma: Optional[float],
    duration: float,
) -> Iterator[Tuple[str, BoundCheck]]:
    base = ExperimentConfig.from_files(paths, package_share=ament_share)
    for scenario in scenarios:
        for kind in controllers:
            overrides: Dict[str, Dict[str, Any]] = {
                PLANT_NODE: {'disturbance.kind': 'none' if scenario == 'nominal' else 'step'}
            }
            if kind == 'fat' and sigma is not None:
                overrides[controller_node('fat')] = {'sigma': [sigma] * base.n}
            config = base.with_overrides(overrides)
            result, _, _ = run_experiment(config, kind, duration)
            for check in analyse_run(config, kind, result):
                yield scenario, check


def _fmt(x: Any) -> str:
    return '—' if x is None else (f'{x:.3g}' if isinstance(x, float) else str(x))


def markdown(rows: Sequence[Tuple[str, BoundCheck]]) -> str:
    lines = [
        '| scenario | controller | interval (s) | key quantities | bound | observed max '
        '| bound/observed | holds |',
        '|---|---|---|---|---:|---:|---:|---|',
    ]
    for scenario, c in rows:
        q = c.quantities
        if c.controller == 'fat':
            key = (
                f"sup\\|ε_φ\\| = {q['eps_phi_sup']:.3g}, ‖W_φ‖ = {q['W_phi_norm']:.3g}, "
                f"σ = {q['sigma']:g}, μ = {q['mu']:.3g}"
            )
        else:
            key = (
                f"δ = {q['delta']:.3g}, ε_c = {q['eps_c']:.3g}, K_v = {q['K_v']:.3g}, "
                f"‖P₂‖ = {q['P2_norm']:.3g}"
            )
        holds = c.premise if c.premise else ('yes' if c.holds else 'no')
        lines.append(
            f'| {scenario} | {c.controller} | {c.interval[0]:g}–{c.interval[1]:g} | {key} | '
            f'{_fmt(c.bound)} | {_fmt(c.observed)} | {_fmt(c.ratio)} | {holds} |'
        )
    return '\n'.join(lines)


def figures(rows: Sequence[Tuple[str, BoundCheck]], out_dir: Union[str, Path]) -> List[Path]:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for scenario, c in rows:
        fig, ax = plt.subplots(figsize=(7.5, 3.6), constrained_layout=True)
        name = '‖x(t)‖ = ‖[e, ė]‖' if c.controller == 'fat' else '‖X(t)‖ = ‖[x1, x2]‖'
        ax.semilogy(c.t, c.norm, lw=1, label=name)
        if c.envelope is not None:
            ax.semilogy(
                c.t,
                c.envelope,
                'r--',
                lw=1,
                label='eq. (57) envelope' if c.controller == 'fat' else 'β, eq. (32)',
            )
        else:
            ax.text(
                0.02, 0.9, f'no bound: {c.premise}', transform=ax.transAxes, fontsize=7, wrap=True
            )
        ax.set_xlabel('time t (s)')
        ax.set_ylabel('norm')
        ax.set_title(
            f'{c.controller.upper()} ({scenario}), joint {c.joint}: the state against its bound',
            fontsize=10,
        )
        ax.grid(alpha=0.3, which='both')
        ax.legend(fontsize=8)
        path = out / f'bounds_{c.controller}_{scenario}_joint{c.joint}.png'
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths
