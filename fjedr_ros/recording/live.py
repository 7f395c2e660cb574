"""The Foxglove WebSocket server of the live view (nodes/live_view.py), without ROS: a channel per
topic, with the topic's `ros2msg` schema, that CDR bytes are forwarded on as they come."""

import threading
from typing import Any, Callable, Dict, Optional, Set

from .bags import typestore

__all__ = ['LiveChannels', 'ros2msg_schema']

SERVER_NAME = 'fjedr_ros'
# the arm's link frames, computed from the joint states and the URDF (robot_state_publisher's tf)
FRAMES = '/tf'


def ros2msg_schema(msgtype: str) -> bytes:
    """The message definition of msgtype with every type it uses, in the concatenated form
    (`MSG: pkg/Type` sections) that foxglove_bridge and rosbag2's MCAP give as `ros2msg`."""
    text, _ = typestore().generate_msgdef(msgtype, ros_version=2)
    return text.encode()


class LiveChannels:
    """A server and its channels: `add` opens a topic's channel, `start` listens (RuntimeError
    when it cannot: the port taken, an address not this machine's)."""

    def __init__(self) -> None:
        import foxglove  # only where a live view runs: its server is a compiled extension

        self._server: Any = None
        self._foxglove = foxglove
        self._channels: Dict[str, Any] = {}
        self._latched: Dict[str, bytes] = {}  # topic -> its last message, for each new subscriber
        self._resend: Set[str] = set()  # latched topics a client subscribed to since the last send
        self._lock = threading.Lock()
        import foxglove.channels

        self._frames = foxglove.channels.FrameTransformsChannel(FRAMES)

    def start(self, host: str, port: int) -> None:
        """Listen on host:port (RuntimeError when it cannot). Add the channels first: the server
        advertises them to each client as it connects; a channel made while a client connected was
        once unknown to the server when that client subscribed to it."""
        live = self

        class Listener(self._foxglove.ServerListener):  # type: ignore[name-defined]
            def on_subscribe(self, client: Any, channel: Any) -> None:
                live.on_subscribe(client, channel)

        self._server = self._foxglove.start_server(
            name=SERVER_NAME,
            host=host,
            port=port,
            supported_encodings=['cdr'],
            server_listener=Listener(),
        )

    def on_subscribe(self, client: Any, channel: Any) -> None:
        """A client subscribed (the server's listener calls it, in the server's thread). A latched
        topic's last message is to go out again, by resend_latched(), so that a client that comes
        late has the URDF too (the others get it twice). Not from here: a message logged from
        inside the listener left a client's next subscriptions unknown to the server."""
        if channel.topic in self._latched:
            with self._lock:
                self._resend.add(channel.topic)

    def resend_latched(self) -> None:
        """Send again each latched topic's last message that a new subscriber asked for."""
        with self._lock:
            topics, self._resend = self._resend, set()
        for topic in sorted(topics):
            self._channels[topic].log(self._latched[topic])

    @property
    def port(self) -> int:
        return int(self._server.port)

    def add(
        self, topic: str, msgtype: str, latched: bool = False
    ) -> Callable[[bytes, Optional[int]], None]:
        """The channel of topic (one per topic); a function forwarding a message's CDR bytes. A
        latched topic's last message is kept for whoever subscribes later."""
        schema = self._foxglove.Schema(
            name=msgtype.replace('/msg/', '/'), encoding='ros2msg', data=ros2msg_schema(msgtype)
        )
        channel = self._foxglove.Channel(topic, schema=schema, message_encoding='cdr')
        self._channels[topic] = channel

        def forward(data: bytes, log_time: Optional[int] = None) -> None:
            if latched:
                self._latched[topic] = bytes(data)
            channel.log(bytes(data), log_time=log_time)

        return forward

    def wants_frames(self) -> bool:
        """Whether a client is subscribed to the arm's frames (nothing is computed for nobody)."""
        return self._frames is not None and self._frames.has_sinks()

    def frames(self, poses, stamp_ns: int) -> None:
        """The arm's link frames, each in its root link's (UrdfRobot.link_poses), on FRAMES as
        foxglove.FrameTransforms: what the 3D panel places the URDF's links by."""
        m = self._foxglove.messages
        root = next(iter(poses))
        stamp = m.Timestamp(stamp_ns // 10**9, stamp_ns % 10**9)
        transforms = [
            m.FrameTransform(
                timestamp=stamp,
                parent_frame_id=root,
                child_frame_id=link,
                translation=m.Vector3(x=t[0], y=t[1], z=t[2]),
                rotation=m.Quaternion(x=r[0], y=r[1], z=r[2], w=r[3]),
            )
            for link, (t, r) in poses.items()
            if link != root
        ]
        self._frames.log(m.FrameTransforms(transforms=transforms), log_time=stamp_ns)

    def topics(self):
        return sorted(self._channels)

    def close(self) -> None:
        for channel in [*self._channels.values(), self._frames]:
            channel.close()
        self._channels.clear()
        if self._server is not None:
            self._server.stop()
