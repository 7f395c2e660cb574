"""The one place that reaches into rclpy's private parts, for what its public API lacks; the
pinned rclpy (Jazzy 7.1.6) is checked by test/test_rclpy_private.py, which fails when an upgrade
changes any of it.

- RCLError: what rcl raises for arguments it refuses (rclpy exports it only from its pybind11
  module).
- A node's parameter overrides (from --params-file and -p) before they are declared: rclpy keeps
  them in Node._parameter_overrides and offers no public reader.
"""

from typing import Any, Dict

from rclpy._rclpy_pybind11 import RCLError  # noqa: F401  (this module's export)

__all__ = ['RCLError', 'parameter_overrides']


def parameter_overrides(node: Any) -> Dict[str, Any]:
    """{name: rclpy Parameter} of the overrides rclpy holds for `node`, declared or not."""
    return dict(node._parameter_overrides)
