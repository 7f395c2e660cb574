"""The plant: accuracy of the integrator against scipy, and the known limits of the model."""

import numpy as np
import pytest

from conftest import SINGLE_LINK, TWO_LINK, core_replay, plant_from, zoh_replay
from fjedr_ros.core.config import PLANT_NODE, ExperimentConfig
from fjedr_ros.core.simulation import run_experiment

H = 0.01


# the fast tier has the single link against LSODA around the step (test_disturbance)
@pytest.mark.slow
def test_integrator_matches_lsoda_over_the_30_s_experiment():
    """The core's exponential integrator against LSODA at tight tolerances, on the voltages of a
    closed-loop FAT run with the 60 V disturbance (saturated steps included): within 1e-6 rad."""
    config = ExperimentConfig.from_files([SINGLE_LINK], {PLANT_NODE: {'disturbance.kind': 'step'}})
    result, _, _ = run_experiment(config, 'fat', 30.0)
    assert np.max(np.abs(result.v)) == 12.0  # the run saturates
    plant = plant_from(config)
    x0 = result.states[0]
    core = core_replay(
        plant, x0, result.u[:-1], H
    )  # the commands, held; the plant's amplifier limits
    np.testing.assert_array_equal(core, result.states)  # the replay is the run itself
    reference = zoh_replay(
        plant, x0, result.v[:-1], H
    )  # the applied voltages (the step is at a sample)
    # every state block, each with its own bound: the stiff motor-side velocity is the hardest
    # (measured here: q 3.5e-10 rad, q_dot 2.3e-9 rad/s, theta_m 1.0e-8 rad, theta_m_dot 7.6e-7
    # rad/s of 64, I_a 3.7e-8 A)
    gaps = np.max(np.abs(core - reference), axis=0)
    bounds = {'q': 1e-8, 'q_dot': 1e-8, 'theta_m': 1e-7, 'theta_m_dot': 2e-6, 'I_a': 2e-7}
    for (name, bound), gap in zip(bounds.items(), gaps):
        assert gap <= bound, f'{name}: {gap:.2e} > {bound:g}'


@pytest.fixture(scope='module')
def arm_on_sines():
    """The two-link arm from rest at (0.8, 0.4) rad, 3 s of sine voltages about its holding
    voltages, and LSODA's motion (the tests that hold the arm's integrator to it share it: the
    integrator's settings do not change the model LSODA integrates)."""
    plant = plant_from(ExperimentConfig.from_files([TWO_LINK]))
    x0, v_hold = plant.rest_state(np.array([0.8, 0.4]))
    t = np.arange(300) * H
    voltages = v_hold + np.stack([3 * np.sin(2 * t), -2 * np.cos(3 * t)], axis=1)
    return x0, voltages, zoh_replay(plant, x0, voltages, H)


@pytest.mark.slow  # the fast tier compares the single link's 30 s with LSODA
def test_two_link_integrator_matches_lsoda(two_link_config, arm_on_sines):
    x0, voltages, reference = arm_on_sines
    core = core_replay(plant_from(two_link_config), x0, voltages, H)
    assert np.max(np.abs(core[:, :2] - reference[:, :2])) <= 1e-6


@pytest.mark.parametrize('config_name', ['single_link_config', 'two_link_config'])
def test_rest_with_the_gravity_holding_current_stays_at_rest(config_name, request):
    config = request.getfixturevalue(config_name)
    plant = plant_from(config)
    q0 = np.asarray(config.nodes[PLANT_NODE]['initial.positions'])
    x0, v_hold = plant.rest_state(q0, hold_current=True)
    np.testing.assert_allclose(plant.rhs(0.0, x0, v_hold), 0.0, atol=1e-9)
    x = core_replay(plant, x0, [v_hold] * 500, H)
    q, qd, th, thd, ia = np.abs(x - x0).reshape(len(x), 5, plant.n).transpose(1, 0, 2)
    assert q.max() < 1e-9 and th.max() < 1e-9  # rad
    # velocities see round-off of the stiff motor-side terms (r^2 K / J ~ 1e6 1/s^2): still tiny
    assert qd.max() < 1e-8 and thd.max() < 1e-7  # rad/s
    assert ia.max() < 1e-9  # A


def _open_loop_voltages(v_hold, seconds=3.0):
    t = np.arange(int(seconds / H)) * H
    return v_hold + 2.0 * np.sin(2.0 * t)[:, None]


def test_very_stiff_joint_approaches_the_rigid_model(single_link_config):
    """With K -> infinity, q = r theta_m and (D + J/r^2) q'' + (F + B/r^2) q' + g = (Km/r) I_a."""

    def rigid_rhs_for(plant):
        m = plant.motors
        r, km, kb = m.gear_ratio[0], m.torque_constant[0], m.back_emf_constant[0]
        d_eff = plant.robot.inertia([0.0])[0, 0] + m.rotor_inertia[0] / r**2
        f_eff = plant.link_friction[0] + m.rotor_damping[0] / r**2

        def rhs(t, y, v):
            q, qd, ia = y
            qdd = (km / r * ia - f_eff * qd - plant.robot.gravity([q])[0]) / d_eff
            iad = (v[0] - m.resistance[0] * ia - kb * qd / r) / m.inductance[0]
            return [qd, qdd, iad]

        return rhs

    gaps = []
    for stiffness in (1e4, 1e6):
        plant = plant_from(single_link_config, **{'motor.stiffness': [stiffness]})
        x0, v_hold = plant.rest_state(np.array([1.26]))
        voltages = _open_loop_voltages(v_hold)
        flexible = core_replay(plant, x0, voltages, H)
        rigid = zoh_replay(None, [1.26, 0.0, x0[4]], voltages, H, rhs=rigid_rhs_for(plant))
        gaps.append(np.max(np.abs(flexible[:, 0] - rigid[:, 0])))
    assert gaps[1] < 1e-4
    assert gaps[1] < gaps[0] / 10


def test_vanishing_inductance_approaches_the_reduced_model(single_link_config):
    """With L -> 0 the armature current is algebraic: I_a = (v - Kb theta_m_dot) / R."""

    def reduced_rhs_for(plant):
        m = plant.motors

        k, r, j, b = m.stiffness[0], m.gear_ratio[0], m.rotor_inertia[0], m.rotor_damping[0]
        d = plant.robot.inertia([0.0])[0, 0]

        def rhs(t, y, v):
            # eqs. (1)-(2) written out, with I_a from eq. (3) at L = 0 (not the plant's own rhs)
            q, qd, th, thd = y
            ia = (v[0] - m.back_emf_constant[0] * thd) / m.resistance[0]
            coupling = k * (r * th - q)
            qdd = (coupling - plant.link_friction[0] * qd - plant.robot.gravity([q])[0]) / d
            thdd = (m.torque_constant[0] * ia - b * thd - r * coupling) / j
            return [qd, qdd, thd, thdd]

        return rhs

    gaps = []
    for inductance in (1e-3, 1e-6):
        plant = plant_from(single_link_config, **{'motor.inductance': [inductance]})
        x0, v_hold = plant.rest_state(np.array([1.26]))
        voltages = _open_loop_voltages(v_hold)
        full = core_replay(plant, x0, voltages, H)
        reduced = zoh_replay(None, x0[:4], voltages, H, rhs=reduced_rhs_for(plant))
        gaps.append(np.max(np.abs(full[:, 0] - reduced[:, 0])))
    assert gaps[1] < 1e-6
    assert gaps[1] < gaps[0] / 100


def test_actuator_saturates_and_subtracts_a_command_disturbance_before_the_limiter(
    single_link_config,
):
    plant = plant_from(single_link_config)
    np.testing.assert_array_equal(plant.actuate(0.0, [20.0]), [12.0])
    np.testing.assert_array_equal(plant.actuate(0.0, [-5.0]), [-5.0])
    disturbed = plant_from(
        single_link_config, **{'disturbance.kind': 'step', 'disturbance.entry': 'command'}
    )
    np.testing.assert_array_equal(disturbed.actuate(14.99, [50.0]), [12.0])
    np.testing.assert_array_equal(
        disturbed.actuate(15.0, [50.0]), [-10.0]
    )  # eq. (3)'s sign: 50 - 60


def test_armature_disturbance_enters_eq_3(single_link_config):
    plant = plant_from(
        single_link_config, **{'disturbance.kind': 'step', 'disturbance.entry': 'armature'}
    )
    clean = plant_from(single_link_config)
    x0, _ = plant.rest_state(np.array([1.0]))
    # the disturbance is invisible to the actuator and subtracts 60 V / L from dI_a/dt
    np.testing.assert_array_equal(plant.actuate(20.0, [5.0]), [5.0])
    gap = clean.rhs(20.0, x0, np.array([5.0])) - plant.rhs(20.0, x0, np.array([5.0]))
    np.testing.assert_allclose(gap, [0, 0, 0, 0, 60.0 / 0.002], rtol=1e-12)


def test_disturbance_kinds():
    from fjedr_ros.core.disturbance import Disturbance

    step = Disturbance('step', [60.0, -5.0], [15.0, 2.0])
    np.testing.assert_array_equal(step(14.0), [0.0, -5.0])
    np.testing.assert_array_equal(step(1500 * 0.01), [60.0, -5.0])  # on the sample instant
    sine = Disturbance('sine', [3.0], [1.0], frequency=0.5)
    assert sine(0.5)[0] == 0.0
    assert sine(1.5)[0] == pytest.approx(3.0 * np.sin(np.pi * 0.5), abs=1e-12)
    np.testing.assert_array_equal(Disturbance('none', [60.0], [0.0])(100.0), [0.0])
    with pytest.raises(ValueError, match='ramp'):
        Disturbance('ramp', [1.0], [0.0])


@pytest.mark.parametrize('entry', ['armature', 'command'])
def test_the_low_rank_integrator_is_the_general_one_for_a_constant_inertia(
    single_link_config, entry
):
    """The single link's fast path (only gravity and the armature input as ETDRK4's nonlinear part)
    is the same scheme as the general one (rhs - A x): 30 s of a sine voltage, with a 3 V sine
    disturbance in the armature circuit or none there, agree to rounding."""
    p = {
        'disturbance.kind': 'sine',
        'disturbance.entry': entry,
        'disturbance.amplitude': [3.0],
        'disturbance.frequency': 0.7,
    }
    fast, general = plant_from(single_link_config, **p), plant_from(single_link_config, **p)
    general.low_rank = False
    x_general, _ = fast.rest_state(np.array([1.26]))
    x_fast = x_general
    for k in range(3000):
        v = np.array([8.0 * np.sin(0.02 * k)])
        x_fast = fast.advance(k * H, x_fast, v, H)
        x_general = general.advance(k * H, x_general, v, H)
    np.testing.assert_allclose(x_fast, x_general, rtol=1e-10, atol=1e-10)


@pytest.mark.slow
def test_an_arms_integrator_is_made_again_only_when_its_inertia_has_moved(
    two_link_config, arm_on_sines
):
    """The two-link arm over 3 s of sine voltages: with integration_refresh 0.01 the
    coefficients are made in fewer than a third of the periods (its light elbow on a stiff spring
    sets the pace), and the motion stays within 1e-6 rad of LSODA and of the arm integrated with
    coefficients made every period (integration_refresh 0)."""
    x0, voltages, reference = arm_on_sines
    fresh = plant_from(two_link_config)
    fresh.stiffness_left = 0.0
    frozen = plant_from(two_link_config, integration_refresh=0.01)
    every_period = core_replay(fresh, x0, voltages, H)
    reused = core_replay(frozen, x0, voltages, H)
    assert fresh.refreshes == 300
    assert frozen.refreshes < 100
    assert np.max(np.abs(reused[:, :2] - every_period[:, :2])) <= 1e-6
    assert np.max(np.abs(reused[:, :2] - reference[:, :2])) <= 1e-6


@pytest.mark.slow
def test_the_refresh_limit_caps_how_far_d_may_move_before_a_remake(two_link_config, arm_on_sines):
    """With integration_refresh 1 the springs' rule would keep an integrator for any move of
    D(q): integration_refresh_limit is then what remakes it. A limit of ~0 remakes it every period
    (the same motion as integration_refresh 0), a looser one less often, and the motion stays
    within 1e-6 rad of LSODA at 0.01 (measured 3.2e-7; at 0.03 it is 1.04e-6 at the file's three
    substeps: the limit is what holds the accuracy here)."""
    x0, voltages, reference = arm_on_sines
    plants = {
        limit: plant_from(
            two_link_config, integration_refresh=1.0, integration_refresh_limit=limit
        )
        for limit in (1e-12, 0.003, 0.01)
    }
    runs = {limit: core_replay(plant, x0, voltages, H) for limit, plant in plants.items()}
    counts = [plants[limit].refreshes for limit in (1e-12, 0.003, 0.01)]
    assert counts[0] == 300 and counts[0] > counts[1] > counts[2] >= 1
    fresh = plant_from(two_link_config)
    fresh.stiffness_left = 0.0
    np.testing.assert_allclose(
        runs[1e-12], core_replay(fresh, x0, voltages, H), rtol=0, atol=1e-12
    )
    assert np.max(np.abs(runs[0.01][:, :2] - reference[:, :2])) <= 1e-6


def test_the_coefficients_from_eigenvectors_equal_those_from_the_exponential(two_link_config):
    """The cheap path (A's eigendecomposition) and the augmented exponential give the same ETDRK4
    coefficients, to 1e-12 relative, for the arm's A in several configurations and a random A."""
    from fjedr_ros.core.integration import ETDRK4

    plant = plant_from(two_link_config)
    rng = np.random.default_rng(4)
    matrices = [plant.linear_part(rng.uniform(-3, 3, 2)) for _ in range(4)]
    matrices.append(rng.normal(size=(25, 25)) * 3 - 40 * np.eye(25))
    for a in matrices:
        eigen, expm = ETDRK4(a, H, method='eigen'), ETDRK4(a, H, method='expm')
        for name in ('e_half', 'half_phi1', 'e_full', 'f1', 'f2', 'f3'):
            reference = getattr(expm, name)
            np.testing.assert_allclose(
                getattr(eigen, name), reference, rtol=0, atol=1e-12 * np.abs(reference).max()
            )


def test_the_full_steps_phi_functions_by_doubling_equal_the_direct_ones():
    """ETDRK4 takes one exponential at h/2 and doubles it; the direct exponential at h agrees."""
    from fjedr_ros.core.integration import ETDRK4, phi_functions

    rng = np.random.default_rng(3)
    a = rng.normal(size=(25, 25)) * 3 - 40 * np.eye(25)
    e, phi1, phi2, phi3 = phi_functions(a, H, order=3)
    step = ETDRK4(a, H, method='expm')
    np.testing.assert_allclose(step.e_full, e, rtol=0, atol=1e-13 * np.abs(e).max())
    np.testing.assert_allclose(step.f1, H * (phi1 - 3 * phi2 + 4 * phi3), rtol=0, atol=1e-13 * H)
    np.testing.assert_allclose(step.f2, H * 2 * (phi2 - 2 * phi3), rtol=0, atol=1e-13 * H)
    np.testing.assert_allclose(step.f3, H * (4 * phi3 - phi2), rtol=0, atol=1e-13 * H)


@pytest.mark.parametrize('entry', ['command', 'armature'])
def test_a_hold_at_zero_volts_cuts_the_command_path_with_its_disturbance(entry):
    """advance_at_zero_volts: the amplifier at 0 V over the period. A disturbance that enters at
    the command is cut with it (a safety hold must not drive the motor at -12 V under the
    paper's step); one at the armature still acts, as advance(u = phi_command = 0) has it."""
    from fjedr_ros.core.config import ExperimentConfig

    config = ExperimentConfig.from_files([SINGLE_LINK])
    disturbed = plant_from(
        config,
        **{'disturbance.kind': 'step', 'disturbance.entry': entry, 'disturbance.time': [0.005]},
    )
    calm = plant_from(config)
    x0, _ = calm.rest_state([1.0])
    held = disturbed.advance_at_zero_volts(0.0, x0, 0.01)
    # split where the disturbed plant splits the period (its step's start), as it integrates
    at_zero = calm.advance(0.005, calm.advance(0.0, x0, [0.0], 0.005), [0.0], 0.005)
    if entry == 'command':
        np.testing.assert_allclose(held, at_zero, rtol=0, atol=1e-15)
    else:
        at_armature = disturbed.advance(0.0, x0, [0.0], 0.01)
        np.testing.assert_allclose(held, at_armature, rtol=0, atol=1e-15)
        assert np.max(np.abs(held - at_zero)) > 1e-6
