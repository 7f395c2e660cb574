"""The parameters of each node (specs) and how they build core objects.

Node names are the ROS node names; the batch simulator reads the same sections of the same files.
"""
import copy
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from .controllers import DAFCController, FATController
from .controllers.dafc import FUZZY_INPUTS
from .disturbance import KINDS as DISTURBANCE_KINDS
from .disturbance import NO_DISTURBANCE, Disturbance
from .errors import ParameterError
from .parameters import Param, ParameterSet, load_parameter_files, validate_section
from .plant import FJEDRPlant, MotorParameters
from .robot import PlanarArm, SingleLink
from .sensing import VELOCITY_MODES, Sensor
from .trajectory import JointReference, Trajectory

PLANT_NODE = 'plant_simulator'
TRAJECTORY_NODE = 'trajectory_generator'
DAFC_NODE = 'dafc_controller'
FAT_NODE = 'fat_controller'
METRICS_NODE = 'metrics'
CONTROLLER_NODES = {'dafc': DAFC_NODE, 'fat': FAT_NODE}
DISTURBANCE_ENTRIES = ('armature', 'command')
ROBOT_MODELS = ('single_link', 'planar_arm')
TIMINGS = ('lockstep', 'realtime')

JOINT_NAMES = Param('joint_names', 'string[]', 'Joint names, in order; their number sets n')
SAMPLE_PERIOD = Param('sample_period', 'double', 'Control and sampling period h', 's', 0.0, 1.0, True)
LYAPUNOV_Q = Param('lyapunov_q', 'double[]', 'Diagonal of Q in the Lyapunov equation A^T P + P A = -Q',
                   '', 0.0, None, True, '2')
ADAPT = Param('adapt', 'bool', 'Adapt the weights (false: the fixed law with the initial weights)')


def _positive(name, description, units):
    return Param(name, 'double[]', description, units, 0.0, None, True, 'n')


def _nonnegative(name, description, units):
    return Param(name, 'double[]', description, units, 0.0, None, False, 'n')


_SINGLE = ('robot.model', 'single_link')
_ARM = ('robot.model', 'planar_arm')

PLANT_PARAMS = (
    JOINT_NAMES, SAMPLE_PERIOD,
    Param('robot.model', 'string', 'Link dynamics model', choices=ROBOT_MODELS),
    Param('robot.link_inertia', 'double[]', 'Link inertia about the joint axis', 'kg*m^2', 0.0, None,
          True, '1', only_for=_SINGLE),
    Param('robot.link_mgl', 'double[]', 'Gravity torque amplitude m*g*l (g = mgl*sin q)', 'N*m',
          None, None, False, '1', only_for=_SINGLE),
    Param('robot.lengths', 'double[]', 'Link lengths', 'm', 0.0, None, True, 'n', only_for=_ARM),
    Param('robot.masses', 'double[]', 'Link masses', 'kg', 0.0, None, True, 'n', only_for=_ARM),
    Param('robot.com', 'double[]', 'Distance of each centre of mass from its joint', 'm', 0.0, None,
          False, 'n', only_for=_ARM),
    Param('robot.com_inertias', 'double[]', 'Link inertias about their centres of mass', 'kg*m^2',
          0.0, None, False, 'n', only_for=_ARM),
    _nonnegative('link_friction', 'Link viscous friction', 'N*m*s/rad'),
    _positive('motor.stiffness', 'Joint coupling stiffness K', 'N*m/rad'),
    _positive('motor.gear_ratio', 'Gear ratio r (joint angle = r * motor angle)', ''),
    _positive('motor.rotor_inertia', 'Rotor inertia J', 'kg*m^2'),
    _nonnegative('motor.rotor_damping', 'Rotor viscous damping B', 'N*m*s/rad'),
    _positive('motor.torque_constant', 'Torque constant Km', 'N*m/A'),
    _positive('motor.back_emf_constant', 'Back-emf constant Kb', 'V*s/rad'),
    _positive('motor.resistance', 'Armature resistance R', 'ohm'),
    _positive('motor.inductance', 'Armature inductance L', 'H'),
    Param('u_max', 'double', 'Actuator voltage limit', 'V', 0.0, None, True),
    Param('integration_substeps', 'integer', 'Integrator steps per sample period', '', 1, 1000),
    Param('initial.positions', 'double[]', 'Initial joint positions (at rest, coupling holding gravity)',
          'rad', None, None, False, 'n'),
    Param('initial.hold_current', 'bool', 'Start with the gravity-holding armature current (else 0 A)'),
    Param('disturbance.kind', 'string', 'External disturbance phi(t)', choices=DISTURBANCE_KINDS),
    Param('disturbance.entry', 'string', 'Where phi enters, with eq. (3)\'s sign at both: the armature '
          'circuit (v - phi drives it, eq. 3), or the command before the limiter (v = sat(u - phi))',
          choices=DISTURBANCE_ENTRIES),
    Param('disturbance.amplitude', 'double[]', 'Disturbance amplitude', 'V', None, None, False, 'n'),
    Param('disturbance.time', 'double[]', 'Disturbance start time', 's', 0.0, None, False, 'n'),
    Param('disturbance.frequency', 'double', 'Frequency of a sine disturbance', 'Hz', 0.0, None),
    Param('sensor.position_resolution', 'double', 'ADC position resolution (0: ideal)', 'rad', 0.0),
    Param('sensor.position_noise', 'double', 'Standard deviation of position noise (0: none)', 'rad', 0.0),
    Param('sensor.velocity', 'string', 'Velocity source', choices=VELOCITY_MODES),
    Param('sensor.velocity_cutoff', 'double', 'Cut-off of the velocity low-pass filter', 'Hz', 0.0,
          None, True),
    Param('sensor.seed', 'integer', 'Seed of the position noise', '', 0),
    # used by the plant simulator node only (the batch simulator ignores them)
    Param('timing', 'string', 'lockstep: a step waits for its commands and /clock is published; '
          'realtime: wall-clock steps every sample_period', choices=TIMINGS),
    Param('duration', 'double', 'Simulated time after which the node stops stepping (0: never)', 's', 0.0),
    Param('autostart', 'bool', 'Start at once (false: wait for a message on /fjedr/start)'),
    Param('command_timeout', 'double', 'Real-time mode: zero volts when no valid command came for this '
          'long (0: never)', 's', 0.0),
    Param('command_limit', 'double', 'Commands beyond this magnitude are rejected, not saturated', 'V', 0.0,
          None, True),
)

TRAJECTORY_PARAMS = (
    JOINT_NAMES,
    Param('publish_period', 'double', 'Real-time mode: period of the reference (with use_sim_time the '
          'reference follows /clock)', 's', 0.0, 1.0, True),
)
# per joint, under '<joint name>.'
JOINT_REFERENCE_PARAMS = (
    Param('offset', 'double', 'Constant part of q_d', 'rad'),
    Param('sine_amplitudes', 'double[]', 'Amplitudes of the sines of q_d', 'rad'),
    Param('sine_periods', 'double[]', 'Periods of the sines of q_d', 's', 0.0, None, True),
    Param('sine_phases', 'double[]', 'Phases of the sines of q_d', 'rad'),
    Param('step_size', 'double', 'Size of a step in q_d', 'rad'),
    Param('step_time', 'double', 'Time of the step in q_d', 's', 0.0),
)

FAT_PARAMS = (
    JOINT_NAMES, LYAPUNOV_Q, ADAPT,
    _positive('gamma_p', 'Proportional gain Gamma_p, eq. (36)', '1/s^2'),
    _positive('gamma_d', 'Derivative gain Gamma_d, eq. (36)', '1/s'),
    _nonnegative('fourier_period', 'Period of the Fourier basis (0: the reference\'s longest period)', 's'),
    Param('harmonics', 'integer', 'Harmonics in the Fourier basis (2: the paper\'s five terms)', '', 0, 50),
    _positive('adaptation_gain', 'Q_phi = adaptation_gain * I, eq. (43)', ''),
    _nonnegative('sigma', 'Sigma-modification sigma_phi, eq. (43)', ''),
    Param('initial_weight', 'double[]', 'Initial constant Fourier weight', 'V', None, None, False, 'n'),
)

DAFC_PARAMS = (
    JOINT_NAMES, LYAPUNOV_Q, ADAPT,
    _positive('k1', 'Integral weight k1 in x1 = e + k1*int(e), x2 = e_dot + k1*e, eqs. (16)-(17)', '1/s'),
    _positive('kp', 'kp of A, eq. (21)', '1/s^2'),
    _positive('kd', 'kd of A, eq. (21)', '1/s'),
    _positive('alpha', 'Adaptation rate alpha, eq. (29)', ''),
    _nonnegative('leakage', 'Leakage (sigma-modification) of the fuzzy weights', '1/s'),
    Param('fuzzy_inputs', 'string', 'Fuzzy inputs: (x1, x2) as eq. (14) or (q, q_dot) as Section 5',
          choices=FUZZY_INPUTS),
    Param('membership_width', 'double', 'Gaussian membership width sigma', '', 0.0, None, True),
    Param('centres_1', 'double[]', 'Centres of the three memberships of the first input, per joint',
          '', None, None, False, '3n'),
    Param('centres_2', 'double[]', 'Centres of the three memberships of the second input, per joint',
          '', None, None, False, '3n'),
    Param('initial_weight', 'double[]', 'Initial value of every fuzzy weight', 'V', None, None, False, 'n'),
)

# -- the physical rig (fjedr_ros.rig): the bridge node, and the emulator that stands in for a board
BRIDGE_NODE = 'hardware_bridge'
EMULATOR_SECTION = 'rig_emulator'     # not a ROS node: fjedr-rig-emulator reads it from the same files
_BY_NAME = {p.name: p for p in PLANT_PARAMS}
_DIRECTION = 'must be +1.0 or -1.0'


def _direction(name, description):
    return Param(name, 'double[]', f'{description} (+1.0 or -1.0)', '', -1.0, 1.0, False, 'n')


BRIDGE_PARAMS = (
    JOINT_NAMES, SAMPLE_PERIOD, _BY_NAME['u_max'], _BY_NAME['duration'], _BY_NAME['autostart'],
    _BY_NAME['command_timeout'], _BY_NAME['command_limit'], _BY_NAME['sensor.velocity_cutoff'],
    _BY_NAME['disturbance.kind'], _BY_NAME['disturbance.amplitude'], _BY_NAME['disturbance.time'],
    _BY_NAME['disturbance.frequency'],
    Param('port', 'string', 'Serial device of the motor-controller board (e.g. /dev/ttyUSB0)'),
    Param('baud', 'integer', 'Serial baud rate', 'bit/s', 1200, 4000000),
    Param('reply_timeout', 'double', 'Longest wait for a sample reply; a later one counts as missed', 's',
          0.0, 1.0, True),
    Param('device_watchdog', 'double', 'The board zeroes the duty when no valid duty frame came for this long',
          's', 0.001, 65.0),
    Param('reconnect_period', 'double', 'Time between attempts to reopen a lost port', 's', 0.0, None, True),
    Param('calibration.joint_gain', 'double[]', 'Joint potentiometer gain', 'rad/count', 0.0, None, True, 'n'),
    Param('calibration.joint_zero', 'double[]', 'Joint potentiometer counts at q = 0', 'count', None, None, False, 'n'),
    _direction('calibration.joint_direction', 'Sign of q per count'),
    Param('calibration.motor_gain', 'double[]', 'Motor potentiometer gain in rotor angle (pot gain / r)',
          'rad/count', 0.0, None, True, 'n'),
    Param('calibration.motor_zero', 'double[]', 'Motor potentiometer counts at theta_m = 0', 'count', None, None,
          False, 'n'),
    _direction('calibration.motor_direction', 'Sign of theta_m per count'),
    Param('calibration.amplifier_volts', 'double', 'Armature voltage at full PWM duty', 'V', 0.0, None, True),
    _direction('calibration.voltage_direction', 'Sign of duty that drives q positive'),
)

EMULATOR_PARAMS = (
    JOINT_NAMES,
    Param('adc_bits', 'integer', 'ADC resolution', 'bit', 8, 16),
    Param('adc_noise', 'double', 'Standard deviation of the ADC noise', 'count', 0.0),
    Param('joint_pot.rad_per_count', 'double[]', 'Joint potentiometer: link radians per count', 'rad/count',
          0.0, None, True, 'n'),
    Param('joint_pot.zero_count', 'double[]', 'Joint potentiometer counts at q = 0', 'count', 0.0, None, False, 'n'),
    _direction('joint_pot.direction', 'Sign of counts per radian of q'),
    Param('motor_pot.rad_per_count', 'double[]', 'Motor potentiometer (gearbox output): radians per count',
          'rad/count', 0.0, None, True, 'n'),
    Param('motor_pot.zero_count', 'double[]', 'Motor potentiometer counts at theta_m = 0', 'count', 0.0, None,
          False, 'n'),
    _direction('motor_pot.direction', 'Sign of counts per radian of r theta_m'),
    Param('amplifier_volts', 'double', 'Armature voltage at full PWM duty', 'V', 0.0, None, True),
    _direction('voltage_direction', 'Sign of duty that drives q positive'),
    Param('duty_full_scale', 'integer', 'Duty value of 100 %', '', 1, 32767),
    Param('step', 'double', 'Integration step of the emulated plant (events are resolved to it)', 's',
          0.0, 0.01, True),
    Param('seed', 'integer', 'Seed of the ADC noise', '', 0),
)

RECORDER_NODE = 'recorder'
STORAGE_FORMATS = ('mcap', 'sqlite3')
RECORDER_PARAMS = (
    JOINT_NAMES,
    Param('output', 'string', 'Folder of the rosbag2 bag to write (must not exist)'),
    Param('storage', 'string', 'Bag storage', choices=STORAGE_FORMATS),
    Param('topics', 'string[]', 'Topics to record: names or shell patterns (/fjedr/*)'),
)

METRICS_PARAMS = (
    JOINT_NAMES,
    Param('joint_state_topic', 'string', 'Joint states the error is measured on (the simulator\'s ground '
          'truth, or /fjedr/joint_states on a rig)'),
    Param('window_start', 'double', 'Start of the index window', 's', 0.0),
    Param('window_end', 'double', 'End of the index window', 's', 0.0),
)


def joint_count(node, values, sources):
    names = values.get('joint_names')
    if names is None:
        raise ParameterError(f'{node}.joint_names', 'is missing', ', '.join(sorted(set(sources.values()))))
    names = validate_section(node, (JOINT_NAMES,), {'joint_names': names}, sources, 0)['joint_names']
    if not names or len(set(names)) != len(names):
        raise ParameterError(f'{node}.joint_names', 'must hold at least one name, each once',
                             sources.get('joint_names'))
    return len(names)


def node_specs(node, values):
    """The parameter specs of a node; the trajectory's depend on its joint names."""
    if node == TRAJECTORY_NODE:
        per_joint = {f'{j}.{p.name}': p for j in values.get('joint_names') or () for p in JOINT_REFERENCE_PARAMS}
        return TRAJECTORY_PARAMS + tuple(
            Param(k, p.kind, p.description, p.units, p.low, p.high, p.low_open) for k, p in per_joint.items())
    return {PLANT_NODE: PLANT_PARAMS, DAFC_NODE: DAFC_PARAMS, FAT_NODE: FAT_PARAMS,
            METRICS_NODE: METRICS_PARAMS, RECORDER_NODE: RECORDER_PARAMS, BRIDGE_NODE: BRIDGE_PARAMS,
            EMULATOR_SECTION: EMULATOR_PARAMS}[node]


def validate_node(node, values, sources):
    """Validate a node's parameters; returns (n, {name: value})."""
    if node == RECORDER_NODE:    # joint-agnostic
        return 0, validate_section(node, RECORDER_PARAMS, values, sources, 0)
    n = joint_count(node, values, sources)
    checked = validate_section(node, node_specs(node, values), values, sources, n)
    if node == PLANT_NODE and checked['robot.model'] == 'single_link' and n != 1:
        raise ParameterError(f'{node}.robot.model', f"is 'single_link' but joint_names has {n} joints",
                             sources.get('robot.model'))
    if node == METRICS_NODE and checked['window_end'] <= checked['window_start']:
        raise ParameterError(f'{node}.window_end', 'must be later than window_start',
                             sources.get('window_end'))
    for spec in node_specs(node, values):
        if spec.name in checked and spec.description.endswith('(+1.0 or -1.0)'):
            for i, value in enumerate(checked[spec.name]):
                if value not in (1.0, -1.0):
                    raise ParameterError(f'{node}.{spec.name}[{i}]', f'{_DIRECTION}, not {value:g}',
                                         sources.get(spec.name))
    if node == BRIDGE_NODE:
        if checked['u_max'] > checked['calibration.amplifier_volts']:
            raise ParameterError(f'{node}.u_max', f'is {checked["u_max"]:g} V, more than the amplifier gives at '
                                 f'full duty (calibration.amplifier_volts = '
                                 f'{checked["calibration.amplifier_volts"]:g} V)', sources.get('u_max'))
    return n, checked


# -- builders --------------------------------------------------------------------------------
def _arr(values, name):
    return np.asarray(values[name], dtype=float)


def build_robot(p):
    if p['robot.model'] == 'single_link':
        return SingleLink(p['robot.link_inertia'][0], p['robot.link_mgl'][0])
    return PlanarArm(_arr(p, 'robot.lengths'), _arr(p, 'robot.masses'), _arr(p, 'robot.com'),
                     _arr(p, 'robot.com_inertias'))


def build_disturbance(p, entry=None):
    """phi(t) of a node's disturbance.* parameters; NO_DISTURBANCE unless it enters at `entry`
    (None: the node has no choice of entry, as the bridge, which adds it to the command)."""
    if p['disturbance.kind'] == 'none' or (entry is not None and p['disturbance.entry'] != entry):
        return NO_DISTURBANCE
    return Disturbance(p['disturbance.kind'], _arr(p, 'disturbance.amplitude'),
                       _arr(p, 'disturbance.time'), p['disturbance.frequency'])


def build_plant(p):
    motors = MotorParameters(*(_arr(p, f'motor.{k}') for k in (
        'stiffness', 'gear_ratio', 'rotor_inertia', 'rotor_damping', 'torque_constant',
        'back_emf_constant', 'resistance', 'inductance')))
    return FJEDRPlant(build_robot(p), motors, _arr(p, 'link_friction'), p['u_max'],
                      armature_disturbance=build_disturbance(p, 'armature'),
                      command_disturbance=build_disturbance(p, 'command'),
                      substeps=p['integration_substeps'])


def build_sensor(p):
    return Sensor(len(p['joint_names']), p['sensor.position_resolution'], p['sensor.position_noise'],
                  p['sensor.velocity'], p['sensor.velocity_cutoff'], p['sensor.seed'])


def build_trajectory(p):
    joints = []
    for name in p['joint_names']:
        g = {r.name: p[f'{name}.{r.name}'] for r in JOINT_REFERENCE_PARAMS}
        try:
            joints.append(JointReference(g['offset'], tuple(g['sine_amplitudes']), tuple(g['sine_periods']),
                                         tuple(g['sine_phases']), g['step_size'], g['step_time']))
        except ValueError as exc:
            raise ParameterError(f'{TRAJECTORY_NODE}.{name}', str(exc)) from None
    return Trajectory(joints)


def fourier_periods(p, trajectory):
    """fourier_period per joint, a 0 replaced by the reference's longest sine period."""
    periods = _arr(p, 'fourier_period').copy()
    if trajectory is None:
        if np.any(periods == 0.0):
            raise ParameterError(f'{FAT_NODE}.fourier_period', 'is 0 (take it from the trajectory), but this '
                                 'node does not see the trajectory: set the period in seconds')
        return periods
    for i, joint in enumerate(trajectory.joints):
        if periods[i] == 0.0:
            if joint.fundamental_period == 0.0:
                raise ParameterError(f'{FAT_NODE}.fourier_period',
                                     f'is 0 for joint {i} but its reference has no sine to take it from')
            periods[i] = joint.fundamental_period
    return periods


def build_controller(kind, p, trajectory):
    n = len(p['joint_names'])
    if kind == 'fat':
        return FATController(n, _arr(p, 'gamma_p'), _arr(p, 'gamma_d'), fourier_periods(p, trajectory),
                             p['harmonics'], _arr(p, 'adaptation_gain'), _arr(p, 'sigma'),
                             p['lyapunov_q'], p['adapt'], _arr(p, 'initial_weight'))
    return DAFCController(n, _arr(p, 'k1'), _arr(p, 'kp'), _arr(p, 'kd'), _arr(p, 'alpha'),
                          _arr(p, 'centres_1'), _arr(p, 'centres_2'), p['membership_width'],
                          p['fuzzy_inputs'], p['lyapunov_q'], _arr(p, 'leakage'), p['adapt'],
                          _arr(p, 'initial_weight'))


@dataclass
class ExperimentConfig:
    """Validated parameters of every node of one experiment, and the files they were read from."""

    nodes: dict                               # node name -> {parameter: value}
    raw: Optional[ParameterSet] = None        # the values as read, before validation
    paths: Tuple[str, ...] = ()

    @classmethod
    def from_files(cls, paths, overrides=None) -> 'ExperimentConfig':
        """Load and validate; `overrides` {node: {name: value}} win over every file."""
        config = cls.from_parameter_set(load_parameter_files(paths), tuple(map(str, paths)))
        return config.with_overrides(overrides) if overrides else config

    def with_overrides(self, overrides, source='command line') -> 'ExperimentConfig':
        """The same files with `overrides` {node: {name: value}} on top, validated again; no file
        is read again. `source` is what an error names as the values' origin."""
        params = copy.deepcopy(self.raw) if self.raw is not None else ParameterSet()
        for node, values in overrides.items():
            params.values.setdefault(node, {}).update(values)
            params.sources.setdefault(node, {}).update({k: str(source) for k in values})
        return self.from_parameter_set(params, self.paths)

    @classmethod
    def from_parameter_set(cls, params: ParameterSet, paths: Tuple[str, ...]) -> 'ExperimentConfig':
        nodes = {}
        for node in (PLANT_NODE, TRAJECTORY_NODE, DAFC_NODE, FAT_NODE, METRICS_NODE):
            values, sources = params.section(node)
            if not values:
                raise ParameterError(node, 'has no section in the parameter files', ', '.join(map(str, paths)))
            _, nodes[node] = validate_node(node, values, sources)
        for node in (BRIDGE_NODE, EMULATOR_SECTION):    # present only where a rig is used
            values, sources = params.section(node)
            if node in params.values:
                _, nodes[node] = validate_node(node, values, sources)
        unknown = set(params.values) - set(nodes) - {RECORDER_NODE}   # the recorder's are its own
        if unknown:
            name = sorted(unknown)[0]
            raise ParameterError(name, 'is not a node of fjedr_ros (unknown section)',
                                 next(iter(params.sources[name].values()), None))
        names = nodes[PLANT_NODE]['joint_names']
        for node, values in nodes.items():
            if values['joint_names'] != names:
                raise ParameterError(f'{node}.joint_names', f'{values["joint_names"]} differs from '
                                     f'{PLANT_NODE}.joint_names {names}')
        return cls(nodes, params, paths)

    @property
    def n(self) -> int:
        return len(self.nodes[PLANT_NODE]['joint_names'])
