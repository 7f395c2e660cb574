"""fjedr-calibrate: find the rig's potentiometer zeros and directions; write the calibration.

    fjedr-calibrate --port /dev/ttyUSB0 --out my_calibration.yaml
    fjedr-experiment --rig serial --params params/single_link.yaml --params params/rig.yaml \\
        --params my_calibration.yaml

fjedr_ros.rig.calibrate says how: zeros at rest hanging down, directions from a short pulse, gains
from the datasheets.
"""

import argparse
import sys
import time
from typing import List, Optional

import numpy as np
import yaml

from ..core.config import BRIDGE_NODE
from ..core.errors import ParameterError
from ..core.output_paths import output_file
from ..rig.calibrate import CalibrationError, calibrate
from ..rig.link import DeviceError, DeviceLink


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='fjedr-calibrate', description=__doc__.split('\n\n')[0])
    parser.add_argument('--port', required=True, help='the board\'s serial device')
    parser.add_argument('--baud', type=int, default=115200)
    parser.add_argument(
        '--gear-ratio',
        type=float,
        nargs='+',
        default=[1 / 30],
        metavar='R',
        help='r per joint (joint angle = r * motor angle; default 1/30)',
    )
    parser.add_argument(
        '--pot-degrees',
        type=float,
        default=340.0,
        help='electrical angle of the potentiometers (datasheet; default 340)',
    )
    parser.add_argument(
        '--amplifier-volts',
        type=float,
        default=12.0,
        help='armature volts at full duty (default 12)',
    )
    parser.add_argument('--pulse-volts', type=float, default=3.0)
    parser.add_argument('--pulse-seconds', type=float, default=0.3)
    parser.add_argument('--rest-timeout', type=float, default=30.0)
    parser.add_argument(
        '--out', help='write the calibration here (ROS 2 parameter file for hardware_bridge)'
    )
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    for name in ('pot_degrees', 'amplifier_volts', 'pulse_volts', 'pulse_seconds', 'rest_timeout'):
        if not getattr(args, name) > 0:
            parser.error(f'--{name.replace("_", "-")} must be positive')
    if any(not r > 0 for r in args.gear_ratio):
        parser.error('--gear-ratio must be positive')
    if args.pulse_volts > args.amplifier_volts:
        parser.error('--pulse-volts is more than the amplifier gives')
    if args.out:  # before the motor moves: a calibration is not measured to be lost
        try:
            output_file(args.out, '--out')
        except ParameterError as exc:
            print(f'fjedr-calibrate: error: {exc}', file=sys.stderr)
            return 2
    try:
        link = DeviceLink(args.port, args.baud, len(args.gear_ratio), 0.2, 0.05)
    except DeviceError as exc:
        print(f'fjedr-calibrate: error: {exc}', file=sys.stderr)
        return 1
    try:
        values, ratio = calibrate(
            link,
            args.gear_ratio,
            args.pot_degrees,
            args.amplifier_volts,
            args.pulse_volts,
            args.pulse_seconds,
            rest_timeout=args.rest_timeout,
        )
    except (CalibrationError, DeviceError) as exc:
        print(f'fjedr-calibrate: error: {exc}', file=sys.stderr)
        return 1
    finally:
        link.stop()
        link.close()
    text = yaml.safe_dump(
        {BRIDGE_NODE: {'ros__parameters': values}}, default_flow_style=None, sort_keys=False
    )
    if args.out:
        with open(args.out, 'w', encoding='utf-8') as f:
            f.write(
                f'# fjedr-calibrate on {args.port}, {time.strftime("%Y-%m-%d %H:%M")}; '
                f'potentiometer ratio check {np.round(ratio, 3).tolist()}\n' + text
            )
        print(f'calibration written to {args.out}')
    else:
        print(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
