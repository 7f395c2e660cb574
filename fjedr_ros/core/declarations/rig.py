"""The physical rig's parameters (fjedr_ros.rig): hardware_bridge, and the emulator that
stands in for a board."""

from dataclasses import replace

from ..parameters import Param, Validation
from ..shared_params import (
    COUNT_CEILING,
    JOINT_NAMES,
    SAMPLE_PERIOD,
    VOLTAGE_CEILING,
)
from .plant import PLANT_PARAMS

__all__ = [
    'BRIDGE_NODE',
    'EMULATOR_SECTION',
    'BRIDGE_PARAMS',
    'EMULATOR_PARAMS',
    'FIRMWARE_SECTION',
    'FIRMWARE_PARAMS',
]

# -- the physical rig (fjedr_ros.rig): the bridge node, and the emulator that stands in for a board
BRIDGE_NODE = 'hardware_bridge'
EMULATOR_SECTION = (
    'rig_emulator'  # not a ROS node: fjedr-rig-emulator reads it from the same files
)
FIRMWARE_SECTION = (
    'rig_firmware'  # not a ROS node: fjedr-rig-firmware reads it (the board's analog side)
)
_BY_NAME = {p.name: p for p in PLANT_PARAMS}


def _direction(name: str, description: str) -> Param:
    return Param(
        name,
        'double[]',
        f'{description} (+1.0 or -1.0)',
        validation=Validation(sign=True, length='n'),
    )


def _amplifier(direction: str) -> tuple:
    """The H-bridge: its supply (the armature voltage at full duty) and the sign of its drive."""
    return (
        Param(
            'amplifier_volts',
            'double',
            "The H-bridge's supply: armature voltage at full PWM duty",
            units='V',
            validation=Validation(gt=0.0, le=VOLTAGE_CEILING),
        ),
        _direction('voltage_direction', direction),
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
    _BY_NAME['start_readers'],
    _BY_NAME['start_after'],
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
    *_amplifier('Sign of duty that drives q positive'),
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


def _pot(which: str, angle: str) -> tuple:
    return (
        Param(
            f'{which}_pot.volts_per_rad',
            'double[]',
            f'{which.capitalize()} potentiometer wiper: volts per radian of {angle}',
            units='V/rad',
            validation=Validation(gt=0.0, le=100.0, length='n'),
        ),
        Param(
            f'{which}_pot.zero_volts',
            'double[]',
            f'{which.capitalize()} potentiometer wiper at {angle} = 0',
            units='V',
            validation=Validation(ge=0.0, le=5.0, length='n'),
        ),
        _direction(f'{which}_pot.direction', f'Sign of wiper volts per radian of {angle}'),
    )


# the firmware on simavr (fjedr_ros.rig.firmware_rig): what the chip's pins are wired to. The
# board's own figures (ADC bits, duty full scale, the watchdog) are the firmware's, not parameters.
FIRMWARE_PARAMS = (
    JOINT_NAMES,
    Param(
        'reference_volts',
        'double',
        "The ADC's reference (AVcc), the potentiometers' supply",
        units='V',
        validation=Validation(gt=0.0, le=5.0),
    ),
    *_pot('joint', 'q'),
    *_pot('motor', 'r theta_m'),
    Param(
        'analog_noise',
        'double',
        'Standard deviation of the noise on each ADC conversion (wiper and converter)',
        units='V',
        validation=Validation(ge=0.0, le=0.5),
    ),
    *_amplifier('Sign of the armature voltage the forward PWM pin drives'),
    Param(
        'step',
        'double',
        "Step of the chip's time at which the plant and the pins are exchanged",
        units='s',
        validation=Validation(ge=1.0e-4, le=0.01),
    ),
    Param('seed', 'integer', 'Seed of the analog noise', validation=Validation(ge=0)),
)
