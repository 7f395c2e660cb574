import numpy as np
import pytest

from fjedr_ros.core.trajectory import JointReference, Trajectory, paper_reference


def test_paper_reference_is_eq_60_with_exact_derivatives():
    traj = Trajectory([paper_reference()])
    w = 2 * np.pi / 5
    for t in np.linspace(0, 30, 61):
        r = traj(t)
        assert r.q[0] == pytest.approx(1.26 - 0.63 * np.sin(w * t), abs=1e-14)
        assert r.qd[0] == pytest.approx(-0.63 * w * np.cos(w * t), abs=1e-14)
        assert r.qdd[0] == pytest.approx(0.63 * w**2 * np.sin(w * t), abs=1e-14)


def test_multisine_derivatives_match_finite_differences():
    traj = Trajectory(
        [
            JointReference(0.2, (0.3, -0.1, 0.05), (5.0, 1.3, 0.7), (0.0, 1.0, -2.0)),
            JointReference(-0.5),
        ]
    )
    eps = 1e-5
    for t in (0.0, 1.234, 17.5):
        r = traj(t)
        np.testing.assert_allclose(
            r.qd, (traj(t + eps).q - traj(t - eps).q) / (2 * eps), atol=1e-8
        )
        np.testing.assert_allclose(
            r.qdd, (traj(t + eps).qd - traj(t - eps).qd) / (2 * eps), atol=1e-7
        )
    np.testing.assert_array_equal(traj(3.0).q[1], -0.5)
    np.testing.assert_array_equal(traj(3.0).qd[1], 0.0)


def test_step_reference():
    traj = Trajectory([JointReference(1.0, step_size=0.5, step_time=2.0)])
    assert traj(1.99).q[0] == 1.0
    assert traj(2.0).q[0] == 1.5
    assert traj(200 * 0.01).q[0] == 1.5  # a step on a sample instant counts there
    assert traj(5.0).qd[0] == 0.0


def test_bad_sine_lists_are_refused():
    with pytest.raises(ValueError, match='same length'):
        JointReference(0.0, (1.0,), (1.0, 2.0), (0.0,))
    with pytest.raises(ValueError, match='> 0'):
        JointReference(0.0, (1.0,), (0.0,), (0.0,))


def test_the_look_ahead_period_is_the_shortest_interval_of_the_run_and_starts_over_with_it():
    """A plant that missed samples or stalled (a rig stamping its next sample at its own instant)
    leaves longer intervals: the look-ahead stays one period on. A repeat of a clock has none;
    a clock gone back is a new run, whose period is its own; a jump past the longest period a
    file may set is not a period."""
    from fjedr_ros.core.stamps import SamplePeriod

    ms = 1_000_000
    period = SamplePeriod(longest_ns=1000 * ms)
    ticks = [0, 10, 20, 20, 50, 360, 370, 5000, 5010, 0, 20, 60, 70]
    got = [period.tick(t * ms) for t in ticks]
    expected = [None, 10, 10, None, 10, 10, 10, 10, 10, None, 20, 20, 10]
    assert got == [None if e is None else e * ms for e in expected]
    jump = SamplePeriod(longest_ns=1000 * ms)
    assert [jump.tick(t * ms) for t in (0, 2000, 2010)] == [None, None, 10 * ms]
