"""The one place that reaches into rclpy's private parts, for what its public API lacks; the
pinned rclpy (Jazzy 7.1.6) is checked by test/test_rclpy_private.py, which fails when an upgrade
changes any of it.

- RCLError: what rcl raises for arguments it refuses (rclpy exports it only from its pybind11
  module).
- A node's parameter overrides (from --params-file and -p) before they are declared: rclpy keeps
  them in Node._parameter_overrides and offers no public reader.
- A subscription's matched-writer counts, read synchronously (MatchedWriters): rclpy exposes them
  only through an event callback.
- A subscription callback that takes the MessageInfo under either executor (with_message_info):
  Jazzy's EventsExecutor passes such a callback the (message, info) tuple as one argument, where
  rclpy's Python executors pass two.
"""

import inspect
from typing import Any, Callable, Dict, Tuple

from rclpy import _rclpy_pybind11 as _rclpy
from rclpy._rclpy_pybind11 import RCLError  # noqa: F401  (this module's export)
from rclpy.event_handler import QoSSubscriptionEventType

__all__ = ['RCLError', 'MatchedWriters', 'parameter_overrides', 'with_message_info']


def parameter_overrides(node: Any) -> Dict[str, Any]:
    """{name: rclpy Parameter} of the overrides rclpy holds for `node`, declared or not."""
    return dict(node._parameter_overrides)


class MatchedWriters:
    """A subscription's matched writers as DDS counts them, read when asked: (ever matched, matched
    now). rclpy offers this status only as an event callback, which its executor runs after the
    subscription's own callbacks of the same wait; a command callback needs it as it takes the
    command, so this holds its own handle on the event (rcl's RCL_SUBSCRIPTION_MATCHED)."""

    def __init__(self, subscription: Any) -> None:
        with subscription.handle:
            self._event = _rclpy.EventHandle(
                subscription.handle, QoSSubscriptionEventType.RCL_SUBSCRIPTION_MATCHED
            )

    def read(self) -> Tuple[int, int]:
        with self._event:
            status = self._event.take_event()
        return int(status.total_count), int(status.current_count)


_TWO_ARGUMENTS = inspect.Signature(
    [inspect.Parameter(n, inspect.Parameter.POSITIONAL_ONLY) for n in ('message', 'info')]
)


def with_message_info(callback: Callable[[Any, Dict[str, Any]], None]) -> Callable[..., None]:
    """`callback(message, info)` as a subscription callback that rclpy gives the MessageInfo to
    (it reads the signature: two arguments) and that either executor can call."""

    def adapter(*args: Any) -> None:
        message, info = args[0] if len(args) == 1 else args
        callback(message, info)

    adapter.__signature__ = _TWO_ARGUMENTS  # type: ignore[attr-defined]
    return adapter
