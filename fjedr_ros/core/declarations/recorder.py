"""recorder's parameters."""

from ..parameters import Param, Validation
from ..shared_params import (
    JOINT_NAMES,
)

__all__ = [
    'RECORDER_NODE',
    'STORAGE_FORMATS',
    'RECORDER_PARAMS',
]

RECORDER_NODE = 'recorder'
STORAGE_FORMATS = ('mcap', 'sqlite3')
RECORDER_PARAMS = (
    JOINT_NAMES,
    Param('output', 'string', 'Folder of the rosbag2 bag to write (must not exist)'),
    Param('storage', 'string', 'Bag storage', validation=Validation(one_of=STORAGE_FORMATS)),
    Param('topics', 'string[]', 'Topics to record: names or shell patterns (/fjedr/*)'),
)
