"""hardware_bridge: a real single-link (or n-channel) rig behind plant_simulator's topics.

It talks to the motor-controller board over a serial line (fjedr_ros.rig.protocol,
docs/hardware.md): every sample_period it requests a sample, turns the potentiometer counts into
radians with the calibration, publishes /clock, the joint and motor states, and, when the
controller has answered, sends the PWM duty for sat(u - phi) (phi with eq. (3)'s sign, applied once
per sample). The command path (rejection, stale-command timeout, zero volts on exit) is the plant
simulator's (actuator_node.py); there is no ground truth on a rig.

Faults go to zero volts and are reported on /diagnostics and in the log:
- the port vanishes or fails: the board's watchdog stops the motor; the bridge retries every
  reconnect_period and, once back, applies zero volts until a command answers a fresh sample;
- a reply that is garbage, partial, has a bad checksum or another sequence number: refused and
  counted; that sample is missed (no state is published for it) and the held duty stays;
- the board reports a flag (its watchdog tripped, a frame it refused, an amplifier fault): counted;
- the duty the board says it applies differs from the one sent: counted and warned.
"""

import sys
from collections import Counter
from typing import Optional

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rosgraph_msgs.msg import Clock

from ..core.actuator import Actuator
from ..core.config import BRIDGE_NODE
from ..core.builders import build_disturbance
from ..core.sensing import VelocityFilter
from ..rig.calibration import Calibration
from ..rig.link import DeviceError, DeviceLink
from .convert import joint_state
from .process import run_node
from .actuator_node import ActuatorNode


class HardwareBridge(ActuatorNode):
    hardware_id = 'fjedr_rig'

    def __init__(self):
        super().__init__(BRIDGE_NODE)
        p = self.p
        self.calibration = Calibration.from_parameters(p)
        self.actuator = Actuator(p['u_max'], build_disturbance(p))
        self.velocity = VelocityFilter(p['sensor.velocity_cutoff'])
        self.link: Optional[DeviceLink] = None
        self.link_error = 'not opened yet'
        # of links that are gone; the live link's are added
        self.counters: Counter[str] = Counter()
        self.device_flags: Counter[str] = Counter()
        self.reconnects = 0
        self.duty_mismatches = 0
        self.sent_duty = None  # the last duty sent, which the next sample should echo
        self.fresh_needed = False  # after a reconnect: zero volts until a fresh answer
        self.last_sampled_k = None
        self.deferred = None  # this sample's clock and motor state, sent after the duty
        self._next_connect = 0.0
        self.connect()
        self.create_timer(p['reconnect_period'], self.reconnect_when_idle)
        if p['autostart']:
            self.start()
        self.get_logger().info(
            f'{self.n} joint(s) on {p["port"]} at {p["baud"]} bit/s, h = {self.h:g} s, '
            f'disturbance {p["disturbance.kind"]} (added to the command)'
        )

    # -- the link ---------------------------------------------------------------------------------
    def _wall(self):
        return self.get_clock().now().nanoseconds * 1e-9

    def connect(self):
        p = self.p
        self._next_connect = self._wall() + p['reconnect_period']
        try:
            self.link = DeviceLink(
                p['port'], p['baud'], self.n, p['device_watchdog'], p['reply_timeout']
            )
        except DeviceError as exc:
            if str(exc) != self.link_error:
                self.get_logger().error(
                    f'{exc}; holding 0 V, retrying every {p["reconnect_period"]:g} s'
                )
            self.link_error = str(exc)
            return False
        info = self.link.info
        self.get_logger().info(
            f'board on {p["port"]}: protocol {info.version}, {info.channels} channel(s), '
            f'{info.adc_bits}-bit ADC, duty full scale {info.duty_full_scale}, '
            f'watchdog {info.watchdog_ms} ms'
        )
        if self.link_error != 'not opened yet':
            self.reconnects += 1
            self.fresh_needed = True
            self.get_logger().warn(
                'the board is back: zero volts until the controller answers a fresh sample'
            )
        self.link_error = ''
        self.sent_duty = None
        self.velocity.reset()
        return True

    def lose_link(self, exc):
        self.get_logger().error(
            f'lost the board: {exc}; holding 0 V (its watchdog stops the motor)'
        )
        if self.link is not None:
            self.counters.update(self.link.counters())
            self.link.close()
            self.link = None
        self.link_error = str(exc)
        self.fresh_needed = True
        self.awaiting = False
        self._next_connect = self._wall() + self.p['reconnect_period']
        self.publish_actuator(
            np.zeros(self.n),
            np.zeros(self.n),
            self.actuator.command_disturbance(self.k * self.h),
            self.actuator.u_max,
        )

    def reconnect_when_idle(self):
        """Before start (or after the run), keep trying to open the port so that it is reported."""
        if self.link is None and not (self.started and not self.finished):
            self.connect()

    # -- the sample cycle -------------------------------------------------------------------------
    def start_sampling(self):
        self.start_timer(self.on_tick)
        self.sample()

    def on_tick(self):
        if self.finished:
            return
        skipped = self.tick_period()
        self.publish_deferred()
        if self.awaiting:  # no complete answer this period: hold (or zero) the duty
            self.count_incomplete()
            self.apply()
        if self.past_duration():
            return self.finish()
        # the rig went on through the periods the timer skipped (the bridge stalled), its duty
        # held: those samples were missed, and this one is stamped with its own instant on the
        # wall clock's grid, so that each sample stands for the time it held (eq. (62)'s h)
        last = self.last_sample_index()
        missed = skipped if last is None else min(skipped, last - self.k - 1)
        self.missed_samples += missed
        self.k += 1 + missed
        self.sample()

    def sample(self):
        clock = Clock(clock=self.stamp())
        if self.link is None and self._wall() >= self._next_connect:
            self.connect()
        if self.link is None:
            self.missed_samples += 1
            return self.pub_clock.publish(clock)
        try:
            s = self.link.sample(self.k)
        except DeviceError as exc:
            self.pub_clock.publish(clock)
            return self.lose_link(exc)
        if s is None:
            self.pub_clock.publish(clock)
            self.missed_samples += 1
            self.warn(
                'missed',
                f'no valid reply for sample {self.k}: the duty is held ({self.link.counters()})',
            )
            return
        for name in s.flag_names():
            self.device_flags[name] += 1
            self.warn(
                ('flag', name), f'the board reports {name} ({self.device_flags[name]} so far)'
            )
        if (
            self.sent_duty is not None
            and 'watchdog' not in s.flag_names()
            and list(s.applied_duty) != self.sent_duty
        ):
            self.duty_mismatches += 1
            self.warn(
                'mismatch',
                f'the board applies duty {list(s.applied_duty)}, the bridge sent {self.sent_duty}',
            )
        theta_m, q = self.calibration.positions(s.motor_counts, s.joint_counts)
        dt = self.h * (self.k - self.last_sampled_k) if self.last_sampled_k is not None else 0.0
        self.last_sampled_k = self.k
        velocities = self.velocity.update(np.concatenate([q, theta_m]), dt, np.zeros(2 * self.n))
        stamp = self.stamp()
        self.begin_sample()
        # the controller's input first; the clock and the motor state once its command is sent
        self.pub_joints.publish(joint_state(stamp, self.names, q, velocities[: self.n]))
        self.deferred = (clock, joint_state(stamp, self.names, theta_m, velocities[self.n :]))

    def publish_deferred(self):
        if self.deferred is not None:
            clock, motors = self.deferred
            self.deferred = None
            self.pub_clock.publish(clock)
            self.pub_motors.publish(motors)

    def commands_complete(self):
        if self.fresh_needed:
            self.fresh_needed = False
            self.get_logger().info('a fresh command: applying commands again')
        self.apply()
        self.publish_deferred()
        if self.past_duration():
            # the last sample is answered: finish now, in the callback that published its actuator
            # state, so that a launcher stopping the graph on the last indexes finds the summary
            # logged
            self.finish()

    def apply(self):
        """sat(u_k - phi(t_k)) as a PWM duty, sent at once; zero when stale or not yet fresh."""
        self.awaiting = False
        t = self.k * self.h
        u = np.zeros(self.n) if self.fresh_needed else self.command_or_zero()
        held = self.fresh_needed or self.holding or self.link is None
        v = np.zeros(self.n) if held else self.actuator(t, u)
        full_scale = self.link.info.duty_full_scale if self.link else 1
        duty = self.calibration.duty(v, full_scale)
        applied = self.calibration.volts(duty, full_scale)
        if self.link is not None:
            try:
                self.link.send_duty(self.k, duty)
                self.sent_duty = [int(d) for d in duty]
            except DeviceError as exc:
                return self.lose_link(exc)
        self.publish_actuator(
            u, applied, self.actuator.command_disturbance(t), self.actuator.u_max
        )

    def finish(self):
        if self.finished:
            return
        self.publish_deferred()
        self.finished = True
        if self.timer is not None:
            self.timer.cancel()
        if self.link is not None:
            self.link.stop()
        self.get_logger().info(
            f'finished at t = {self.k * self.h:g} s ({self.k + 1} samples, {self.missed_samples} '
            f'missed, {self.late_steps} late, {self.no_command_steps} '
            'without a command); '
            'board stopped at 0 V'
        )
        self.get_logger().info(f'timing: {self.timing_summary()}; link: {self.link_counters()}')

    # -- health ---------------------------------------------------------------------------------
    def link_counters(self):
        total = Counter(self.counters)
        if self.link is not None:
            total.update(self.link.counters())
        return dict(total)

    def diagnostics(self):
        problems, level, values = super().diagnostics()
        if self.link is None:
            problems.insert(0, f'board not connected ({self.link_error}): holding 0 V')
            level = DiagnosticStatus.ERROR
        elif self.fresh_needed and self.started:
            problems.append('reconnected: 0 V until a fresh command')
        counters = self.link_counters()
        faults = sum(
            counters.get(k, 0)
            for k in ('skipped_bytes', 'out_of_order', 'missed_replies', 'malformed_payloads')
        )
        if faults or self.device_flags or self.duty_mismatches:
            problems.append(
                f'link faults: {faults} counted, board flags {dict(self.device_flags)}, '
                f'duty mismatches {self.duty_mismatches}'
            )
            level = max(level, DiagnosticStatus.WARN)
        values.update(
            {
                'port': self.p['port'],
                'connected': self.link is not None,
                'reconnects': self.reconnects,
                'missed_samples': self.missed_samples,
                'duty_mismatches': self.duty_mismatches,
            }
        )
        values.update({f'link_{k}': v for k, v in counters.items()})
        values.update({f'board_{k}': v for k, v in self.device_flags.items()})
        return problems, level, values

    def on_shutdown(self):
        if self.link is not None:
            self.link.stop()
            self.link.close()
        super().on_shutdown()


def main(args=None):
    return run_node(HardwareBridge, BRIDGE_NODE, args)


if __name__ == '__main__':
    sys.exit(main())
