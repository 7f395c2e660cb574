"""The core objects of a node's validated parameters: robot, plant, disturbance, sensor, trajectory
and controllers (the parameters themselves are declared in config.py)."""

from typing import Optional, Sequence, Union

import numpy as np

from .config import TRAJECTORY_NODE, Values
from .declarations.trajectory import JOINT_REFERENCE_PARAMS
from .controllers.base import Controller
from .controllers.plugin import controller_plugin
from .disturbance import NO_DISTURBANCE, Disturbance
from .errors import ParameterError
from .plant import MOTOR_FIELDS, FJEDRPlant, MotorParameters
from .robot import PlanarArm, RigidBody, SingleLink
from .sensing import Sensor
from .trajectory import JointReference, Trajectory
from .types import FloatArray
from .urdf_robot import UrdfRobot, read_urdf

__all__ = [
    'build_robot',
    'build_disturbance',
    'build_plant',
    'initial_state',
    'build_sensor',
    'build_trajectory',
    'build_controller',
]


def _arr(values, name):
    return np.asarray(values[name], dtype=float)


def build_robot(p: Values) -> RigidBody:
    if p['robot.model'] == 'single_link':
        return SingleLink(p['robot.link_inertia'][0], p['robot.link_mgl'][0])
    if p['robot.model'] == 'urdf':  # robot.urdf is a checked absolute path (config.py)
        path = p['robot.urdf']
        return UrdfRobot(read_urdf(path), p['joint_names'], p['robot.gravity'], path)
    return PlanarArm(
        _arr(p, 'robot.lengths'),
        _arr(p, 'robot.masses'),
        _arr(p, 'robot.com'),
        _arr(p, 'robot.com_inertias'),
    )


def build_disturbance(p: Values, entry: Optional[str] = None) -> Disturbance:
    """phi(t) of a node's disturbance.* parameters; NO_DISTURBANCE unless it enters at `entry`
    (None: the node has no choice of entry, as the bridge, which adds it to the command)."""
    if p['disturbance.kind'] == 'none' or (entry is not None and p['disturbance.entry'] != entry):
        return NO_DISTURBANCE
    return Disturbance(
        p['disturbance.kind'],
        _arr(p, 'disturbance.amplitude'),
        _arr(p, 'disturbance.time'),
        p['disturbance.frequency'],
    )


def build_plant(p: Values) -> FJEDRPlant:
    motors = MotorParameters(*(_arr(p, f'motor.{k}') for k in MOTOR_FIELDS))
    return FJEDRPlant(
        build_robot(p),
        motors,
        _arr(p, 'link_friction'),
        p['u_max'],
        armature_disturbance=build_disturbance(p, 'armature'),
        command_disturbance=build_disturbance(p, 'command'),
        substeps=p['integration_substeps'],
        stiffness_left=p['integration_refresh'],
        refresh_limit=p['integration_refresh_limit'],
    )


def initial_state(plant: FJEDRPlant, p: Values) -> FloatArray:
    """The plant's state at rest at initial.positions (the motor current holding it there when
    initial.hold_current): where every run of these parameters starts."""
    x, _ = plant.rest_state(_arr(p, 'initial.positions'), hold_current=p['initial.hold_current'])
    return x


def build_sensor(
    p: Values, noise_seeds: Optional[Union[Sequence[int], np.ndarray]] = None
) -> Sensor:
    """noise_seeds: one per joint (a sweep's runs), instead of the one `sensor.seed`."""
    return Sensor(
        len(p['joint_names']),
        p['sensor.position_resolution'],
        p['sensor.position_noise'],
        p['sensor.velocity'],
        p['sensor.velocity_cutoff'],
        p['sensor.seed'] if noise_seeds is None else noise_seeds,
    )


def build_trajectory(p: Values) -> Trajectory:
    joints = []
    for name in p['joint_names']:
        g = {r.name: p[f'{name}.{r.name}'] for r in JOINT_REFERENCE_PARAMS}
        try:
            joints.append(
                JointReference(
                    g['offset'],
                    tuple(g['sine_amplitudes']),
                    tuple(g['sine_periods']),
                    tuple(g['sine_phases']),
                    g['step_size'],
                    g['step_time'],
                )
            )
        except ValueError as exc:
            raise ParameterError(f'{TRAJECTORY_NODE}.{name}', str(exc)) from None
    return Trajectory(joints)


def build_controller(kind: str, p: Values, trajectory: Optional[Trajectory]) -> Controller:
    """The registered controller `kind` from its validated section (trajectory: None where a
    node cannot see it)."""
    return controller_plugin(kind).build(p, trajectory)
