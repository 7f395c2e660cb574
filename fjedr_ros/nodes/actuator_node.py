"""What the plant simulator and the hardware bridge share: the rig's topics and the command path.

Subscribes /fjedr/<joint>/voltage_command (std_msgs/Float64), or all joints at once on
/fjedr/voltage_commands (sensor_msgs/JointState: name and effort in volts); publishes the measured
joint and motor states (sensor_msgs/JointState), the applied voltage per joint (std_msgs/Float64),
the actuator's view (fjedr_msgs/ActuatorState), /clock with each sample's time, and health on
/diagnostics (1 Hz).

A command that is not a finite number or (on the JointState topic) names the joints wrongly is
rejected whole: it is never applied, it is counted, and a throttled warning names the topic and the
field. Every finite command is applied through the core's one limiter, |v| <= u_max, as the
amplifier does (eq. 3); one beyond command_limit is counted, said on /diagnostics and in
ActuatorState, and marks the run (command_limit_action: cut turns it into 0 V instead). After
command_timeout without a valid command the voltage goes to zero; on shutdown the node applies
zero volts.
"""

import functools
import math
import time
from collections import deque
from typing import Deque, Optional

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from fjedr_msgs.msg import ActuatorState
from rclpy.node import Node
from rclpy.timer import Timer
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty, Float64, String

from ..core.arrival import ArrivalWatch
from ..core.command_gate import BeyondLimit, CommandGate
from ..core.command_sources import CommandSources, Matched, TopicJudge
from ..core.start_readers import parse_start_readers
from .actuator_diagnostics import actuator_diagnostics
from .actuator_sources import from_strangers, late_on_its_way, pinned
from .actuator_start import start_when_matched
from .actuator_timing import LoopTiming
from ..core.errors import ParameterError
from .convert import actuator_state, time_from_ns, topic_writers
from .parameter_bridge import load_parameters, params_files
from .qos import DATA_QOS, DURABLE_QOS, READY_QOS, REALTIME_LOOP_QOS
from .rclpy_private import MatchedWriters, with_message_info
from .watch import PublisherWatch, WarnEvery
from ..recording.topics import (
    ACTUATOR,
    CLOCK,
    JOINT_STATES,
    MOTOR_STATES,
    READY,
    START,
    VOLTAGE_COMMANDS,
    applied_voltage_topic,
    voltage_command_topic,
)


PUBLISHED_KEPT = 256  # samples' publish times kept: 2.5 s at 100 Hz, beyond any command_timeout


class ActuatorNode(Node):
    """Subclasses set hardware_id and implement start_sampling(), commands_complete() and the
    sample cycle; they may add to diagnostics() and on_shutdown()."""

    hardware_id = ''

    def __init__(self, node_name):
        super().__init__(node_name)
        self.node_name = node_name
        p = load_parameters(self, node_name, tuple(self._run_time_handlers()), self.on_parameter)
        if self.get_parameter('use_sim_time').value:
            # it would wait, silently and for ever, for the /clock it is the one to publish
            raise ParameterError(
                f'{node_name}.use_sim_time',
                'is true, but this node is the graph\'s clock '
                '(it publishes /clock): leave use_sim_time false for it',
                params_files(),
            )
        self.p = p
        self.names = p['joint_names']
        self.n = len(self.names)
        self.h = p['sample_period']
        self.h_ns = round(self.h * 1e9)
        self.duration = p['duration']
        # the command checks and the stale-command timeout live in the core (core/command_gate.py)
        self.gate = CommandGate(
            self.names,
            p['command_limit'],
            p['command_timeout'],
            BeyondLimit(p['command_limit_action']),
        )
        # who may drive (core/command_sources.py): each command judged at its arrival
        self.sources = CommandSources(p.get('command_sources', ()))
        self.start_readers = parse_start_readers(
            p.get('start_readers', ()), f'{node_name}.start_readers'
        )
        # the nodes whose readers must have matched, by their own word (nodes/readiness.py)
        self.start_after = set(p.get('start_after', ()))
        self.ready_nodes = set()
        self.get_logger().info(self.sources.describe())
        self.timer: Optional[Timer] = None  # the sample timer, in real time
        self._init_counters()
        self._init_command_path(p)
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # this node is the clock; each command topic has one controller
        self.publishers_watch = PublisherWatch(
            self,
            {
                CLOCK: 'this node',
                **{voltage_command_topic(j): 'the controller' for j in self.names},
            },
        )
        self.create_timer(1.0, self.publish_diagnostics)
        self._start_asked_ns = 0
        self._start_check: Optional[Timer] = None
        if not p['autostart']:
            self.create_subscription(Empty, START, lambda _m: start_when_matched(self), DATA_QOS)

    def _init_counters(self):
        self.holding = False  # the actuator holds 0 V now (command_or_zero says)
        self.foreign = {}  # command topic -> why its commands are not applied now
        self.foreign_commands = 0  # commands not applied for strangers on their topic
        self.late_commands = 0  # commands not applied for their way here (late_on_its_way)
        self.published_ns: Deque[int] = deque(maxlen=PUBLISHED_KEPT)  # the latest samples' times
        self.k = 0
        self.received = [False] * self.n
        self.awaiting = False
        self.started = False
        self.finished = False
        self.warn = WarnEvery(self.get_logger())
        self.late_steps = 0  # ticks whose commands came too late (the previous was held)
        # a rig's samples with no valid reply from its board (a simulated sample always exists)
        self.missed_samples = 0
        self.stale_episodes = 0  # times valid commands stopped and 0 V was held
        self.no_command_steps = 0  # ticks with no valid command at all (none yet, or stale)
        self.loop = LoopTiming(self.h)  # real time

    def _init_command_path(self, p):
        """The samples' publishers and the command readers, each judged at its arrival."""
        offered = DURABLE_QOS
        qos = DATA_QOS if p.get('timing') == 'lockstep' else REALTIME_LOOP_QOS
        self.pub_joints = self.create_publisher(JointState, JOINT_STATES, offered)
        self.pub_motors = self.create_publisher(JointState, MOTOR_STATES, offered)
        self.pub_actuator = self.create_publisher(ActuatorState, ACTUATOR, offered)
        self.pub_applied = [
            self.create_publisher(Float64, applied_voltage_topic(j), offered) for j in self.names
        ]
        self.pub_clock = self.create_publisher(Clock, CLOCK, offered)
        # the callbacks take (message, MessageInfo): a command is judged by when it was received
        self.command_subs = {
            voltage_command_topic(joint): self.create_subscription(
                Float64,
                voltage_command_topic(joint),
                with_message_info(functools.partial(self.on_joint_command, i)),
                qos,
            )
            for i, joint in enumerate(self.names)
        }
        self.command_subs[VOLTAGE_COMMANDS] = self.create_subscription(
            JointState, VOLTAGE_COMMANDS, with_message_info(self.on_joint_state_command), qos
        )
        self.judges = {
            topic: TopicJudge(self.sources, p['command_timeout'] * 1e9)
            for topic in self.command_subs
        }
        self.matched = {topic: MatchedWriters(sub) for topic, sub in self.command_subs.items()}
        # each command's way here against the topic's usual, in real time (late_on_its_way; a
        # limit of 0 judges nothing: lock-step waits for its commands)
        way_limit = 0.0 if p.get('timing') == 'lockstep' else p['command_timeout']
        self.command_ways = {topic: ArrivalWatch(way_limit) for topic in self.command_subs}
        if self.start_after:
            self.create_subscription(String, READY, self.on_ready, READY_QOS)

    # -- start ----------------------------------------------------------------------------------
    def _run_time_handlers(self):
        """The parameters that may change while the node runs, each with its handler (a change
        is checked against its declaration first: parameter_bridge.load_parameters)."""
        return {
            'command_timeout': self._set_command_timeout,
            'command_limit': lambda volts: self.gate.set_command_limit(volts),
        }

    def _set_command_timeout(self, seconds):
        self.gate.set_timeout(seconds)
        for way in self.command_ways.values():
            if way.active:
                way.limit_ns = round(seconds * 1e9)
        for judge in self.judges.values():
            judge.quarantine_ns = int(seconds * 1e9)  # a stranger's quarantine: command_timeout

    def on_parameter(self, name, value):
        self._run_time_handlers()[name](value)
        self.get_logger().info(f'{name} is now {value}')

    def start_sampling(self) -> None:
        """Begin the samples (the simulator's clock, the bridge's board); a subclass says how."""
        raise NotImplementedError

    def commands_complete(self) -> None:
        """Every joint's command for this sample has come; a subclass acts on it."""
        raise NotImplementedError

    def data_publishers(self):
        """The publishers of the samples: a reader of these must get them from the first."""
        return [
            self.pub_joints,
            self.pub_motors,
            self.pub_actuator,
            *self.pub_applied,
            self.pub_clock,
        ]

    def on_ready(self, msg):
        if msg.data in self.start_after and msg.data not in self.ready_nodes:
            self.ready_nodes.add(msg.data)
            self.get_logger().info(f'{msg.data} is ready: its readers have matched')

    def _publisher_names(self, topic):
        return {w.node for w in self._writers(topic)}

    def _writers(self, topic):
        return topic_writers(self, topic)

    def _matched(self, topic):
        return Matched(*self.matched[topic].read())

    def start(self):
        if self.started:
            return
        self.started = True
        if self.sources.enforced:
            # the writers under the allowed names now are the ones that drive (by GID)
            for topic, judge in self.judges.items():
                judge.pin(self._writers(topic), self._matched(topic))
            self.get_logger().info(f'command writers pinned: {pinned(self)}')
        self.get_logger().info('starting')
        self.start_sampling()

    def stamp(self):
        return time_from_ns(self.k * self.h_ns)

    def begin_sample(self):
        """A sample's messages are about to go out: its commands are awaited from now."""
        self.awaiting = True
        self.received = [False] * self.n
        self.loop.published()
        self.published_ns.append(time.time_ns())  # the system clock, a command's source stamp's

    def start_timer(self, callback):
        """The sample timer (real time)."""
        self.timer = self.loop.start(self, callback)

    def tick_period(self) -> int:
        """Record the timer's tick; returns how many periods it skipped before this one."""
        return self.loop.tick()

    def count_incomplete(self):
        """A tick found this sample's commands incomplete: late, if valid commands are coming
        (the previous one is held), else a sample without a command at all (counted apart)."""
        if self.gate.stale(self.get_clock().now().nanoseconds) or self.gate.last_valid_ns is None:
            self.no_command_steps += 1
        else:
            self.late_steps += 1

    # -- commands -------------------------------------------------------------------------------
    def reject(self, topic, rejected):
        total = self.gate.reject(rejected)
        self.warn(
            (topic, rejected.field, rejected.reason),
            f'rejected a command on {topic}: {rejected.field} {rejected.problem}; '
            f'never applied ({total} rejected so far)',
        )

    def on_joint_command(self, i, msg, info):
        topic = voltage_command_topic(self.names[i])
        if not from_strangers(self, topic, [i], info) and not late_on_its_way(self, topic, info):
            self._offer(topic, self.gate.check_joint_command(i, msg.data))

    def on_joint_state_command(self, msg, info):
        if not from_strangers(self, VOLTAGE_COMMANDS, range(self.n), info) and not late_on_its_way(
            self, VOLTAGE_COMMANDS, info
        ):
            self._offer(VOLTAGE_COMMANDS, self.gate.check_arm_command(msg.name, msg.effort))

    def _offer(self, topic, checked):
        if isinstance(checked, dict):
            self.accept(checked)
        else:
            self.reject(topic, checked)

    def accept(self, values):
        beyond = self.gate.beyond_limit_count
        if self.gate.accept(values, self.get_clock().now().nanoseconds):
            self.get_logger().info('valid commands are back: applying them again')
        if self.gate.beyond_limit_count > beyond:
            action = (
                'cut to 0 V'
                if self.gate.beyond_limit is BeyondLimit.CUT
                else 'saturated at u_max as any command'
            )
            self.warn(
                'beyond_limit',
                f'a command of {max(abs(v) for v in values.values()):g} V is beyond the '
                f'command limit of {self.gate.command_limit:g} V: {action}; the run is '
                f'marked ({self.gate.beyond_limit_count} so far)',
            )
        self.count_received(values)

    def count_received(self, joints):
        complete_before = all(self.received)
        for i in joints:
            self.received[i] = True
        complete = self.awaiting and all(self.received) and not complete_before
        if complete:
            self.loop.answered()
            self.commands_complete()

    @property
    def rejections(self):
        return self.gate.rejections

    @property
    def timed_out(self):
        return self.gate.timed_out

    def command_or_zero(self, timeout_applies=True):
        """The commands to apply now: the latest valid ones, or zero volts once they are stale.
        `self.holding` says whether the actuator is to hold 0 V (the command path cut: stale,
        none yet, or strangers), whatever a disturbance at the command would add."""
        u, began = self.gate.current(self.get_clock().now().nanoseconds, timeout_applies)
        self.holding = bool(self.foreign) or (timeout_applies and self.gate.timed_out)
        if began:
            self.get_logger().warn(
                f'no valid command for {self.gate.timeout:g} s'
                f'{self.gate.refusals_since_valid()}: holding 0 V'
            )
            if self.held_for_stale():
                # said at once, not at the next 1 Hz report: an episode may be over by then
                self.stale_episodes += 1
                self.publish_diagnostics()
        return np.zeros(self.n) if self.foreign else u

    # -- outputs --------------------------------------------------------------------------------
    def held_for_stale(self):
        """The actuator holds 0 V now because valid commands stopped coming (not because none has
        come yet: the start, before the controller's first command, is not an episode; nor while
        strangers hold it: that hold has its own cause, held_for_strangers)."""
        return self.gate.timed_out and self.gate.last_valid_ns is not None and not self.foreign

    def publish_actuator(self, u, v, phi, u_max, stamp=None, stale=None):
        msg = actuator_state(
            self.stamp() if stamp is None else stamp, self.names, u, v, phi, u_max
        )
        msg.command_stale = bool(self.held_for_stale() if stale is None else stale)
        msg.held_for_strangers = bool(self.foreign)
        msg.commands_beyond_limit = self.gate.beyond_limit_count
        msg.late_samples = self.late_steps
        msg.missed_samples = self.missed_samples
        for pub, x in zip(self.pub_applied, v):
            pub.publish(Float64(data=float(x)))
        self.pub_actuator.publish(msg)

    def diagnostics(self):
        """(problems, level, values) of this node; subclasses extend it."""
        return actuator_diagnostics(self)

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
        """Real time: latency (state published -> every command received), the timer's period
        error and the periods it missed and skipped."""
        return self.loop.summary()

    def past_duration(self):
        return self.duration > 0 and (self.k + 1) * self.h > self.duration + 1e-9

    def last_sample_index(self) -> Optional[int]:
        """k of the run's last sample (the one at its duration), None for a run without end."""
        return None if self.duration <= 0 else int(math.floor(self.duration / self.h + 1e-9))

    def on_shutdown(self):
        """Zero volts on the way out: what an amplifier is told when its driver stops."""
        for pub in self.pub_applied:
            pub.publish(Float64(data=0.0))
        self.get_logger().info('stopping: 0 V applied')
