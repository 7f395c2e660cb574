"""live_view's parameters: where it serves the Foxglove WebSocket protocol, and what."""

from ..parameters import Param, Validation
from ..shared_params import JOINT_NAMES

__all__ = ['LIVE_VIEW_NODE', 'LIVE_VIEW_PARAMS', 'LIVE_VIEW_TOPICS']

LIVE_VIEW_NODE = 'live_view'
# the run's own topics: a stranger's topic, or a stranger's type on one of these, is never served
LIVE_VIEW_TOPICS = ['/fjedr/*', '/*_controller/state', '/diagnostics', '/robot_description']
LIVE_VIEW_PARAMS = (
    JOINT_NAMES,
    Param(
        'port',
        'integer',
        'TCP port of the Foxglove WebSocket server (0: any free port, logged)',
        validation=Validation(ge=0, le=65535),
        default=8765,
    ),
    Param(
        'host',
        'string',
        'Address the server binds: 127.0.0.1 (this machine only) unless told otherwise',
        default='127.0.0.1',
    ),
    Param(
        'topics',
        'string[]',
        "Topics to serve (names or shell patterns), each only with the project's own type",
        default=LIVE_VIEW_TOPICS,
    ),
)
