"""The compiled arm period (fjedr_ros/core/native): the same model and the same ETDRK4 steps as
the Python path, so the same states to rounding; built once and reused; and where it cannot be
built, an arm takes the Python path and says why (or, asked for, fails saying why)."""

import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO, TWO_LINK, UR5E, plant_from
from fjedr_ros.core.config import PLANT_NODE, ExperimentConfig
from fjedr_ros.core.native import NativeArm
from fjedr_ros.core.native.build import build
from fjedr_ros.core.urdf_robot import UrdfRobot, read_urdf

H = 0.01
# params/two_link.yaml's arm from its URDF (the analytic model has no compiled period)
TWO_LINK_URDF = {
    'robot.model': 'urdf',
    'robot.urdf': str(REPO / 'urdf' / 'two_link.urdf'),
    'robot.gravity': [0.0, 0.0, -9.81],
}
UR5E_JOINTS = ExperimentConfig.from_files([UR5E]).nodes[PLANT_NODE]['joint_names']


@pytest.mark.parametrize('order', ['the URDFs', 'reversed'])
def test_the_compiled_accelerations_are_pinocchios_in_the_packages_joint_order(order):
    """The library loads the Python side's own pin.Model: its ABA is Pinocchio's, to rounding,
    and the package's joint order (reversed: not Pinocchio's) maps both ways."""
    names = UR5E_JOINTS if order == 'the URDFs' else UR5E_JOINTS[::-1]
    robot = UrdfRobot(read_urdf(str(REPO / 'urdf' / 'ur5e.urdf')), names)
    assert (order == 'reversed') == (list(robot.velocity_index) != list(range(6)))
    ones = np.ones(6)
    arm = NativeArm(robot.model, robot.velocity_index, ones, ones, ones, ones)
    rng = np.random.default_rng(7)
    for _ in range(50):
        q, qd, torque = rng.normal(size=(3, 6)) * [[1.5], [2.0], [40.0]]
        expected = robot.accelerations(q, qd, torque)
        np.testing.assert_allclose(
            arm.accelerations(q, qd, torque), expected, rtol=1e-12, atol=1e-12
        )


def _sine_voltages(plant, q0, seconds):
    x0, v_hold = plant.rest_state(np.asarray(q0))
    t = np.arange(int(round(seconds / H))) * H
    phase = np.arange(plant.n)
    return x0, v_hold + 3.0 * np.sin(2.0 * t[:, None] + phase) + 1.0 * np.cos(5.0 * t[:, None])


def _run(plant, x0, voltages, start=0.0):
    x, out = np.asarray(x0, dtype=float), []
    for k, v in enumerate(voltages):
        x = plant.advance(start + k * H, x, v, H)
        out.append(x)
    return np.array(out)


def _period_by_period(compiled, python, x0, voltages):
    """Each period from the Python path's state on both paths (an open loop in an unstable pose
    would grow a difference of rounding from period to period, which would say nothing of a
    period): the largest difference of a period's result, relative to the largest size of that
    state variable over the run, and the Python path's motion."""
    x, differences, states = np.asarray(x0, dtype=float), [], []
    for k, v in enumerate(voltages):
        fast, slow = compiled.advance(k * H, x, v, H), python.advance(k * H, x, v, H)
        differences.append(np.abs(fast - slow))
        states.append(x := slow)
    states = np.array(states)
    return float(np.max(np.array(differences) / np.max(np.abs(states), axis=0))), states


@pytest.mark.parametrize(
    'params, robot, q0',
    [(UR5E, {}, [0.0, -1.2, 1.0, -1.4, -1.5, 0.0]), (TWO_LINK, TWO_LINK_URDF, [0.8, 0.4])],
    ids=['ur5e', 'two_link'],
)
def test_a_compiled_period_gives_the_python_periods_states(params, robot, q0):
    """3 s of sine voltages through the arm's plant, compiled and in Python, each period from the
    same state: every period's result the same to 1e-10 of each state variable's size, and the
    integrator remade at the same periods, more than once. The two take the same steps; what
    differs is the order of the products' sums (Eigen's, BLAS's), and in the springs' rows those
    sums cancel terms some 1e4 times the result (K r / D times the motor angle), so the rounding
    left is about 1e-11 of a wrist's velocity (measured: 9e-12 at most), where a wrong term
    (a friction, a sign) would leave 1e-4 or more."""
    config = ExperimentConfig.from_files([params])
    compiled, python = plant_from(config, **robot), plant_from(config, **robot)
    compiled.compiled, python.compiled = True, False
    x0, voltages = _sine_voltages(python, q0, 3.0)
    worst, states = _period_by_period(compiled, python, x0, voltages)
    assert compiled.integrator == 'compiled' and python.integrator == 'Python'
    assert worst <= 1e-10
    assert compiled.refreshes == python.refreshes > 1
    assert np.ptp(states[:, 0]) > 0.05  # the arm moved: D(q) changed under the comparison


def test_the_librarys_test_of_a_moved_inertia_is_the_plants():
    """advance(..., within=True) steps only where D(q) at the state is still within the plant's
    allowance of the D its integrator was made at (FJEDRPlant._stepper's test, there taken from
    Python): over 200 states about the pose, some within and some not, the library says "moved"
    exactly where the Python side's D(q) says so, and a state within is stepped as without the
    test. The package's joint order is not Pinocchio's here (reversed), so that D's entries are
    compared in the right places."""
    config = ExperimentConfig.from_files([UR5E])
    robot_order = {'joint_names': UR5E_JOINTS[::-1]}
    plant = plant_from(config, **robot_order)
    plant.compiled = True
    assert plant.integrator == 'compiled'
    q0 = np.array([0.0, -1.2, 1.0, -1.4, -1.5, 0.0])
    x0, _ = plant.rest_state(q0)
    plant._stepper(x0, H)
    made = plant._steppers[H]
    compiled = plant._compiled
    net = np.full(6, 2.0)
    rng = np.random.default_rng(3)
    verdicts = []
    for _ in range(200):
        x = x0.copy()
        x[:6] += rng.normal(size=6) * 10 ** rng.uniform(-5, -1)  # from far within to far beyond
        moved = not (np.abs(plant.robot.inertia(x[:6]) - made[2]) <= made[3]).all()
        stepped = compiled.advance_within(made, net, plant.substeps, x)
        assert (stepped is None) == moved
        if stepped is not None:
            np.testing.assert_array_equal(stepped, compiled.advance(made, net, plant.substeps, x))
        verdicts.append(moved)
    assert 20 <= sum(verdicts) <= 180, sum(verdicts)  # both answers were put to the test


def test_a_period_cut_by_a_disturbances_start_is_compiled_piece_by_piece():
    """A 2 V step of the command disturbance at t = 0.505 s, inside a period: the compiled path
    integrates the two pieces with the voltages on each, as the Python path does."""
    config = ExperimentConfig.from_files([TWO_LINK])
    step = {
        'disturbance.kind': 'step',
        'disturbance.entry': 'command',
        'disturbance.amplitude': [2.0, -1.5],
        'disturbance.time': [0.505, 0.505],
        **TWO_LINK_URDF,
    }
    compiled, python = plant_from(config, **step), plant_from(config, **step)
    compiled.compiled, python.compiled = True, False
    assert compiled.breakpoints(0.5, 0.51) == [pytest.approx(0.505)]
    x0, voltages = _sine_voltages(python, [0.8, 0.4], 1.0)
    worst, states = _period_by_period(compiled, python, x0, voltages)
    assert worst <= 1e-10
    # the step moved the arm: the comparison is not of two undisturbed runs
    undisturbed = _run(plant_from(config, **TWO_LINK_URDF), x0, voltages)
    assert np.max(np.abs(undisturbed[:, :2] - states[:, :2])) > 1e-4


def _in_a_process(code, **env):
    return subprocess.run(
        [sys.executable, '-c', code],
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, **env},
    )


PLANT_SAYS = (
    'from conftest import plant_from, TWO_LINK\n'
    'from test_native import TWO_LINK_URDF\n'
    'from fjedr_ros.core.config import ExperimentConfig\n'
    'plant = plant_from(ExperimentConfig.from_files([TWO_LINK]), **TWO_LINK_URDF)\n'
    'plant.compiled = {compiled}\n'
    'x, v = plant.rest_state([0.8, 0.4]); plant.advance(0.0, x, v, 0.01)\n'
    'print(plant.integrator)\n'
)


def test_without_a_compiler_an_arm_takes_the_python_path_and_says_why(tmp_path):
    """An empty cache and no compiler: the arm's plant runs, on the Python path, and says why;
    asked for the compiled period (compiled=True), it fails naming what is missing."""
    env = dict(CXX=str(tmp_path / 'no-such-c++'), FJEDR_NATIVE_CACHE=str(tmp_path / 'cache'))
    env['PYTHONPATH'] = os.pathsep.join([str(REPO / 'test'), os.environ.get('PYTHONPATH', '')])
    done = _in_a_process(PLANT_SAYS.format(compiled=None), **env)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == (
        "Python (the compiled period is unavailable: no C++ compiler ('"
        + env['CXX']
        + "' is not on PATH; Debian: g++))"
    )
    required = _in_a_process(PLANT_SAYS.format(compiled=True), **env)
    assert required.returncode != 0
    assert 'NativeBuildError: no C++ compiler' in required.stderr
    off = _in_a_process(
        PLANT_SAYS.format(compiled=None), FJEDR_NATIVE='0', PYTHONPATH=env['PYTHONPATH']
    )
    assert off.stdout.strip() == 'Python (FJEDR_NATIVE=0)', off.stderr[-2000:]


def test_the_library_is_built_once_and_then_reused():
    """The cache holds the built library: a second build, here or in another process, returns
    the same file untouched (the suite's first arm built it, or make venv did)."""
    path = build()
    stamp = path.stat().st_mtime_ns
    again = _in_a_process('from fjedr_ros.core.native.build import build; print(build())')
    assert again.stdout.strip() == str(path), again.stderr[-2000:]
    assert build() == path and path.stat().st_mtime_ns == stamp
