"""metrics: the indexes, live over the configured window, on /fjedr/indexes (fjedr_msgs/Indexes).

Pairs the joint states (joint_state_topic; by default the simulator's ground truth), the reference
and the actuator's applied voltage of each sample by stamp (the reference: the latest one when not
on sim time), and feeds the core's IndexAccumulator. It publishes the indexes every 10 samples and
at every sample from the one that completes the window (which it logs as a table).
"""

import sys
from typing import Dict

import numpy as np
from fjedr_msgs.msg import ActuatorState, Indexes, Reference
from rclpy.node import Node
from sensor_msgs.msg import JointState

from ..core.config import METRICS_NODE
from ..core.metrics import INDEX_NAMES, IndexAccumulator, RunHealthAccumulator
from ..core.stamps import StampGate, Verdict
from .convert import time_from_ns
from .parameter_bridge import load_parameters
from .process import run_node
from .qos import DATA_QOS, DURABLE_QOS
from .readiness import ReadyWhenMatched
from .watch import PublisherWatch
from ..recording.messages import ns_from_time
from ..recording.topics import ACTUATOR, CLOCK, INDEXES, REFERENCE


class Metrics(Node):
    def __init__(self):
        super().__init__(METRICS_NODE)
        p = load_parameters(self, METRICS_NODE)
        self.names = p['joint_names']
        self.n = len(self.names)
        self.window = (p['window_start'], p['window_end'])
        # u_max is the plant's: a sample counts as saturated when the actuator says so
        self.acc = IndexAccumulator(self.n, None, 0.0, self.window)
        self.health = RunHealthAccumulator()  # over the whole run: the results must say so
        self.exact_pairing = bool(self.get_parameter('use_sim_time').value)
        self.states: Dict[int, JointState] = {}
        self.actuators: Dict[int, ActuatorState] = {}
        self.references: Dict[int, Reference] = {}
        self.latest_reference = None
        self.last_stamp = None
        # per stream: a forged or stray stamp never becomes the latest; a clock that went back
        # and stayed back (a new run) starts the indexes over
        self.gates = {
            id(store): StampGate() for store in (self.states, self.actuators, self.references)
        }
        self.rejected = 0
        self.done = False
        self.lost = 0
        self.samples = 0
        qos = DATA_QOS
        self.pub = self.create_publisher(Indexes, INDEXES, DURABLE_QOS)
        readers = [
            self.create_subscription(
                JointState, p['joint_state_topic'], lambda m: self.on(self.states, m), qos
            ),
            self.create_subscription(
                ActuatorState, ACTUATOR, lambda m: self.on(self.actuators, m), qos
            ),
            self.create_subscription(Reference, REFERENCE, self.on_reference, qos),
        ]
        self.ready = ReadyWhenMatched(self, readers)
        self.publishers_watch = PublisherWatch(
            self, {CLOCK: 'the plant', p['joint_state_topic']: 'the plant', ACTUATOR: 'the plant'}
        )

    def on_reference(self, msg):
        stamp = ns_from_time(msg.header.stamp)
        if self.gates[id(self.references)].ahead(stamp, self.get_clock().now().nanoseconds):
            return self.reject(REFERENCE, stamp)
        self.latest_reference = msg
        if self.exact_pairing:
            self.on(self.references, msg)
        else:
            self.match()

    def reject(self, topic, stamp):
        self.rejected += 1
        self.get_logger().warn(
            f'rejected a message on {topic}: its stamp {stamp * 1e-9:.9g} s is ahead of this '
            f'node\'s clock ({self.get_clock().now().nanoseconds * 1e-9:.9g} s): not a sample of '
            f'this run; {self.rejected} rejected so far',
            throttle_duration_sec=1.0,
        )

    def start_over(self, stamp):
        self.get_logger().warn(
            f'the clock went back to {stamp * 1e-9:g} s and stayed there: a new run; the '
            f'indexes start over'
        )
        self.acc = IndexAccumulator(self.n, None, 0.0, self.window)
        self.health = RunHealthAccumulator()
        for store in (self.states, self.actuators, self.references):
            store.clear()
        for gate in self.gates.values():
            gate.latest = None
            gate.behind.clear()
        self.last_stamp, self.done, self.samples = None, False, 0

    def on(self, store, msg):
        if list(msg.name) != self.names:
            self.get_logger().warn(
                f'ignored a message naming {list(msg.name)}', throttle_duration_sec=1.0
            )
            return
        stamp = ns_from_time(msg.header.stamp)
        verdict = self.gates[id(store)].check(stamp, self.get_clock().now().nanoseconds)
        if verdict is Verdict.AHEAD:
            return self.reject(msg.__class__.__name__, stamp)
        if verdict is Verdict.RESYNC and store is self.states:
            self.start_over(stamp)
            self.gates[id(store)].check(stamp, self.get_clock().now().nanoseconds)
        if self.last_stamp is not None and stamp <= self.last_stamp:
            return  # a sample already counted (a lock-step plant may publish a sample again)
        store[stamp] = msg
        self.match()

    def match(self):
        for stamp in sorted(set(self.states) & set(self.actuators)):
            ref = self.references.pop(stamp, None) if self.exact_pairing else self.latest_reference
            if ref is None:
                if not any(s > stamp for s in self.references):
                    return  # not here yet
                # a later reference came, so this one is lost: drop the sample rather than stall
                self.lost += 1
                self.get_logger().warn(
                    f'no reference for t = {stamp * 1e-9:g} s: sample dropped '
                    f'({self.lost} so far)',
                    throttle_duration_sec=1.0,
                )
                del self.states[stamp], self.actuators[stamp]
                continue
            state, act = self.states.pop(stamp), self.actuators.pop(stamp)
            self.add(
                stamp,
                np.array(ref.position) - np.array(state.position),
                np.array(act.applied),
                np.array(act.saturated, dtype=bool),
                act,
            )

    PUBLISH_EVERY = 10  # samples between Indexes messages (and the one that completes the window)

    def add(self, stamp, e, v, saturated, act):
        t = stamp * 1e-9
        # eq. (62)'s h, per sample: the time since the previous one (2 h after a missed sample;
        # the very first sample, with no interval known, stands for none)
        interval = 0.0 if self.last_stamp is None else (stamp - self.last_stamp) * 1e-9
        self.last_stamp = stamp
        self.acc.update(t, e, v, saturated, interval)
        stale, strangers = bool(act.command_stale), bool(act.held_for_strangers)
        if self.health.update(
            interval,
            stale,
            strangers,
            act.commands_beyond_limit,
            act.late_samples,
            act.missed_samples,
        ):
            episodes = self.health.stale if stale else self.health.strangers
            self.get_logger().warn(
                f'the plant holds 0 V for {episodes.cause} at t = {t:g} s (episode '
                f'{episodes.episodes}): the indexes of this run are no longer the '
                'controller\'s alone',
                throttle_duration_sec=1.0,
            )
        self.samples += 1
        complete = bool(self.acc.complete(t))
        # a message per sample would cost the graph more than the index computation; once the
        # window is complete every sample is published, so that a follower sees the run's end
        if complete or self.samples % self.PUBLISH_EVERY == 0:
            self.publish(t)

    def publish(self, t):
        complete = bool(self.acc.complete(t))
        msg = Indexes()
        msg.header.stamp = time_from_ns(self.last_stamp)
        msg.name = list(self.names)
        msg.window_start, msg.window_end = (float(w) for w in self.window)
        msg.sample_count = int(self.acc.count)
        msg.complete = complete
        health = self.health.health()
        msg.stale_command_episodes = health.stale_episodes
        msg.stale_command_seconds = health.stale_seconds
        msg.samples = health.samples
        msg.stranger_episodes = health.stranger_episodes
        msg.stranger_seconds = health.stranger_seconds
        msg.commands_beyond_limit = health.commands_beyond_limit
        msg.late_samples = health.late_samples
        msg.missed_samples = health.missed_samples
        if self.acc.count:
            for key, values in self.acc.result().items():
                setattr(msg, key, [float(x) for x in values])
        self.pub.publish(msg)
        if complete and not self.done:
            self.done = True
            rows = ', '.join(
                f'{k} = {[round(x, 6) for x in getattr(msg, k)]}' for k in INDEX_NAMES
            )
            self.get_logger().info(
                f'indexes over {self.window[0]:g} <= t <= {self.window[1]:g} s: {rows}'
                + ''.join(f'; {reason}' for reason in health.reasons())
            )


def main(args=None):
    return run_node(Metrics, METRICS_NODE, args)


if __name__ == '__main__':
    sys.exit(main())
