"""live_view: the run's topics, live, on the Foxglove WebSocket protocol (foxglove-sdk), for the
Foxglove app or any client of the protocol (docs/live_view.md).

Each of the project's own topics that matches `topics` is forwarded as it comes: its CDR bytes on
a channel with encoding `cdr` and its `ros2msg` schema (the message definition with those it
uses, as foxglove_bridge gives it), so that the client decodes it as any ROS 2 message. A topic
is picked up once a publisher of the project's own type is on it; a stranger's type is never
served. With a URDF robot it also gives the arm's link frames on /tf (foxglove.FrameTransforms,
computed from the joint states as robot_state_publisher would, at most 30 times a second and only
while a client is subscribed), so that a 3D panel draws the arm moving. It never disturbs the
loop: it is its own process, and its readers are best effort (a reliable writer then never waits
on it), except /robot_description's, which is latched. The server binds `host` (127.0.0.1
unless told otherwise) on `port`.
"""

import functools
import sys
import time
from typing import Callable
from fnmatch import fnmatch

from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from ..core.config import LIVE_VIEW_NODE
from ..core.errors import ModelError, ParameterError
from ..core.urdf_robot import UrdfRobot
from ..recording.live import LiveChannels
from ..core.controllers.plugin import registry
from ..recording.topics import JOINT_STATES, ROBOT_DESCRIPTION, own_topics, own_type
from .parameter_bridge import load_parameters, params_files
from .process import run_node
from .qos import DESCRIPTION_QOS, LIVE_QOS
from .recorder import message_class

RESCAN = 0.5  # s between looks at the graph for new topics
RESEND = 0.1  # s: how soon a client that subscribed gets a latched topic's last message
FRAME_RATE = 30.0  # Hz: the arm's frames at most this often (a viewer's, not the loop's, rate)


def _forward_now(forward: Callable[[bytes, int], None], data: bytes) -> None:
    """A reader's callback: the message's bytes to its channel, stamped with the time they came."""
    forward(data, time.time_ns())


class LiveView(Node):
    def __init__(self):
        super().__init__(LIVE_VIEW_NODE)
        p = load_parameters(self, LIVE_VIEW_NODE)
        self.patterns = p['topics']
        self.joints = p.get('joint_names') or []
        self.channels = LiveChannels()
        self.served = set()
        # every topic the project has, its channel made before the server listens (LiveChannels.
        # start says why); a topic of another name is served once a publisher of its type is seen
        controllers = [plugin.node for plugin in registry().plugins.values()]
        for name, msgtype in sorted(own_topics(self.joints, controllers).items()):
            if any(fnmatch(name, pat) for pat in self.patterns):
                self.serve(name, msgtype)
        try:
            self.channels.start(p['host'], p['port'])
        except RuntimeError as exc:  # foxglove-sdk: the port is taken, the address not ours
            self.channels.close()
            raise ParameterError(
                f'{LIVE_VIEW_NODE}.port',
                f'is {p["port"]} on {p["host"]}: the server cannot listen there ({exc}); give '
                'another port (fjedr-experiment --live PORT) or stop what holds it',
                params_files(),
            ) from None
        # the arm's frames (the 3D panel's tf) from the joint states, once the URDF is known
        self.robot = None
        self.frames_every_ns = round(1e9 / FRAME_RATE)
        self.last_frames_ns = 0
        self.create_subscription(String, ROBOT_DESCRIPTION, self.on_description, DESCRIPTION_QOS)
        self.create_subscription(JointState, JOINT_STATES, self.on_joint_state, LIVE_QOS)
        self.create_timer(RESCAN, self.discover)
        self.create_timer(RESEND, self.channels.resend_latched)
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
            self.serve(name, msgtype)

    def serve(self, name, msgtype):
        """A channel for the topic, and the reader that forwards its messages' bytes to it."""
        latched = name == ROBOT_DESCRIPTION
        forward = self.channels.add(name, msgtype, latched)
        qos = DESCRIPTION_QOS if latched else LIVE_QOS
        self.create_subscription(
            message_class(msgtype),
            name,
            functools.partial(_forward_now, forward),
            qos,
            raw=True,
        )
        self.served.add(name)

    def on_description(self, msg):
        try:
            self.robot = UrdfRobot(msg.data, self.joints, source=ROBOT_DESCRIPTION)
        except ModelError as exc:
            self.get_logger().warn(f'no frames of the arm: {exc}')

    def on_joint_state(self, msg):
        now = time.monotonic_ns()
        if self.robot is None or not self.channels.wants_frames():
            return
        if now - self.last_frames_ns < self.frames_every_ns:
            return
        if len(msg.position) != len(self.joints):
            return
        self.last_frames_ns = now
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        self.channels.frames(self.robot.link_poses(list(msg.position)), stamp)

    def on_shutdown(self):
        self.channels.close()


def main(args=None):
    return run_node(LiveView, LIVE_VIEW_NODE, args)


if __name__ == '__main__':
    sys.exit(main())
