"""The paper's bounds: known cases, and the premises that fail."""

import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO
from fjedr_ros.core.bounds import dafc_bounds, extremes, fat_bounds
from fjedr_ros.core.controllers import FATController, lyapunov_solution
from fjedr_ros.core.sensing import Measurement
from fjedr_ros.core.trajectory import Reference


@pytest.mark.parametrize(
    'kp, kd, q', [(150.0, 24.45, (1.0, 1.0)), (4.0, 1.0, (2.0, 0.5)), (150.0, 24.45, (1e6, 1.0))]
)
def test_lyapunov_extremes_equal_the_closed_form_for_2x2(kp, kd, q):
    p12 = q[0] / (2 * kp)
    p22 = (q[1] + 2 * p12) / (2 * kd)
    p11 = kd * p12 + kp * p22
    mean, radius = (p11 + p22) / 2, np.hypot((p11 - p22) / 2, p12)
    lmin, lmax = extremes(lyapunov_solution(kp, kd, q))
    assert lmin == pytest.approx(mean - radius, rel=1e-9)
    assert lmax == pytest.approx(mean + radius, rel=1e-9)
    assert extremes(np.diag(q)) == (min(q), max(q))


def _fat_on_a_linear_plant(sigma, seconds=40.0, h=1e-3):
    """q'' = u - p(t) with p exactly five Fourier terms of the controller's own period."""
    w = 2 * np.pi / 5
    p_true = lambda t: 4.0 + 2.0 * np.sin(w * t) - 1.5 * np.cos(2 * w * t)  # noqa: E731
    fat = FATController(
        1,
        gamma_p=[150.0],
        gamma_d=[24.45],
        fourier_period=[5.0],
        lyapunov_q=(1e6, 1.0),
        sigma=[sigma],
    )
    ref = Reference(np.zeros(1), np.zeros(1), np.zeros(1))
    q, qd = 0.3, 0.0
    rows = []
    for k in range(int(seconds / h)):
        t = k * h
        u = fat.step(
            t, h if k else 0.0, ref, Measurement(np.array([q]), np.array([qd]), None, None)
        )[0]
        qdd = u - p_true(t)
        rows.append((t, -q, -qd, u, qdd, *fat.basis(t)[0], *fat.weights[0]))
        qd += h * qdd
        q += h * qd
    a = np.array(rows)
    return fat, a[:, 0], a[:, 1:3], a[:, 3] - a[:, 4], a[:, 5:10], a[:, 10:15]


def test_fat_bound_holds_where_the_uncertainty_is_exactly_a_fourier_series():
    fat, t, x, uncertainty, z, weights = _fat_on_a_linear_plant(sigma=0.5)
    check = fat_bounds(
        t,
        x,
        uncertainty,
        z,
        fat.lyapunov_p[0],
        np.diag([1e6, 1.0]),
        50.0 * np.eye(5),
        0.5,
        weights[0],
    )
    assert check.quantities['eps_phi_sup'] < 1e-9  # the fit is exact
    np.testing.assert_allclose(
        check.quantities['W_phi_norm'], np.linalg.norm([4.0, 2.0, 0.0, 0.0, -1.5]), rtol=1e-9
    )
    assert check.premise == '' and check.holds  # ||x(t)|| <= eq. (57) at every sample
    # mu and the ultimate bound of eq. (58), from P written out for the 2x2 case
    p12 = 1e6 / (2 * 150.0)
    p22 = (1.0 + 2 * p12) / (2 * 24.45)
    p11 = 24.45 * p12 + 150.0 * p22
    mean, radius = (p11 + p22) / 2, np.hypot((p11 - p22) / 2, p12)
    lmin_p, lmax_p = mean - radius, mean + radius
    mu = min(1.0 / (2 * lmax_p), 0.5 / 50.0)
    assert check.quantities['mu'] == pytest.approx(mu, rel=1e-9)
    w_norm = np.linalg.norm([4.0, 2.0, 0.0, 0.0, -1.5])
    eps = check.quantities['eps_phi_sup']
    ultimate = (
        np.sqrt(2 * lmax_p**2 / (mu * lmin_p * 1.0)) * eps + np.sqrt(0.5 / (mu * lmin_p)) * w_norm
    )
    assert check.bound == pytest.approx(ultimate, rel=1e-9)


def test_fat_without_sigma_modification_has_no_finite_bound_and_says_so():
    fat, t, x, uncertainty, z, weights = _fat_on_a_linear_plant(sigma=0.0, seconds=2.0)
    check = fat_bounds(
        t,
        x,
        uncertainty,
        z,
        fat.lyapunov_p[0],
        np.diag([1e6, 1.0]),
        50.0 * np.eye(5),
        0.0,
        weights[0],
    )
    assert check.bound is None and check.holds is None
    assert 'mu = 0' in check.premise


def test_dafc_delta_is_lemma_1s_and_beta_is_eq_32():
    t = np.linspace(0, 1, 100)  # 50 samples each side of 0.5
    limiter_input = np.where(t > 0.5, 24.0, 3.0)  # saturates: delta = 1 - 12/24
    basis = np.ones((100, 1))
    ideal = np.where(t > 0.5, 1.0, -1.0)  # the best constant leaves |eps| = 1
    p, q = lyapunov_solution(150.0, 24.45, (1e4, 0.01)), np.diag([1e4, 0.01])
    big_x = np.stack([np.linspace(2.0, 0.0, 100), np.zeros(100)], axis=1)  # ||X||: 2 down to 0
    check = dafc_bounds(t, big_x, ideal, basis, p, q, 80.0, limiter_input, 12.0)
    assert check.quantities['delta'] == pytest.approx(0.5)
    assert check.quantities['eps_c'] == pytest.approx(1.0)
    beta = 2 * np.linalg.norm(p[:, 1]) * 80.0 / 0.01 * (1.0 + 0.5 * 12.0 / 0.5)
    assert check.bound == pytest.approx(beta, rel=1e-12)
    assert check.holds and check.entered_at == 0.0
    assert check.observed == pytest.approx(2.0)  # the largest ||X|| inside the bound


def test_fjedr_bounds_reports_every_run():
    p = subprocess.run(
        [sys.executable, '-m', 'fjedr_ros.cli.bounds', '--duration', '20', '--sigma', '0.01'],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    rows = json.loads(p.stdout.strip().splitlines()[-1])
    assert {(r['scenario'], r['controller']) for r in rows} == {
        (s, c) for s in ('nominal', 'disturbance') for c in ('dafc', 'fat')
    }
    # the figures of each run, recorded (docs/results.md shows the same quantities for 30 s runs):
    # a change of the bounds' formulas or of the runs shows here
    recorded = {
        ('nominal', 'dafc'): {
            'bound': 2504566.864063349,
            'observed': 1.5845998141685838,
            'eps_c': 4.5044532905911785,
            'delta': 0.0,
        },
        ('nominal', 'fat'): {
            'bound': 234235256.7389587,
            'observed': 0.7916813487046279,
            'mu': 4.89898406621347e-06,
            'eps_phi_sup': 18.781689271823286,
            'W_phi_norm': 2.960216734521223,
        },
        ('disturbance', 'dafc'): {
            'bound': 61253780.02527438,
            'observed': 5.3752980769075736,
            'eps_c': 16.423787847887084,
            'delta': 0.8865150417564902,
        },
        ('disturbance', 'fat'): {
            'bound': 688019694.2203838,
            'observed': 1.4643619274440827,
            'mu': 4.89898406621347e-06,
            'eps_phi_sup': 55.16745782362395,
            'W_phi_norm': 60.84336422789074,
        },
    }
    for r in rows:
        assert r['premise'] is None and r['holds'] is True
        for name, value in recorded[(r['scenario'], r['controller'])].items():
            where = (r['scenario'], r['controller'], name)
            assert r[name] == pytest.approx(value, rel=1e-6, abs=1e-12), where
