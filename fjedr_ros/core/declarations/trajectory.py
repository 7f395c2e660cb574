"""trajectory_generator's parameters, and each joint's reference q_d (eq. (60))."""

from ..parameters import Param, Validation
from ..shared_params import (
    JOINT_NAMES,
    LOOP_RELIABILITY,
    ANGLE as _ANGLE,
)

__all__ = [
    'TRAJECTORY_NODE',
    'TRAJECTORY_PARAMS',
    'JOINT_REFERENCE_PARAMS',
]

TRAJECTORY_NODE = 'trajectory_generator'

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
