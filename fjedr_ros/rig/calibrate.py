"""fjedr-calibrate: find the rig's potentiometer zeros and directions, and write the bridge's calibration.

    fjedr-calibrate --port /dev/ttyUSB0 --out my_calibration.yaml
    fjedr-experiment --rig serial --params params/single_link.yaml --params params/rig.yaml --params my_calibration.yaml

With the bridge stopped and the link free to hang: (1) at zero volts, wait until the link is at rest
hanging down (q = 0, and with no gravity torque the coupling is undeflected, so theta_m = 0) and
take the mean counts as the zeros; (2) apply a short positive voltage pulse and take the sign of
each potentiometer's change as its direction (positive volts drive q positive by definition);
(3) the gains come from the potentiometers' electrical angle (datasheet) and the ADC's bits, the
motor's divided by the gear ratio, since its potentiometer is on the gearbox output. The two
potentiometers see nearly the same angle during the pulse (the coupling deflects little), so the
ratio of their changes checks the gains; a ratio far from 1 is reported.
"""
import argparse
import math
import sys
import time

import numpy as np
import yaml

from ..core.config import BRIDGE_NODE
from .link import DeviceError, DeviceLink


class CalibrationError(RuntimeError):
    """The rig did not behave as calibration needs (it did not come to rest, or did not move)."""


def _collect(link, seconds, period, duty=None, seq0=0):
    """Sample for `seconds` at `period`, sending `duty` each time (None: zero). Returns (counts
    motor, counts joint) arrays and the next sequence number."""
    motor, joint = [], []
    seq = seq0
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        s = link.sample(seq)
        if s is not None:
            motor.append(s.motor_counts)
            joint.append(s.joint_counts)
            link.send_duty(seq, duty if duty is not None else [0] * link.channels)
        seq += 1
        time.sleep(period)
    return np.array(motor, dtype=float), np.array(joint, dtype=float), seq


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
    raise CalibrationError(f'the link did not come to rest within {timeout:g} s (its mean counts still moved more '
                           f'than {tolerance:g} per {window:g} s): let it hang free, then run again')


def calibrate(link, gear_ratio, pot_degrees, amplifier_volts, pulse_volts, pulse_seconds, period=0.01,
              rest_timeout=30.0, log=print):
    n = link.channels
    fs = link.info.duty_full_scale
    seq = 0
    log('waiting for the link to hang at rest at zero volts ...')
    motor_zero, joint_zero, seq = wait_for_rest(link, period, 1.0, 0.2, rest_timeout, seq)
    log(f'zeros: joint {joint_zero.round(1).tolist()} counts, motor {motor_zero.round(1).tolist()} counts')
    pulse = [round(pulse_volts / amplifier_volts * fs)] * n
    log(f'pulse: {pulse_volts:g} V (duty {pulse[0]} of {fs}) for {pulse_seconds:g} s')
    motor, joint, seq = _collect(link, pulse_seconds, period, pulse, seq)
    _collect(link, 0.05, period, None, seq)          # zero volts at once after the pulse
    if not len(joint):
        raise CalibrationError('no sample came during the pulse: check the link')
    d_joint, d_motor = joint[-1] - joint_zero, motor[-1] - motor_zero
    moved = np.minimum(np.abs(d_joint), np.abs(d_motor))
    if np.any(moved < 10):
        raise CalibrationError(f'the pulse moved the potentiometers by only {moved.tolist()} counts: give a '
                               'larger --pulse-volts or --pulse-seconds, or check the amplifier')
    gain = math.radians(pot_degrees) / 2 ** link.info.adc_bits
    ratio = np.abs(d_motor / d_joint)
    for i, r in enumerate(ratio):
        if abs(r - 1.0) > 0.1:
            log(f'warning: joint {i}: the motor potentiometer moved {r:.2f} times the joint one; with the same '
                'potentiometer on both they move alike: check --pot-degrees and the wiring')
    return {'calibration': {
        'joint_gain': [gain] * n, 'joint_zero': [float(x) for x in joint_zero.round(2)],
        'joint_direction': [float(np.sign(x)) for x in d_joint],
        'motor_gain': [gain / r for r in gear_ratio], 'motor_zero': [float(x) for x in motor_zero.round(2)],
        'motor_direction': [float(np.sign(x)) for x in d_motor],
        'amplifier_volts': float(amplifier_volts), 'voltage_direction': [1.0] * n,
    }}, ratio


def main(argv=None):
    parser = argparse.ArgumentParser(prog='fjedr-calibrate', description=__doc__.split('\n\n')[0])
    parser.add_argument('--port', required=True, help='the board\'s serial device')
    parser.add_argument('--baud', type=int, default=115200)
    parser.add_argument('--gear-ratio', type=float, nargs='+', default=[1 / 30], metavar='R',
                        help='r per joint (joint angle = r * motor angle; default 1/30)')
    parser.add_argument('--pot-degrees', type=float, default=340.0,
                        help='electrical angle of the potentiometers (datasheet; default 340)')
    parser.add_argument('--amplifier-volts', type=float, default=12.0, help='armature volts at full duty (default 12)')
    parser.add_argument('--pulse-volts', type=float, default=3.0)
    parser.add_argument('--pulse-seconds', type=float, default=0.3)
    parser.add_argument('--rest-timeout', type=float, default=30.0)
    parser.add_argument('--out', help='write the calibration here (ROS 2 parameter file for hardware_bridge)')
    args = parser.parse_args(argv)
    for name in ('pot_degrees', 'amplifier_volts', 'pulse_volts', 'pulse_seconds', 'rest_timeout'):
        if not getattr(args, name) > 0:
            parser.error(f'--{name.replace("_", "-")} must be positive')
    if any(not r > 0 for r in args.gear_ratio):
        parser.error('--gear-ratio must be positive')
    if args.pulse_volts > args.amplifier_volts:
        parser.error('--pulse-volts is more than the amplifier gives')
    try:
        link = DeviceLink(args.port, args.baud, len(args.gear_ratio), 0.2, 0.05)
    except DeviceError as exc:
        print(f'fjedr-calibrate: error: {exc}', file=sys.stderr)
        return 1
    try:
        values, ratio = calibrate(link, args.gear_ratio, args.pot_degrees, args.amplifier_volts, args.pulse_volts,
                                  args.pulse_seconds, rest_timeout=args.rest_timeout)
    except (CalibrationError, DeviceError) as exc:
        print(f'fjedr-calibrate: error: {exc}', file=sys.stderr)
        return 1
    finally:
        link.stop()
        link.close()
    text = yaml.safe_dump({BRIDGE_NODE: {'ros__parameters': values}}, default_flow_style=None, sort_keys=False)
    if args.out:
        with open(args.out, 'w', encoding='utf-8') as f:
            f.write(f'# fjedr-calibrate on {args.port}, {time.strftime("%Y-%m-%d %H:%M")}; '
                    f'potentiometer ratio check {np.round(ratio, 3).tolist()}\n' + text)
        print(f'calibration written to {args.out}')
    else:
        print(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
