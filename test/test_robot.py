import numpy as np
import pytest

from fjedr_ros.core.robot import GRAVITY, PlanarArm, SingleLink, accelerations_from_terms

ARM = PlanarArm([0.5, 0.4, 0.3], [2.0, 1.0, 0.5], [0.25, 0.2, 0.15], [0.04, 0.015, 0.004])
RNG = np.random.default_rng(7)
CONFIGS = [RNG.uniform(-np.pi, np.pi, 3) for _ in range(20)]


@pytest.mark.parametrize('q', CONFIGS)
def test_inertia_is_symmetric_positive_definite(q):
    d = ARM.inertia(q)
    np.testing.assert_allclose(d, d.T, atol=1e-14)
    assert np.linalg.eigvalsh(d).min() > 1e-3


@pytest.mark.parametrize('q', CONFIGS)
def test_inertia_derivatives_match_finite_differences(q):
    dd = ARM.inertia_derivatives(q)
    eps = 1e-6
    for m in range(3):
        dq = np.zeros(3)
        dq[m] = eps
        fd = (ARM.inertia(q + dq) - ARM.inertia(q - dq)) / (2 * eps)
        np.testing.assert_allclose(dd[m], fd, atol=1e-8)


@pytest.mark.parametrize('q', CONFIGS)
def test_d_dot_minus_2c_is_skew_symmetric(q):
    qdot = RNG.uniform(-2, 2, 3)
    d_dot = np.einsum('mkj,m->kj', ARM.inertia_derivatives(q), qdot)
    n = d_dot - 2 * ARM.coriolis(q, qdot)
    np.testing.assert_allclose(n, -n.T, atol=1e-12)


@pytest.mark.parametrize('q', CONFIGS)
def test_the_arms_accelerations_are_those_of_its_inertia_christoffel_symbols_and_gravity(q):
    """accelerations (complex centre positions, C q_dot from dJ/dt) against D, C and g solved
    (C from the Christoffel symbols of dD/dq): two forms of one model, equal to round-off."""
    qdot, torque = RNG.uniform(-3, 3, 3), RNG.uniform(-20, 20, 3)
    want = accelerations_from_terms(ARM, q, qdot, torque)
    np.testing.assert_allclose(ARM.accelerations(q, qdot, torque), want, rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize('q', CONFIGS[:5])
def test_gravity_is_the_gradient_of_the_potential(q):
    def potential(q):
        phi = np.cumsum(q)
        heights = [
            -(np.sum(ARM.lengths[:i] * np.cos(phi[:i])) + ARM.com[i] * np.cos(phi[i]))
            for i in range(3)
        ]
        return GRAVITY * np.dot(ARM.masses, heights)

    eps = 1e-6
    grad = [(potential(q + eps * e) - potential(q - eps * e)) / (2 * eps) for e in np.eye(3)]
    np.testing.assert_allclose(ARM.gravity(q), grad, atol=1e-7)


def test_one_link_arm_equals_the_single_link_model():
    m, lc, ic = 2.0, 0.3, 0.05
    arm = PlanarArm([0.6], [m], [lc], [ic])
    link = SingleLink(ic + m * lc**2, m * GRAVITY * lc)
    for q in np.linspace(-3, 3, 7):
        np.testing.assert_allclose(arm.inertia([q]), link.inertia([q]), atol=1e-14)
        np.testing.assert_allclose(arm.gravity([q]), link.gravity([q]), atol=1e-12)
        np.testing.assert_allclose(arm.coriolis([q], [1.0]), 0.0, atol=1e-14)
