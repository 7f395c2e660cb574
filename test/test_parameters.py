"""Invalid parameters stop with a message that names the parameter and the file."""

import math

import pytest
import yaml

from conftest import SINGLE_LINK, TWO_LINK
from fjedr_ros.core.config import ExperimentConfig
from fjedr_ros.core.errors import ParameterError


def _override(tmp_path, node, text):
    path = tmp_path / 'override.yaml'
    path.write_text(
        f'{node}:\n  ros__parameters:\n' + ''.join(f'    {line}\n' for line in text.splitlines())
    )
    return path


@pytest.mark.parametrize(
    'node, text, name, problem',
    [
        (
            'plant_simulator',
            'motor:\n  resistance: [0.0]',
            'plant_simulator.motor.resistance[0]',
            '> 0',
        ),
        (
            'plant_simulator',
            'motor:\n  resistance: [-2.0]',
            'plant_simulator.motor.resistance[0]',
            '> 0',
        ),
        ('plant_simulator', 'u_max: 0.0', 'plant_simulator.u_max', '> 0'),
        ('plant_simulator', 'u_max: .nan', 'plant_simulator.u_max', 'finite'),
        ('plant_simulator', 'u_max: .inf', 'plant_simulator.u_max', 'finite'),
        (
            'plant_simulator',
            'u_max: 12',
            'plant_simulator.u_max',
            'write it as a floating-point number (12.0)',
        ),
        (
            'plant_simulator',
            'link_friction: [0.01, 0.01]',
            'plant_simulator.link_friction',
            'needs 1',
        ),
        (
            'plant_simulator',
            'motr:\n  stiffness: [1.0]',
            'plant_simulator.motr.stiffness',
            'unknown key',
        ),
        (
            'plant_simulator',
            'disturbance:\n  entry: motor',
            'plant_simulator.disturbance.entry',
            'armature, command',
        ),
        (
            'plant_simulator',
            'robot:\n  lengths: [1.0]',
            'plant_simulator.robot.lengths',
            "robot.model is 'planar_arm'",
        ),
        ('fat_controller', 'gamma_p: [150.0, 1.0]', 'fat_controller.gamma_p', 'needs 1'),
        ('fat_controller', 'adapt: 1', 'fat_controller.adapt', 'true or false'),
        ('dafc_controller', 'centres_1: [0.0, 1.0]', 'dafc_controller.centres_1', 'needs 3'),
        (
            'dafc_controller',
            'fuzzy_inputs: states_and_errors',
            'dafc_controller.fuzzy_inputs',
            'errors, states',
        ),
        (
            'trajectory_generator',
            'joint1:\n  sine_periods: [0.0]',
            'trajectory_generator.joint1.sine_periods[0]',
            '> 0',
        ),
        (
            'trajectory_generator',
            'joint2:\n  offset: 1.0',
            'trajectory_generator.joint2.offset',
            'unknown key',
        ),
        ('metrics', 'window_end: 10.0', 'metrics.window_end', 'later than window_start'),
        ('controller_x', 'gain: 1.0', 'controller_x', 'unknown section'),
        # ceilings (hardening): volts beyond the extra-low-voltage limit, a command limit that
        # switches its own check off, gains that overflow
        (
            'plant_simulator',
            'u_max: 1.0e6',
            'plant_simulator.u_max',
            'must be > 0 and <= 120, not 1e+06',
        ),
        # just beyond the bound: said so, not as the bound itself ("<= 120, not 120")
        (
            'plant_simulator',
            'u_max: 120.0000001',
            'plant_simulator.u_max',
            'must be > 0 and <= 120, not 120.0000001',
        ),
        ('plant_simulator', 'command_limit: 1.0e308', 'plant_simulator.command_limit', '<= 10000'),
        ('plant_simulator', 'command_timeout: 1.0e9', 'plant_simulator.command_timeout', '<= 60'),
        (
            'plant_simulator',
            'motor:\n  stiffness: [1.0e308]',
            'plant_simulator.motor.stiffness[0]',
            '<= 1e+07',
        ),
        (
            'plant_simulator',
            'disturbance:\n  amplitude: [-1.0e300]',
            'plant_simulator.disturbance.amplitude[0]',
            '>= -10000',
        ),
        ('fat_controller', 'gamma_p: [1.0e308]', 'fat_controller.gamma_p[0]', '<= 1e+06'),
        (
            'fat_controller',
            'adaptation_gain: [1.0e300]',
            'fat_controller.adaptation_gain[0]',
            '<= 1e+06',
        ),
        ('dafc_controller', 'alpha: [1.0e300]', 'dafc_controller.alpha[0]', '<= 1e+06'),
        ('dafc_controller', 'kd: [1.0e5]', 'dafc_controller.kd[0]', '<= 10000'),
        (
            'trajectory_generator',
            'joint1:\n  offset: 1.0e9',
            'trajectory_generator.joint1.offset',
            '<= 1000',
        ),
    ],
)
def test_invalid_parameter_is_named_with_its_file(tmp_path, node, text, name, problem):
    path = _override(tmp_path, node, text)
    with pytest.raises(ParameterError) as err:
        ExperimentConfig.from_files([SINGLE_LINK, path])
    message = str(err.value)
    assert f"'{name}'" in message
    assert problem in message
    assert str(path) in message


def test_missing_key_is_named(tmp_path):
    doc = yaml.safe_load(SINGLE_LINK.read_text())
    del doc['plant_simulator']['ros__parameters']['motor']['inductance']
    path = tmp_path / 'incomplete.yaml'
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ParameterError, match=r"'plant_simulator\.motor\.inductance' is missing"):
        ExperimentConfig.from_files([path])


def test_later_files_override_earlier_ones(tmp_path):
    path = _override(tmp_path, 'plant_simulator', 'u_max: 24.0\nmotor:\n  stiffness: [2000.0]')
    config = ExperimentConfig.from_files([SINGLE_LINK, path])
    assert config.nodes['plant_simulator']['u_max'] == 24.0
    assert config.nodes['plant_simulator']['motor.stiffness'] == [2000.0]
    assert config.nodes['plant_simulator']['motor.resistance'] == [2.0]


def test_shipped_files_are_valid_and_their_joint_counts_follow_joint_names():
    assert ExperimentConfig.from_files([SINGLE_LINK]).n == 1
    assert ExperimentConfig.from_files([TWO_LINK]).n == 2


def test_the_default_rig_matches_its_physical_description():
    """Steel tube 0.8 m x 30 mm x 2 mm, 1.4 kg end payload, 4.2 kg counterweight 0.30 m behind."""
    config = ExperimentConfig.from_files([SINGLE_LINK])
    plant = config.nodes['plant_simulator']
    tube = 7850 * math.pi * (0.015**2 - 0.013**2) * 0.8
    inertia = tube * 0.8**2 / 3 + 1.4 * 0.8**2 + 4.2 * 0.3**2
    mgl = 9.81 * (tube * 0.4 + 1.4 * 0.8 - 4.2 * 0.3)
    assert plant['robot.link_inertia'][0] == pytest.approx(inertia, abs=1e-4)
    assert plant['robot.link_mgl'][0] == pytest.approx(mgl, abs=1e-3)
    # the voltage -> acceleration gain Km / (r R (D + J / r^2)) is about 1 rad/s^2 per volt
    r, km, res, j = (
        plant[k][0]
        for k in (
            'motor.gear_ratio',
            'motor.torque_constant',
            'motor.resistance',
            'motor.rotor_inertia',
        )
    )
    assert km / (r * res * (inertia + j / r**2)) == pytest.approx(1.0, abs=0.05)


def test_a_parameter_file_that_is_not_a_regular_file_is_named_as_what_it_is(tmp_path):
    """A folder, a FIFO (the read blocked for ever: the fault report hung on it) or /dev/zero
    (endless) given as a parameter file, or one far larger than any: each refused, saying what
    it is, before anything reads it."""
    import os

    from fjedr_ros.core.errors import ParameterError
    from fjedr_ros.core.parameters import PARAMETER_FILE_LIMIT, load_parameter_files

    fifo = tmp_path / 'params.fifo'
    os.mkfifo(fifo)
    huge = tmp_path / 'huge.yaml'
    huge.write_text('#' * (PARAMETER_FILE_LIMIT + 1))
    for path, said in (
        (tmp_path, 'is a folder'),
        (fifo, 'is not a regular file'),
        ('/dev/zero', 'is not a regular file'),
        (tmp_path / 'missing.yaml', 'does not exist'),
        (huge, 'more than a parameter file has'),
    ):
        with pytest.raises(ParameterError, match=said) as caught:
            load_parameter_files([path])
        assert str(path) in str(caught.value)
