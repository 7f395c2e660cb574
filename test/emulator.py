"""The device emulator as a test fixture: fjedr-rig-emulator in its own process, on a
pseudo-terminal."""

import json
import os
import signal
import subprocess
import sys
import time

from conftest import PARAMS, SINGLE_LINK

RIG_FILES = [SINGLE_LINK, PARAMS / 'rig.yaml', PARAMS / 'rig_emulator.yaml']


class Emulator:
    def __init__(self, tmp_path, *args, params=()):
        self.port = str(tmp_path / 'rig.pty')
        self.log = tmp_path / 'duty.jsonl'
        cmd = [
            sys.executable,
            '-m',
            'fjedr_ros.cli.rig_emulator',
            '--port',
            self.port,
            '--log',
            str(self.log),
            *args,
        ]
        for f in [*RIG_FILES, *params]:
            cmd += ['--params', str(f)]
        self.out_path = tmp_path / 'emulator.out'
        self.out = open(self.out_path, 'w')
        self.proc = subprocess.Popen(
            cmd, stdout=self.out, stderr=subprocess.STDOUT, start_new_session=True
        )
        deadline = time.monotonic() + 20
        while not os.path.islink(self.port):
            assert self.proc.poll() is None, (tmp_path / 'emulator.out').read_text()
            assert time.monotonic() < deadline, 'the emulator did not open its port'
            time.sleep(0.05)

    def events(self):
        return [json.loads(line) for line in self.log.read_text().splitlines()]

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            self.proc.wait(10)
        self.out.close()
