"""What the package reads from its messages without rclpy: rclpy's messages and rosbags' decoded
ones have the same fields, so the launcher, the report and the nodes share these."""

from typing import Any, Dict, List, Tuple

from .core.metrics import INDEX_NAMES


def ns_from_time(stamp: Any) -> int:
    """A builtin_interfaces/Time (sec, nanosec) in integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def indexes_from_msg(msg: Any) -> Dict[str, List[float]]:
    """An fjedr_msgs/Indexes as {index name: one value per joint}."""
    return {k: [float(x) for x in getattr(msg, k)] for k in INDEX_NAMES}


def stale_from_msg(msg: Any) -> Tuple[int, float]:
    """An fjedr_msgs/Indexes' stale-command episodes over its run so far: (count, seconds)."""
    return int(msg.stale_command_episodes), float(msg.stale_command_seconds)
