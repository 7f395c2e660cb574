"""plant_simulator: the FJEDR plant of the core behind the rig's topics.

The topics and the command path are the actuator node's (actuator_node.py): the same as the
hardware bridge's, so a graph runs unchanged on either. The simulator adds its ground truth
(/fjedr/ground_truth/joint_states).

The plant is the clock of the graph: it publishes /clock with each sample's time, and the other
nodes run with use_sim_time. Timing `lockstep`: sample k is published, and the plant steps to k+1
only when every joint's command for k has come: deterministic, as fast as the graph allows. A
sample that nobody answers within a second is published again (nodes started late, or a message
sent before its subscription was matched), so the graph starts in any order. Timing `realtime`: a
wall-clock timer every sample_period; the commands that came since the previous sample are applied
at it, and after command_timeout without a valid command the voltage goes to zero. With a
controller in the graph the timer starts when the first sample is answered (5 s at most)."""

import sys
import time
from typing import NamedTuple, Optional

import numpy as np
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from ..core.config import PLANT_NODE
from ..core.builders import build_plant, build_sensor, initial_state
from ..core.threads import one_blas_thread
from ..recording.topics import ROBOT_DESCRIPTION
from .convert import joint_state
from .process import run_node
from .qos import DESCRIPTION_QOS, DURABLE_QOS
from ..recording.topics import GROUND_TRUTH
from .actuator_node import ActuatorNode

FIRST_ANSWER_WAIT = 5.0  # s real time waits for the controller's answer to the first sample


class PendingSample(NamedTuple):
    """The messages of the sample that awaits its commands: the controller's input (joints) goes
    out first, the rest when the plant is free (_publish_pending)."""

    clock: Clock
    truth: JointState
    motors: JointState
    joints: JointState


class PlantSimulator(ActuatorNode):
    hardware_id = 'fjedr_simulator'

    def __init__(self):
        super().__init__(PLANT_NODE)
        p = self.p
        self.plant = build_plant(p)
        self._blas_limit = one_blas_thread()  # held while the node runs (threads.py says why)
        self.sensor = build_sensor(p)
        self.lockstep = p['timing'] == 'lockstep'
        self.x = initial_state(self.plant, p)
        self.pub_truth = self.create_publisher(JointState, GROUND_TRUTH, DURABLE_QOS)
        if p['robot.model'] == 'urdf':  # for RViz or Foxglove to draw the arm from joint states
            self.pub_description = self.create_publisher(
                String, ROBOT_DESCRIPTION, DESCRIPTION_QOS
            )
            from ..core.urdf_robot import UrdfRobot

            assert isinstance(self.plant.robot, UrdfRobot)  # robot.model urdf builds one
            self.pub_description.publish(String(data=self.plant.robot.urdf))
            # chosen (and the compiled period built, on a cold cache) before the first sample
            self.get_logger().info(f'arm integrator: {self.plant.integrator}')
        self.held = False  # the actuator holds 0 V over this period (no command drives)
        self.pending: Optional[PendingSample] = (
            None  # the messages of the sample awaiting its commands
        )
        self.actuation = None  # what the actuator did at the previous sample, not yet published
        self.deferred = (
            False  # the pending sample's messages after its joint state are not out yet
        )
        self.progress = 0
        self._seen_progress = -1
        if self.lockstep:
            self.create_timer(1.0, self.reannounce)
        if p['autostart']:
            self.start()
        self.get_logger().info(
            f'{self.n} joint(s), {p["timing"]}, h = {self.h:g} s, '
            f'disturbance {p["disturbance.kind"]} ({p["disturbance.entry"]})'
        )

    # -- the sample cycle ------------------------------------------------------------------------
    def data_publishers(self):
        return [*super().data_publishers(), self.pub_truth]

    def start_sampling(self):
        self.publish_sample()
        if self.lockstep:
            return
        if self._controller_in_graph():
            # Real time runs once the loop is closed: sample 0 waits for its answer (published
            # again every 0.5 s), FIRST_ANSWER_WAIT s at most. Across two loaded hosts the first
            # command came most of a second after the start, the plant at 0 V meanwhile; the
            # simulated time can wait, a rig cannot.
            self.publish_deferred()
            self._first_answer_by = time.monotonic() + FIRST_ANSWER_WAIT
            self._next_offer = time.monotonic() + 0.5
            self._first_answer_wait = self.create_timer(0.05, self._await_first_answer)
        else:
            self._start_clock()

    def _controller_in_graph(self):
        return any(self.count_publishers(t) for t in self.command_subs)

    def _start_clock(self):
        if self.timer is None:
            self.start_timer(self.on_tick)

    def _await_first_answer(self):
        now = time.monotonic()
        if self.timer is None and now >= self._first_answer_by:
            self.get_logger().warning(
                f'no answer to the first sample within {FIRST_ANSWER_WAIT:g} s: real time starts '
                'without it'
            )
            self._start_clock()
        if self.timer is not None:
            self.destroy_timer(self._first_answer_wait)
            return
        if now >= self._next_offer:
            self._next_offer = now + 0.5
            self.deferred = True
            self._publish_pending()
            self.publish_deferred()

    def publish_sample(self):
        stamp = self.stamp()
        m = self.sensor.measure(self.x, self.h if self.k else 0.0)
        q, qd, th, thd, ia = self.plant.split(self.x)
        self.pending = PendingSample(
            clock=Clock(clock=stamp),
            truth=joint_state(stamp, self.names, q, qd),
            motors=joint_state(stamp, self.names, m.theta_m, m.theta_m_dot, ia),
            joints=joint_state(stamp, self.names, m.q, m.qdot),
        )
        self.progress += 1
        self.begin_sample()
        self._publish_pending()

    def _publish_pending(self):
        """The controller's input first. In lock-step the rest follows at once (the previous
        sample's actuator state, this sample's clock, truth and motor state), while the controller
        computes; in real time it waits until the commands are in (or the next tick), so that the
        plant is free to take them the moment they come."""
        assert self.pending is not None  # the sample just made
        self.pub_joints.publish(self.pending.joints)
        self.deferred = True
        if self.lockstep:
            self.publish_deferred()

    def publish_deferred(self):
        if not self.deferred:
            return
        self.deferred = False
        assert self.pending is not None  # deferred is set with a pending sample
        self._publish_actuation()
        self.pub_clock.publish(self.pending.clock)
        self.pub_truth.publish(self.pending.truth)
        self.pub_motors.publish(self.pending.motors)

    def _publish_actuation(self):
        if self.actuation is not None:
            self.publish_actuator(*self.actuation)
            self.actuation = None

    def reannounce(self):
        """Lock-step: publish the pending sample again if nothing has answered it for a second."""
        if (
            self.started
            and self.awaiting
            and not self.finished
            and self.progress == self._seen_progress
        ):
            self.get_logger().info(
                f'no commands yet for t = {self.k * self.h:g} s: publishing it again',
                throttle_duration_sec=5.0,
            )
            self.deferred = True
            self._publish_pending()
        self._seen_progress = self.progress

    def commands_complete(self):
        if self.lockstep:
            self.apply()
            self.step()
        else:
            self._start_clock()  # the first sample answered: real time begins
            self.publish_deferred()

    def on_tick(self):
        if self.finished:
            return
        self.tick_period()
        self.publish_deferred()
        if self.awaiting:
            if not all(self.received):
                self.count_incomplete()
            self.apply()
        self.step()

    def apply(self):
        """The actuator takes the commands for sample k: v_k = sat(u_k [- phi])."""
        t = self.k * self.h
        u = self.command_or_zero(timeout_applies=not self.lockstep)
        phi = self.plant.command_disturbance(t) + self.plant.armature_disturbance(t)
        self.u = u
        self.held = self.holding
        self.v = np.zeros(self.n) if self.held else self.plant.actuate(t, u)
        self.awaiting = False
        # published with the next sample, after its joint state (see _publish_pending)
        self.actuation = (u, self.v, phi, self.plant.u_max, self.stamp(), self.held_for_stale())

    def step(self):
        if self.past_duration():
            self.publish_deferred()
            self._publish_actuation()
            self.finished = True
            if self.timer is not None:
                self.timer.cancel()
            self.get_logger().info(
                f'finished at t = {self.k * self.h:g} s ({self.k + 1} samples, '
                f'{self.late_steps} late, {self.no_command_steps} without a command, '
                f'{sum(self.rejections.values())} commands rejected)'
            )
            if not self.lockstep:
                self.get_logger().info(f'timing: {self.timing_summary()}')
            return
        t = self.k * self.h
        self.x = (
            self.plant.advance_at_zero_volts(t, self.x, self.h)
            if self.held
            else self.plant.advance(t, self.x, self.u, self.h)
        )
        self.k += 1
        self.publish_sample()


def main(args=None):
    return run_node(PlantSimulator, PLANT_NODE, args)


if __name__ == '__main__':
    sys.exit(main())
