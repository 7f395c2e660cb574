"""fjedr-rig-firmware: the reference firmware on simavr, its pins on the core plant, its UART on a
pseudo-terminal.

    fjedr-rig-firmware --params params/single_link.yaml --params params/rig_firmware.yaml \\
        --port /tmp/fjedr_rig [--firmware firmware/build]

The port is a symlink to the pseudo-terminal, so hardware_bridge opens it as it would /dev/ttyUSB0
(fjedr_ros.rig.firmware_rig says what is joined to what). `make firmware` builds the ELF and the
harness into firmware/build.
"""

import argparse
import os
import signal
import sys
from typing import List, Optional

from ..reports.json_lines import strict_json
from ..core.errors import ParameterError
from ..core.output_paths import output_file
from ..core.lifetime import stop_with_the_parent
from ..rig.firmware_rig import FirmwareRigError, build_rig, harness_command, serve

DEFAULT_FIRMWARE = os.environ.get('FJEDR_FIRMWARE', 'firmware/build')


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(
        prog='fjedr-rig-firmware', description=__doc__.split('\n\n')[0]
    )
    parser.add_argument(
        '--params',
        action='append',
        required=True,
        metavar='FILE',
        help='ROS 2 parameter files with plant_simulator (the physics) and rig_firmware sections',
    )
    parser.add_argument(
        '--port', required=True, help='path of the symlink to create for the pseudo-terminal'
    )
    parser.add_argument(
        '--firmware',
        default=DEFAULT_FIRMWARE,
        metavar='DIR',
        help='the folder with fjedr_board.elf and fjedr-simavr (default: $FJEDR_FIRMWARE or '
        'firmware/build)',
    )
    parser.add_argument(
        '--seed', type=int, help='seed of the analog noise (default: the parameter)'
    )
    parser.add_argument(
        '--truth',
        metavar='FILE',
        help="JSON lines: the link's true angle in the step each SAMPLE began (count, chip time)",
    )
    args = parser.parse_args(argv)
    stop_with_the_parent()  # a launcher killed outright leaves no board driving (core/lifetime.py)
    try:
        if args.truth:
            output_file(args.truth, '--truth')
        rig, section = build_rig(args.params, seed=args.seed)
        command = harness_command(
            args.firmware, args.port, section['step'], section['analog_noise'], section['seed']
        )
    except (ParameterError, FirmwareRigError) as exc:
        print(f'fjedr-rig-firmware: error: {exc}', file=sys.stderr)
        return 2
    stop: list = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(1))
    print(f'fjedr-rig-firmware: {" ".join(command)}', flush=True)
    truth_file = open(args.truth, 'w', encoding='utf-8') if args.truth else None
    if truth_file:
        rig.truth = lambda event: truth_file.write(strict_json(event)[0] + '\n')
    try:
        status = serve(rig, command, stop)
    except FirmwareRigError as exc:
        print(f'fjedr-rig-firmware: error: {exc}', file=sys.stderr)
        return 1
    finally:
        if truth_file:
            truth_file.close()
    print(f'fjedr-rig-firmware: stopped at {rig.t:.3f} s of chip time (harness status {status})')
    return 0 if status == 0 else 1


if __name__ == '__main__':
    sys.exit(main())
