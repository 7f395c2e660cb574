"""fjedr-rig-emulator: the core plant behind the board's protocol, on a pseudo-terminal.

    fjedr-rig-emulator --params params/single_link.yaml --params params/rig_emulator.yaml \\
        --port /tmp/fjedr_rig

The port is a symlink to the pseudo-terminal, so hardware_bridge opens it as it would /dev/ttyUSB0
(fjedr_ros.rig.emulator says what the board does). For tests and demonstrations: --inject KIND@N
corrupts the N-th sample reply; SIGUSR1 unplugs the board for --unplug-seconds; --log writes every
duty change (JSON lines).
"""

import argparse
import signal
import sys
from typing import List, Optional, Tuple

from ..reports.json_lines import strict_json
from ..core.errors import ParameterError
from ..core.lifetime import stop_with_the_parent
from ..core.output_paths import output_file
from ..rig.emulator import FAULTS, build_board, serve


def parse_fault(text: str) -> Tuple[int, str]:
    kind, _, number = text.partition('@')
    if kind not in FAULTS or not number.isdigit() or int(number) < 1:
        raise argparse.ArgumentTypeError(
            f'{text!r}: expected KIND@N with KIND one of {", ".join(FAULTS)} '
            'and N >= 1 (the N-th sample reply)'
        )
    return int(number), kind


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='fjedr-rig-emulator', description=__doc__.split('\n\n')[0]
    )
    parser.add_argument(
        '--params',
        action='append',
        required=True,
        metavar='FILE',
        help='ROS 2 parameter files with plant_simulator (the physics) and rig_emulator sections',
    )
    parser.add_argument(
        '--port', required=True, help='path of the symlink to create for the pseudo-terminal'
    )
    parser.add_argument('--log', metavar='FILE', help='write every duty change here (JSON lines)')
    parser.add_argument(
        '--truth',
        metavar='FILE',
        help="write the plant's true joint angles at each sample reply here (JSON lines: seq, t, "
        'q): what the potentiometers read, before the ADC and the calibration',
    )
    parser.add_argument(
        '--inject',
        action='append',
        type=parse_fault,
        default=[],
        metavar='KIND@N',
        help=f'corrupt the N-th sample reply; KIND: {", ".join(FAULTS)} (repeatable)',
    )
    parser.add_argument(
        '--unplug-seconds',
        type=float,
        default=1.0,
        help='how long SIGUSR1 unplugs the board (default 1 s)',
    )
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    stop_with_the_parent()  # a launcher killed outright leaves no board driving (core/lifetime.py)
    try:
        for option, path in (('--log', args.log), ('--truth', args.truth)):
            if path:
                output_file(path, option)
    except ParameterError as exc:
        print(f'fjedr-rig-emulator: error: {exc}', file=sys.stderr)
        return 2
    log_file = open(args.log, 'w', encoding='utf-8') if args.log else None
    truth_file = open(args.truth, 'w', encoding='utf-8') if args.truth else None

    def truth(event: dict) -> None:
        assert truth_file is not None
        truth_file.write(strict_json(event)[0] + '\n')  # buffered: 100 lines a second

    def log(event: dict) -> None:
        assert log_file is not None  # only given to the board when there is a file
        log_file.write(strict_json(event)[0] + '\n')
        log_file.flush()

    try:
        board = build_board(args.params, log=log if log_file else None)
    except ParameterError as exc:
        print(f'fjedr-rig-emulator: error: {exc}', file=sys.stderr)
        return 2
    board.faults = dict(args.inject)
    board.truth = truth if truth_file else None
    stop, unplug = [], []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(1))
    signal.signal(signal.SIGUSR1, lambda *_: unplug.append(1))
    try:
        serve(board, args.port, args.unplug_seconds, stop, unplug)
    finally:
        for f in (log_file, truth_file):
            if f:
                f.close()
    print(
        f'fjedr-rig-emulator: stopped; {board.replies} samples, '
        f'{board.reader.stats.as_dict()}, {board.counts}'
    )
    return 0


if __name__ == '__main__':
    sys.exit(main())
