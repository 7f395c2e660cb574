"""The external disturbance phi(t): one sign at both entries, exact integration across its start.

The reference is written out here from eqs. (1)-(3) and integrated by scipy's LSODA at rtol 1e-10,
the closed loop's commands held over each period, every period split at the disturbance's start,
phi evaluated directly (a step by which side of its start a piece lies on, a sine at every
instant). The core must agree with it to 1e-6 rad at every sample of a 30 s run.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import SINGLE_LINK, TWO_LINK, core_replay, plant_from
from fjedr_ros.core.config import PLANT_NODE, TRAJECTORY_NODE, ExperimentConfig
from fjedr_ros.core.builders import build_controller, build_plant, build_sensor, build_trajectory
from fjedr_ros.core.disturbance import Disturbance
from fjedr_ros.core.simulation import simulate

H = 0.01
BOUND = 1e-6  # rad, the core's promise against LSODA


def reference_rhs(plant, phi_armature):
    """dx/dt of eqs. (1)-(3), written out (not the plant's rhs), for an applied voltage v(t)."""
    m, n, robot = plant.motors, plant.n, plant.robot

    def rhs(t, x, v):
        q, qd, th, thd, ia = x.reshape(5, n)
        coupling = m.stiffness * (m.gear_ratio * th - q)  # K (r theta_m - q)
        qdd = np.linalg.solve(
            robot.inertia(q),
            coupling - plant.link_friction * qd - robot.coriolis(q, qd) @ qd - robot.gravity(q),
        )  # eq. (1)
        thdd = (
            m.torque_constant * ia - m.rotor_damping * thd - m.gear_ratio * coupling
        ) / m.rotor_inertia  # (2)
        iad = (
            v - phi_armature(t) - m.resistance * ia - m.back_emf_constant * thd
        ) / m.inductance  # (3)
        return np.concatenate([qd, qdd, thd, thdd, iad])

    return rhs


def phi_of(kind, amplitude, start, frequency):
    """phi(t) on a piece [a, b] of time without `start`: (a + b) / 2 decides the side."""
    amplitude = np.asarray(amplitude, dtype=float)

    def on_piece(a, b):
        on = (a + b) / 2 > start
        if kind == 'step':
            return lambda t: amplitude * on
        return lambda t: amplitude * np.sin(2 * np.pi * frequency * (t - start)) * on

    return on_piece


def reference_run(plant, x0, commands, entry, phi_piece, start, u_max, t0=0.0):
    """The closed loop's commands u_k replayed from x0 at t0: v(t) = sat(u_k - phi(t)) at the
    command entry, or v = sat(u_k) with phi in eq. (3) at the armature entry; pieces split at
    `start`."""
    x, out = np.asarray(x0, dtype=float), [np.asarray(x0, dtype=float)]
    zero = lambda t: np.zeros(plant.n)  # noqa: E731
    for k, u in enumerate(commands):
        a, b = t0 + k * H, t0 + (k + 1) * H
        edges = [a, start, b] if a + 1e-9 < start < b - 1e-9 else [a, b]
        for lo, hi in zip(edges[:-1], edges[1:]):
            phi = phi_piece(lo, hi)
            if entry == 'armature':
                rhs = reference_rhs(plant, phi)

                def f(t, y, rhs=rhs):
                    return rhs(t, y, np.clip(u, -u_max, u_max))
            else:
                rhs = reference_rhs(plant, zero)

                def f(t, y, rhs=rhs, phi=phi):
                    return rhs(t, y, np.clip(u - phi(t), -u_max, u_max))

            sol = solve_ivp(f, (lo, hi), x, method='LSODA', rtol=1e-10, atol=1e-12)
            assert sol.success, sol.message
            x = sol.y[:, -1]
        out.append(x)
    return np.array(out)


CASES = {
    # kind, entry, amplitude per joint (V), start (s), frequency (Hz)
    'step at a sample, armature': ('step', 'armature', 3.0, 15.0, 0.0),
    'step between samples, armature': ('step', 'armature', 3.0, 12.345, 0.0),
    'step at a sample, command': ('step', 'command', 60.0, 15.0, 0.0),
    'step between samples, command': ('step', 'command', 60.0, 12.345, 0.0),
    'sine, armature': ('sine', 'armature', 3.0, 10.005, 0.7),
    'sine, command': ('sine', 'command', 20.0, 10.005, 0.37),
}


def _check(
    case,
    duration=30.0,
    low_rank=True,
    params=SINGLE_LINK,
    controller='fat',
    substeps=1,
    around_start=None,
    start=None,
):
    """A closed-loop run with the case's disturbance on every joint, and the reference; the
    largest |q - q_ref| over the joints and samples. around_start (s): the reference only from a
    second before the disturbance starts, for that long, from the run's state there (between
    samples the closed loop is the plant driven by the run's held commands). start (s): another
    start than the case's, its place within a period kept."""
    kind, entry, amplitude, case_start, frequency = CASES[case]
    start = case_start if start is None else start
    n = ExperimentConfig.from_files([params]).n
    overrides = {
        'disturbance.kind': kind,
        'disturbance.entry': entry,
        'disturbance.amplitude': [amplitude] * n,
        'disturbance.time': [start] * n,
        'disturbance.frequency': frequency,
        'sensor.velocity': 'exact',
        'integration_substeps': substeps,
    }
    config = ExperimentConfig.from_files([params], {PLANT_NODE: overrides})
    p = config.nodes[PLANT_NODE]
    plant = build_plant(p)
    plant.low_rank = low_rank
    trajectory = build_trajectory(config.nodes[TRAJECTORY_NODE])
    result = simulate(
        plant,
        build_controller(controller, config.controller_params(controller), trajectory),
        trajectory,
        build_sensor(p),
        duration,
        H,
        np.asarray(p['initial.positions']),
        p['initial.hold_current'],
    )
    first, last = 0, len(result.t) - 1
    if around_start is not None:
        first = int(np.floor((start - 1.0) / H))
        last = min(last, first + int(round(around_start / H)))
    reference = reference_run(
        plant,
        result.states[first],
        result.u[first:last],
        entry,
        phi_of(kind, [amplitude] * n, start, frequency),
        start,
        plant.u_max,
        t0=first * H,
    )
    gap = np.max(np.abs(result.states[first : last + 1, :n] - reference[:, :n]))
    return gap, result


# LSODA from a second before the start, for 6 s: the start and the transient it drives, and 2 to
# 4 periods of a sine (the reference over the whole 30 s took 20-30 s a case; before the start the
# integrator is held to LSODA over the 30 s by test_plant's accuracy tests)
AROUND_START = 6.0


# the paper's case in the fast tier, the others in the whole suite
@pytest.mark.parametrize(
    'case',
    [
        pytest.param(c, marks=() if c == 'step at a sample, command' else pytest.mark.slow)
        for c in sorted(CASES)
    ],
)
def test_the_single_link_is_exact_across_the_disturbance_start(case):
    gap, result = _check(case, around_start=AROUND_START)
    assert np.max(np.abs(result.e[1500:])) > 1e-3  # the disturbance did act
    assert gap <= BOUND, f'{case}: max |q - q_ref| = {gap:.2e} rad'


@pytest.mark.slow
def test_the_general_integrator_path_is_exact_across_a_step_between_samples():
    gap, _ = _check('step between samples, armature', low_rank=False, around_start=AROUND_START)
    assert gap <= BOUND


# The arm's closed loop disturbed 8 s sooner than the single link's (the same place within a
# period): it saturates there too, and the 8 s it takes the core to reach the start are not run
ARM_START = {'step between samples, armature': 4.345, 'sine, command': 2.005}


@pytest.mark.slow
@pytest.mark.parametrize('case', sorted(ARM_START))
def test_the_two_link_arms_closed_loop_is_exact_across_the_disturbance_start(case):
    """The arm's experiment, both kinds and both entries between them, run to 4 s past the
    disturbance's start and compared with LSODA from a second before it (the reference over the
    whole 30 s took a minute a case; before the start the arm's integrator is held to LSODA by
    its own accuracy test). The DAFC, and 8 integrator steps per period: the shipped arm's closed
    loop saturates there, and at one step per period the arm's integrator path is not within
    1e-6 rad of LSODA there even without a disturbance (docs/design.md, "The disturbance")."""
    start = ARM_START[case]
    gap, result = _check(
        case,
        start + 4.0,
        params=TWO_LINK,
        controller='dafc',
        substeps=8,
        around_start=5.0,
        start=start,
    )
    compared = (result.t >= start - 1.0) & (result.t <= start + 4.0)
    assert np.max(np.abs(result.v[compared])) == 12.0  # it saturates where it is compared
    assert gap <= BOUND, f'{case}: max |q - q_ref| = {gap:.2e} rad'


ARM_CASES = [
    ('step', 'armature', 1.2345),
    ('step', 'command', 1.2345),
    ('step', 'armature', 1.5),
    ('step', 'command', 1.5),
    ('sine', 'armature', 1.005),
    ('sine', 'command', 1.005),
]


@pytest.mark.slow
@pytest.mark.parametrize('kind, entry, start', ARM_CASES)
def test_the_two_link_arm_is_exact_across_the_disturbance_start(kind, entry, start):
    """Every case on the arm's general integrator path at one step per period, open loop for 3 s
    (smooth voltages, as the arm's own accuracy test; a double pendulum driven open loop for 30 s
    is chaotic)."""
    config = ExperimentConfig.from_files([TWO_LINK])
    amplitude = [3.0, -3.0]
    plant = plant_from(
        config,
        **{
            'disturbance.kind': kind,
            'disturbance.entry': entry,
            'disturbance.amplitude': amplitude,
            'disturbance.time': [start, start],
            'disturbance.frequency': 0.7,
        },
    )
    x0, v_hold = plant.rest_state(np.array([0.8, 0.4]))
    t = np.arange(300) * H
    commands = v_hold + np.stack([3 * np.sin(2 * t), -2 * np.cos(3 * t)], axis=1)
    core = core_replay(plant, x0, commands, H)
    reference = reference_run(
        plant, x0, commands, entry, phi_of(kind, amplitude, start, 0.7), start, plant.u_max
    )
    undisturbed = core_replay(plant_from(config), x0, commands, H)
    assert np.max(np.abs(core[:, :2] - undisturbed[:, :2])) > 1e-3  # the disturbance did act
    assert np.max(np.abs(core[:, :2] - reference[:, :2])) <= BOUND


def test_a_period_is_split_at_a_start_between_samples_and_not_at_a_sample():
    plant = plant_from(
        ExperimentConfig.from_files([SINGLE_LINK]),
        **{
            'disturbance.kind': 'step',
            'disturbance.entry': 'armature',
            'disturbance.time': [12.345],
        },
    )
    assert plant.breakpoints(12.34, 12.35) == [12.345]
    assert plant.breakpoints(12.33, 12.34) == []
    at_sample = Disturbance('step', [1.0], [15.0])
    assert at_sample.breakpoints(1499 * H, 1500 * H) == []  # 15 s is that period's end
    assert at_sample.breakpoints(1500 * H, 1501 * H) == []  # and the next one's start
    np.testing.assert_array_equal(
        at_sample.on_segment(1499 * H)(1500 * H), [0.0]
    )  # not felt early
    np.testing.assert_array_equal(at_sample.on_segment(1500 * H)(1500 * H), [1.0])


@pytest.mark.parametrize('entry', ['armature', 'command'])
def test_a_positive_phi_moves_the_link_the_same_way_at_both_entries(entry):
    """Eq. (3)'s sign at both entries: a positive phi opposes a positive voltage, so a positive
    step held on an open-loop plant at rest drives q down at either entry."""
    config = ExperimentConfig.from_files([SINGLE_LINK])
    plant = plant_from(
        config,
        **{
            'disturbance.kind': 'step',
            'disturbance.entry': entry,
            'disturbance.amplitude': [3.0],
            'disturbance.time': [0.0],
        },
    )
    x0, v_hold = plant.rest_state(np.array([1.26]), hold_current=True)
    x = x0
    for k in range(50):
        x = plant.advance(k * H, x, v_hold, H)
    assert x[0] < 1.26 - 1e-3


def test_the_two_entries_move_the_link_alike_while_nothing_saturates():
    """Without saturation, sat(u - phi) at the amplifier and -phi in eq. (3) are the same input:
    0.5 s of a held voltage with a 2 V step give the same motion at both entries."""
    config = ExperimentConfig.from_files([SINGLE_LINK])
    runs = []
    for entry in ('armature', 'command'):
        plant = plant_from(
            config,
            **{
                'disturbance.kind': 'step',
                'disturbance.entry': entry,
                'disturbance.amplitude': [2.0],
                'disturbance.time': [0.1234],
            },
        )
        x, _ = plant.rest_state(np.array([1.26]))
        for k in range(50):
            x = plant.advance(k * H, x, [3.0], H)
        runs.append(x)
    np.testing.assert_allclose(runs[0], runs[1], rtol=0, atol=1e-9)
