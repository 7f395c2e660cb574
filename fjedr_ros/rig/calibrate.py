"""Find the rig's potentiometer zeros and directions (the library of fjedr-calibrate).

With the bridge stopped and the link free to hang: (1) at zero volts, wait until the link is at
rest hanging down (q = 0, and with no gravity torque the coupling is undeflected, so theta_m = 0)
and take the mean counts as the zeros; (2) apply a short positive voltage pulse and take the sign
of each potentiometer's change as its direction (positive volts drive q positive by definition);
(3) the gains come from the potentiometers' electrical angle (datasheet) and the ADC's bits, the
motor's divided by the gear ratio, since its potentiometer is on the gearbox output. The two
potentiometers see nearly the same angle during the pulse (the coupling deflects little), so the
ratio of their changes checks the gains; a ratio far from 1 is reported."""

import math
import time

import numpy as np


class CalibrationError(RuntimeError):
    """The rig did not behave as calibration needs (it did not come to rest, or did not move)."""


def _collect(link, seconds, period, duty=None, seq0=0):
    """Sample for `seconds` of the board's own clock (each sample's device_time_us) at `period`,
    sending `duty` each time (None: zero). Returns (counts motor, counts joint) arrays and the next
    sequence number. The board's clock, not the wall's: a rig simulated slower than real time (the
    firmware on simavr on a busy machine) would otherwise be driven for less than `seconds`; a
    board whose clock stands is given up on after 10 x `seconds` + 10 s of the wall's."""
    motor: list[tuple] = []
    joint: list[tuple] = []
    seq = seq0
    first = None
    give_up = time.monotonic() + 10.0 * seconds + 10.0
    while time.monotonic() < give_up:
        s = link.sample(seq)
        if s is not None:
            first = s.device_time_us if first is None else first
            if ((s.device_time_us - first) & 0xFFFFFFFF) >= seconds * 1e6:  # a 32-bit clock
                return _arrays(motor, joint) + (seq + 1,)  # its seq used: the next one's is new
            motor.append(s.motor_counts)
            joint.append(s.joint_counts)
            link.send_duty(seq, duty if duty is not None else [0] * link.channels)
        seq += 1
        time.sleep(period)
    return _arrays(motor, joint) + (seq,)


def _arrays(motor, joint):
    return np.array(motor, dtype=float), np.array(joint, dtype=float)


def wait_for_rest(link, period, window, tolerance, timeout, seq):
    """Until two successive windows of `window` seconds have means within `tolerance` counts: a
    heavily damped link creeps to rest, and a spread test alone passes while it still creeps."""
    deadline = time.monotonic() + timeout
    previous = None
    while time.monotonic() < deadline:
        motor, joint, seq = _collect(link, window, period, seq0=seq)
        if len(joint) < 5:
            continue
        means = np.concatenate([motor.mean(axis=0), joint.mean(axis=0)])
        if previous is not None and np.all(np.abs(means - previous) < tolerance):
            return motor.mean(axis=0), joint.mean(axis=0), seq
        previous = means
    raise CalibrationError(
        f'the link did not come to rest within {timeout:g} s (its mean counts still moved more '
        f'than {tolerance:g} per {window:g} s): let it hang free, then run again'
    )


def calibrate(
    link,
    gear_ratio,
    pot_degrees,
    amplifier_volts,
    pulse_volts,
    pulse_seconds,
    period=0.01,
    rest_timeout=30.0,
    log=print,
):
    n = link.channels
    fs = link.info.duty_full_scale
    seq = 0
    log('waiting for the link to hang at rest at zero volts ...')
    motor_zero, joint_zero, seq = wait_for_rest(link, period, 1.0, 0.2, rest_timeout, seq)
    log(
        f'zeros: joint {joint_zero.round(1).tolist()} counts, '
        f'motor {motor_zero.round(1).tolist()} counts'
    )
    pulse = [round(pulse_volts / amplifier_volts * fs)] * n
    log(f'pulse: {pulse_volts:g} V (duty {pulse[0]} of {fs}) for {pulse_seconds:g} s')
    motor, joint, seq = _collect(link, pulse_seconds, period, pulse, seq)
    _collect(link, 0.05, period, None, seq)  # zero volts at once after the pulse
    if not len(joint):
        raise CalibrationError('no sample came during the pulse: check the link')
    d_joint, d_motor = joint[-1] - joint_zero, motor[-1] - motor_zero
    moved = np.minimum(np.abs(d_joint), np.abs(d_motor))
    if np.any(moved < 10):
        raise CalibrationError(
            f'the pulse moved the potentiometers by only {moved.tolist()} counts: give a '
            'larger --pulse-volts or --pulse-seconds, or check the amplifier'
        )
    gain = math.radians(pot_degrees) / 2**link.info.adc_bits
    ratio = np.abs(d_motor / d_joint)
    for i, r in enumerate(ratio):
        if abs(r - 1.0) > 0.1:
            log(
                f'warning: joint {i}: the motor potentiometer moved {r:.2f} times the joint '
                'one; with the same potentiometer on both they move alike: check --pot-degrees '
                'and the wiring'
            )
    return {
        'calibration': {
            'joint_gain': [gain] * n,
            'joint_zero': [float(x) for x in joint_zero.round(2)],
            'joint_direction': [float(np.sign(x)) for x in d_joint],
            'motor_gain': [gain / r for r in gear_ratio],
            'motor_zero': [float(x) for x in motor_zero.round(2)],
            'motor_direction': [float(np.sign(x)) for x in d_motor],
            'amplifier_volts': float(amplifier_volts),
            'voltage_direction': [1.0] * n,
        }
    }, ratio
