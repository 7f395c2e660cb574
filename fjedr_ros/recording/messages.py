"""What the package reads from its messages without rclpy: rclpy's messages and rosbags' decoded
ones have the same fields, so the launcher, the report and the nodes share these."""

from typing import Any, Dict, List

from ..core.metrics import INDEX_NAMES, RunHealth


def ns_from_time(stamp: Any) -> int:
    """A builtin_interfaces/Time (sec, nanosec) in integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def indexes_from_msg(msg: Any) -> Dict[str, List[float]]:
    """An fjedr_msgs/Indexes as {index name: one value per joint}."""
    return {k: [float(x) for x in getattr(msg, k)] for k in INDEX_NAMES}


def health_from_msg(msg: Any) -> RunHealth:
    """An fjedr_msgs/Indexes' account of what, beside the controller, acted on its run so far."""
    return RunHealth(
        samples=int(msg.samples),
        stale_episodes=int(msg.stale_command_episodes),
        stale_seconds=float(msg.stale_command_seconds),
        stranger_episodes=int(msg.stranger_episodes),
        stranger_seconds=float(msg.stranger_seconds),
        commands_beyond_limit=int(msg.commands_beyond_limit),
        late_samples=int(msg.late_samples),
        missed_samples=int(getattr(msg, 'missed_samples', 0)),
    )
