"""live_view: the run's topics, live, on the Foxglove WebSocket protocol (foxglove-sdk), for the
Foxglove app or any client of the protocol (docs/live_view.md).

Each of the project's own topics that matches `topics` is forwarded as it comes: its CDR bytes on
a channel with encoding `cdr` and its `ros2msg` schema (the message definition with those it
uses, as foxglove_bridge gives it), so that the client decodes it as any ROS 2 message. A topic
is picked up once a publisher of the project's own type is on it; a stranger's type is never
served. It never disturbs the loop: it is its own process, and its readers are best effort (a
reliable writer then never waits on it), except /robot_description's, which is latched. The
server binds `host` (127.0.0.1 unless told otherwise) on `port`.
"""

import sys
import time
from fnmatch import fnmatch

from rclpy.node import Node

from ..core.config import LIVE_VIEW_NODE
from ..core.errors import ParameterError
from ..recording.live import LiveChannels
from ..recording.topics import ROBOT_DESCRIPTION, own_type
from .parameter_bridge import load_parameters, params_files
from .process import run_node
from .qos import DESCRIPTION_QOS, LIVE_QOS
from .recorder import message_class

RESCAN = 0.5  # s between looks at the graph for new topics


class LiveView(Node):
    def __init__(self):
        super().__init__(LIVE_VIEW_NODE)
        p = load_parameters(self, LIVE_VIEW_NODE)
        self.patterns = p['topics']
        self.joints = p.get('joint_names') or []
        try:
            self.channels = LiveChannels.serve(p['host'], p['port'])
        except RuntimeError as exc:  # foxglove-sdk: the port is taken, the address not ours
            raise ParameterError(
                f'{LIVE_VIEW_NODE}.port',
                f'is {p["port"]} on {p["host"]}: the server cannot listen there ({exc}); give '
                'another port (fjedr-experiment --live PORT) or stop what holds it',
                params_files(),
            ) from None
        self.served = set()
        self.create_timer(RESCAN, self.discover)
        self.discover()
        self.get_logger().info(
            f'live view on ws://{p["host"]}:{self.channels.port} (Foxglove: open connection, '
            f'Foxglove WebSocket); serving {self.patterns}'
        )

    def discover(self):
        for name, types in self.get_topic_names_and_types():
            if name in self.served or not any(fnmatch(name, pat) for pat in self.patterns):
                continue
            msgtype = own_type(name, self.joints)
            if msgtype is None or msgtype not in types:
                continue  # not the project's topic, or no publisher of its own type yet
            if not any(i.topic_type == msgtype for i in self.get_publishers_info_by_topic(name)):
                continue
            forward = self.channels.add(name, msgtype)
            qos = DESCRIPTION_QOS if name == ROBOT_DESCRIPTION else LIVE_QOS
            self.create_subscription(
                message_class(msgtype),
                name,
                lambda data, forward=forward: forward(data, time.time_ns()),
                qos,
                raw=True,
            )
            self.served.add(name)

    def on_shutdown(self):
        self.channels.close()


def main(args=None):
    return run_node(LiveView, LIVE_VIEW_NODE, args)


if __name__ == '__main__':
    sys.exit(main())
