"""The reference firmware's budget, measured on simavr beside what docs/firmware.md allows.

    python bench/firmware_budget.py [--exchanges 500] [--write docs/firmware_budget.md]

Builds firmware/ into a scratch folder, reads its flash and RAM from avr-size, then runs it on
simavr behind the project's DeviceLink: one exchange (SAMPLE_REQUEST, SAMPLE, DUTY) every 10 ms
of the chip's time, as hardware_bridge at the paper's h. simavr counts the CPU's awake cycles per
1 ms step; an exchange's cost is what the steps spent beyond the idle loop's median. The wall
clock's figures (the exchange as the host saw it) are the harness's pacing on this machine, not
the chip's, and are given for what they are.
"""

import argparse
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from benchlib import publish  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
FILES = [REPO / 'params' / f for f in ('single_link.yaml', 'rig.yaml', 'rig_firmware.yaml')]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--exchanges', type=int, default=500)
    parser.add_argument('--write', metavar='FILE')
    args = parser.parse_args()
    from fjedr_ros.rig import firmware_rig as fw
    from fjedr_ros.rig.link import DeviceLink

    scratch = Path(tempfile.mkdtemp(prefix='fjedr-firmware-'))
    made = subprocess.run(
        ['make', '-C', str(REPO / 'firmware'), f'BUILD={scratch}'], capture_output=True, text=True
    )
    if made.returncode:
        sys.exit(f'make firmware failed:\n{made.stdout}{made.stderr}')
    flash, ram = fw.image_size(scratch / fw.ELF)
    board = fw.start_in_thread(FILES, scratch, str(scratch / 'rig.pty'), scratch / 'harness.log')
    link = DeviceLink(board.port, 115200, 1, 1.0, 0.5)
    t0 = board.rig.t
    wall = []
    for seq in range(args.exchanges):
        started = time.monotonic()
        if link.sample(seq) is None:
            sys.exit(f'sample {seq} was not answered: {link.counters()}')
        wall.append(time.monotonic() - started)
        link.send_duty(seq, [(-1) ** seq * 300])
        board.wait_chip(0.01)
    budget = fw.exchange_budget(board.rig.steps, t0)
    link.close()
    board.stop()
    wall_ms = np.array(wall) * 1e3
    period = 0.01 * fw.CPU_HZ
    cost = budget.cycles_per_exchange

    def row(figure, measured, allowed, share=''):
        return f'| {figure} | {measured} | {allowed} | {share} |'

    lines = [
        f'{platform.machine()}, Python {platform.python_version()}, {time.strftime("%Y-%m-%d")}; '
        f'avr-gcc -Os, ATmega328P at 16 MHz on simavr; {budget.exchanges} exchanges, one per '
        '10 ms of chip time',
        '',
        '| figure | measured | budget | of the budget |',
        '|---|---:|---:|---:|',
        row(
            'flash (.text + .data)',
            f'{flash} B',
            f'{fw.FLASH_BUDGET} B',
            f'{100 * flash / fw.FLASH_BUDGET:.1f} %',
        ),
        row(
            'static RAM (.data + .bss)',
            f'{ram} B',
            f'{fw.RAM_BUDGET} B',
            f'{100 * ram / fw.RAM_BUDGET:.1f} %',
        ),
        row(
            'cycles per exchange',
            f'{cost:.0f}',
            fw.CYCLES_PER_EXCHANGE_BUDGET,
            f'{100 * cost / fw.CYCLES_PER_EXCHANGE_BUDGET:.1f} %',
        ),
        row(
            'that, of a 10 ms period',
            f'{100 * cost / period:.2f} %',
            f'{100 * fw.CYCLES_PER_EXCHANGE_BUDGET / period:.0f} %',
        ),
        row(
            'idle load (ADC oversampling, clock)',
            f'{100 * budget.idle_load:.1f} %',
            f'{100 * fw.IDLE_LOAD_BUDGET:.0f} %',
            f'{100 * budget.idle_load / fw.IDLE_LOAD_BUDGET:.1f} %',
        ),
        row('busiest 1 ms step', f'{100 * budget.busiest_step_load:.1f} % awake', ''),
        '',
        '- the exchange as this host saw it (pseudo-terminal, the harness paced to the wall '
        f'clock): median {np.median(wall_ms):.2f} ms, p99 {np.percentile(wall_ms, 99):.2f} ms, '
        f'max {wall_ms.max():.2f} ms; on the line, 27 bytes take 2.30 ms at the Uno\'s '
        '117,647 bit/s, 2.52 ms on simavr 1.6 (11 bits a byte)',
    ]
    publish(lines, args.write, "The reference firmware's budget, on simavr", 'firmware_budget.py')


if __name__ == '__main__':
    main()
