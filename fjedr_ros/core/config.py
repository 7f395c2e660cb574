"""The parameters of each node, declared once (NodeSpec), and the validated experiment.

Node names are the ROS node names; the batch simulator reads the same sections of the same files.
The core objects are built from the validated values in builders.py.
"""

import copy
from dataclasses import dataclass, replace
from typing import Any, Callable, Dict, Optional, Sequence, Tuple

from .command_sources import full_node_name
from .disturbance import KINDS as DISTURBANCE_KINDS
from .controllers.plugin import (
    PluginLoadError,
    controller_plugin,
    known_kinds,
    plugin_of_node,
    registry,
)
from .errors import ModelError, ParameterError
from .parameters import Param, ParameterSet, Validation, load_parameter_files, validate_section
from .sensing import VELOCITY_MODES
from .shared_params import (  # noqa: F401  (config's names for them, as before)
    ADAPT,
    ANGLE_CEILING,
    COMMAND_CEILING,
    COUNT_CEILING,
    GAIN_CEILING,
    JOINT_NAME,
    JOINT_NAMES,
    LYAPUNOV_Q,
    RATE_CEILING,
    SAMPLE_PERIOD,
    VOLTAGE_CEILING,
    ANGLE as _ANGLE,
    nonnegative_per_joint as _nonnegative,
    positive_per_joint as _positive,
)
from .urdf_robot import UrdfRobot, read_urdf, resolve_urdf_path

PLANT_NODE = 'plant_simulator'
TRAJECTORY_NODE = 'trajectory_generator'
METRICS_NODE = 'metrics'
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
        'a rig); while running it may only be shortened',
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
)

# the controller's joint states and the trajectory generator's /clock: the loop's samples
LOOP_RELIABILITY = Param(
    'loop_reliability',
    'string',
    "How the node reads the control loop's samples (the controller its joint states, the "
    'trajectory generator /clock): reliable (lock-step: each is a step) or best_effort (real '
    'time: a lost sample is not waited for, where reliable delivery holds the later ones back '
    'until it is sent again; the launcher sets it in real time)',
    validation=Validation(one_of=('reliable', 'best_effort')),
    default='reliable',
)

TRAJECTORY_PARAMS = (
    JOINT_NAMES,
    LOOP_RELIABILITY,
    Param(
        'publish_period',
        'double',
        'Real-time mode: period of the reference (with use_sim_time the reference follows /clock)',
        units='s',
        validation=Validation(gt=0.0, le=1.0),
    ),
)
# per joint, under '<joint name>.'
JOINT_REFERENCE_PARAMS = (
    Param('offset', 'double', 'Constant part of q_d', units='rad', validation=_ANGLE),
    Param(
        'sine_amplitudes',
        'double[]',
        'Amplitudes of the sines of q_d',
        units='rad',
        validation=_ANGLE,
    ),
    Param(
        'sine_periods',
        'double[]',
        'Periods of the sines of q_d',
        units='s',
        validation=Validation(gt=0.0),
    ),
    Param('sine_phases', 'double[]', 'Phases of the sines of q_d', units='rad'),
    Param('step_size', 'double', 'Size of a step in q_d', units='rad', validation=_ANGLE),
    Param(
        'step_time', 'double', 'Time of the step in q_d', units='s', validation=Validation(ge=0.0)
    ),
)

# -- the physical rig (fjedr_ros.rig): the bridge node, and the emulator that stands in for a board
BRIDGE_NODE = 'hardware_bridge'
EMULATOR_SECTION = (
    'rig_emulator'  # not a ROS node: fjedr-rig-emulator reads it from the same files
)
_BY_NAME = {p.name: p for p in PLANT_PARAMS}


def _direction(name: str, description: str) -> Param:
    return Param(
        name,
        'double[]',
        f'{description} (+1.0 or -1.0)',
        validation=Validation(sign=True, length='n'),
    )


BRIDGE_PARAMS = (
    JOINT_NAMES,
    SAMPLE_PERIOD,
    _BY_NAME['u_max'],
    _BY_NAME['duration'],
    _BY_NAME['autostart'],
    # a rig always times out: a silent controller must never leave the motor driven
    replace(
        _BY_NAME['command_timeout'],
        description='Zero volts when no valid command came for this long (never 0 on a rig); '
        'while running it may only be shortened',
        validation=Validation(gt=0.0, le=60.0),
    ),
    _BY_NAME['command_limit'],
    _BY_NAME['command_limit_action'],
    _BY_NAME['command_sources'],
    _BY_NAME['sensor.velocity_cutoff'],
    _BY_NAME['disturbance.kind'],
    _BY_NAME['disturbance.amplitude'],
    _BY_NAME['disturbance.time'],
    _BY_NAME['disturbance.frequency'],
    Param('port', 'string', 'Serial device of the motor-controller board (e.g. /dev/ttyUSB0)'),
    Param(
        'baud',
        'integer',
        'Serial baud rate',
        units='bit/s',
        validation=Validation(ge=1200, le=4000000),
    ),
    Param(
        'reply_timeout',
        'double',
        'Longest wait for a sample reply; a later one counts as missed',
        units='s',
        validation=Validation(gt=0.0, le=1.0),
    ),
    Param(
        'device_watchdog',
        'double',
        'The board zeroes the duty when no valid duty frame came for this long',
        units='s',
        validation=Validation(ge=0.001, le=65.0),
    ),
    Param(
        'reconnect_period',
        'double',
        'Time between attempts to reopen a lost port',
        units='s',
        validation=Validation(gt=0.0, le=60.0),
    ),
    Param(
        'calibration.joint_gain',
        'double[]',
        'Joint potentiometer gain',
        units='rad/count',
        validation=Validation(gt=0.0, le=1.0, length='n'),
    ),
    Param(
        'calibration.joint_zero',
        'double[]',
        'Joint potentiometer counts at q = 0',
        units='count',
        validation=Validation(ge=-COUNT_CEILING, le=COUNT_CEILING, length='n'),
    ),
    _direction('calibration.joint_direction', 'Sign of q per count'),
    Param(
        'calibration.motor_gain',
        'double[]',
        'Motor potentiometer gain in rotor angle (pot gain / r)',
        units='rad/count',
        validation=Validation(gt=0.0, le=1.0, length='n'),
    ),
    Param(
        'calibration.motor_zero',
        'double[]',
        'Motor potentiometer counts at theta_m = 0',
        units='count',
        validation=Validation(ge=-COUNT_CEILING, le=COUNT_CEILING, length='n'),
    ),
    _direction('calibration.motor_direction', 'Sign of theta_m per count'),
    Param(
        'calibration.amplifier_volts',
        'double',
        'Armature voltage at full PWM duty',
        units='V',
        validation=Validation(gt=0.0, le=VOLTAGE_CEILING),
    ),
    _direction('calibration.voltage_direction', 'Sign of duty that drives q positive'),
)

EMULATOR_PARAMS = (
    JOINT_NAMES,
    Param(
        'adc_bits', 'integer', 'ADC resolution', units='bit', validation=Validation(ge=8, le=16)
    ),
    Param(
        'adc_noise',
        'double',
        'Standard deviation of the ADC noise',
        units='count',
        validation=Validation(ge=0.0, le=1.0e3),
    ),
    Param(
        'joint_pot.rad_per_count',
        'double[]',
        'Joint potentiometer: link radians per count',
        units='rad/count',
        validation=Validation(gt=0.0, le=1.0, length='n'),
    ),
    Param(
        'joint_pot.zero_count',
        'double[]',
        'Joint potentiometer counts at q = 0',
        units='count',
        validation=Validation(ge=0.0, le=COUNT_CEILING, length='n'),
    ),
    _direction('joint_pot.direction', 'Sign of counts per radian of q'),
    Param(
        'motor_pot.rad_per_count',
        'double[]',
        'Motor potentiometer (gearbox output): radians per count',
        units='rad/count',
        validation=Validation(gt=0.0, le=1.0, length='n'),
    ),
    Param(
        'motor_pot.zero_count',
        'double[]',
        'Motor potentiometer counts at theta_m = 0',
        units='count',
        validation=Validation(ge=0.0, le=COUNT_CEILING, length='n'),
    ),
    _direction('motor_pot.direction', 'Sign of counts per radian of r theta_m'),
    Param(
        'amplifier_volts',
        'double',
        'Armature voltage at full PWM duty',
        units='V',
        validation=Validation(gt=0.0, le=VOLTAGE_CEILING),
    ),
    _direction('voltage_direction', 'Sign of duty that drives q positive'),
    Param(
        'duty_full_scale', 'integer', 'Duty value of 100 %', validation=Validation(ge=1, le=32767)
    ),
    Param(
        'step',
        'double',
        'Integration step of the emulated plant (events are resolved to it)',
        units='s',
        validation=Validation(gt=0.0, le=0.01),
    ),
    Param('seed', 'integer', 'Seed of the ADC noise', validation=Validation(ge=0)),
)

RECORDER_NODE = 'recorder'
STORAGE_FORMATS = ('mcap', 'sqlite3')
RECORDER_PARAMS = (
    JOINT_NAMES,
    Param('output', 'string', 'Folder of the rosbag2 bag to write (must not exist)'),
    Param('storage', 'string', 'Bag storage', validation=Validation(one_of=STORAGE_FORMATS)),
    Param('topics', 'string[]', 'Topics to record: names or shell patterns (/fjedr/*)'),
)

METRICS_PARAMS = (
    JOINT_NAMES,
    Param(
        'joint_state_topic',
        'string',
        'Joint states the error is measured on (the simulator\'s ground '
        'truth, or /fjedr/joint_states on a rig)',
    ),
    Param(
        'window_start',
        'double',
        'Start of the index window',
        units='s',
        validation=Validation(ge=0.0),
    ),
    Param(
        'window_end', 'double', 'End of the index window', units='s', validation=Validation(ge=0.0)
    ),
)


def joint_count(node: str, values: Dict[str, Any], sources: Dict[str, str]) -> int:
    names = values.get('joint_names')
    if names is None:
        raise ParameterError(
            f'{node}.joint_names', 'is missing', ', '.join(sorted(set(sources.values())))
        )
    names = validate_section(node, (JOINT_NAMES,), {'joint_names': names}, sources, 0)[
        'joint_names'
    ]
    if not names:
        raise ParameterError(
            f'{node}.joint_names', 'is empty; name at least one joint', sources.get('joint_names')
        )
    if len(set(names)) != len(names):
        raise ParameterError(
            f'{node}.joint_names', 'must name each joint once', sources.get('joint_names')
        )
    for name in names:
        # a joint's name is part of its topics' names (/fjedr/<joint>/voltage_command)
        if not JOINT_NAME.fullmatch(name):
            raise ParameterError(
                f'{node}.joint_names',
                f'holds {name!r}: a joint name is a letter, then letters, digits or _ '
                '(it is part of the joint\'s topic names)',
                sources.get('joint_names'),
            )
    return len(names)


# -- the nodes: each one's parameters and its cross-field checks -------------------------------
Values = Dict[str, Any]
Sources = Dict[str, str]
Check = Callable[[str, int, Values, Sources], None]


@dataclass(frozen=True)
class NodeSpec:
    """A node's parameters, declared once: the batch simulator validates files with it and the
    node turns it into ROS parameter descriptors. `per_joint` parameters stand under each joint's
    name (`joint1.offset`); `checks` see the checked values and raise ParameterError."""

    node: str
    params: Tuple[Param, ...]
    per_joint: Tuple[Param, ...] = ()
    checks: Tuple[Check, ...] = ()
    joint_agnostic: bool = False

    def specs(self, values: Values) -> Tuple[Param, ...]:
        """The parameters, the per-joint ones named for the joints in `values`."""
        joints = values.get('joint_names') or ()
        return self.params + tuple(
            replace(p, name=f'{j}.{p.name}') for j in joints for p in self.per_joint
        )

    def validate(self, values: Values, sources: Sources) -> Values:
        """{name: value} of valid values. Raises ParameterError naming the first bad one."""
        if self.joint_agnostic:
            return validate_section(self.node, self.params, values, sources, 0)
        n = joint_count(self.node, values, sources)
        checked = validate_section(self.node, self.specs(values), values, sources, n)
        for check in self.checks:
            check(self.node, n, checked, sources)
        return checked


def _single_link_has_one_joint(node: str, n: int, p: Values, sources: Sources) -> None:
    if p['robot.model'] == 'single_link' and n != 1:
        raise ParameterError(
            f'{node}.robot.model',
            f"is 'single_link' but joint_names has {n} joints",
            sources.get('robot.model'),
        )


def _urdf_serves_as_the_robot(node: str, n: int, p: Values, sources: Sources) -> None:
    """robot.urdf resolved to a file that Pinocchio reads, with every joint of joint_names in it
    revolute and every link's inertia sound: refused here, before anything starts."""
    if p['robot.model'] != 'urdf':
        return
    source = sources.get('robot.urdf')
    try:
        p['robot.urdf'] = resolve_urdf_path(p['robot.urdf'], source)
        UrdfRobot(
            read_urdf(p['robot.urdf']), p['joint_names'], p['robot.gravity'], p['robot.urdf']
        )
    except ModelError as exc:
        raise ParameterError(f'{node}.robot.urdf', str(exc), source) from None


def _command_sources_are_node_names(node: str, n: int, p: Values, sources: Sources) -> None:
    for name in p.get('command_sources', ()):
        full_node_name(name, f'{node}.command_sources')


def _window_is_not_empty(node: str, n: int, p: Values, sources: Sources) -> None:
    if p['window_end'] <= p['window_start']:
        raise ParameterError(
            f'{node}.window_end', 'must be later than window_start', sources.get('window_end')
        )


def _amplifier_gives_u_max(node: str, n: int, p: Values, sources: Sources) -> None:
    if p['u_max'] > p['calibration.amplifier_volts']:
        raise ParameterError(
            f'{node}.u_max',
            f'is {p["u_max"]:g} V, more than the amplifier gives at full duty '
            f'(calibration.amplifier_volts = {p["calibration.amplifier_volts"]:g} V)',
            sources.get('u_max'),
        )


NODE_SPECS = {
    spec.node: spec
    for spec in (
        NodeSpec(
            PLANT_NODE,
            PLANT_PARAMS,
            checks=(
                _single_link_has_one_joint,
                _urdf_serves_as_the_robot,
                _command_sources_are_node_names,
            ),
        ),
        NodeSpec(TRAJECTORY_NODE, TRAJECTORY_PARAMS, per_joint=JOINT_REFERENCE_PARAMS),
        NodeSpec(METRICS_NODE, METRICS_PARAMS, checks=(_window_is_not_empty,)),
        NodeSpec(RECORDER_NODE, RECORDER_PARAMS, joint_agnostic=True),
        NodeSpec(
            BRIDGE_NODE,
            BRIDGE_PARAMS,
            checks=(_amplifier_gives_u_max, _command_sources_are_node_names),
        ),
        NodeSpec(EMULATOR_SECTION, EMULATOR_PARAMS),
    )
}


# every controller node's own, beside its plug-in's parameters
STEP_DEADLINE = Param(
    'step_deadline',
    'double',
    'The longest a controller step may take (wall clock) before its command is withheld: a late '
    "command is never sent, and the plant's command timeout brings 0 V (0: no deadline, as in "
    'lock-step, where the plant waits; the launcher sets the sample period in real time)',
    units='s',
    validation=Validation(ge=0.0, le=10.0),
    default=0.0,
)


ARRIVAL_LIMIT = Param(
    'arrival_limit',
    'double',
    'Real time: a joint state that reaches the node this much later than the quickest one did is '
    'stepped on but its command is not sent (it would reach the plant after the plant gave up '
    'waiting, and act on a state that is gone), and a pause this long between joint states is '
    "reported as a gap (0: none, as in lock-step; the launcher sets the plant's command_timeout "
    'in real time)',
    units='s',
    validation=Validation(ge=0.0, le=10.0),
    default=0.0,
)


ADAPTATION_DURING_HOLD = Param(
    'adaptation_during_hold',
    'string',
    'While the actuator holds 0 V instead of the commands (a stale command, strangers, a command '
    'not sent): freeze (no adaptation or integration over those intervals: an addition to the '
    "paper's laws, docs/hiccups.md), continue (the paper's laws as written), or auto (freeze in "
    'real time, which arrival_limit > 0 marks; continue in lock-step, so that its results are '
    "the batch simulator's)",
    validation=Validation(one_of=('auto', 'freeze', 'continue')),
    default='auto',
)


HOLD_RECOVERY = Param(
    'hold_recovery',
    'double',
    'With adaptation frozen during holds: how long after a hold the adaptation stays frozen, the '
    "error then being the hold's own transient, which the feedback settles (the FAT's PD part "
    'in about 0.4 s), not the plant\'s uncertainty (0: none)',
    units='s',
    validation=Validation(ge=0.0, le=10.0),
    default=0.5,
)


def controller_node(kind: str) -> str:
    """The node (and parameter section) of a registered controller; ParameterError if unknown."""
    return controller_plugin(kind).node


def node_spec(node: str) -> NodeSpec:
    """The spec of a node of fjedr_ros or of a registered controller's node."""
    if node in NODE_SPECS:
        return NODE_SPECS[node]
    plugin = plugin_of_node(node)
    if plugin is None:
        raise ParameterError(node, 'is not a node of fjedr_ros nor of a registered controller')
    return NodeSpec(
        plugin.node,
        (JOINT_NAMES, STEP_DEADLINE, ARRIVAL_LIMIT, ADAPTATION_DURING_HOLD, HOLD_RECOVERY,
         LOOP_RELIABILITY)
        + plugin.params,
        checks=plugin.checks,
    )


def node_specs(node: str, values: Values) -> Tuple[Param, ...]:
    """The parameter specs of a node; the trajectory's depend on its joint names."""
    return node_spec(node).specs(values)


def validate_node(node: str, values: Values, sources: Sources) -> Values:
    """A node's valid parameters, {name: value}. Raises ParameterError naming the first bad one."""
    return node_spec(node).validate(values, sources)


@dataclass
class ExperimentConfig:
    """Validated parameters of every node of one experiment, and the files they were read from."""

    nodes: dict  # node name -> {parameter: value}
    raw: Optional[ParameterSet] = None  # the values as read, before validation
    paths: Tuple[str, ...] = ()

    @classmethod
    def from_files(
        cls,
        paths: Sequence[Any],
        overrides: Optional[Dict[str, Dict[str, Any]]] = None,
    ) -> 'ExperimentConfig':
        """Load and validate; `overrides` {node: {name: value}} win over every file."""
        config = cls.from_parameter_set(load_parameter_files(paths), tuple(map(str, paths)))
        return config.with_overrides(overrides) if overrides else config

    def with_overrides(
        self,
        overrides: Dict[str, Dict[str, Any]],
        source: str = 'command line',
    ) -> 'ExperimentConfig':
        """The same files with `overrides` {node: {name: value}} on top, validated again; no file
        is read again. `source` is what an error names as the values' origin."""
        params = copy.deepcopy(self.raw) if self.raw is not None else ParameterSet()
        for node, values in overrides.items():
            params.values.setdefault(node, {}).update(values)
            params.sources.setdefault(node, {}).update({k: str(source) for k in values})
        return self.from_parameter_set(params, self.paths)

    @classmethod
    def from_parameter_set(
        cls, params: ParameterSet, paths: Tuple[str, ...]
    ) -> 'ExperimentConfig':
        nodes = {}
        for node in (PLANT_NODE, TRAJECTORY_NODE, METRICS_NODE):
            values, sources = params.section(node)
            if not values:
                raise ParameterError(
                    node, 'has no section in the parameter files', ', '.join(map(str, paths))
                )
            nodes[node] = validate_node(node, values, sources)
        # present only where a rig is used, and the sections of the controllers the files tune
        controllers = [p.node for p in registry().plugins.values()]
        for node in (BRIDGE_NODE, EMULATOR_SECTION, *controllers):
            values, sources = params.section(node)
            if node in params.values:
                nodes[node] = validate_node(node, values, sources)
        unknown = set(params.values) - set(nodes) - {RECORDER_NODE}  # the recorder's are its own
        if unknown:
            name = sorted(unknown)[0]
            source = next(iter(params.sources[name].values()), None)
            kind = name[: -len('_controller')] if name.endswith('_controller') else None
            if kind in registry().broken:
                raise PluginLoadError(name, f"is the section of controller '{kind}', which "
                                      f'{registry().broken[kind]}', source)
            raise ParameterError(
                name,
                'is not a node of fjedr_ros nor of a registered controller (unknown section; '
                f'registered controllers: {", ".join(known_kinds())})',
                source,
            )
        names = nodes[PLANT_NODE]['joint_names']
        for node, values in nodes.items():
            if values['joint_names'] != names:
                raise ParameterError(
                    f'{node}.joint_names',
                    f'{values["joint_names"]} differs from {PLANT_NODE}.joint_names {names}',
                )
        return cls(nodes, params, paths)

    @property
    def n(self) -> int:
        return len(self.nodes[PLANT_NODE]['joint_names'])

    @property
    def controllers(self) -> Tuple[str, ...]:
        """The registered controllers the files give a section, in the registry's order."""
        return tuple(k for k, p in registry().plugins.items() if p.node in self.nodes)

    def controller_params(self, kind: str) -> Values:
        """The validated section of controller `kind`; ParameterError naming what is missing."""
        node = controller_node(kind)
        if node not in self.nodes:
            raise ParameterError(
                node,
                f"has no section in the parameter files: give controller '{kind}' its parameters "
                'in a file passed with --params',
                ', '.join(map(str, self.paths)) or None,
            )
        return self.nodes[node]
