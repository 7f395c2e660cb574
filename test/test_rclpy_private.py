"""The private rclpy that fjedr_ros/nodes/rclpy_private.py reaches into, on the pinned rclpy: an
upgrade that moves any of it fails here, by name, not in a node at run time."""

import time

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


def test_a_subscriptions_matched_writers_are_counted_also_after_one_left():
    """The count a command callback reads as it takes a command: a writer that matched and left
    before anyone looked is still in the total."""
    from std_msgs.msg import Float64

    from fjedr_ros.nodes.rclpy_private import MatchedWriters

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        reader = rclpy.create_node('matched_reader', context=context)
        writer = rclpy.create_node('matched_writer', context=context)
        sub = reader.create_subscription(Float64, '/fjedr_test/matched', lambda m: None, 10)
        matched = MatchedWriters(sub)
        assert matched.read() == (0, 0)
        pub = writer.create_publisher(Float64, '/fjedr_test/matched', 10)
        deadline = time.monotonic() + 10.0
        while sub.get_publisher_count() < 1:
            assert time.monotonic() < deadline, 'the writer never matched'
            time.sleep(0.01)
        writer.destroy_publisher(pub)
        while sub.get_publisher_count() > 0:
            assert time.monotonic() < deadline, 'the writer never left'
            time.sleep(0.01)
        assert matched.read() == (1, 0)
        assert matched.read() == (1, 0)  # reading does not reset it
        reader.destroy_node()
        writer.destroy_node()
    finally:
        rclpy.shutdown(context=context)


@pytest.mark.parametrize('kind', ['events', 'single'])
def test_a_callback_with_message_info_gets_the_message_and_its_info_under_either_executor(kind):
    from std_msgs.msg import Float64

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor

    from fjedr_ros.nodes.rclpy_private import with_message_info

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node('info_reader', context=context)
        got = []
        node.create_subscription(
            Float64, '/fjedr_test/info', with_message_info(lambda m, i: got.append((m, i))), 10
        )
        pub = node.create_publisher(Float64, '/fjedr_test/info', 10)
        kinds = {'events': EventsExecutor, 'single': SingleThreadedExecutor}
        executor = kinds[kind](context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 10.0
        while not got:
            assert time.monotonic() < deadline, 'no message in 10 s'
            pub.publish(Float64(data=2.5))
            executor.spin_once(timeout_sec=0.05)
        message, info = got[0]
        assert message.data == 2.5
        assert info['received_timestamp'] >= info['source_timestamp'] > 0
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
