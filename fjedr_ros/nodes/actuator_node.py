"""What the plant simulator and the hardware bridge share: the rig's topics and the command path.

Subscribes /fjedr/<joint>/voltage_command (std_msgs/Float64), or all joints at once on
/fjedr/voltage_commands (sensor_msgs/JointState: name and effort in volts); publishes the measured
joint and motor states (sensor_msgs/JointState), the applied voltage per joint (std_msgs/Float64),
the actuator's view (fjedr_msgs/ActuatorState), /clock with each sample's time, and health on
/diagnostics (1 Hz).

A command that is not a finite number, is beyond command_limit, or (on the JointState topic) names
the joints wrongly is rejected whole: it is never applied, it is counted, and a throttled warning
names the topic and the field. |v| <= u_max always (the core's one limiter). After command_timeout
without a valid command the voltage goes to zero; on shutdown the node applies zero volts.
"""
import time
from collections import Counter

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from fjedr_msgs.msg import ActuatorState
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty, Float64

from ..core.actuator import command_problem
from . import common

VOLTAGE_COMMANDS = '/fjedr/voltage_commands'   # all joints in one sensor_msgs/JointState (effort: V)


class ActuatorNode(Node):
    """Subclasses set hardware_id and implement start_sampling(), commands_complete() and the
    sample cycle; they may add to diagnostics() and on_shutdown()."""

    hardware_id = ''

    def __init__(self, node_name):
        super().__init__(node_name)
        self.node_name = node_name
        p = common.load_parameters(self, node_name, ('command_timeout', 'command_limit'),
                                   lambda name, value: setattr(self, name, value))
        self.p = p
        self.names = p['joint_names']
        self.n = len(self.names)
        self.h = p['sample_period']
        self.h_ns = round(self.h * 1e9)
        self.duration = p['duration']
        self.command_timeout = p['command_timeout']
        self.command_limit = p['command_limit']
        self.k = 0
        self.commands = np.zeros(self.n)
        self.received = [False] * self.n
        self.awaiting = False
        self.started = False
        self.finished = False
        self.rejections = Counter()   # reason -> count
        self.warn = common.WarnEvery(self.get_logger())
        self.late_steps = 0
        # real time: state published -> every command in (ns), and the timer's period (ns)
        self.latencies, self.periods = [], []
        self._published_at = self._last_tick = None
        self.last_valid_command = None   # this node's clock at the last valid command (ns)
        self.timed_out = False

        qos, offered = common.DATA_QOS, common.DURABLE_QOS
        self.pub_joints = self.create_publisher(JointState, common.JOINT_STATES, offered)
        self.pub_motors = self.create_publisher(JointState, common.MOTOR_STATES, offered)
        self.pub_actuator = self.create_publisher(ActuatorState, common.ACTUATOR, offered)
        self.pub_applied = [self.create_publisher(Float64, common.applied_voltage_topic(j), offered)
                            for j in self.names]
        self.pub_clock = self.create_publisher(Clock, common.CLOCK, offered)
        for i, joint in enumerate(self.names):
            self.create_subscription(Float64, common.voltage_command_topic(joint),
                                     lambda msg, i=i: self.on_joint_command(i, msg), qos)
        self.create_subscription(JointState, VOLTAGE_COMMANDS, self.on_joint_state_command, qos)
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(1.0, self.publish_diagnostics)
        if not p['autostart']:
            self.create_subscription(Empty, common.START, lambda _msg: self.start(), qos)

    # -- start ----------------------------------------------------------------------------------
    def start(self):
        if self.started:
            return
        self.started = True
        self.get_logger().info('starting')
        self.start_sampling()

    def stamp(self):
        return common.time_from_ns(self.k * self.h_ns)

    def begin_sample(self):
        """A sample's messages are about to go out: its commands are awaited from now."""
        self.awaiting = True
        self.received = [False] * self.n
        self._published_at = time.perf_counter_ns()

    def tick_period(self):
        """Record the timer's period (real time)."""
        now = time.perf_counter_ns()
        if self._last_tick is not None:
            self.periods.append(now - self._last_tick)
        self._last_tick = now

    # -- commands -------------------------------------------------------------------------------
    def reject(self, topic, field, problem, reason):
        self.rejections[reason] += 1
        total = sum(self.rejections.values())
        self.warn((topic, field), f'rejected a command on {topic}: {field} {problem}; never applied '
                                  f'({total} rejected so far)')

    def on_joint_command(self, i, msg):
        topic = common.voltage_command_topic(self.names[i])
        problem = command_problem(msg.data, self.command_limit)
        if problem:
            return self.reject(topic, 'data', problem, 'non_finite' if 'finite' in problem else 'out_of_range')
        self.accept({i: msg.data})

    def on_joint_state_command(self, msg):
        names, effort = list(msg.name), list(msg.effort)
        if sorted(names) != sorted(self.names) or len(set(names)) != len(names):
            unknown = sorted(set(names) - set(self.names))
            what = f'names unknown joint(s) {unknown}' if unknown else f'has {len(names)} name(s) for {self.n} joint(s)'
            return self.reject(VOLTAGE_COMMANDS, 'name', f'{what}; it must name each of {self.names} once',
                               'malformed')
        if len(effort) != len(names):
            return self.reject(VOLTAGE_COMMANDS, 'effort', f'has {len(effort)} values for {len(names)} names',
                               'malformed')
        for k, value in enumerate(effort):
            problem = command_problem(value, self.command_limit)
            if problem:
                return self.reject(VOLTAGE_COMMANDS, f'effort[{k}]', problem,
                                   'non_finite' if 'finite' in problem else 'out_of_range')
        self.accept({self.names.index(name): value for name, value in zip(names, effort)})

    def accept(self, values):
        complete_before = all(self.received)
        for i, value in values.items():
            self.commands[i] = value
            self.received[i] = True
        complete = self.awaiting and all(self.received) and not complete_before
        if complete and self._published_at is not None:
            self.latencies.append(time.perf_counter_ns() - self._published_at)
        self.last_valid_command = self.get_clock().now().nanoseconds
        if self.timed_out:
            self.timed_out = False
            self.get_logger().info('valid commands are back: applying them again')
        if complete:
            self.commands_complete()

    def stale(self):
        if self.command_timeout <= 0:
            return False
        now = self.get_clock().now().nanoseconds
        started = self.last_valid_command
        return started is None or (now - started) * 1e-9 > self.command_timeout

    def command_or_zero(self, timeout_applies=True):
        """The commands to apply now: the latest valid ones, or zero volts once they are stale."""
        if timeout_applies and self.stale():
            if not self.timed_out:
                self.get_logger().warn(f'no valid command for {self.command_timeout:g} s: holding 0 V')
            self.timed_out = True
            return np.zeros(self.n)
        return self.commands.copy()

    # -- outputs --------------------------------------------------------------------------------
    def publish_actuator(self, u, v, phi, u_max, stamp=None):
        msg = ActuatorState()
        msg.header.stamp = self.stamp() if stamp is None else stamp
        msg.name = list(self.names)
        msg.u_max = u_max
        msg.command = [float(x) for x in u]
        msg.applied = [float(x) for x in v]
        msg.disturbance = [float(x) for x in np.broadcast_to(phi, (self.n,))]
        msg.saturated = [bool(abs(x) >= u_max - 1e-9) for x in v]
        for pub, x in zip(self.pub_applied, v):
            pub.publish(Float64(data=float(x)))
        self.pub_actuator.publish(msg)

    def diagnostics(self):
        """(problems, level, values) of this node; subclasses extend it."""
        problems = []
        if self.timed_out:
            problems.append(f'no valid command for {self.command_timeout:g} s: holding 0 V')
        if self.rejections:
            problems.append(f'{sum(self.rejections.values())} command(s) rejected')
        values = {'sample': self.k, 'time': f'{self.k * self.h:.3f}', 'late_samples': self.late_steps,
                  'timed_out': self.timed_out, 'rejected_non_finite': self.rejections['non_finite'],
                  'rejected_out_of_range': self.rejections['out_of_range'],
                  'rejected_malformed': self.rejections['malformed']}
        return problems, DiagnosticStatus.WARN if problems else DiagnosticStatus.OK, values

    def publish_diagnostics(self):
        problems, level, values = self.diagnostics()
        status = DiagnosticStatus(name=f'{self.node_name}: actuator', hardware_id=self.hardware_id)
        status.level = level
        status.message = '; '.join(problems) or 'ok'
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diagnostics.publish(msg)

    def timing_summary(self):
        """Real time: latency (state published -> every command received) and the timer's period
        error, in microseconds; a missed period is one longer than 1.5 h."""
        lat = np.array(self.latencies) * 1e-3
        err = (np.array(self.periods) - self.h_ns) * 1e-3
        if not len(lat) or not len(err):
            return 'no samples'
        missed = int(np.sum(np.array(self.periods) > 1.5 * self.h_ns))
        return (f'latency median {np.median(lat):.0f} us, p99 {np.percentile(lat, 99):.0f} us, max {lat.max():.0f} us '
                f'over {len(lat)} samples; period error median {np.median(np.abs(err)):.0f} us, '
                f'p99 {np.percentile(np.abs(err), 99):.0f} us, max {np.abs(err).max():.0f} us; missed periods {missed}')

    def past_duration(self):
        return self.duration > 0 and (self.k + 1) * self.h > self.duration + 1e-9

    def on_shutdown(self):
        """Zero volts on the way out: what an amplifier is told when its driver stops."""
        for pub in self.pub_applied:
            pub.publish(Float64(data=0.0))
