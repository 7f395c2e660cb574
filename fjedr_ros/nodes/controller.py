"""The controller nodes (dafc_controller, fat_controller): a core controller between topics.

Subscribes /fjedr/joint_states (sensor_msgs/JointState) and /fjedr/reference
(fjedr_msgs/Reference); for each state it publishes the voltage command per joint on
/fjedr/<joint>/voltage_command (std_msgs/Float64) and its internal state on ~/state
(fjedr_msgs/ControllerState). With use_sim_time (lock-step) a state is paired with the reference of
the same stamp; in real time with the latest reference. A state or reference stamped far ahead of
the node's clock is rejected (core/stamps.py).
"""

import math

import numpy as np
from fjedr_msgs.msg import ControllerState, Reference
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ..core.config import CONTROLLER_NODES
from ..core.builders import build_controller
from ..core.pairing import StampPairer
from ..core.sensing import Measurement
from ..core.stamps import StampGate, Verdict
from ..core.trajectory import Reference as CoreReference
from . import common


# gains that may change while the controller runs (its adaptive weights are kept)
DYNAMIC = {'fat': ('gamma_p', 'gamma_d', 'adaptation_gain', 'sigma'), 'dafc': ('alpha', 'leakage')}


class ControllerNode(Node):
    def __init__(self, kind):
        self.kind = kind
        super().__init__(CONTROLLER_NODES[kind])
        p = common.load_parameters(self, CONTROLLER_NODES[kind], DYNAMIC[kind], self.on_parameter)
        self.names = p['joint_names']
        self.n = len(self.names)
        self.controller = build_controller(kind, p, trajectory=None)
        # lock-step (use_sim_time): a state with the reference of its stamp; else the latest one
        self.pairer = StampPairer(exact=bool(self.get_parameter('use_sim_time').value))
        self.state_stamps = StampGate()  # a forged or stray stamp never becomes the latest
        self.last_stamp = None
        self.last_command = None
        self.rejected = 0
        self.warn = common.WarnEvery(self.get_logger())
        qos = common.DATA_QOS
        self.pub_commands = [
            self.create_publisher(Float64, common.voltage_command_topic(j), common.DURABLE_QOS)
            for j in self.names
        ]
        self.pub_state = self.create_publisher(ControllerState, '~/state', common.DURABLE_QOS)
        self.create_subscription(JointState, common.JOINT_STATES, self.on_state, qos)
        self.create_subscription(Reference, common.REFERENCE, self.on_reference, qos)
        self.publishers_watch = common.PublisherWatch(
            self, {common.CLOCK: 'the plant', common.JOINT_STATES: 'the plant'})

    def on_parameter(self, name, value):
        self.controller.set_gain(name, np.asarray(value, dtype=float))
        self.get_logger().info(f'{name} is now {value}')

    def _reject(self, topic, why):
        self.rejected += 1
        self.warn(
            (topic, why[:20]),
            f'rejected a message on {topic}: {why}; {self.rejected} rejected so far',
        )

    def on_state(self, msg):
        if list(msg.name) != self.names:
            return self._reject(
                common.JOINT_STATES, f'names {list(msg.name)} are not {self.names}'
            )
        if (
            common.finite_vector(msg.position, self.n) is None
            or common.finite_vector(msg.velocity, self.n) is None
        ):
            return self._reject(
                common.JOINT_STATES, f'position and velocity must be {self.n} finite numbers'
            )
        stamp = common.ns_from_time(msg.header.stamp)
        verdict = self.state_stamps.check(stamp, self.get_clock().now().nanoseconds)
        if verdict is Verdict.AHEAD:
            return self._reject(common.JOINT_STATES, self._ahead(stamp))
        if verdict is Verdict.BEHIND:
            return self._reject(common.JOINT_STATES, 'its stamp is earlier than the previous one')
        if verdict is Verdict.RESYNC:
            self.resync(stamp)
        elif stamp == self.last_stamp:
            # the lock-step plant published this sample again: our answer did not reach it
            return self.publish_commands(self.last_command)
        self.pairer.add_state(stamp, msg)
        self.try_steps()

    def _ahead(self, stamp):
        return (
            f'its stamp {stamp * 1e-9:.9g} s is ahead of this node\'s clock '
            f'({self.get_clock().now().nanoseconds * 1e-9:.9g} s) by more than '
            f'{self.state_stamps.ahead_tolerance_ns * 1e-9:g} s: not a sample of this run'
        )

    def resync(self, stamp):
        """The stamps went back and stayed back (the plant restarted, or the latest stamp came from
        a message that slipped through): follow them, with no interval from the old ones."""
        self.get_logger().warn(
            f'the joint states\' stamps went back from {self.last_stamp} ns to {stamp} ns '
            f'and stayed there: following them (resynchronised)'
        )
        self.last_stamp = None
        self.pairer = StampPairer(exact=self.pairer.exact)

    def on_reference(self, msg):
        fields = (msg.position, msg.velocity, msg.acceleration)
        if list(msg.name) != self.names or any(
            common.finite_vector(f, self.n) is None for f in fields
        ):
            return self._reject(common.REFERENCE, f'it must name {self.names} with finite values')
        stamp = common.ns_from_time(msg.header.stamp)
        if self.state_stamps.ahead(stamp, self.get_clock().now().nanoseconds):
            return self._reject(common.REFERENCE, self._ahead(stamp))
        self.pairer.add_reference(common.ns_from_time(msg.header.stamp), msg)
        if self.pairer.exact:
            self.try_steps()

    def try_steps(self):
        for stamp, state, ref in self.pairer.ready(self.last_stamp):
            self.compute(stamp, state, ref)

    def compute(self, stamp, state, ref):
        t = stamp * 1e-9
        dt = 0.0 if self.last_stamp is None else (stamp - self.last_stamp) * 1e-9
        self.last_stamp = stamp
        reference = CoreReference(
            np.array(ref.position), np.array(ref.velocity), np.array(ref.acceleration)
        )
        zeros = np.zeros(self.n)
        measurement = Measurement(np.array(state.position), np.array(state.velocity), zeros, zeros)
        u = self.controller.step(t, dt, reference, measurement)
        if not all(math.isfinite(x) for x in u):
            # never send a non-finite voltage: the plant would reject it; zero volts instead
            self.get_logger().error(f'non-finite command {list(u)} at t = {t:g} s: sending 0 V')
            u = zeros
        self.last_command = u
        self.publish_commands(u)
        s = self.controller.state
        msg = ControllerState()
        msg.header.stamp = state.header.stamp
        msg.controller = self.kind
        msg.name = list(self.names)
        msg.error = [float(x) for x in s.e]
        msg.error_rate = [float(x) for x in s.edot]
        msg.command = [float(x) for x in u]
        msg.estimate = [float(x) for x in s.estimate]
        msg.weight_norm = [float(x) for x in s.weight_norm]
        self.pub_state.publish(msg)

    def publish_commands(self, u):
        for pub, value in zip(self.pub_commands, u):
            pub.publish(Float64(data=float(value)))


def main_for(kind):
    def main(args=None):
        return common.run_node(lambda: ControllerNode(kind), CONTROLLER_NODES[kind], args)

    return main
