"""plant_simulator's parameters: the plant (eqs. (1)-(3)), its sensor, its disturbance and
its actuator, declared once; config.py checks them across fields."""

from ..disturbance import KINDS as DISTURBANCE_KINDS
from ..parameters import Param, Validation
from ..shared_params import (
    ANGLE_CEILING,
    COMMAND_CEILING,
    JOINT_NAMES,
    SAMPLE_PERIOD,
    VOLTAGE_CEILING,
    nonnegative_per_joint as _nonnegative,
    positive_per_joint as _positive,
)
from ..sensing import VELOCITY_MODES

__all__ = [
    'PLANT_NODE',
    'DISTURBANCE_ENTRIES',
    'ROBOT_MODELS',
    'TIMINGS',
    'PLANT_PARAMS',
]

PLANT_NODE = 'plant_simulator'
DISTURBANCE_ENTRIES = ('armature', 'command')
ROBOT_MODELS = ('single_link', 'planar_arm', 'urdf')
TIMINGS = ('lockstep', 'realtime')

_SINGLE = ('robot.model', 'single_link')
_ARM = ('robot.model', 'planar_arm')
_URDF = ('robot.model', 'urdf')

PLANT_PARAMS = (
    JOINT_NAMES,
    SAMPLE_PERIOD,
    Param(
        'robot.model', 'string', 'Link dynamics model', validation=Validation(one_of=ROBOT_MODELS)
    ),
    Param(
        'robot.link_inertia',
        'double[]',
        'Link inertia about the joint axis',
        units='kg*m^2',
        validation=Validation(gt=0.0, le=1.0e4, length='1'),
        only_for=_SINGLE,
    ),
    Param(
        'robot.link_mgl',
        'double[]',
        'Gravity torque amplitude m*g*l (g = mgl*sin q)',
        units='N*m',
        validation=Validation(ge=-1.0e5, le=1.0e5, length='1'),
        only_for=_SINGLE,
    ),
    Param(
        'robot.lengths',
        'double[]',
        'Link lengths',
        units='m',
        validation=Validation(gt=0.0, le=100.0, length='n'),
        only_for=_ARM,
    ),
    Param(
        'robot.masses',
        'double[]',
        'Link masses',
        units='kg',
        validation=Validation(gt=0.0, le=1.0e4, length='n'),
        only_for=_ARM,
    ),
    Param(
        'robot.com',
        'double[]',
        'Distance of each centre of mass from its joint',
        units='m',
        validation=Validation(ge=0.0, le=100.0, length='n'),
        only_for=_ARM,
    ),
    Param(
        'robot.com_inertias',
        'double[]',
        'Link inertias about their centres of mass',
        units='kg*m^2',
        validation=Validation(ge=0.0, le=1.0e4, length='n'),
        only_for=_ARM,
    ),
    Param(
        'robot.urdf',
        'string',
        'The URDF: an absolute path, one relative to the parameter file, or '
        'package://<package>/<path>; joint_names picks its actuated joints',
        only_for=_URDF,
    ),
    Param(
        'robot.gravity',
        'double[]',
        "Gravity in the URDF's world (root link) frame",
        units='m/s^2',
        validation=Validation(ge=-1.0e3, le=1.0e3, length='3'),
        only_for=_URDF,
        default=[0.0, 0.0, -9.81],
    ),
    _nonnegative('link_friction', 'Link viscous friction', 'N*m*s/rad', le=1.0e4),
    _positive('motor.stiffness', 'Joint coupling stiffness K', 'N*m/rad', le=1.0e7),
    _positive('motor.gear_ratio', 'Gear ratio r (joint angle = r * motor angle)', '', le=10.0),
    _positive('motor.rotor_inertia', 'Rotor inertia J', 'kg*m^2', le=10.0),
    _nonnegative('motor.rotor_damping', 'Rotor viscous damping B', 'N*m*s/rad', le=100.0),
    _positive('motor.torque_constant', 'Torque constant Km', 'N*m/A', le=100.0),
    _positive('motor.back_emf_constant', 'Back-emf constant Kb', 'V*s/rad', le=100.0),
    _positive('motor.resistance', 'Armature resistance R', 'ohm', le=1.0e4),
    _positive('motor.inductance', 'Armature inductance L', 'H', le=10.0),
    Param(
        'u_max',
        'double',
        'Actuator voltage limit',
        units='V',
        validation=Validation(gt=0.0, le=VOLTAGE_CEILING),
    ),
    Param(
        'integration_substeps',
        'integer',
        'Integrator steps per sample period',
        validation=Validation(ge=1, le=1000),
    ),
    Param(
        'integration_refresh',
        'double',
        "An arm's integrator is made again once D(q) has moved so far that the spring stiffness "
        'left to its explicit stages, (change of D / D) * max(K / D_ii) * (h / substeps)^2, '
        'passes this (smaller: more accurate, slower)',
        validation=Validation(gt=0.0, le=1.0),
        default=0.001,
    ),
    Param(
        'integration_refresh_limit',
        'double',
        "An arm's integrator is made again, whatever integration_refresh, once an entry of D(q) "
        'has moved by this share of sqrt(D_ii D_jj) from the D it was made for',
        validation=Validation(gt=0.0, le=1.0),
        default=0.1,
    ),
    Param(
        'initial.positions',
        'double[]',
        'Initial joint positions (at rest, coupling holding gravity)',
        units='rad',
        validation=Validation(ge=-ANGLE_CEILING, le=ANGLE_CEILING, length='n'),
    ),
    Param(
        'initial.hold_current',
        'bool',
        'Start with the gravity-holding armature current (else 0 A)',
    ),
    Param(
        'disturbance.kind',
        'string',
        'External disturbance phi(t)',
        validation=Validation(one_of=DISTURBANCE_KINDS),
    ),
    Param(
        'disturbance.entry',
        'string',
        'Where phi enters, with eq. (3)\'s sign at both: the armature '
        'circuit (v - phi drives it, eq. 3), or the command before the limiter (v = sat(u - phi))',
        validation=Validation(one_of=DISTURBANCE_ENTRIES),
    ),
    Param(
        'disturbance.amplitude',
        'double[]',
        'Disturbance amplitude',
        units='V',
        validation=Validation(ge=-COMMAND_CEILING, le=COMMAND_CEILING, length='n'),
    ),
    Param(
        'disturbance.time',
        'double[]',
        'Disturbance start time',
        units='s',
        validation=Validation(ge=0.0, length='n'),
    ),
    Param(
        'disturbance.frequency',
        'double',
        'Frequency of a sine disturbance',
        units='Hz',
        validation=Validation(ge=0.0, le=1.0e4),
    ),
    Param(
        'sensor.position_resolution',
        'double',
        'ADC position resolution (0: ideal)',
        units='rad',
        validation=Validation(ge=0.0, le=1.0),
    ),
    Param(
        'sensor.position_noise',
        'double',
        'Standard deviation of position noise (0: none)',
        units='rad',
        validation=Validation(ge=0.0, le=1.0),
    ),
    Param(
        'sensor.velocity',
        'string',
        'Velocity source',
        validation=Validation(one_of=VELOCITY_MODES),
    ),
    Param(
        'sensor.velocity_cutoff',
        'double',
        'Cut-off of the velocity low-pass filter',
        units='Hz',
        validation=Validation(gt=0.0, le=1.0e5),
    ),
    Param('sensor.seed', 'integer', 'Seed of the position noise', validation=Validation(ge=0)),
    # used by the plant simulator node only (the batch simulator ignores them)
    Param(
        'timing',
        'string',
        'lockstep: a step waits for its commands and /clock is published; '
        'realtime: wall-clock steps every sample_period',
        validation=Validation(one_of=TIMINGS),
    ),
    Param(
        'duration',
        'double',
        'Simulated time after which the node stops stepping (0: never)',
        units='s',
        validation=Validation(ge=0.0),
    ),
    Param('autostart', 'bool', 'Start at once (false: wait for a message on /fjedr/start)'),
    Param(
        'command_timeout',
        'double',
        'Real-time mode: zero volts when no valid command came for this long (0: never, not on '
        'a rig), and a command not applied that was on its way, beyond the usual, while more '
        'than this of samples went out; while running it may only be shortened',
        units='s',
        validation=Validation(ge=0.0, le=60.0),
        tighten_only=True,
        zero_means_never=True,
    ),
    Param(
        'command_limit',
        'double',
        'A command beyond this magnitude is a fault of the controller: counted, reported and '
        'marking the run, and saturated as any other (command_limit_action); while running it '
        'may only be lowered',
        units='V',
        validation=Validation(gt=0.0, le=COMMAND_CEILING),
        tighten_only=True,
    ),
    Param(
        'command_limit_action',
        'string',
        'What a finite command beyond command_limit becomes: saturate (applied as the amplifier '
        'saturates any command, eq. 3) or cut (0 V on that joint while the controller asks for '
        'it; docs/hiccups.md says what that costs)',
        validation=Validation(one_of=('saturate', 'cut')),
        default='saturate',
    ),
    Param(
        'command_sources',
        'string[]',
        'The nodes whose commands drive the actuator (/fat_controller): while any other node '
        'publishes on a command topic the actuator holds 0 V; not given: any node drives',
        optional=True,
    ),
    Param(
        'start_readers',
        'string[]',
        'Readers the first sample waits for (TOPIC=COUNT), beyond those this node\'s graph '
        'lists: fjedr-experiment gives the run\'s, since on two machines this node can start '
        'before it has heard of the other machine\'s readers (core/start_readers.py)',
        optional=True,
    ),
    Param(
        'start_after',
        'string[]',
        'Nodes whose readers of this node\'s samples must have matched their writers, by their '
        'word on /fjedr/ready, before the first sample: a reader that matches late drops what '
        'came before (nodes/readiness.py); fjedr-experiment names the run\'s controller and '
        'metrics node',
        optional=True,
    ),
)
