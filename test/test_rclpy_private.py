"""The private rclpy that fjedr_ros/nodes/rclpy_private.py reaches into, on the pinned rclpy: an
upgrade that moves any of it fails here, by name, not in a node at run time."""

import graph  # noqa: F401  (this run's ROS domain)
import pytest
import rclpy
from rclpy.parameter import Parameter

from fjedr_ros.nodes.rclpy_private import RCLError, parameter_overrides


def test_a_nodes_overrides_are_read_before_they_are_declared():
    context = rclpy.Context()
    rclpy.init(args=['--ros-args', '-p', 'probe:from_args:=2.5'], context=context)
    try:
        node = rclpy.create_node(
            'probe',
            context=context,
            parameter_overrides=[Parameter('given', value=[1.0, 2.0])],
            automatically_declare_parameters_from_overrides=False,
        )
        overrides = parameter_overrides(node)
        assert overrides['from_args'].value == 2.5
        assert list(overrides['given'].value) == [1.0, 2.0]
        assert not node.has_parameter('from_args')  # read, not declared
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_rcl_refusing_its_arguments_raises_the_error_the_nodes_catch():
    context = rclpy.Context()
    with pytest.raises(RCLError):
        rclpy.init(args=['--ros-args', '-p', 'no value'], context=context)
