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
import time
from typing import List, Optional, Tuple

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from fjedr_msgs.msg import ActuatorState
from rclpy.node import Node
from rclpy.timer import Timer
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty, Float64, String

from ..core.command_gate import BeyondLimit, CommandGate
from ..core.command_sources import UNKNOWN_NODE, CommandSources, Matched, TopicJudge, Writer
from ..core.start_readers import parse_start_readers
from ..core.streaming import StreamingHistogram
from ..core.errors import ParameterError
from .convert import time_from_ns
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

START_MATCH_WAIT = 5.0  # s a start waits for this node's writers to match the graph's readers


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
        self.holding = False  # the actuator holds 0 V now (command_or_zero says)
        self.foreign = {}  # command topic -> why its commands are not applied now
        self.foreign_commands = 0  # commands not applied for strangers on their topic
        self.k = 0
        self.received = [False] * self.n
        self.awaiting = False
        self.started = False
        self.finished = False
        self.warn = WarnEvery(self.get_logger())
        self.late_steps = 0  # ticks whose commands came too late (the previous was held)
        self.stale_episodes = 0  # times valid commands stopped and 0 V was held
        self.no_command_steps = 0  # ticks with no valid command at all (none yet, or stale)
        # real time: state published -> every command in (ns), and the timer's period (ns)
        # in constant memory, however long a run (duration 0 runs for ever)
        self.latencies, self.period_errors = StreamingHistogram(), StreamingHistogram()
        self.missed_periods = 0
        self._published_at = self._last_tick = None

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
        if self.start_after:
            self.create_subscription(String, READY, self.on_ready, READY_QOS)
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
            self.create_subscription(Empty, START, lambda _m: self.start_when_matched(), DATA_QOS)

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

    def unmatched_readers(self):
        """Topics where the graph lists more readers than this node's writer has matched yet (or
        the launcher's start_readers says there are more; or, for its command readers, more
        writers), as (topic, matched, in the graph); and the start_after nodes not yet ready.
        Discovery is not symmetric: another machine's reader is in this node's graph some time
        before this writer sends to it (seen across two hosts: a metrics node that never got a
        sample of a 3 s lock-step run), and a volatile reader gets nothing sent before."""
        counts = [
            (
                pub.topic_name,
                pub.get_subscription_count(),
                max(
                    self.count_subscribers(pub.topic_name),
                    self.start_readers.get(pub.topic_name, 0),
                ),
            )
            for pub in self.data_publishers()
        ]
        # and the command readers: every writer the graph lists matched, and one of the
        # command_sources among them (the launcher starts the plant when its graph is complete,
        # but that is the launcher's view of the graph, not this node's)
        counts += [
            (topic, sub.get_publisher_count(), self.count_publishers(topic))
            for topic, sub in self.command_subs.items()
        ]
        unmatched: List[Tuple[str, object, object]] = [c for c in counts if c[1] < c[2]]
        # and every command writer named: the writers are pinned by name at the start, and one
        # whose node the graph does not name yet (rmw's _NODE_NAME_UNKNOWN_, or matched but not
        # listed) would be a stranger at once (seen: a UR5e run's controller held 0 V for 0.06 s,
        # its seven command topics' names not all heard when the plant started)
        if self.sources.enforced:
            for topic in self.command_subs:
                writers = self._writers(topic)
                unnamed = sum(UNKNOWN_NODE in w.node for w in writers)
                unlisted = max(0, self._matched(topic).current - len(writers))
                if unnamed or unlisted:
                    unmatched.append((topic, 'writers not yet named', unnamed + unlisted))
        # and the readers' side of their matches, which only their nodes see
        waiting = sorted(self.start_after - self.ready_nodes)
        if waiting:
            unmatched.append((READY, 'not yet from', ', '.join(waiting)))
        if self.sources.enforced and not any(
            set(self.sources.allowed) & self._publisher_names(t) for t in self.command_subs
        ):
            unmatched.append(('command topics', 'none of', ', '.join(self.sources.allowed)))
        return unmatched

    def on_ready(self, msg):
        if msg.data in self.start_after and msg.data not in self.ready_nodes:
            self.ready_nodes.add(msg.data)
            self.get_logger().info(f'{msg.data} is ready: its readers have matched')

    def _publisher_names(self, topic):
        return {w.node for w in self._writers(topic)}

    def _writers(self, topic):
        return [
            Writer(f'{i.node_namespace.rstrip("/")}/{i.node_name}', tuple(i.endpoint_gid))
            for i in self.get_publishers_info_by_topic(topic)
        ]

    def _matched(self, topic):
        return Matched(*self.matched[topic].read())

    def start_when_matched(self):
        """/fjedr/start: start once every reader the graph lists is matched by this node's writers
        (checked every 10 ms), or after START_MATCH_WAIT s anyway, saying which were not."""
        if self.started or self._start_check is not None:
            return
        self._start_asked_ns = time.monotonic_ns()
        self._start_check = self.create_timer(0.01, self._check_start)

    def _check_start(self):
        unmatched = self.unmatched_readers()
        waited = (time.monotonic_ns() - self._start_asked_ns) * 1e-9
        if unmatched and waited < START_MATCH_WAIT:
            return
        if self._start_check is not None:
            self.destroy_timer(self._start_check)
        if unmatched:
            self.get_logger().warning(
                f'starting after {waited:.1f} s with readers not yet matched (topic, matched, in '
                f'the graph): {unmatched}; they may miss the first samples'
            )
        self.start()

    def start(self):
        if self.started:
            return
        self.started = True
        if self.sources.enforced:
            # the writers under the allowed names now are the ones that drive (by GID)
            for topic, judge in self.judges.items():
                judge.pin(self._writers(topic), self._matched(topic))
            self.get_logger().info(f'command writers pinned: {self._pinned()}')
        self.get_logger().info('starting')
        self.start_sampling()

    def stamp(self):
        return time_from_ns(self.k * self.h_ns)

    def begin_sample(self):
        """A sample's messages are about to go out: its commands are awaited from now."""
        self.awaiting = True
        self.received = [False] * self.n
        self._published_at = time.perf_counter_ns()

    def tick_period(self):
        """Record the timer's period (real time)."""
        now = time.perf_counter_ns()
        if self._last_tick is not None:
            period = now - self._last_tick
            self.period_errors.add(period - self.h_ns)
            self.missed_periods += period > 1.5 * self.h_ns
        self._last_tick = now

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
        if not self._from_strangers(topic, [i], info):
            self._offer(topic, self.gate.check_joint_command(i, msg.data))

    def on_joint_state_command(self, msg, info):
        if not self._from_strangers(VOLTAGE_COMMANDS, range(self.n), info):
            self._offer(VOLTAGE_COMMANDS, self.gate.check_arm_command(msg.name, msg.effort))

    def _pinned(self):
        pins = {name: gid for judge in self.judges.values() for name, gid in judge.pinned.items()}
        return (
            ', '.join(f'{name} ({bytes(gid[:12]).hex()})' for name, gid in sorted(pins.items()))
            or 'none yet'
        )

    def _judge(self, topic):
        """Look at the topic's writers now; its judge then says what a command received when may
        do (the system clock: MessageInfo's received_timestamp is on it)."""
        judge = self.judges[topic]
        judge.observe(time.time_ns(), self._writers(topic), self._matched(topic))
        return judge

    def _from_strangers(self, topic, joints, info):
        """True if this command is not applied: a stranger was on its topic when it was received,
        or its quarantine had not ended (core/command_sources.TopicJudge). Then the actuator holds
        0 V, and in lock-step the sample still counts as answered, so that the run goes on at
        0 V rather than stall."""
        if not self.sources.enforced:
            return False
        judge = self._judge(topic)
        self._follow(topic, judge)
        if judge.admits(info['received_timestamp']):
            return False
        self.foreign_commands += 1
        self._count_received(joints)
        return True

    def _follow(self, topic, judge):
        """Say when a topic's commands stop being applied, and when they drive again."""
        holding = judge.holding(time.time_ns())
        if holding and self.foreign.get(topic) != judge.cause:
            self.get_logger().error(
                f'{judge.cause} publish on {topic}, where only {", ".join(self.sources.allowed)} '
                f'(pinned: {self._pinned()}) may: no command received on it is applied while '
                f'they do, nor for {judge.quarantine_ns * 1e-9:g} s after; holding 0 V'
            )
            self.foreign[topic] = judge.cause
        elif not holding and topic in self.foreign:
            del self.foreign[topic]
            self.get_logger().info(f'no stranger on {topic} any more: its commands drive again')

    def recheck_strangers(self):
        """Strangers seen between commands, and topics whose quarantine has ended."""
        if self.sources.enforced:
            for topic in self.judges:
                self._follow(topic, self._judge(topic))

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
        self._count_received(values)

    def _count_received(self, joints):
        complete_before = all(self.received)
        for i in joints:
            self.received[i] = True
        complete = self.awaiting and all(self.received) and not complete_before
        if complete and self._published_at is not None:
            self.latencies.add(time.perf_counter_ns() - self._published_at)
        if complete:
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
            self.get_logger().warn(f'no valid command for {self.gate.timeout:g} s: holding 0 V')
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
        msg = ActuatorState()
        msg.header.stamp = self.stamp() if stamp is None else stamp
        msg.command_stale = bool(self.held_for_stale() if stale is None else stale)
        msg.name = list(self.names)
        msg.u_max = u_max
        msg.command = [float(x) for x in u]
        msg.applied = [float(x) for x in v]
        msg.disturbance = [float(x) for x in np.broadcast_to(phi, (self.n,))]
        msg.saturated = [bool(abs(x) >= u_max - 1e-9) for x in v]
        msg.held_for_strangers = bool(self.foreign)
        msg.commands_beyond_limit = self.gate.beyond_limit_count
        msg.late_samples = self.late_steps
        for pub, x in zip(self.pub_applied, v):
            pub.publish(Float64(data=float(x)))
        self.pub_actuator.publish(msg)

    def diagnostics(self):
        """(problems, level, values) of this node; subclasses extend it."""
        problems = []
        if self.timed_out:
            problems.append(f'no valid command for {self.gate.timeout:g} s: holding 0 V')
        if self.rejections:
            problems.append(f'{sum(self.rejections.values())} command(s) rejected')
        if self.gate.beyond_limit_count:
            problems.append(
                f'{self.gate.beyond_limit_count} command(s) beyond the command limit '
                f'of {self.gate.command_limit:g} V (the largest '
                f'{self.gate.largest_beyond_limit:g} V)'
            )
        problems += self.publishers_watch.problems()
        self.recheck_strangers()
        problems += [
            f'{cause} on {topic}: not among command_sources; holding 0 V'
            for topic, cause in self.foreign.items()
        ]
        values = {
            'sample': self.k,
            'time': f'{self.k * self.h:.3f}',
            'late_samples': self.late_steps,
            'samples_without_command': self.no_command_steps,
            'stale_command_episodes': self.stale_episodes,
            'timed_out': self.timed_out,
            'rejected_non_finite': self.rejections['non_finite'],
            'commands_beyond_limit': self.gate.beyond_limit_count,
            'rejected_malformed': self.rejections['malformed'],
            'commands_from_strangers_not_applied': self.foreign_commands,
            'command_sources': ', '.join(self.sources.allowed) or '(any node)',
        }
        level = (
            DiagnosticStatus.ERROR
            if self.foreign
            else DiagnosticStatus.WARN
            if problems
            else DiagnosticStatus.OK
        )
        return problems, level, values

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
        lat, err = self.latencies, self.period_errors
        if lat.max is None or err.max is None:
            return 'no samples'
        return (
            f'latency median {lat.quantile(0.5) * 1e-3:.0f} us, '
            f'p99 {lat.quantile(0.99) * 1e-3:.0f} us, '
            f'max {lat.max * 1e-3:.0f} us over {lat.count} samples; period error median '
            f'{err.quantile(0.5) * 1e-3:.0f} us, p99 {err.quantile(0.99) * 1e-3:.0f} us, '
            f'max {err.max * 1e-3:.0f} us; missed periods {self.missed_periods}'
        )

    def past_duration(self):
        return self.duration > 0 and (self.k + 1) * self.h > self.duration + 1e-9

    def on_shutdown(self):
        """Zero volts on the way out: what an amplifier is told when its driver stops."""
        for pub in self.pub_applied:
            pub.publish(Float64(data=0.0))
        self.get_logger().info('stopping: 0 V applied')
