"""trajectory_generator: q_d, q_d_dot, q_d_ddot per joint on /fjedr/reference
(fjedr_msgs/Reference).

With use_sim_time it publishes the reference for every /clock message (one per sample), and one
sample ahead: on /clock t_k it also publishes the reference for t_k + h, h the shortest interval
between two clocks of the run (core/stamps.SamplePeriod: a missed sample or a stalled rig leaves
a longer one), so that a controller has the reference of a sample before the sample's state
comes, and the trajectory is off the critical path from a state to its command (in lock-step and
in real time alike). A
reference is published once per stamp, unless the same clock comes again (a lock-step plant
re-announcing a sample nobody answered). Without use_sim_time: on a wall-clock timer every
publish_period.
"""

from collections import deque
from typing import Deque
import sys

from fjedr_msgs.msg import Reference
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from ..core.config import TRAJECTORY_NODE
from ..core.shared_params import SAMPLE_PERIOD
from ..core.builders import build_trajectory
from ..core.stamps import SamplePeriod, fits_time
from .convert import reference, time_from_ns
from .parameter_bridge import load_parameters
from .process import run_node
from .qos import DURABLE_QOS, loop_qos
from .watch import PublisherWatch
from ..recording.messages import ns_from_time
from ..recording.topics import CLOCK, REFERENCE


assert SAMPLE_PERIOD.high is not None  # the schema bounds the sample period
LONGEST_PERIOD_NS = round(SAMPLE_PERIOD.high * 1e9)  # the schema's longest sample period


class TrajectoryGenerator(Node):
    def __init__(self):
        super().__init__(TRAJECTORY_NODE)
        p = load_parameters(self, TRAJECTORY_NODE)
        self.names = p['joint_names']
        self.trajectory = build_trajectory(p)
        self.pub = self.create_publisher(Reference, REFERENCE, DURABLE_QOS)
        self.sent: Deque[int] = deque(maxlen=8)  # the stamps (ns) published lately
        self.last_clock = None
        self.period = SamplePeriod(LONGEST_PERIOD_NS)
        if self.get_parameter('use_sim_time').value:
            self.create_subscription(Clock, CLOCK, self.on_clock, loop_qos(p['loop_reliability']))
            self.publishers_watch = PublisherWatch(self, {CLOCK: 'the plant'})
        else:
            self.create_timer(
                p['publish_period'], lambda: self.publish(self.get_clock().now().to_msg())
            )

    def on_clock(self, msg):
        now = ns_from_time(msg.clock)
        # the same clock again is a lock-step plant re-announcing an unanswered sample: perhaps
        # its reference went out before a controller had subscribed, so it goes out again
        if now not in self.sent or now == self.last_clock:
            self.publish(msg.clock)
        # the look-ahead is one sample period on, and only to a time that builtin_interfaces/Time
        # can carry
        period = self.period.tick(now)
        if period is not None:
            ahead = now + period
            if not fits_time(ahead):
                self.get_logger().warn(
                    f'no look-ahead reference after t = {now * 1e-9:.9g} s: '
                    f'{ahead * 1e-9:.9g} s does not fit builtin_interfaces/Time',
                    throttle_duration_sec=5.0,
                )
            elif ahead not in self.sent:
                self.publish(time_from_ns(ahead))
        self.last_clock = now

    def publish(self, stamp):
        self.sent.append(ns_from_time(stamp))
        r = self.trajectory(ns_from_time(stamp) * 1e-9)
        self.pub.publish(reference(stamp, self.names, r.q, r.qd, r.qdd))


def main(args=None):
    return run_node(TrajectoryGenerator, TRAJECTORY_NODE, args)


if __name__ == '__main__':
    sys.exit(main())
