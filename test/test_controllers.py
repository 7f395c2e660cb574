"""Known results of the two controllers."""

import numpy as np
import pytest

from fjedr_ros.core.controllers import DAFCController, FATController, lyapunov_solution
from fjedr_ros.core.sensing import Measurement
from fjedr_ros.core.trajectory import Reference

RNG = np.random.default_rng(3)


def _sample(n):
    ref = Reference(RNG.uniform(0, 2, n), RNG.uniform(-1, 1, n), RNG.uniform(-1, 1, n))
    meas = Measurement(RNG.uniform(0, 2, n), RNG.uniform(-1, 1, n), np.zeros(n), np.zeros(n))
    return ref, meas


def _fat(n=2, **kw):
    args = dict(
        gamma_p=[150.0, 90.0][:n],
        gamma_d=[24.45, 19.0][:n],
        fourier_period=5.0,
        lyapunov_q=(1e6, 1.0),
    )
    args.update(kw)
    return FATController(n, **args)


def _dafc(n=2, **kw):
    args = dict(
        k1=1.0,
        kp=150.0,
        kd=24.45,
        alpha=2.0,
        centres_1=[-1.0, 0.0, 1.0] * n,
        centres_2=[-1.0, 0.0, 1.0] * n,
        lyapunov_q=(1e4, 0.01),
    )
    args.update(kw)
    return DAFCController(n, **args)


@pytest.mark.parametrize(
    'kp, kd, q', [(150.0, 24.45, (1.0, 1.0)), (4.0, 0.5, (3.0, 0.2)), (150.0, 24.45, (1e6, 1.0))]
)
def test_lyapunov_solution_satisfies_its_equation_and_the_closed_form(kp, kd, q):
    p = lyapunov_solution(kp, kd, q)
    a = np.array([[0, 1], [-kp, -kd]])
    np.testing.assert_allclose(a.T @ p + p @ a, -np.diag(q), atol=1e-9 * max(q))
    p12 = q[0] / (2 * kp)
    p22 = (q[1] + 2 * p12) / (2 * kd)
    closed = np.array([[kd * p12 + kp * p22, p12], [p12, p22]])
    np.testing.assert_allclose(p, closed, rtol=1e-10)
    assert np.all(np.linalg.eigvalsh(p) > 0)


def test_fat_without_adaptation_is_pd_plus_feedforward():
    fat = _fat(adapt=False)
    for k in range(50):
        ref, meas = _sample(2)
        u = fat.step(k * 0.01, 0.01 if k else 0.0, ref, meas)
        expected = ref.qdd + fat.gamma_d * (ref.qd - meas.qdot) + fat.gamma_p * (ref.q - meas.q)
        np.testing.assert_allclose(u, expected, rtol=1e-14)
    np.testing.assert_array_equal(fat.weights, 0.0)


def test_fat_update_is_forward_euler_of_eq_43():
    fat = _fat(n=1, gamma_p=[150.0], gamma_d=[24.45], sigma=[0.1])
    fat.weights[:] = RNG.uniform(-1, 1, (1, 5))
    w0 = fat.weights.copy()
    ref, meas = _sample(1)
    t, h = 1.3, 0.01
    fat.step(t, 0.0, ref, meas)
    x = np.array([ref.q[0] - meas.q[0], ref.qd[0] - meas.qdot[0]])
    z = fat.basis(t)[0]
    w = 2 * np.pi / 5
    np.testing.assert_allclose(
        z, [1, np.sin(w * t), np.cos(w * t), np.sin(2 * w * t), np.cos(2 * w * t)]
    )
    p = lyapunov_solution(150.0, 24.45, (1e6, 1.0))
    rate = (z * (np.array([0, 1]) @ p @ x) - 0.1 * w0[0]) / 50.0
    fat.step(t + h, h, *_sample(1))
    np.testing.assert_allclose(fat.weights[0], w0[0] + h * rate, rtol=1e-12)


def test_fat_learns_a_constant_uncertainty_on_the_nominal_plant():
    """On q'' = u - p exactly (eq. 34 with p = 5), the estimate converges to p and e to 0."""
    fat = _fat(n=1, gamma_p=[150.0], gamma_d=[24.45])
    h, q, qd, p = 0.001, 0.0, 0.0, 5.0
    ref = Reference(np.zeros(1), np.zeros(1), np.zeros(1))
    for k in range(40_000):
        u = fat.step(
            k * h, h if k else 0.0, ref, Measurement(np.array([q]), np.array([qd]), None, None)
        )
        qd += h * (u[0] - p)
        q += h * qd
    assert fat.state.estimate[0] == pytest.approx(p, rel=1e-3)
    assert abs(q) < 1e-4


def test_dafc_basis_is_a_partition_of_unity_even_far_from_every_centre():
    dafc = _dafc()
    for z in ([0.1, -0.3], [5.0, -7.0], [1e3, -1e3]):
        psi = dafc.basis(np.array(z), np.array(z[::-1]))
        assert psi.shape == (2, 9)
        np.testing.assert_allclose(psi.sum(axis=1), 1.0, rtol=1e-14)
        assert np.all(psi >= 0) and np.all(np.isfinite(psi))


def test_dafc_basis_is_the_product_of_gaussians():
    dafc = _dafc(n=1, centres_1=[-1.0, 0.0, 1.0], centres_2=[-2.0, 0.0, 2.0], width=0.5)
    z1, z2 = 0.3, -0.7

    def g(z, c):
        return np.exp(-0.5 * ((z - c) / 0.5) ** 2)

    strengths = np.array([g(z1, a) * g(z2, b) for a in (-1, 0, 1) for b in (-2, 0, 2)])
    np.testing.assert_allclose(
        dafc.basis(np.array([z1]), np.array([z2]))[0], strengths / strengths.sum(), rtol=1e-12
    )


def test_dafc_without_adaptation_keeps_its_fixed_fuzzy_law():
    """With every consequent y0 and sum(Psi) = 1, the fixed law is u = y0 whatever the state."""
    dafc = _dafc(adapt=False, initial_weight=[1.5, -2.0])
    for k in range(50):
        u = dafc.step(k * 0.01, 0.01 if k else 0.0, *_sample(2))
        np.testing.assert_allclose(u, [1.5, -2.0], rtol=1e-13)
    np.testing.assert_array_equal(dafc.weights, np.array([[1.5] * 9, [-2.0] * 9]))


@pytest.mark.parametrize('inputs, k1', [('errors', 1.0), ('states', 1.0), ('errors', 2.5)])
def test_dafc_update_is_forward_euler_of_eq_29(inputs, k1):
    """k1 = 1 in every shipped file: 2.5 too, so that a law that drops it is caught."""
    dafc = _dafc(n=1, inputs=inputs, leakage=[0.2], k1=k1)
    dafc.weights[:] = RNG.uniform(-1, 1, (1, 9))
    dafc.error_integral[:] = 0.4
    dafc._last_error[:] = 0.0
    y0 = dafc.weights.copy()
    ref, meas = _sample(1)
    u = dafc.step(0.5, 0.0, ref, meas)
    e, ed = ref.q[0] - meas.q[0], ref.qd[0] - meas.qdot[0]
    x1, x2 = e + k1 * 0.4, ed + k1 * e
    z = (x1, x2) if inputs == 'errors' else (meas.q[0], meas.qdot[0])
    psi = dafc.basis(np.array([z[0]]), np.array([z[1]]))[0]
    np.testing.assert_allclose(u, [y0[0] @ psi], rtol=1e-13)
    p = lyapunov_solution(150.0, 24.45, (1e4, 0.01))
    rate = 2.0 * psi * (np.array([0, 1]) @ p @ np.array([x1, x2])) - 0.2 * y0[0]
    dafc.step(0.51, 0.01, *_sample(1))
    np.testing.assert_allclose(dafc.weights[0], y0[0] + 0.01 * rate, rtol=1e-12)
    assert dafc.error_integral[0] == pytest.approx(0.4 + 0.01 * e, rel=1e-14)


def test_controllers_are_decentralized():
    """Joint 1's command does not depend on joint 2's signals."""
    for make in (_fat, _dafc):
        a, b = make(), make()
        ref, meas = _sample(2)
        q_d, qdot = ref.q.copy(), meas.qdot.copy()
        q_d[1] += 0.5
        qdot[1] -= 0.3
        ref2 = Reference(q_d, ref.qd, ref.qdd)
        meas2 = Measurement(meas.q, qdot, meas.theta_m, meas.theta_m_dot)
        for k in range(20):
            ua = a.step(k * 0.01, 0.01 if k else 0.0, ref, meas)
            ub = b.step(k * 0.01, 0.01 if k else 0.0, ref2, meas2)
            assert ua[0] == ub[0]
            if k:  # (the DAFC's first command is 0 V for any input: its weights start at 0)
                assert ua[1] != ub[1]


def _pid(n=2):
    from fjedr_ros.core.controllers.baselines import PIDController

    return PIDController(
        n,
        kp=[100.0] * n,
        ki=[50.0] * n,
        kd=[10.0] * n,
        u_limit=[12.0] * n,
        output_limit=[1000.0] * n,
    )


def _integrator_states(controller):
    """Every state a step carries over an interval: weights, the DAFC's error integral, the
    PID's integral."""
    return [
        np.array(getattr(controller, name), copy=True)
        for name in ('weights', 'error_integral', 'integral')
        if hasattr(controller, name)
    ]


@pytest.mark.parametrize('make', [_fat, _dafc, _pid], ids=['fat', 'dafc', 'pid'])
def test_after_hold_the_next_step_carries_no_state_over_the_held_interval(make):
    """hold(): the command was not applied, so the next step does not adapt over that interval;
    the one after adapts again, from the rate of the step before it (nothing is lost)."""
    held, free = make(), make()
    samples = [_sample(2) for _ in range(4)]
    for c in (held, free):
        c.step(0.0, 0.0, *samples[0])
    held.hold()
    held.step(0.01, 0.01, *samples[1])
    free.step(0.01, 0.01, *samples[1])
    before = _integrator_states(free)
    assert any(np.any(a != b) for a, b in zip(_integrator_states(make()), before))  # free moved
    for a, b in zip(_integrator_states(held), _integrator_states(make())):
        np.testing.assert_array_equal(a, b)  # held: still the initial states
    # from here both integrate alike: the held one is behind by the held interval only
    a0 = _integrator_states(held)
    held.step(0.02, 0.01, *samples[2])
    assert any(np.any(a != b) for a, b in zip(_integrator_states(held), a0))


def test_hold_watch_says_an_interval_was_held_for_each_of_its_reasons():
    from fjedr_ros.core.holds import HoldWatch

    ms = 1_000_000
    watch = HoldWatch(0.05)
    assert not watch.interval_held(10 * ms, 10 * ms)
    assert watch.interval_held(61 * ms, 51 * ms)  # longer than the plant's command timeout
    watch.command_sent(False)
    assert watch.interval_held(71 * ms, 10 * ms)  # its command was not sent
    watch.command_sent(True)
    watch.actuator_report(100 * ms, True)
    assert watch.interval_held(81 * ms, 10 * ms)  # the actuator says it holds 0 V
    watch.actuator_report(90 * ms, False)  # an older report, out of order: ignored
    assert watch.interval_held(91 * ms, 10 * ms)
    watch.actuator_report(110 * ms, False)
    assert not watch.interval_held(101 * ms, 10 * ms)
    assert watch.held_intervals == 4
    assert not HoldWatch(0.0).interval_held(10**12, 10**12)  # no timeout: judged by the rest


def test_hold_watch_keeps_the_adaptation_frozen_for_the_recovery_after_a_hold():
    from fjedr_ros.core.holds import HoldWatch

    ms = 1_000_000
    watch = HoldWatch(0.05, recovery_s=0.5)
    watch.command_sent(False)
    assert watch.interval_held(1000 * ms, 10 * ms)  # held: recovery until 1.5 s
    watch.command_sent(True)
    frozen = [watch.interval_held(k * 10 * ms, 10 * ms) for k in range(101, 160)]
    assert frozen == [k * 10 <= 1500 for k in range(101, 160)]


@pytest.mark.parametrize('kind', ['fat', 'dafc', 'pd', 'pid'])
def test_a_controller_changes_exactly_its_run_time_gains_and_refuses_any_other_name(kind):
    """The gains a node may change while it runs are the plug-in's `dynamic`: each changes the
    controller (a Lyapunov gain solves P again); any other name is refused, naming it, rather
    than set as a stray attribute."""
    from conftest import SINGLE_LINK
    from fjedr_ros.core.builders import build_controller
    from fjedr_ros.core.config import ExperimentConfig
    from fjedr_ros.core.controllers.plugin import controller_plugin

    config = ExperimentConfig.from_files([SINGLE_LINK])
    controller = build_controller(kind, config.controller_params(kind), trajectory=None)
    dynamic = controller_plugin(kind).dynamic
    assert dynamic and set(controller.run_time_setters()) == set(dynamic)
    for name in dynamic:
        before = np.array(getattr(controller, name), dtype=float)
        controller.set_gain(name, before * 2.0 + 1.0)
        assert np.array_equal(getattr(controller, name), before * 2.0 + 1.0), name
    if kind == 'fat':
        kp, kd = controller.gamma_p[0], controller.gamma_d[0]
        solved = lyapunov_solution(kp, kd, controller.lyapunov_q)
        assert np.allclose(controller.lyapunov_p[0], solved, rtol=1e-12)
        # and the error gradient of the update law uses the new P
        assert controller._p21[0] == solved[1, 0] and controller._p22[0] == solved[1, 1]
    for name in ('n', 'weights', 'k_1', 'state'):
        with pytest.raises(ValueError, match=repr(name)):
            controller.set_gain(name, 1.0)
