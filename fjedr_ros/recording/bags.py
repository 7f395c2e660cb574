"""rosbag2 bags with rosbags: the type store that knows fjedr_msgs, and reading a run back."""

from pathlib import Path
from typing import Any, List, Union

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

_TYPESTORE = None


def msg_folders() -> List[Path]:
    """Where fjedr_msgs' .msg files are: the install's share/fjedr_msgs/msg, or msg_defs/ in a
    checkout."""
    import sys

    checkout = Path(__file__).resolve().parents[2]  # fjedr_ros/recording/ -> the checkout
    return [
        p
        for p in (
            Path(sys.prefix) / 'share' / 'fjedr_msgs' / 'msg',
            checkout / 'msg_defs' / 'msg',
        )
        if p.is_dir()
    ]


def typestore() -> Any:
    """Jazzy's standard types plus fjedr_msgs, registered from their .msg text (the RIHS01 hash
    rosbags computes equals rosidl's)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        store = get_typestore(Stores.ROS2_JAZZY)
        folders = msg_folders()
        if not folders:
            raise FileNotFoundError('cannot find the fjedr_msgs .msg files (share/fjedr_msgs/msg)')
        types = {}
        for path in sorted(folders[0].glob('*.msg')):
            types.update(
                get_types_from_msg(path.read_text(encoding='utf-8'), f'fjedr_msgs/msg/{path.stem}')
            )
        store.register(types)
        _TYPESTORE = store
    return _TYPESTORE


def topic_messages(bag: Union[str, Path], topic: str) -> List[Any]:
    """Every message of one topic of a bag, deserialized, in recorded order (none if the bag has
    no such topic)."""
    from rosbags.highlevel import AnyReader

    with AnyReader([Path(bag)], default_typestore=typestore()) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        return [
            reader.deserialize(raw, c.msgtype)
            for c, _, raw in reader.messages(connections=connections)
        ]


def bag_qos(profile: Any) -> Qos:
    """A publisher's offered QoS (rclpy's QoSProfile, from get_publishers_info_by_topic) as rosbags
    records it in metadata.yaml, so that `ros2 bag play` offers the same: rmw's numeric policy
    values are rosbags' enum values; durations are split into seconds and nanoseconds."""

    def split(duration: Any) -> QosTime:
        ns = int(duration.nanoseconds)
        return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)

    return Qos(
        QosHistory(int(profile.history)),
        int(profile.depth),
        QosReliability(int(profile.reliability)),
        QosDurability(int(profile.durability)),
        split(profile.deadline),
        split(profile.lifespan),
        QosLiveliness(int(profile.liveliness)),
        split(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )
