"""The parameters and bounds that several nodes share, and that a controller plug-in declares its
own parameters with (config.py declares the rest of each node's)."""

import re

from .parameters import Param, Validation

__all__ = [
    'JOINT_NAMES',
    'JOINT_NAME',
    'SAMPLE_PERIOD',
    'LYAPUNOV_Q',
    'ADAPT',
    'VOLTAGE_CEILING',
    'COMMAND_CEILING',
    'GAIN_CEILING',
    'RATE_CEILING',
    'ANGLE_CEILING',
    'COUNT_CEILING',
    'ANGLE',
    'positive_per_joint',
    'nonnegative_per_joint',
    'volts_per_joint',
    'LOOP_RELIABILITY',
]

JOINT_NAMES = Param('joint_names', 'string[]', 'Joint names, in order; their number sets n')
JOINT_NAME = re.compile(r'[A-Za-z][A-Za-z0-9_]*')
SAMPLE_PERIOD = Param(
    'sample_period',
    'double',
    'Control and sampling period h',
    units='s',
    validation=Validation(gt=0.0, le=1.0),
)
LYAPUNOV_Q = Param(
    'lyapunov_q',
    'double[]',
    'Diagonal of Q in the Lyapunov equation A^T P + P A = -Q',
    validation=Validation(gt=0.0, le=1.0e12, length='2'),
)
ADAPT = Param('adapt', 'bool', 'Adapt the weights (false: the fixed law with the initial weights)')


# Ceilings. Every physical parameter and gain has an upper bound: a value beyond it is not of a
# robot this package models (or overflows the arithmetic, as 1e308 does), and a file that
# holds one is refused before anything runs. The voltages' ceiling is the extra-low-voltage limit
# for ripple-free DC (120 V, IEC 61140 / IEC 60449 band I): a drive above it needs protections
# this package knows nothing of. docs/parameters.md lists every bound (make docs).
VOLTAGE_CEILING = 120.0  # V: u_max, amplifier_volts
COMMAND_CEILING = 10_000.0  # V: command_limit, the magnitude beyond which a command is a fault
GAIN_CEILING = 1.0e6  # gains and adaptation gains (1/s^2 for the proportional ones)
RATE_CEILING = 1.0e4  # derivative gains, 1/s
ANGLE_CEILING = 1.0e3  # rad: positions and references (about 160 turns)
COUNT_CEILING = 1.0e6  # ADC counts (a 16-bit ADC has 65,536)
ANGLE = Validation(ge=-ANGLE_CEILING, le=ANGLE_CEILING)


def positive_per_joint(name: str, description: str, units: str, *, le: float) -> Param:
    """A double per joint, > 0 and <= le."""
    return Param(
        name,
        'double[]',
        description,
        units=units,
        validation=Validation(gt=0.0, le=le, length='n'),
    )


def nonnegative_per_joint(name: str, description: str, units: str, *, le: float) -> Param:
    """A double per joint, >= 0 and <= le."""
    return Param(
        name,
        'double[]',
        description,
        units=units,
        validation=Validation(ge=0.0, le=le, length='n'),
    )


def volts_per_joint(name: str, description: str) -> Param:
    """A voltage per joint, within the command ceiling (an initial weight, a switching gain)."""
    return Param(
        name,
        'double[]',
        description,
        units='V',
        validation=Validation(ge=-COMMAND_CEILING, le=COMMAND_CEILING, length='n'),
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
