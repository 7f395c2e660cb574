"""The reference firmware on simavr as a test fixture: built from firmware/ into the test's own
folder, run by fjedr_ros.rig.firmware_rig in a thread of the test, its UART on a
pseudo-terminal."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from conftest import PARAMS, REPO, SINGLE_LINK

RIG_FILES = [SINGLE_LINK, PARAMS / 'rig.yaml', PARAMS / 'rig_firmware.yaml']
TOOLS = {'avr-gcc': 'gcc-avr', 'avr-size': 'binutils-avr', 'pkg-config': 'pkg-config'}
HEADERS = {
    '/usr/lib/avr/include/avr/io.h': 'avr-libc',
    '/usr/include/simavr/sim_avr.h': 'libsimavr-dev',
}


def build(folder: Path) -> subprocess.CompletedProcess:
    """`make -C firmware` into folder, from nothing (a test's own build: never a stale one). Skips,
    naming the Debian packages, only where the toolchain is not installed (tools/system_packages.sh
    installs it where it can)."""
    missing = sorted(
        {pkg for tool, pkg in TOOLS.items() if shutil.which(tool) is None}
        | {pkg for header, pkg in HEADERS.items() if not os.path.exists(header)}
    )
    if missing:
        pytest.skip(
            f'the firmware needs Debian\'s {", ".join(missing)}: `make system-packages` as root '
            'installs them'
        )
    return subprocess.run(
        ['make', '-C', str(REPO / 'firmware'), f'BUILD={folder}'],
        capture_output=True,
        text=True,
        timeout=300,
    )


class Chip:
    """The firmware on simavr behind `port`, the core's plant on its pins; `rig.steps` holds what
    the chip did each step of its time (the armature voltage its pins gave, its awake cycles)."""

    def __init__(self, tmp_path, firmware_dir):
        from fjedr_ros.rig.firmware_rig import start_in_thread

        self.port = str(tmp_path / 'rig.pty')
        self.board = start_in_thread(
            RIG_FILES, firmware_dir, self.port, tmp_path / 'fjedr-simavr.log'
        )
        self.rig = self.board.rig
        self.wait_chip = self.board.wait_chip

    def volts(self):
        """The armature voltage of every step so far, with the chip time at each step's end."""
        steps = list(self.rig.steps)
        return [s.t for s in steps], [s.volts for s in steps]

    def chip_time(self):
        return self.rig.t

    def stop(self):
        return self.board.stop()
