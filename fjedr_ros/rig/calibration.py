"""Counts to radians and volts to PWM duty: the rig's calibration, one entry per joint.

Positions: angle = direction * gain * (counts - zero_count). The joint potentiometer is on the
link; the motor potentiometer is on the gearbox output (a single-turn potentiometer cannot follow
the rotor through 30 turns), so its gain is in radians of rotor angle theta_m per count:
the potentiometer's radians per count divided by the gear ratio r.
Voltage: duty = direction * v / amplifier_volts * duty_full_scale, rounded, where amplifier_volts
is the armature voltage at full duty (the supply of a PWM H-bridge, 12 V on the paper's rig).
"""

from dataclasses import dataclass

import numpy as np

from ..core.parameters import per_joint


@dataclass(frozen=True)
class Calibration:
    joint_gain: np.ndarray  # rad per count
    joint_zero: np.ndarray  # counts at q = 0
    joint_direction: np.ndarray  # +1 or -1
    motor_gain: np.ndarray  # rad of theta_m per count
    motor_zero: np.ndarray  # counts at theta_m = 0
    motor_direction: np.ndarray
    amplifier_volts: float  # V at full duty
    voltage_direction: np.ndarray  # +1 or -1: the sign of duty that drives q positive

    @classmethod
    def from_parameters(cls, p):
        def a(name):
            return per_joint(p, f'calibration.{name}')

        return cls(
            a('joint_gain'),
            a('joint_zero'),
            a('joint_direction'),
            a('motor_gain'),
            a('motor_zero'),
            a('motor_direction'),
            float(p['calibration.amplifier_volts']),
            a('voltage_direction'),
        )

    def positions(self, motor_counts, joint_counts):
        """(theta_m, q) in radians from ADC counts."""
        m = np.asarray(motor_counts, dtype=float)
        j = np.asarray(joint_counts, dtype=float)
        return (
            self.motor_direction * self.motor_gain * (m - self.motor_zero),
            self.joint_direction * self.joint_gain * (j - self.joint_zero),
        )

    def duty(self, volts, full_scale):
        """The PWM duty for an armature voltage (already through the limiter), within full
        scale."""
        d = np.rint(
            self.voltage_direction
            * np.asarray(volts, dtype=float)
            / self.amplifier_volts
            * full_scale
        )
        return np.clip(d, -full_scale, full_scale).astype(int)

    def volts(self, duty, full_scale):
        """The armature voltage a duty applies: what the actuator really gets, after rounding."""
        return (
            self.voltage_direction
            * np.asarray(duty, dtype=float)
            / full_scale
            * self.amplifier_volts
        )
