"""Robots from URDF (Pinocchio): the same eq. (1) as the analytic models, the shipped UR5e and its
drive rule, and every bad URDF refused before anything runs."""

import copy
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO, SINGLE_LINK, TWO_LINK, UR5E, single_link_from_urdf
from fjedr_ros.core.builders import build_robot
from fjedr_ros.core.config import PLANT_NODE, TRAJECTORY_NODE, ExperimentConfig
from fjedr_ros.core.drive_sizing import drives_for
from fjedr_ros.core.errors import ModelError, ParameterError
from fjedr_ros.core.plant import MOTOR_FIELDS
from fjedr_ros.core.robot import PlanarArm, SingleLink
from fjedr_ros.core.simulation import run_experiment
from fjedr_ros.core.urdf_robot import URDF_SIZE_LIMIT, UrdfRobot, read_urdf
from fjedr_ros.recording.packages import ament_share

URDF = REPO / 'urdf'

GRAVITY = [0.0, 0.0, -9.81]
SIM = shutil.which('fjedr-sim', path=str(Path(sys.executable).parent))


def as_urdf(config, urdf, source, package_share=None):
    """The same experiment with robot.model: urdf, the file named as `source` wrote it."""
    params = copy.deepcopy(config.raw)
    plant = params.values[PLANT_NODE]
    for key in [k for k in plant if k.startswith('robot.')]:
        del plant[key]
    plant.update({'robot.model': 'urdf', 'robot.urdf': urdf, 'robot.gravity': GRAVITY})
    params.sources[PLANT_NODE].update({k: str(source) for k in plant if k.startswith('robot.')})
    if package_share is None:
        return ExperimentConfig.from_parameter_set(params, config.paths)
    return ExperimentConfig.from_parameter_set(params, config.paths, package_share)


def urdf_robot(name, joints):
    return UrdfRobot(read_urdf(str(URDF / name)), joints, GRAVITY, name)


def test_the_single_link_urdf_is_the_analytic_single_link():
    urdf, analytic = urdf_robot('single_link.urdf', ['joint1']), SingleLink(1.5097, 2.962)
    rng = np.random.default_rng(7)
    for q, qd, tau in rng.uniform(-3, 3, size=(20, 3, 1)):
        np.testing.assert_allclose(urdf.inertia(q), analytic.inertia(q), rtol=0, atol=1e-9)
        np.testing.assert_allclose(urdf.gravity(q), analytic.gravity(q), rtol=0, atol=1e-9)
        np.testing.assert_allclose(urdf.coriolis(q, qd) @ qd, 0.0, atol=1e-9)
        np.testing.assert_allclose(
            urdf.accelerations(q, qd, tau), analytic.accelerations(q, qd, tau), atol=1e-9
        )


def test_the_two_link_urdf_is_the_analytic_planar_arm():
    """D, C q_dot, g and q_ddot at random configurations and velocities, to 1e-9; the elbow is a
    continuous joint and the tool frame a fixed one (merged), as URDFs have them."""
    urdf = urdf_robot('two_link.urdf', ['shoulder', 'elbow'])
    analytic = PlanarArm([0.5, 0.4], [1.5, 0.8], [0.25, 0.2], [0.031, 0.011])
    rng = np.random.default_rng(8)
    for q, qd, tau in rng.uniform(-3, 3, size=(50, 3, 2)):
        np.testing.assert_allclose(urdf.inertia(q), analytic.inertia(q), rtol=0, atol=1e-9)
        np.testing.assert_allclose(
            urdf.coriolis(q, qd) @ qd, analytic.coriolis(q, qd) @ qd, rtol=0, atol=1e-9
        )
        np.testing.assert_allclose(urdf.gravity(q), analytic.gravity(q), rtol=0, atol=1e-9)
        np.testing.assert_allclose(
            urdf.accelerations(q, qd, tau), analytic.accelerations(q, qd, tau), rtol=0, atol=1e-9
        )


def test_joint_names_set_the_order_whatever_the_urdfs():
    """joint_names in the URDF's reverse order: the analytic arm's D, g and q_ddot, permuted
    (judged against the analytic model, so that a mapping wrong both ways cannot pass)."""
    backward = urdf_robot('two_link.urdf', ['elbow', 'shoulder'])
    arm = PlanarArm([0.5, 0.4], [1.5, 0.8], [0.25, 0.2], [0.031, 0.011])
    q, qd = np.array([0.3, -1.1]), np.array([0.7, 0.2])
    swap = [1, 0]
    np.testing.assert_allclose(
        backward.inertia(q[swap]), arm.inertia(q)[np.ix_(swap, swap)], rtol=0, atol=1e-9
    )
    np.testing.assert_allclose(backward.gravity(q[swap]), arm.gravity(q)[swap], rtol=0, atol=1e-9)
    np.testing.assert_allclose(
        backward.accelerations(q[swap], qd[swap], q[swap]),
        arm.accelerations(q, qd, q)[swap],
        rtol=0,
        atol=1e-9,
    )


def test_a_joint_left_out_of_joint_names_is_locked_at_zero():
    """The shoulder alone, the elbow locked straight: the arm's D_11 and g_1 at q_2 = 0."""
    shoulder = urdf_robot('two_link.urdf', ['shoulder'])
    arm = PlanarArm([0.5, 0.4], [1.5, 0.8], [0.25, 0.2], [0.031, 0.011])
    for q in (0.0, 0.9, -2.0):
        np.testing.assert_allclose(
            shoulder.inertia([q]), arm.inertia([q, 0.0])[:1, :1], atol=1e-12
        )
        np.testing.assert_allclose(shoulder.gravity([q]), arm.gravity([q, 0.0])[0], atol=1e-12)


@pytest.mark.parametrize(
    'params, urdf',
    [
        (SINGLE_LINK, '../urdf/single_link.urdf'),
        (TWO_LINK, 'package://fjedr_ros/urdf/two_link.urdf'),
    ],
)
# the fast tier: the FAT's; the DAFC's in the whole suite
@pytest.mark.parametrize('controller', ['fat', pytest.param('dafc', marks=pytest.mark.slow)])
def test_the_closed_loop_on_the_urdf_model_is_the_analytic_ones(params, urdf, controller):
    """The 30 s experiment with the 60 V step on the URDF robot equals the analytic one to 1e-8 rad
    at every sample (a path relative to the parameter file, and a package:// one)."""
    disturbed = {PLANT_NODE: {'disturbance.kind': 'step'}}
    analytic = ExperimentConfig.from_files([params], disturbed)
    from_urdf = as_urdf(analytic, urdf, params).with_overrides(disturbed)
    assert from_urdf.nodes[PLANT_NODE]['robot.urdf'] == str(URDF / Path(urdf).name)
    expected, _, _ = run_experiment(analytic, controller, 30.0)
    got, _, _ = run_experiment(from_urdf, controller, 30.0)
    assert np.max(np.abs(expected.v)) == 12.0  # saturated: the hard case
    assert np.max(np.abs(got.q - expected.q)) <= 1e-8


def test_the_ur5e_drives_are_the_rules():
    """params/ur5e.yaml's motor section is what the rule of drive_sizing.py gives (to its six
    digits), and the rule keeps every joint's voltage -> acceleration gain in [0.9, 1.12] over
    the configurations the reference visits, the gravity load within half of u_max."""
    config = ExperimentConfig.from_files([UR5E])
    plant = config.nodes[PLANT_NODE]
    drives = drives_for(plant, config.nodes[TRAJECTORY_NODE])
    for name in MOTOR_FIELDS:
        np.testing.assert_allclose(plant[f'motor.{name}'], drives[name], rtol=1e-5, err_msg=name)
    assert np.all(drives['gain_min'] >= 0.9) and np.all(drives['gain_max'] <= 1.12)
    assert np.all(drives['holding_voltage'] <= 0.5 * plant['u_max'] + 1e-12)
    limits = 2 * np.pi  # the UR5e's +-2 pi on every joint (urdf/ur5e.urdf)
    offsets = np.array(
        [config.nodes[TRAJECTORY_NODE][f'{j}.offset'] for j in plant['joint_names']]
    )
    amplitudes = [
        config.nodes[TRAJECTORY_NODE][f'{j}.sine_amplitudes'] for j in plant['joint_names']
    ]
    assert np.all(np.abs(offsets) + np.abs(np.array(amplitudes)).sum(axis=1) < limits)


# The largest max |e| over the six joints (15-30 s) each run may reach: about twice what it does
# (measured: FAT 0.00141 and DAFC 0.169 rad undisturbed, 0.310 and 2.09 rad under the step)
UR5E_BOUNDS = {
    ('none', 'fat'): 0.003,
    ('none', 'dafc'): 0.35,
    ('step', 'fat'): 0.5,
    ('step', 'dafc'): 4.0,
}


@pytest.mark.slow
def test_the_ur5e_runs_with_both_controllers_and_the_fat_tracks_every_joint():
    """The six-joint arm with the paper's gains on every joint: both controllers run the 30 s
    experiment with and without the 60 V step, each within about twice its measured max |e|,
    and under the step the FAT beats the DAFC on every joint, as on the single link."""
    undisturbed = ExperimentConfig.from_files([UR5E])
    disturbed = undisturbed.with_overrides({PLANT_NODE: {'disturbance.kind': 'step'}})
    worst = {}
    for scenario, config in (('none', undisturbed), ('step', disturbed)):
        for controller in ('fat', 'dafc'):
            result, indexes, _ = run_experiment(config, controller, 30.0)
            assert result.q.shape == (3001, 6) and np.isfinite(result.q).all()
            worst[(scenario, controller)] = np.array(indexes['max_abs_e'])
            assert max(indexes['max_abs_e']) <= UR5E_BOUNDS[(scenario, controller)], (
                scenario,
                controller,
                indexes['max_abs_e'],
            )
    assert np.all(worst[('step', 'fat')] < worst[('step', 'dafc')])


BAD_URDFS = {
    'does not parse': ('<robot name="x"><link name="a">', ['j1'], 'is not valid XML'),
    'joint not in it': (
        '<robot name="x"><link name="a"/></robot>',
        ['j1'],
        "has no joint 'j1'",
    ),
    'joint not revolute': (
        '<robot name="x"><link name="a"/><link name="b"><inertial><mass value="1"/>'
        '<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        '<joint name="j1" type="prismatic"><parent link="a"/><child link="b"/>'
        '<limit lower="0" upper="1" effort="1" velocity="1"/></joint></robot>',
        ['j1'],
        "joint 'j1' is 'prismatic'",
    ),
    'inertia not positive definite': (
        '<robot name="x"><link name="a"/><link name="b"><inertial><mass value="1"/>'
        '<inertia ixx="1" iyy="-1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        '<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>',
        ['j1'],
        "link 'b' has an inertia that is not positive definite",
    ),
    'a link heavier than a robot link': (
        '<robot name="x"><link name="a"/><link name="b"><inertial><mass value="1e300"/>'
        '<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        '<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>',
        ['j1'],
        "link 'b' has mass 1e+300 kg, more than a robot link has (at most 10000 kg)",
    ),
    'an inertia beyond a robot link': (
        '<robot name="x"><link name="a"/><link name="b"><inertial><mass value="1"/>'
        '<inertia ixx="1" iyy="1" izz="2e4" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        '<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>',
        ['j1'],
        "link 'b' has a principal moment of inertia of 20000 kg*m^2",
    ),
    'no mass below the joint': (
        '<robot name="x"><link name="a"/><link name="b"/>'
        '<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>',
        ['j1'],
        "joint 'j1' moves no mass",
    ),
}


@pytest.mark.parametrize('case', sorted(BAD_URDFS))
def test_a_bad_urdf_is_refused_naming_the_file_and_the_joint(tmp_path, case):
    text, joints, problem = BAD_URDFS[case]
    path = tmp_path / 'bad.urdf'
    path.write_text(text)
    with pytest.raises(ModelError) as raised:
        UrdfRobot(read_urdf(str(path)), joints, GRAVITY, str(path))
    assert str(raised.value).startswith(f'{path}: ') and problem in str(raised.value)


def test_a_urdf_larger_than_a_robot_description_is_refused_before_it_is_read(tmp_path):
    path = tmp_path / 'huge.urdf'
    text = (URDF / 'two_link.urdf').read_text()
    path.write_text(text.replace('<robot', '<!--' + 'x' * (URDF_SIZE_LIMIT + 1) + '-->\n<robot'))
    with pytest.raises(
        ModelError, match=r'huge\.urdf: is 4\.0 MiB, more than a robot description'
    ):
        read_urdf(str(path))
    path.write_text(text)  # the same robot at its size is read
    assert read_urdf(str(path)) == text


@pytest.mark.parametrize('case', sorted(BAD_URDFS) + ['missing file'])
def test_fjedr_sim_stops_with_status_2_before_it_runs_for_a_bad_urdf(tmp_path, case):
    text, joints, problem = BAD_URDFS.get(case, ('', ['joint1'], 'does not exist'))
    params = single_link_from_urdf(tmp_path, text, joints[0])
    if case == 'missing file':
        (tmp_path / 'robot.urdf').unlink()
    p = subprocess.run(
        [SIM, '--params', str(params), '--controller', 'fat', '--duration', '1'],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2, p.stderr
    assert str(tmp_path / 'robot.urdf') in p.stderr and problem in p.stderr
    assert 'robot.urdf' in p.stderr and p.stdout == ''


def test_a_urdf_robot_runs_through_fjedr_sim_from_a_parameter_file_beside_it(tmp_path):
    params = single_link_from_urdf(tmp_path, (URDF / 'single_link.urdf').read_text())
    p = subprocess.run(
        [SIM, '--params', str(params), '--controller', 'fat', '--duration', '2'],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path.parent,  # the path is the file's, not the working folder's
    )
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout.splitlines()[-1])['joint_names'] == ['joint1']


def test_the_urdf_path_of_a_missing_package_is_refused():
    config = ExperimentConfig.from_files([TWO_LINK])
    with pytest.raises(ParameterError, match="no_such_package"):
        as_urdf(config, 'package://no_such_package/urdf/arm.urdf', TWO_LINK)
    with pytest.raises(ParameterError, match="no_such_package.*ament index"):
        as_urdf(config, 'package://no_such_package/urdf/arm.urdf', TWO_LINK, ament_share)


def test_a_package_address_is_resolved_inside_its_share_folder_only(tmp_path):
    """package://fjedr_ros/../../x would read a file outside the package: refused by name, as is
    a folder or a device where a URDF's file belongs."""
    config = ExperimentConfig.from_files([TWO_LINK])
    escape = 'package://fjedr_ros/urdf/../../../../../../../etc/passwd'
    with pytest.raises(ParameterError, match=r'robot\.urdf.*leaves the share folder of fjedr_ros'):
        as_urdf(config, escape, TWO_LINK)
    with pytest.raises(ParameterError, match=r'robot\.urdf.*is not a regular file'):
        as_urdf(config, str(tmp_path), TWO_LINK)
    with pytest.raises(ParameterError, match=r'robot\.urdf.*is not a regular file'):
        as_urdf(config, '/dev/zero', TWO_LINK)


def test_a_package_of_the_ament_index_is_found_above_the_core_only(tmp_path, monkeypatch):
    """The core alone knows fjedr_ros's share folder; the commands and nodes pass it the ament
    index (recording/packages.py), where another package's robot is found."""
    prefix = tmp_path / 'prefix'
    share = prefix / 'share' / 'arm_description'
    (share / 'urdf').mkdir(parents=True)
    shutil.copy(URDF / 'two_link.urdf', share / 'urdf' / 'arm.urdf')
    marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'arm_description'
    marker.parent.mkdir(parents=True)
    marker.touch()
    monkeypatch.setenv('AMENT_PREFIX_PATH', f'{prefix}:{os.environ.get("AMENT_PREFIX_PATH", "")}')
    config = ExperimentConfig.from_files([TWO_LINK])
    address = 'package://arm_description/urdf/arm.urdf'
    with pytest.raises(ParameterError, match='only a command or node that reads the ament index'):
        as_urdf(config, address, TWO_LINK)
    found = as_urdf(config, address, TWO_LINK, ament_share)
    assert found.nodes[PLANT_NODE]['robot.urdf'] == str((share / 'urdf' / 'arm.urdf').resolve())
    # the lookup stays with the config: overrides validate again with it
    again = found.with_overrides({PLANT_NODE: {'robot.urdf': address}})
    assert again.nodes[PLANT_NODE]['robot.urdf'] == found.nodes[PLANT_NODE]['robot.urdf']


def test_gravity_comes_from_the_parameter():
    config = as_urdf(
        ExperimentConfig.from_files([SINGLE_LINK]), '../urdf/single_link.urdf', SINGLE_LINK
    )
    p = dict(config.nodes[PLANT_NODE])
    p['robot.gravity'] = [0.0, 0.0, -1.62]  # the Moon
    np.testing.assert_allclose(build_robot(p).gravity([0.5]), 2.962 * 1.62 / 9.81 * np.sin(0.5))


@pytest.mark.slow
def test_fjedr_experiment_runs_the_ur5e_over_the_graph_and_the_report_shows_every_joint(tmp_path):
    """Both controllers, both scenarios, through the nodes and the recorder; fjedr-report's Table 1
    has a table per joint, its CSV a row per joint, every figure a panel per joint (the lines of
    all six), and the bag holds the URDF on /robot_description, as robot_state_publisher gives
    it."""
    import graph  # noqa: F401  (this test run's ROS domain)

    out = tmp_path / 'out'
    run = subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.experiment',
            '--params',
            str(UR5E),
            '--duration',
            '3',
            '--disturbance-time',
            '1.5',
            '--out',
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=tmp_path,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    joints = ExperimentConfig.from_files([UR5E]).nodes[PLANT_NODE]['joint_names']
    assert all(f'Joint {name}:' in run.stdout for name in joints)
    bags = sorted((out / 'bags').iterdir())
    assert [b.name for b in bags] == [
        'disturbance_dafc',
        'disturbance_fat',
        'nominal_dafc',
        'nominal_fat',
    ]
    from fjedr_ros.reports.experiment import report

    runs, results, figures = report(bags, tmp_path / 'report')
    assert all(r.names == joints and r.q.shape[1] == 6 for r in runs)
    table = (tmp_path / 'report' / 'table1.md').read_text()
    assert [line for line in table.splitlines() if line.startswith('Joint ')] == [
        f'Joint {name}:' for name in joints
    ]
    rows = (tmp_path / 'report' / 'table1.csv').read_text().splitlines()[1:]
    assert sorted({row.split(',')[0] for row in rows}) == sorted(joints) and len(rows) == 6 * 4
    assert len(figures) == 8
    tracking = next(f for f in figures if f.path.name == 'fig04_nominal_tracking.png')
    assert {label.split(': ')[0] for label in tracking.lines} == set(joints)
    from rosbags.highlevel import AnyReader

    with AnyReader([bags[0]]) as reader:
        described = [c for c in reader.connections if c.topic == '/robot_description']
        messages = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(described)]
    assert [m.data for m in messages] == [(URDF / 'ur5e.urdf').read_text()]


@pytest.mark.parametrize('case', ['joint not in it', 'inertia not positive definite'])
def test_the_plant_node_refuses_a_bad_urdf_before_it_starts(tmp_path, case):
    """The node, as ros2 run starts it with the parameter file beside the URDF: exit status 2, the
    file and the joint or link named, no traceback."""
    from graph import run_node, ros_args

    text, joints, problem = BAD_URDFS[case]
    params = single_link_from_urdf(tmp_path, text, joints[0])
    other = tmp_path / 'elsewhere'
    other.mkdir()
    (other / 'more.yaml').write_text('plant_simulator:\n  ros__parameters:\n    duration: 1.0\n')
    # two files: the URDF is read from beside the one that names it
    p = run_node('plant_simulator', ros_args(params, other / 'more.yaml'))
    assert p.returncode == 2, p.stderr[-2000:]
    assert str(tmp_path / 'robot.urdf') in p.stderr and problem in p.stderr
    assert 'Traceback' not in p.stderr


def test_gravity_defaults_to_minus_z_and_an_absolute_path_serves(tmp_path):
    """robot.gravity left out is [0, 0, -9.81] m/s^2; robot.urdf may be absolute."""
    params = tmp_path / 'arm.yaml'
    text = TWO_LINK.read_text()
    start, end = text.index('    robot:\n'), text.index('    link_friction:')
    params.write_text(
        text[:start]
        + f'    robot:\n      model: urdf\n      urdf: {URDF / "two_link.urdf"}\n'
        + text[end:]
    )
    plant = ExperimentConfig.from_files([params]).nodes[PLANT_NODE]
    assert plant['robot.gravity'] == [0.0, 0.0, -9.81]
    arm = PlanarArm([0.5, 0.4], [1.5, 0.8], [0.25, 0.2], [0.031, 0.011])
    np.testing.assert_allclose(build_robot(plant).gravity([0.4, 0.2]), arm.gravity([0.4, 0.2]))


def test_link_poses_are_the_arms_forward_kinematics():
    """What the live view draws the arm with (frames relative to the root link, as tf
    from robot_state_publisher): the single link turns about y by q; the UR5e at its zero pose puts
    tool0 where its DH parameters do (x = a2 + a3, y = -(d4 + d6), z = d1 - d5), its flange facing
    along y."""
    single = UrdfRobot((URDF / 'single_link.urdf').read_text(), ['joint1'])
    for q in (0.0, 0.5, -2.0):
        translation, quaternion = single.link_poses([q])['link1']
        np.testing.assert_allclose(translation, 0.0, atol=1e-15)
        turned = [0.0, np.sin(q / 2), 0.0, np.cos(q / 2)]
        np.testing.assert_allclose(quaternion, turned, atol=1e-12)
    names = ExperimentConfig.from_files([UR5E]).nodes[PLANT_NODE]['joint_names']
    arm = UrdfRobot((URDF / 'ur5e.urdf').read_text(), names)
    poses = arm.link_poses(np.zeros(6))
    assert list(poses)[0] == 'base_link' and 'tool0' in poses
    dh = [-0.425 - 0.3922, -(0.1333 + 0.0996), 0.1625 - 0.0997]
    np.testing.assert_allclose(poses['tool0'][0], dh, atol=1e-9)
    half = np.sqrt(0.5)
    np.testing.assert_allclose(poses['tool0'][1], [half, 0.0, 0.0, half], atol=1e-9)
