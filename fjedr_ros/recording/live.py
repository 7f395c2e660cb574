"""The Foxglove WebSocket server of the live view (nodes/live_view.py), without ROS: a channel per
topic, with the topic's `ros2msg` schema, that CDR bytes are forwarded on as they come."""

from typing import Any, Callable, Dict, Optional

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
    """A running server and its channels. `serve` starts it (RuntimeError when it cannot listen:
    the port taken, an address not this machine's); `add` opens a topic's channel."""

    def __init__(self, foxglove):
        self._server: Any = None
        self._foxglove = foxglove
        self._channels: Dict[str, Any] = {}
        self._latched: Dict[str, bytes] = {}  # topic -> its last message, for each new subscriber
        import foxglove.channels

        self._frames = foxglove.channels.FrameTransformsChannel(FRAMES)

    @classmethod
    def serve(cls, host: str, port: int) -> 'LiveChannels':
        import foxglove  # only where a live view runs: its server is a compiled extension

        live = cls(foxglove)

        class Listener(foxglove.ServerListener):
            def on_subscribe(self, client: Any, channel: Any) -> None:
                live.on_subscribe(client, channel)

        live._server = foxglove.start_server(
            name=SERVER_NAME,
            host=host,
            port=port,
            supported_encodings=['cdr'],
            server_listener=Listener(),
        )
        return live

    def on_subscribe(self, client: Any, channel: Any) -> None:
        """A client subscribed (the server's listener calls it). A latched topic's last message
        goes out again, so that a client that comes late has the URDF too (the others get it
        twice)."""
        data = self._latched.get(channel.topic)
        if data is not None:
            self._channels[channel.topic].log(data)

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
        self._server.stop()
