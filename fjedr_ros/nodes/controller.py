"""The controller node: any registered controller (core/controllers/plugin.py) between topics.

    ros2 run fjedr_ros controller --ros-args -p kind:=fat --params-file params/single_link.yaml

The node is named `<kind>_controller` and reads that section of the parameter files (the
dafc_controller and fat_controller executables are this node with their kind).

Subscribes /fjedr/joint_states (sensor_msgs/JointState) and /fjedr/reference
(fjedr_msgs/Reference); for each state it publishes the voltage command per joint on
/fjedr/<joint>/voltage_command (std_msgs/Float64) and its internal state on ~/state
(fjedr_msgs/ControllerState). With use_sim_time (lock-step) a state is paired with the reference of
the same stamp; in real time with the latest reference. A state or reference stamped far ahead of
the node's clock is rejected (core/stamps.py).

A step that raises, returns a command that is not n finite numbers, or takes longer than
step_deadline sends no command for that sample (the plant's command timeout then brings 0 V):
the node logs it and reports it on /diagnostics, naming the controller and the error. In real time
a state that came more than arrival_limit late (a network gap) is stepped on and not answered,
and the gap is logged and reported; so is one whose answer is ready more than arrival_limit
after the state usually comes (its lateness and the step's time together) (core/arrival.py). With
adaptation_during_hold freezing (real time, by default) it also reads /fjedr/actuator, and does not
adapt over an interval in which the actuator held 0 V instead of its command (core/holds.py).
"""

import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from fjedr_msgs.msg import ActuatorState, ControllerState, Reference
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ..core.arrival import ArrivalWatch
from ..core.builders import build_controller
from ..core.controllers.base import hold_adaptation, set_run_time_gain, uses_applied
from ..core.controllers.guard import guarded_step
from ..core.controllers.plugin import controller_plugin
from ..core.errors import ParameterError
from ..core.holds import HoldWatch, freezes_adaptation
from ..core.pairing import AppliedReports, StampPairer
from ..core.sensing import Measurement
from ..core.stamps import StampGate, Verdict, resync_reason
from ..core.trajectory import Reference as CoreReference
from .controller_diagnostics import controller_status
from .convert import finite_vector, time_from_ns
from .parameter_bridge import load_parameters
from .process import run_node
from .qos import DATA_QOS, DURABLE_QOS, loop_qos
from .readiness import ReadyWhenMatched
from .watch import PublisherWatch, WarnEvery
from ..recording.messages import ns_from_time
from ..recording.topics import ACTUATOR, CLOCK, JOINT_STATES, REFERENCE, voltage_command_topic

KIND = 'kind'  # the generic node's own parameter: which registered controller it runs


class ControllerNode(Node):
    def __init__(self, kind):
        plugin = controller_plugin(kind, KIND)
        self.kind = kind
        super().__init__(plugin.node)
        # the plug-in's dynamic gains may change while it runs (its adaptive weights are kept)
        p = load_parameters(self, plugin.node, plugin.dynamic, self.on_parameter, own=(KIND,))
        self.declare_parameter(
            KIND,
            kind,
            ParameterDescriptor(
                description='The registered controller this node runs', read_only=True
            ),
        )
        self.names = p['joint_names']
        self.n = len(self.names)
        self.controller = build_controller(kind, p, trajectory=None)
        self.deadline = p['step_deadline']
        self.arrivals = ArrivalWatch(p['arrival_limit'])
        # auto freezes in real time, which arrival_limit > 0 marks (the launcher sets it there;
        # both timings run on the plant's /clock, so use_sim_time does not tell them apart)
        self.freezes = freezes_adaptation(p)
        self.holds = HoldWatch(p['arrival_limit'], p['hold_recovery'])
        self.cannot_hold = False  # a plug-in without hold() adapts on; said once
        self.late_stamps = set()  # states that came late: stepped on, their commands not sent
        self.last_gap = None
        self.faults = {}  # what went wrong -> how many samples, since the start
        self.fault_since_report = None
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(
            1.0, self.publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        # lock-step (use_sim_time): a state with the reference of its stamp; else the latest one
        self.pairer: StampPairer[JointState, Reference] = StampPairer(
            exact=bool(self.get_parameter('use_sim_time').value)
        )
        # a controller that reads the applied voltage: the actuator's reports, by sample
        self.applied = (
            AppliedReports(exact=self.pairer.exact) if uses_applied(self.controller) else None
        )
        self.applied_used = None  # the report the latest step was given: (stamp, volts)
        self.state_stamps = StampGate()  # a forged or stray stamp never becomes the latest
        self.last_stamp = None
        self.clock_at_last_stamp = None
        self.adaptation_held = False  # the latest step did not adapt (ControllerState says so)
        self.last_command = None
        self.rejected = 0
        self.warn = WarnEvery(self.get_logger())
        self._init_topics(p)

    def _init_topics(self, p):
        """The commands and state it publishes, the samples and references it reads."""
        qos = DATA_QOS
        self.pub_commands = [
            self.create_publisher(Float64, voltage_command_topic(j), DURABLE_QOS)
            for j in self.names
        ]
        self.pub_state = self.create_publisher(ControllerState, '~/state', DURABLE_QOS)
        state_qos = loop_qos(p['loop_reliability'])
        readers = [
            self.create_subscription(JointState, JOINT_STATES, self.on_state, state_qos),
            self.create_subscription(Reference, REFERENCE, self.on_reference, qos),
        ]
        if self.freezes or self.applied is not None:
            readers.append(
                self.create_subscription(ActuatorState, ACTUATOR, self.on_actuator, state_qos)
            )
        self.ready = ReadyWhenMatched(self, readers, self.pub_commands)
        self.get_logger().info(
            'adaptation during a hold: '
            + ('frozen' if self.freezes else 'continued (as the paper)')
        )
        self.publishers_watch = PublisherWatch(
            self, {CLOCK: 'the plant', JOINT_STATES: 'the plant'}
        )

    def on_parameter(self, name, value):
        set_run_time_gain(self.controller, name, np.asarray(value, dtype=float))
        self.get_logger().info(f'{name} is now {value}')

    def _reject(self, topic, why):
        self.rejected += 1
        self.warn(
            (topic, why[:20]),
            f'rejected a message on {topic}: {why}; {self.rejected} rejected so far',
        )

    def on_state(self, msg):
        if list(msg.name) != self.names:
            return self._reject(JOINT_STATES, f'names {list(msg.name)} are not {self.names}')
        if (
            finite_vector(msg.position, self.n) is None
            or finite_vector(msg.velocity, self.n) is None
        ):
            return self._reject(
                JOINT_STATES, f'position and velocity must be {self.n} finite numbers'
            )
        stamp = ns_from_time(msg.header.stamp)
        verdict = self.state_stamps.check(stamp, self.get_clock().now().nanoseconds)
        if verdict is Verdict.AHEAD:
            return self._reject(JOINT_STATES, self._ahead(stamp))
        if verdict is Verdict.BEHIND:
            return self._reject(JOINT_STATES, 'its stamp is earlier than the previous one')
        if verdict is Verdict.RESYNC:
            self.resync(stamp)
        elif stamp == self.last_stamp:
            # the lock-step plant published this sample again: our answer did not reach it (or
            # the step faulted and there was none)
            if self.last_command is not None:
                self.publish_commands(self.last_command)
            return
        arrival = self.arrivals.arrived(stamp, time.monotonic_ns())
        if arrival.gap is not None:
            self.last_gap = arrival.gap
            self.get_logger().warn(
                f'{arrival.gap.describe()}: the link to the plant was interrupted or starved '
                f'({self.arrivals.gaps} gap(s) so far)'
            )
        if arrival.late:
            self.late_stamps.add(stamp)
        last = self.last_stamp
        if self.applied is not None and stamp in self.pairer.states and last is not None:
            if self.applied.state_again(last):  # published again, its step still waiting
                self.get_logger().warn(
                    f'no actuator report of t = {last * 1e-9:g} s came before the plant '
                    f'published t = {stamp * 1e-9:g} s again: stepping with an older one '
                    "(this run is no longer the batch simulator's)"
                )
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
        now = self.get_clock().now().nanoseconds
        said = resync_reason(self.last_stamp, self.clock_at_last_stamp, stamp, now)
        self.get_logger().warn(f'{said}; following the stamps from {stamp} ns (resynchronised)')
        self.last_stamp = None
        self.pairer = StampPairer(exact=self.pairer.exact)
        if self.applied is not None:
            self.applied = AppliedReports(exact=self.applied.exact)

    def on_actuator(self, msg):
        stamp = ns_from_time(msg.header.stamp)
        if list(msg.name) != self.names:
            return self._reject(ACTUATOR, f'names {list(msg.name)} are not {self.names}')
        if self.state_stamps.ahead(stamp, self.get_clock().now().nanoseconds):
            # a forged future report would be "the latest" for ever, and freeze the adaptation
            return self._reject(ACTUATOR, self._ahead(stamp))
        self.holds.actuator_report(stamp, msg.command_stale or msg.held_for_strangers)
        if self.applied is not None:
            volts = finite_vector(msg.applied, self.n)
            if volts is None:
                return self._reject(ACTUATOR, f'applied must be {self.n} finite numbers')
            self.applied.add(stamp, volts)
            self.try_steps()  # lock-step: a step may have waited for this report

    def on_reference(self, msg):
        fields = (msg.position, msg.velocity, msg.acceleration)
        if list(msg.name) != self.names or any(finite_vector(f, self.n) is None for f in fields):
            return self._reject(REFERENCE, f'it must name {self.names} with finite values')
        stamp = ns_from_time(msg.header.stamp)
        if self.state_stamps.ahead(stamp, self.get_clock().now().nanoseconds):
            return self._reject(REFERENCE, self._ahead(stamp))
        self.pairer.add_reference(ns_from_time(msg.header.stamp), msg)
        if self.pairer.exact:
            self.try_steps()

    def try_steps(self):
        if self.applied is None:
            for stamp, state, ref in self.pairer.ready(self.last_stamp):
                self.compute(stamp, state, ref)
            return
        # one at a time: each step may wait for the report of the one before it (AppliedReports)
        while self.applied.ready(self.last_stamp):
            pairs = self.pairer.ready(self.last_stamp, most=1)
            if not pairs:
                return
            self.compute(*pairs[0])

    def compute(self, stamp, state, ref):
        t = stamp * 1e-9
        dt_ns = 0 if self.last_stamp is None else stamp - self.last_stamp
        dt = dt_ns * 1e-9
        self.last_stamp = stamp
        self.clock_at_last_stamp = self.get_clock().now().nanoseconds
        self.adaptation_held = bool(
            self.freezes and dt_ns and self.holds.interval_held(stamp, dt_ns)
        )
        if self.adaptation_held:
            self.hold()
        reference = CoreReference(
            np.array(ref.position), np.array(ref.velocity), np.array(ref.acceleration)
        )
        zeros = np.zeros(self.n)
        self.applied_used = None if self.applied is None else self.applied.before(stamp)
        given = None if self.applied_used is None else np.array(self.applied_used[1])
        position, velocity = np.array(state.position), np.array(state.velocity)
        measurement = Measurement(position, velocity, zeros, zeros, given)
        u, fault = guarded_step(
            self.controller, self.n, self.deadline, t, dt, reference, measurement
        )
        self.last_command = u if fault is None else None
        if fault is not None:
            self.holds.command_sent(False)
            if u is not None:  # computed past its deadline: recorded, never sent
                self.publish_state(state.header.stamp, u, sent=False)
            return self.fault(t, fault)
        if self.late_stamps and stamp >= min(self.late_stamps):
            came_late = stamp in self.late_stamps
            self.late_stamps = {s for s in self.late_stamps if s > stamp}  # none left behind
        else:
            came_late = False
        answered_late = not came_late and self.arrivals.late_answer(stamp, time.monotonic_ns())
        late = came_late or answered_late
        if late:
            what = 'came' if came_late else 'was answered (its lateness and the step together)'
            self.warn(
                'late',
                f'the joint state of t = {t:g} s {what} more than arrival_limit '
                f'({self.arrivals.limit_ns * 1e-9:g} s) late: its command is not sent '
                f'({self.arrivals.late_samples + self.arrivals.late_answers} so far)',
            )
        else:
            self.publish_commands(u)
        self.holds.command_sent(not late)
        self.publish_state(state.header.stamp, u, sent=not late)

    def publish_state(self, stamp, u, sent):
        s = self.controller.state
        assert s is not None  # published after a step
        msg = ControllerState()
        msg.header.stamp = stamp
        msg.controller = self.kind
        msg.name = list(self.names)
        msg.error = [float(x) for x in s.e]
        msg.error_rate = [float(x) for x in s.edot]
        msg.command = [float(x) for x in u]
        msg.estimate = [float(x) for x in s.estimate]
        msg.weight_norm = [float(x) for x in s.weight_norm]
        msg.command_sent = sent
        msg.adaptation_held = self.adaptation_held
        if self.applied_used is not None:
            msg.applied_given = True
            msg.applied_stamp = time_from_ns(self.applied_used[0])
        self.pub_state.publish(msg)

    def hold(self):
        """The interval just passed was held at 0 V: the controller does not adapt over it."""
        if not hold_adaptation(self.controller) and not self.cannot_hold:
            self.cannot_hold = True
            self.get_logger().warn(
                f'{self.kind} has no hold(): it adapts on while the actuator holds 0 V'
            )

    def fault(self, t, fault):
        """No command for this sample: the plant's timeout brings 0 V. Logged (once a second per
        kind of fault) and reported on /diagnostics."""
        self.faults[fault.kind] = self.faults.get(fault.kind, 0) + 1
        self.fault_since_report = (t, fault.text)
        self.warn(
            ('fault', fault.kind),
            f'{self.kind}: {fault.text} at t = {t:g} s: no command sent for this '
            f'sample ({sum(self.faults.values())} so far)',
        )

    def publish_diagnostics(self):
        status = controller_status(self)
        self.last_gap = None
        self.fault_since_report = None
        self.pub_diagnostics.publish(DiagnosticArray(status=[status]))

    def publish_commands(self, u):
        for pub, value in zip(self.pub_commands, u):
            pub.publish(Float64(data=float(value)))


def kind_from_arguments(argv):
    """The kind given as `-p kind:=NAME` (or `-p NAME_controller:kind:=NAME`) after --ros-args:
    read before the node exists, since it names the node."""
    found = None
    for i, word in enumerate(argv[:-1]):
        if word in ('-p', '--param') and ':=' in argv[i + 1]:
            name, value = argv[i + 1].split(':=', 1)
            if name == KIND or name == f'{value}_controller:{KIND}':
                found = value.strip().strip('\'"')
    return found


def main(args=None):
    argv = sys.argv if args is None else args
    kind = kind_from_arguments(argv)
    try:
        if kind is None:
            raise ParameterError(
                KIND, 'is not given: run the controller node with --ros-args -p kind:=NAME'
            )
        node = controller_plugin(kind, KIND).node
    except ParameterError as exc:
        print(f'controller: refusing to start: {exc}', file=sys.stderr, flush=True)
        return 2
    return run_node(lambda: ControllerNode(kind), node, args)


def main_for(kind):
    """The main() of the dafc_controller and fat_controller executables, kept as they were."""

    def main_of_kind(args=None):
        return run_node(lambda: ControllerNode(kind), controller_plugin(kind).node, args)

    return main_of_kind


if __name__ == '__main__':
    sys.exit(main())
