"""Where the UR5e's integrator spends its accuracy: integrator steps per period, and what A is.

    python bench/arm_integrator.py [--write docs/arm_integrator.md] [--seconds 10]

Issue 34 asks for the UR5e's core at >= 60x real time (166 us per 10 ms period) within 1e-6 rad
of the LSODA closed loop, and names an exponential Rosenbrock scheme with Pinocchio's derivatives
as one way. Side by side in one run, the FAT closed loop on params/ur5e.yaml, each row's largest
difference of q from the same loop at 32 steps per period (A remade at a 1e-5 refresh: converged
to well below the differences shown), and its cost per period:
- A as the plant makes it (D(q) frozen, remade when D has moved: integration_refresh), at 0.01
  and at 1e-4;
- A the full Jacobian of the right-hand side at the period's start, made every period from
  Pinocchio's ABA derivatives (computeABADerivatives: gravity, Coriolis and D's change to first
  order), as an exponential Rosenbrock scheme linearises.
If the Jacobian left less to the explicit stages, its rows would need fewer steps; and the cost of
one Pinocchio call through Python, beside the cost of a period, bounds what any scheme that calls
it per stage can reach in Python.
"""

import argparse
import platform
import time
import timeit

import numpy as np

from fjedr_ros.core.builders import build_plant
from fjedr_ros.core.config import PLANT_NODE, ExperimentConfig
from fjedr_ros.core.integration import ETDRK4
from fjedr_ros.core.plant import FJEDRPlant
from fjedr_ros.core.simulation import run_experiment
from fjedr_ros.core.threads import one_blas_thread

from benchlib import publish  # noqa: E402

H = 0.01
STEPS = (1, 2, 3, 4, 8)


class JacobianPlant(FJEDRPlant):
    """The same plant, its ETDRK4's A the full Jacobian of rhs at each period's start."""

    def _stepper(self, x, h):
        import pinocchio as pin  # type: ignore[import-untyped]

        n, m, robot = self.n, self.motors, self.robot
        q, qd, th = x[:n], x[n : 2 * n], x[2 * n : 3 * n]
        torque = m.stiffness * (m.gear_ratio * th - q) - self.link_friction * qd
        pin.computeABADerivatives(robot.model, robot.data, q, qd, torque)
        d_inv = np.triu(robot.data.Minv) + np.triu(robot.data.Minv, 1).T
        a = self.linear_part(q).copy()
        a[n : 2 * n, :n] = robot.data.ddq_dq - d_inv * m.stiffness
        a[n : 2 * n, n : 2 * n] = robot.data.ddq_dv - d_inv * self.link_friction
        a[n : 2 * n, 2 * n : 3 * n] = d_inv * (m.stiffness * m.gear_ratio)
        self.refreshes += 1
        return ETDRK4(a, h / self.substeps), a


def closed_loop(config, seconds, steps, refresh, jacobian=False):
    p = dict(config.nodes[PLANT_NODE])
    p['integration_substeps'], p['integration_refresh'] = steps, refresh
    plant = build_plant(p)
    if jacobian:
        plant.__class__ = JacobianPlant
    started = time.perf_counter()
    result = run_experiment(config, 'fat', seconds, plant=plant)[0]
    per_period = (time.perf_counter() - started) / (seconds / H + 1)
    return result, per_period, plant.refreshes


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--write', metavar='FILE')
    parser.add_argument('--seconds', type=float, default=10.0)
    args = parser.parse_args()
    config = ExperimentConfig.from_files(['params/ur5e.yaml'])
    reference, _, _ = closed_loop(config, args.seconds, 32, 1e-5)
    rows, gaps = [], {}
    for steps in STEPS:
        for label, refresh, jacobian in (
            ('D(q) frozen, refresh 0.01', 0.01, False),
            ('D(q) frozen, refresh 1e-4', 1e-4, False),
            ('full Jacobian (ABA derivatives), every period', 0.0, True),
        ):
            result, cost, remade = closed_loop(config, args.seconds, steps, refresh, jacobian)
            gap = float(np.max(np.abs(result.q - reference.q)))
            gaps[steps, refresh, jacobian] = gap
            share = remade / (len(result.u) - 1)
            rows.append(f'| {steps} | {label} | {gap:.1e} | {cost * 1e6:.0f} | {share:.2f} |')
    plant = build_plant(config.nodes[PLANT_NODE])
    robot = plant.robot
    import pinocchio as pin  # type: ignore[import-untyped]

    q = np.asarray(config.nodes[PLANT_NODE]['initial.positions'], dtype=float)
    v, tau = np.full(6, 0.1), np.ones(6)
    calls = 20000
    a = plant.linear_part(q)
    with one_blas_thread():  # as the core runs an arm (core/threads.py)
        aba = timeit.timeit(lambda: pin.aba(robot.model, robot.data, q, v, tau), number=calls)
        remake = timeit.timeit(lambda: ETDRK4(a, H / 8), number=200) / 200
    aba /= calls
    ratios = [gaps[steps, 0.0, True] / gaps[steps, 1e-4, False] for steps in STEPS]
    lines = [
        f'{platform.machine()}, Python {platform.python_version()}, {time.strftime("%Y-%m-%d")}, '
        f'the FAT closed loop on params/ur5e.yaml over {args.seconds:g} s; the reference: 32 '
        'steps per period, refresh 1e-5',
        '',
        '| steps per period | A | max difference of q from the reference (rad) | cost per '
        'period (us) | A made (share of periods) |',
        '|---:|---|---:|---:|---:|',
        *rows,
        '',
        f'At every step count, the full Jacobian leaves {min(ratios):.2f} to {max(ratios):.2f} '
        'times the difference of D(q) frozen and remade at a 1e-4 refresh: '
        + (
            'the linearisation is not what limits the accuracy (the nonlinearity within a step '
            'is), so an exponential Rosenbrock scheme would need about as many steps. '
            if min(ratios) > 0.5
            else 'the linearisation is a large part of the error, and fewer steps may do. '
        )
        + 'Making the ETDRK4 coefficients for one A '
        f'(its eigendecomposition, integration.py) takes {remake * 1e6:.0f} us: a scheme that '
        'remakes them every period spends that alone.',
        '',
        f'One `pinocchio.aba` call from Python: {aba * 1e6:.2f} us. A four-stage scheme calls it '
        f'4 times a step: at 8 steps a period, {32 * aba * 1e6:.0f} us of the 166 us that 60x '
        'real time allows, before any of the arithmetic around it.',
    ]
    title = "The UR5e's integrator: steps per period and A"
    publish(lines, args.write, title, 'arm_integrator.py')


if __name__ == '__main__':
    main()
