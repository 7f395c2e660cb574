import numpy as np
import pytest

from fjedr_ros.core.sensing import Sensor


def _state(q, qd):
    return np.array([q, qd, q * 30, qd * 30, 0.0])


def test_exact_mode_returns_the_true_state():
    s = Sensor(1, velocity='exact')
    m = s.measure(_state(0.7, -0.2), 0.0)
    assert (m.q[0], m.qdot[0], m.theta_m[0], m.theta_m_dot[0]) == (0.7, -0.2, 21.0, -6.0)


def test_filtered_velocity_converges_to_the_slope_of_a_ramp_with_the_filter_lag():
    h, fc, slope = 0.01, 20.0, 0.8
    s = Sensor(1, velocity='filtered', cutoff_hz=fc)
    s.measure(_state(0.0, 0.0), 0.0)  # starts from rest
    for k in range(1, 200):
        m = s.measure(_state(slope * k * h, slope), h)
    assert m.qdot[0] == pytest.approx(slope, rel=1e-9)
    # the first filtered sample: (1 - a) * slope with a = exp(-2 pi fc h)
    s.reset()
    s.measure(_state(0.0, 0.0), 0.0)
    a = np.exp(-2 * np.pi * fc * h)
    assert s.measure(_state(slope * h, slope), h).qdot[0] == pytest.approx(
        (1 - a) * slope, rel=1e-12
    )


def test_adc_quantizes_to_its_resolution_and_adds_seeded_noise():
    res = 2 * np.pi / 4096
    s = Sensor(1, resolution=res, velocity='exact')
    q = s.measure(_state(1.2345, 0.0), 0.0).q[0]
    assert abs(q - 1.2345) <= res / 2
    assert q / res == pytest.approx(round(q / res), abs=1e-9)
    a = Sensor(1, noise=1e-3, seed=4, velocity='exact').measure(_state(1.0, 0.0), 0.0).q[0]
    b = Sensor(1, noise=1e-3, seed=4, velocity='exact').measure(_state(1.0, 0.0), 0.0).q[0]
    assert a == b and a != 1.0 and abs(a - 1.0) < 5e-3
