"""The Foxglove WebSocket server of the live view (nodes/live_view.py), without ROS: a channel per
topic, with the topic's `ros2msg` schema, that CDR bytes are forwarded on as they come."""

from typing import Any, Callable, Dict, Optional

from .bags import typestore

__all__ = ['LiveChannels', 'ros2msg_schema']

SERVER_NAME = 'fjedr_ros'


def ros2msg_schema(msgtype: str) -> bytes:
    """The message definition of msgtype with every type it uses, in the concatenated form
    (`MSG: pkg/Type` sections) that foxglove_bridge and rosbag2's MCAP give as `ros2msg`."""
    text, _ = typestore().generate_msgdef(msgtype, ros_version=2)
    return text.encode()


class LiveChannels:
    """A running server and its channels. `serve` starts it (RuntimeError when it cannot listen:
    the port taken, an address not this machine's); `add` opens a topic's channel."""

    def __init__(self, server, foxglove):
        self._server, self._foxglove = server, foxglove
        self._channels: Dict[str, Any] = {}

    @classmethod
    def serve(cls, host: str, port: int) -> 'LiveChannels':
        import foxglove  # only where a live view runs: its server is a compiled extension

        server = foxglove.start_server(
            name=SERVER_NAME, host=host, port=port, supported_encodings=['cdr']
        )
        return cls(server, foxglove)

    @property
    def port(self) -> int:
        return int(self._server.port)

    def add(self, topic: str, msgtype: str) -> Callable[[bytes, Optional[int]], None]:
        """The channel of topic (one per topic); a function forwarding a message's CDR bytes."""
        schema = self._foxglove.Schema(
            name=msgtype.replace('/msg/', '/'), encoding='ros2msg', data=ros2msg_schema(msgtype)
        )
        channel = self._foxglove.Channel(topic, schema=schema, message_encoding='cdr')
        self._channels[topic] = channel

        def forward(data: bytes, log_time: Optional[int] = None) -> None:
            channel.log(bytes(data), log_time=log_time)

        return forward

    def topics(self):
        return sorted(self._channels)

    def close(self) -> None:
        for channel in self._channels.values():
            channel.close()
        self._channels.clear()
        self._server.stop()
