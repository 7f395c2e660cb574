"""The reference firmware on simavr as a test fixture: built from firmware/ into the test's own
folder, run by fjedr_ros.rig.firmware_rig in a thread of the test, its UART on a
pseudo-terminal."""

import os
import shutil
import subprocess
import threading
import time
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
        from fjedr_ros.rig.firmware_rig import build_rig, harness_command, serve

        self.port = str(tmp_path / 'rig.pty')
        self.rig, section = build_rig(RIG_FILES)
        self.rig.keep_steps = True
        command = harness_command(
            firmware_dir, self.port, section['step'], section['analog_noise'], section['seed']
        )
        self.log_path = tmp_path / 'fjedr-simavr.log'
        self._log = open(self.log_path, 'w')
        self._stop: list = []
        self.status = None
        self.error = None
        self._thread = threading.Thread(target=self._serve, args=(serve, command), daemon=True)
        self._thread.start()
        deadline = time.monotonic() + 20
        while not os.path.islink(self.port):
            assert self._thread.is_alive(), (
                f'the harness ended: {self.error}; {self.log_path.read_text()}'
            )
            assert time.monotonic() < deadline, 'the harness did not open its port'
            time.sleep(0.01)

    def _serve(self, serve, command):
        try:
            self.status = serve(self.rig, command, self._stop, self._log)
        except Exception as exc:  # noqa: BLE001 - said by stop()
            self.error = exc

    def volts(self):
        """The armature voltage of every step so far, with the chip time at each step's end."""
        steps = list(self.rig.steps)
        return [s.t for s in steps], [s.volts for s in steps]

    def chip_time(self):
        return self.rig.t

    def wait_chip(self, seconds):
        """Let `seconds` of the chip's time pass (the harness trails the wall clock when the
        machine is busy: the chip's time is what its watchdog counts)."""
        until = self.rig.t + seconds
        deadline = time.monotonic() + 60 + 20 * seconds
        while self.rig.t < until:
            assert self._thread.is_alive(), f'the harness ended: {self.error}'
            assert time.monotonic() < deadline, 'the chip\'s time stood still'
            time.sleep(0.002)

    def stop(self):
        self._stop.append(1)
        self._thread.join(30)
        self._log.close()
        assert self.error is None, f'{self.error}; {self.log_path.read_text()}'
        return self.status
