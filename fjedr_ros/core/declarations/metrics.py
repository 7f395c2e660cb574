"""metrics' parameters: the index window of eqs. (61)-(62)."""

from ..parameters import Param, Validation
from ..shared_params import (
    JOINT_NAMES,
)

__all__ = [
    'METRICS_NODE',
    'METRICS_PARAMS',
]

METRICS_NODE = 'metrics'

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
