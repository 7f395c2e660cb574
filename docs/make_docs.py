"""Regenerate docs/results.md, docs/parameters.md and docs/figures/*.png from the shipped
parameters (make docs).

Everything with a number in docs/ comes from here: the rig's derived figures, Table 1, and the
runs behind each choice that the paper leaves open (disturbance entry, DAFC inputs, readings and
gains, FAT's Lyapunov Q, the velocity filter). parameters.md is rendered from
parameters.template.md, each {{name}} replaced by a figure computed here (FACTS).
"""

import json
import re
import sys
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fjedr_ros.core.config import (
    PLANT_NODE,
    TRAJECTORY_NODE,
    ExperimentConfig,  # noqa: E402
    controller_node,
)
from fjedr_ros.core.builders import build_plant, build_trajectory
from fjedr_ros.core.simulation import run_experiment  # noqa: E402
from fjedr_ros.reports.figures import paper_figures  # noqa: E402
from fjedr_ros.reports.tables import format_table1_markdown  # noqa: E402

DOCS = Path(__file__).resolve().parent
PARAMS = DOCS.parent / 'params' / 'single_link.yaml'
FIGURES = DOCS / 'figures'
DISTURBED = {'disturbance.kind': 'step'}
FACTS = {}  # name -> text, for parameters.template.md


def run(controller, plant=None, controller_params=None, duration=30.0):
    node = controller_node(controller)
    overrides = {PLANT_NODE: plant or {}, node: controller_params or {}}
    config = ExperimentConfig.from_files([PARAMS], overrides)
    result, indexes, _ = run_experiment(config, controller, duration)
    return result, indexes


def fmt(indexes):
    return (
        f"{indexes['max_abs_e'][0]:.4f} | {indexes['rms_e'][0]:.4f} | "
        f"{indexes['saturation_fraction'][0]:.3f}"
    )


def rig_section():
    config = ExperimentConfig.from_files([PARAMS])
    p = config.nodes[PLANT_NODE]
    plant = build_plant(p)
    m = plant.motors
    r, km, kb, res, j, b = (
        float(getattr(m, k)[0])
        for k in (
            'gear_ratio',
            'torque_constant',
            'back_emf_constant',
            'resistance',
            'rotor_inertia',
            'rotor_damping',
        )
    )
    d = float(plant.robot.inertia([0.0])[0, 0])
    mgl = p['robot.link_mgl'][0]
    d_eff = d + j / r**2
    f_eff = p['link_friction'][0] + b / r**2
    # linearization at q_d's mean, gravity included
    a = plant.linear_part(np.array([1.26]))
    a[1, 0] -= mgl * np.cos(1.26) / d
    eig = np.linalg.eigvals(a)
    traj = build_trajectory(config.nodes[TRAJECTORY_NODE])
    t = np.arange(0, 5.0, 0.001)
    refs = [traj(x) for x in t]
    q, qd, qdd = (np.array([getattr(x, k)[0] for x in refs]) for k in ('q', 'qd', 'qdd'))
    torque = d_eff * qdd + f_eff * qd + mgl * np.sin(q)  # rigid inverse dynamics at the joint
    current = r * torque / km
    v_needed = res * current + kb * qd / r
    FACTS['voltage_gain'] = f'{km / (r * res * d_eff):.2f}'
    lines = [
        '## The default rig, derived',
        '',
        f'- Link inertia D = {d:.4f} kg·m², gravity mgl = {mgl:.4f} N·m; reflected rotor inertia '
        f'J/r² = {j / r**2:.4f} kg·m².',
        f'- Voltage → acceleration gain Km/(r·R·(D + J/r²)) = {km / (r * res * d_eff):.4f} rad/s² '
        'per V '
        '(eq. 34 treats the voltage as an acceleration).',
        f'- Back-emf damping at the joint Km·Kb/(r²·R) = {km * kb / (r**2 * res):.3f} N·m·s/rad; '
        f'mechanical time constant (D + J/r²)/that = {d_eff / (km * kb / (r**2 * res)):.3f} s.',
        f'- Stall current u_max/R = {p["u_max"] / res:.1f} A; stall torque at the joint '
        f'Km·u_max/(R·r) = {km * p["u_max"] / (res * r):.1f} N·m (gravity needs at most {mgl:.2f} '
        'N·m).',
        f'- Electrical time constant L/R = {m.inductance[0] / res * 1e3:.2f} ms.',
        '- Eigenvalues of the plant linearized at q = 1.26 rad (1/s): '
        + ', '.join(
            f'{z.real:.1f}{z.imag:+.1f}j' if abs(z.imag) > 1e-9 else f'{z.real:.2f}'
            for z in sorted(eig, key=lambda z: (abs(z), z.imag))
        )
        + '.',
        f'- Voltage budget of eq. (60) on the rigid model: |v| ≤ {np.max(np.abs(v_needed)):.2f} V '
        f'(resistive {np.max(np.abs(res * current)):.2f} V, back-emf '
        f'{np.max(np.abs(kb * qd / r)):.2f} V) '
        f'of the {p["u_max"]:g} V available.',
        '',
    ]
    return lines


def table1_section():
    results, runs = {}, {}
    for scenario, plant in (('nominal', {}), ('disturbance', DISTURBED)):
        results[scenario], runs[scenario] = {}, {}
        for c in ('dafc', 'fat', 'pd', 'pid'):
            result, indexes = run(c, plant)
            results[scenario][c] = indexes
            runs[scenario][c] = vars(result)
    paper_figures(runs, FIGURES, 12.0, 15.0)
    inside = np.sum(
        np.abs(np.arange(3001) * 0.01 - 22.5) <= 7.5 + 1e-9
    )  # samples in [15, 30] at h = 10 ms
    FACTS['window_samples'] = str(inside)
    FACTS['eq62_bias_percent'] = f'{(np.sqrt(inside * 0.01 / 15.0) - 1) * 100:.3f}'
    for scenario in results:
        for c in results[scenario]:
            FACTS[f'{c}_{scenario}_max_e'] = f"{results[scenario][c]['max_abs_e'][0]:.4f}"
            FACTS[f'{c}_{scenario}_rms_e'] = f"{results[scenario][c]['rms_e'][0]:.4f}"
    return [
        '## Table 1, reproduced',
        '',
        'Indexes over 15 ≤ t ≤ 30 s (eqs. 61–62). The paper reports the disturbance scenario; '
        'the PD and PID columns are baselines it does not have (next section).',
        '',
        format_table1_markdown(results),
        '',
        'Figures 4–11: `figures/fig04_nominal_tracking.png` … '
        '`figures/fig11_disturbance_estimate.png`.',
        '',
    ]


def baselines_section():
    """What adaptation buys under the 60 V step: the FAT beside its own error dynamics without the
    estimate (PD), and a PID whose anti-windup reads what the actuator applied; beside it the same
    PID bounded at the actuator's 12 V, to show why that bound is not the baseline's."""
    rows = [
        '## Baselines: what adaptation buys',
        '',
        '| controller | scenario | max \\|e\\| (rad) | RMS e (rad) | saturated fraction |',
        '|---|---|---:|---:|---:|',
    ]
    cases = (
        ('fat', 'FAT', {}),
        ('pd', 'PD (the FAT with W = 0)', {}),
        ('pid', 'PID, anti-windup on the applied voltage', {}),
        ('pid', 'PID, its output bounded at ±12 V', {'output_limit': [12.0]}),
    )
    for c, label, over in cases:
        for scenario, plant in (('nominal', {}), ('disturbance', DISTURBED)):
            _, indexes = run(c, plant, over)
            rows.append(f'| {label} | {scenario} | {fmt(indexes)} |')
    return rows + [
        '',
        ' '.join(
            (
                "The PD is eq. (36) with the Fourier estimate removed: the FAT's gain over it",
                "under the step is what the adaptation buys. The paper's disturbance enters the",
                'command before the limiter (v = sat(u − φ), docs/design.md), so rejecting 60 V',
                "takes a command near 65 V. The FAT's and the PD's unbounded commands give it; so",
                "does the PID, whose output is bounded by the plant's command_limit (1000 V) and",
                'whose integral stops only where it would grow into a limit the actuator',
                'reports it sat at (conditional integration on the applied voltage,',
                "parameters.md): it rejects the step. Bounded at the actuator's ±12 V (the last",
                'rows), as a PID that judged',
                'saturation by its own command would have to be, it saturates and the link falls',
                'away. What each baseline cannot do: the PD has no integral, so a constant',
                'disturbance leaves it an offset; the PID has no model of the trajectory\'s',
                'acceleration (the PD and the FAT feed q̈_d forward), so it lags the reference.',
                "The shipped gains are the FAT's Γp, Γd for both baselines and T_i = 1 s for the",
                'PID (parameters.md); no controller here is tuned for the step (the next section',
                'tunes them).',
            )
        ),
        '',
    ]


LABELS = (('dafc', 'DAFC'), ('fat', 'FAT'), ('pd', 'PD'), ('pid', 'PID'))


def tuned_alike_section():
    """The outcome of bench/tuning.py (docs/tuning.json): does the FAT still win when both are
    tuned alike, through the rig's sensor?"""
    from fjedr_ros.core.tuning import TuningResult, at_bounds
    from fjedr_ros.reports.tables import controller_label

    record = json.loads((DOCS / 'tuning.json').read_text())
    rows = {(r['controller'], r['gains'], r['scenario']): r for r in record['held_out']}
    scenarios = list(dict.fromkeys(r['scenario'] for r in record['held_out']))
    paper = scenarios[0]
    b = record['budget']
    results = {r['kind']: r for r in record['results']}

    def cell(kind, gains, scenario=paper):
        r = rows[(kind, gains, scenario)]
        return f"{r['max_abs_e_worst']:.4f} | {r['rms_e_worst']:.4f}"

    def jitter(kind, gains):
        return f"{results[kind][gains + '_jitter']:.2f}"

    lines = [
        '## Tuned alike (`fjedr-tune`)',
        '',
        ' '.join(
            (
                "Every controller's free parameters tuned by the same differential evolution",
                f"(seed {b['seed']}, population {b['population']}, {b['generations']} "
                'generations,',
                f"{results['fat']['simulations']} simulations each) on a set of scenarios",
                "seen through the rig's sensor (its counts, their noise, the 20 Hz velocity",
                'filter), a member whose applied voltage jitters by more than',
                f"{record['jitter_limit']:g} V out; then run, through the same sensor, on the",
                "paper's 60 V step, which the tuning never saw ([tuning.md](tuning.md) has the",
                'protocol, every held-out scenario, the tuned values and the time, from',
                '`bench/tuning.py`).',
            )
        ),
        '',
        '| controller | shipped: max \\|e\\| (rad) | RMS e | jitter (V) | tuned: max \\|e\\| '
        '| RMS e | jitter (V) |',
        '|---|---:|---:|---:|---:|---:|---:|',
    ]
    for kind, label in LABELS:
        lines.append(
            f'| {label} | {cell(kind, "shipped")} | {jitter(kind, "shipped")} | '
            f'{cell(kind, "tuned")} | {jitter(kind, "tuned")} |'
        )
    worst = {
        k: max(rows[(k, 'tuned', s)]['max_abs_e_worst'] for s in scenarios)
        for k in ('dafc', 'fat', 'pd', 'pid')
    }
    tuned_rms = {k: rows[(k, 'tuned', paper)]['rms_e_worst'] for k in ('dafc', 'fat')}
    if tuned_rms['dafc'] < tuned_rms['fat']:
        verdict = (
            'With both tuned alike the ranking of Table 1 does not hold: the tuned DAFC '
            "tracks the paper's step better than the tuned FAT"
        )
    else:
        verdict = (
            "With both tuned alike the FAT still tracks the paper's step better than the DAFC"
        )
    robust = (
        'the tuned FAT is the more robust'
        if worst['fat'] <= worst['dafc']
        else 'the tuned DAFC is the more robust'
    )
    best = min(
        ((label, rows[(k, 'tuned', paper)]['rms_e_worst']) for k, label in LABELS),
        key=lambda pair: pair[1],
    )
    beyond = [
        label for kind, label in LABELS if results[kind]['shipped_jitter'] > record['jitter_limit']
    ]
    bound = [
        f"{controller_label(k)} {name}"
        for k, r in results.items()
        for name in at_bounds(TuningResult(k, tuple(r['tuned']), r['tuned'], r['shipped'], 0, 0))
    ]
    lines += [
        '',
        ' '.join(
            (
                f'{verdict}. Over every held-out scenario the tuned DAFC\'s worst max|e| is',
                f"{worst['dafc']:.3f} rad and the tuned FAT's {worst['fat']:.3f} rad: {robust};",
                f"the tuned baselines' are {worst['pd']:.3f} rad (PD) and {worst['pid']:.3f} rad",
                '(PID, whose anti-windup reads the applied voltage).',
                f"The lowest RMS e on the paper's step is the tuned {best[0]}'s",
                f'({best[1]:.4f} rad):',
                'a baseline that can reject the step, tuned alike, is a rival to reckon with.'
                if best[0] in ('PD', 'PID')
                else 'no baseline, tuned alike, matches the adaptive laws.',
                'Through the rig\'s sensor the shipped gains of '
                + (', '.join(beyond) if beyond else 'no controller')
                + ' jitter beyond the limit: what the paper runs would put that noise on a motor.',
                'At a bound of its search range: '
                + (', '.join(bound) if bound else 'no tuned value')
                + '. One seed and one draw of plants: the spread of these numbers over seeds is',
                "issue 35's next step, and the ranking above is no more than this one draw's.",
            )
        ),
        '',
    ]
    return lines


def pinned_table_section():
    """docs/table1.json: every index of `fjedr-sim --compare` (both scenarios and controllers), at
    full precision, which test_sim_cli pins the command to: a change of the results shows here."""
    from fjedr_ros.studies.paper import DisturbanceOptions, compare

    table = compare([PARAMS], 30.0, DisturbanceOptions())
    doc = {
        'command': 'fjedr-sim --compare',
        'window': list(table.window),
        'results': table.results,
    }
    (DOCS / 'table1.json').write_text(json.dumps(doc, indent=1) + '\n', encoding='utf-8')
    return []


def disturbance_entry_section():
    fig, axes = plt.subplots(2, 1, figsize=(7.5, 6), sharex=True, constrained_layout=True)
    rows = [
        '## Where the 60 V disturbance enters',
        '',
        '| entry | controller | max \\|e\\| (rad) | RMS e (rad) | saturated fraction |',
        '|---|---|---:|---:|---:|',
    ]
    for ax, entry in zip(axes, ('armature', 'command')):
        for c, colour in (('dafc', 'tab:red'), ('fat', 'tab:blue')):
            result, indexes = run(c, {**DISTURBED, 'disturbance.entry': entry})
            rows.append(f'| {entry} | {c} | {fmt(indexes)} |')
            ax.plot(result.t, result.q[:, 0], color=colour, lw=1, label=c.upper())
        ax.plot(result.t, result.q_d[:, 0], 'k--', lw=1, label='$q_d$')
        ax.axvline(15.0, color='k', lw=0.8, alpha=0.6)
        ax.set_title(
            f'60 V step at t = 15 s entering the {entry}'
            + (' circuit, eq. (3)' if entry == 'armature' else ' before the limiter'),
            fontsize=10,
        )
        ax.set_ylabel('q (rad)')
    return rows + save_panels(fig, axes, 'disturbance_entry')


def save_panels(fig, axes, name):
    """Grid, legend and time axis on stacked panels; write figures/<name>.png; its Markdown."""
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[-1].set_xlabel('time t (s)')
    fig.savefig(FIGURES / f'{name}.png', dpi=110)
    plt.close(fig)
    return ['', f'![{name}](figures/{name}.png)', '']


def dafc_inputs_section():
    states = {
        'fuzzy_inputs': 'states',
        'centres_1': [0.63, 1.26, 1.89],
        'centres_2': [-0.8, 0.0, 0.8],
    }
    fig, axes = plt.subplots(2, 1, figsize=(7.5, 6), sharex=True, constrained_layout=True)
    rows = [
        '## DAFC fuzzy inputs: (x1, x2) of eq. (14) or (q, q̇) of Section 5',
        '',
        '| inputs | scenario | max \\|e\\| (rad) | RMS e (rad) | saturated fraction |',
        '|---|---|---:|---:|---:|',
    ]
    for ax, (scenario, plant) in zip(axes, (('nominal', {}), ('disturbance', DISTURBED))):
        for label, extra, colour in (
            ('errors (x1, x2)', {}, 'tab:red'),
            ('states (q, q̇)', states, 'tab:green'),
        ):
            result, indexes = run('dafc', plant, extra)
            rows.append(f'| {label} | {scenario} | {fmt(indexes)} |')
            ax.plot(result.t, result.e[:, 0], color=colour, lw=1, label=label)
        ax.set_title(f'DAFC joint error, {scenario}', fontsize=10)
        ax.set_ylabel('e (rad)')
    return rows + save_panels(fig, axes, 'dafc_inputs')


def dafc_readings_section():
    """The DAFC choices the paper leaves open, each against the shipped one, both scenarios."""
    width = 0.5
    variants = (
        ('shipped: exp(−½((z−c)/σ)²), σ = 0.5, Q = diag(1e4, 0.01)', 'shipped', {}),
        (
            'the other Gaussian reading: exp(−((z−c)/σ)²), σ = 0.5 (width σ/√2 = '
            f'{width / np.sqrt(2):.4f})',
            'narrow',
            {'membership_width': width / np.sqrt(2)},
        ),
        ('Q = diag(1e6, 1), the FAT\'s Q', 'fat_q', {'lyapunov_q': [1e6, 1.0]}),
    )
    rows = [
        '## DAFC: the readings and gains the paper leaves open',
        '',
        'Each row changes one thing against the shipped DAFC; the FAT row is the shipped FAT.',
        '',
        '| DAFC variant | nominal max \\|e\\| | nominal RMS e | disturbed max \\|e\\| | disturbed '
        'RMS e |',
        '|---|---:|---:|---:|---:|',
    ]
    for label, key, extra in variants:
        _, nominal = run('dafc', {}, extra)
        _, disturbed = run('dafc', DISTURBED, extra)
        for scenario, indexes in (('nominal', nominal), ('disturbance', disturbed)):
            FACTS[f'dafc_{key}_{scenario}_max_e'] = f"{indexes['max_abs_e'][0]:.4f}"
            FACTS[f'dafc_{key}_{scenario}_rms_e'] = f"{indexes['rms_e'][0]:.4f}"
        rows.append(
            f'| {label} | {nominal["max_abs_e"][0]:.4f} | {nominal["rms_e"][0]:.4f} | '
            f'{disturbed["max_abs_e"][0]:.4f} | {disturbed["rms_e"][0]:.4f} |'
        )
    _, nominal = run('fat', {})
    _, disturbed = run('fat', DISTURBED)
    rows.append(
        f'| (FAT, shipped) | {nominal["max_abs_e"][0]:.4f} | {nominal["rms_e"][0]:.4f} | '
        f'{disturbed["max_abs_e"][0]:.4f} | {disturbed["rms_e"][0]:.4f} |'
    )
    FACTS['narrow_width'] = f'{width / np.sqrt(2):.4f}'
    return rows + ['']


def lyapunov_q_section():
    rows = [
        '## FAT: the Lyapunov Q of eq. (46)',
        '',
        '| Q | τ = 2Γp²·Q_φ/q11 (s) | nominal max \\|e\\| | nominal RMS e | disturbed max \\|e\\| '
        '| disturbed RMS e |',
        '|---|---:|---:|---:|---:|---:|',
    ]
    for q11 in (1.0, 1e4, 1e5, 1e6, 3e6):
        _, nominal = run('fat', {}, {'lyapunov_q': [q11, 1.0]})
        _, disturbed = run('fat', DISTURBED, {'lyapunov_q': [q11, 1.0]})
        tau = 2 * 150.0**2 * 50.0 / q11
        rows.append(
            f'| diag({q11:g}, 1) | {tau:.3g} | {nominal["max_abs_e"][0]:.4f} | '
            f'{nominal["rms_e"][0]:.4f} | '
            f'{disturbed["max_abs_e"][0]:.4f} | {disturbed["rms_e"][0]:.4f} |'
        )
    rows.append('')
    rows += [
        '## DAFC: Q and k1',
        '',
        '| Q | k1 | nominal max \\|e\\| | nominal RMS e | disturbed max \\|e\\| | disturbed RMS e '
        '|',
        '|---|---:|---:|---:|---:|---:|',
    ]
    for q, k1 in (
        ((1e4, 0.01), 1.0),
        ((1e4, 0.01), 0.5),
        ((1e4, 0.01), 2.0),
        ((1e3, 0.001), 1.0),
        ((1e5, 0.1), 1.0),
        ((1e6, 1.0), 1.0),
    ):
        extra = {'lyapunov_q': list(q), 'k1': [k1]}
        _, nominal = run('dafc', {}, extra)
        _, disturbed = run('dafc', DISTURBED, extra)
        rows.append(
            f'| diag({q[0]:g}, {q[1]:g}) | {k1:g} | {nominal["max_abs_e"][0]:.4f} | '
            f'{nominal["rms_e"][0]:.4f} | {disturbed["max_abs_e"][0]:.4f} | '
            f'{disturbed["rms_e"][0]:.4f} |'
        )
    return rows + ['']


def velocity_section():
    rows = [
        '## Velocity from filtered differentiation',
        '',
        '| velocity | controller | nominal max \\|e\\| | disturbed max \\|e\\| | disturbed RMS e '
        '|',
        '|---|---|---:|---:|---:|',
    ]
    for label, plant in (
        ('exact', {'sensor.velocity': 'exact'}),
        ('filtered, 10 Hz', {'sensor.velocity_cutoff': 10.0}),
        ('filtered, 20 Hz (default)', {}),
        ('filtered, 40 Hz', {'sensor.velocity_cutoff': 40.0}),
    ):
        for c in ('dafc', 'fat'):
            _, nominal = run(c, plant)
            _, disturbed = run(c, {**plant, **DISTURBED})
            rows.append(
                f'| {label} | {c} | {nominal["max_abs_e"][0]:.4f} | '
                f'{disturbed["max_abs_e"][0]:.4f} | '
                f'{disturbed["rms_e"][0]:.4f} |'
            )
    return rows + ['']


def weight_drift_section():
    """Adaptive weights under a persistent disturbance their basis cannot represent."""
    disturbance = {
        'disturbance.kind': 'sine',
        'disturbance.amplitude': [20.0],
        'disturbance.time': [0.0],
        'disturbance.frequency': 0.37,
    }
    seconds = 300.0
    rows = [
        '## Weight drift and its bound (σ-modification, leakage)',
        '',
        'A 20 V sine at 0.37 Hz on the command (not a harmonic of the 0.2 Hz reference), '
        f'{seconds:g} s.',
        '',
        '| controller | bound parameter | weight norm at 30 s | at 150 s | at 300 s | RMS e, last '
        '15 s (rad) |',
        '|---|---|---:|---:|---:|---:|',
    ]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), constrained_layout=True)
    for ax, (kind, key, values) in zip(
        axes, (('dafc', 'leakage', (0.0, 0.05)), ('fat', 'sigma', (0.0, 0.5)))
    ):
        for value in values:
            result, _ = run(kind, disturbance, {key: [value]}, duration=seconds)
            w = result.weight_norm[:, 0]
            at = lambda t: w[int(round(t / 0.01))]  # noqa: E731
            tail = result.t >= seconds - 15
            rms = float(np.sqrt(np.mean(result.e[tail, 0] ** 2)))
            rows.append(
                f'| {kind} | {key} = {value:g} | {at(30):.1f} | {at(150):.1f} | {at(300):.1f} | '
                f'{rms:.4f} |'
            )
            ax.plot(result.t, w, lw=1, label=f'{key} = {value:g}')
        ax.set_title(f'{kind.upper()}: norm of the adaptive weights', fontsize=10)
        ax.set_xlabel('time t (s)')
        ax.set_ylabel('‖weights‖ (V)')
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.savefig(FIGURES / 'weight_drift.png', dpi=110)
    plt.close(fig)
    return rows + ['', '![weight drift](figures/weight_drift.png)', '']


def bounds_section():
    from fjedr_ros.reports.bounds import figures as bound_figures, markdown, runs

    lines = ['## The stability bounds against the runs (fjedr-bounds)', '']
    for label, sigma in (
        ("the shipped parameters (FAT σ_φ = 0)", None),
        ('FAT with σ_φ = 0.01', 0.01),
    ):
        rows = list(runs([PARAMS], ('dafc', 'fat'), ('nominal', 'disturbance'), sigma, 30.0))
        if sigma is not None:
            rows = [r for r in rows if r[1].controller == 'fat']
            bound_figures(rows, FIGURES)
        else:
            bound_figures([r for r in rows if r[1].controller == 'dafc'], FIGURES)
        lines += [f'### {label}', '', markdown(rows), '']
    lines += [
        'Figures: `figures/bounds_<controller>_<scenario>_joint0.png` (the FAT ones with σ_φ = '
        '0.01).',
        '',
    ]
    return lines


def ur5e_section():
    """The six-joint UR5e (params/ur5e.yaml): its drives by the rule, and Table 1 per joint."""
    from fjedr_ros.core.drive_sizing import drives_for

    config = ExperimentConfig.from_files([DOCS.parent / 'params' / 'ur5e.yaml'])
    plant = config.nodes[PLANT_NODE]
    drives = drives_for(plant, config.nodes[TRAJECTORY_NODE])
    names = plant['joint_names']
    rows = [
        '| joint | D_ii over the reference (kg·m²) | M = Km/(r R) (N·m/V) | J (kg·m²) '
        '| R (Ω) | K (N·m/rad) | gain b(q) | gravity holding (V) |',
        '|---|---|---:|---:|---:|---:|---|---:|',
    ]
    for j, name in enumerate(names):
        d = {key: value[j] for key, value in drives.items()}
        m = d['torque_constant'] / (d['gear_ratio'] * d['resistance'])
        rows.append(
            f"| `{name}` | {d['inertia_min']:.4g} – {d['inertia_max']:.4g} "
            f"| {m:.4g} | {d['rotor_inertia']:.3g} | {d['resistance']:.4g} "
            f"| {d['stiffness']:.4g} | {d['gain_min']:.3f} – {d['gain_max']:.3f} "
            f"| {d['holding_voltage']:.2f} |"
        )
    FACTS['ur5e_drive_table'] = '\n'.join(rows)
    FACTS['ur5e_gain_min'] = f"{drives['gain_min'].min():.2f}"
    FACTS['ur5e_gain_max'] = f"{drives['gain_max'].max():.2f}"
    lines = [
        '## The six-joint UR5e (`params/ur5e.yaml`)',
        '',
        "Both controllers with the single link's gains on every joint (drives by the rule of "
        'parameters.md), the 30 s experiment with eq. (60) on every joint; indexes over '
        '15 <= t <= 30 s.',
        '',
        '| joint | scenario | DAFC max \\|e\\| | FAT max \\|e\\| | DAFC RMS e | FAT RMS e |',
        '|---|---|---:|---:|---:|---:|',
    ]
    results = {}
    for scenario, plant_overrides in (('nominal', {}), ('disturbance', DISTURBED)):
        for c in ('dafc', 'fat'):
            scenario_config = config.with_overrides({PLANT_NODE: plant_overrides})
            _, results[scenario, c], _ = run_experiment(scenario_config, c, 30.0)
    for j, name in enumerate(names):
        for scenario in ('nominal', 'disturbance'):
            d, f = results[scenario, 'dafc'], results[scenario, 'fat']
            lines.append(
                f"| `{name}` | {scenario} | {d['max_abs_e'][j]:.4f} "
                f"| {f['max_abs_e'][j]:.4f} | {d['rms_e'][j]:.4f} "
                f"| {f['rms_e'][j]:.4f} |"
            )
    FACTS['ur5e_fat_nominal_worst'] = f"{max(results['nominal', 'fat']['max_abs_e']):.4f}"
    return lines + ['']


def ceilings_facts():
    """The table of every bounded number in the parameter specs (the hardening ceilings)."""
    from fjedr_ros.core.config import NODE_SPECS, node_spec
    from fjedr_ros.core.controllers.plugin import registry

    rows = ['| node | parameter | range | units | while running |', '|---|---|---|---|---|']
    controllers = {p.node: node_spec(p.node) for p in registry().plugins.values()}
    for node, spec in {**NODE_SPECS, **controllers}.items():
        for param in spec.params + tuple(spec.per_joint):
            if param.kind.startswith('double') and param.high is not None:
                name = param.name if param in spec.params else f'<joint>.{param.name}'
                running = 'only tightened' if param.tighten_only else ''
                rows.append(
                    f'| `{node}` | `{name}` | {param.range_text()} | {param.units} | {running} |'
                )
    FACTS['ceilings_table'] = '\n'.join(rows)


def main():
    FIGURES.mkdir(exist_ok=True)
    ceilings_facts()
    lines = [
        '# Results (generated by `make docs`; do not edit)',
        '',
        f'From `params/single_link.yaml`, Python {sys.version.split()[0]}, numpy '
        f'{np.__version__}.',
        '',
    ]
    for section in (
        rig_section,
        table1_section,
        baselines_section,
        tuned_alike_section,
        pinned_table_section,
        disturbance_entry_section,
        dafc_inputs_section,
        dafc_readings_section,
        lyapunov_q_section,
        velocity_section,
        weight_drift_section,
        bounds_section,
        ur5e_section,
    ):
        lines += section()
        print(f'{section.__name__}: done', flush=True)
    (DOCS / 'results.md').write_text('\n'.join(lines), encoding='utf-8')
    (DOCS / 'parameters.md').write_text(
        render(DOCS / 'parameters.template.md', FACTS), encoding='utf-8'
    )
    print(f'wrote {DOCS / "results.md"}, {DOCS / "parameters.md"} and {FIGURES}/')


def render(template, facts):
    """The template's text with each {{name}} replaced by facts[name]; an unknown name is an
    error."""
    text = template.read_text(encoding='utf-8')
    missing = sorted(set(re.findall(r'\{\{(\w+)\}\}', text)) - set(facts))
    if missing:
        raise SystemExit(
            f'{template}: no figure for {{{{{missing[0]}}}}} (make_docs.py FACTS has '
            f'{sorted(facts)})'
        )
    body = re.sub(r'\{\{(\w+)\}\}', lambda m: facts[m.group(1)], text)
    return (
        '<!-- generated by `make docs` from parameters.template.md; edit the template -->\n' + body
    )


if __name__ == '__main__':
    main()
