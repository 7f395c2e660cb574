"""The core plant behind the motor-controller board's protocol, on a pseudo-terminal (the library
of fjedr-rig-emulator).

The port is a symlink to the pseudo-terminal, so hardware_bridge opens it as it would /dev/ttyUSB0.
The emulated board samples its potentiometers through an ADC (resolution, noise, clipping at the
rails), drives the plant with the PWM duty it was last given (converted to volts by its amplifier),
keeps a watchdog, and answers in real time: the plant integrates in wall-clock time in steps of
`rig_emulator.step`, and every event (a sample, a new duty, the watchdog) is resolved to that step.
Until the first sample request the plant is held at its initial state (as a link resting on its
support), so that an experiment through the emulator starts where the simulator's does.

For tests and demonstrations: --inject KIND@N corrupts the N-th sample reply (garbage before it,
a partial frame, a bad checksum, an old sequence number, or the reply sent twice) or makes it
report a board fault (`amplifier`: the amplifier's fault flag; `wrong_duty`: an echoed duty one
count off the one applied, as a board whose PWM register was overwritten would); SIGUSR1 unplugs
the board for --unplug-seconds (the port vanishes, then returns); --log writes every duty change
(JSON lines: device time, duty, volts, cause, and the seq of a DUTY frame), every duty frame
included.
"""

import functools
import os
import select
import sys
import time
import tty
from dataclasses import dataclass

import numpy as np

from ..recording.packages import ament_share
from ..core.parameters import per_joint
from ..core.config import EMULATOR_SECTION, PLANT_NODE, validate_node
from ..core.parameters import load_parameter_files
from ..core.builders import build_plant, initial_state
from ..core.errors import ParameterError
from . import protocol as proto
from . import require_command_entry

FAULTS = ('garbage', 'partial', 'bad_crc', 'old_seq', 'duplicate', 'amplifier', 'wrong_duty')


@dataclass(frozen=True)
class BoardModel:
    """What the board is, per channel: its potentiometers, ADC and amplifier."""

    adc_bits: int
    adc_noise: float
    joint_rad_per_count: np.ndarray
    joint_zero: np.ndarray
    joint_direction: np.ndarray
    motor_rad_per_count: np.ndarray  # of the gearbox output, r * theta_m
    motor_zero: np.ndarray
    motor_direction: np.ndarray
    amplifier_volts: float
    voltage_direction: np.ndarray
    duty_full_scale: int

    @classmethod
    def from_parameters(cls, p):
        a = functools.partial(per_joint, p)
        return cls(
            p['adc_bits'],
            p['adc_noise'],
            a('joint_pot.rad_per_count'),
            a('joint_pot.zero_count'),
            a('joint_pot.direction'),
            a('motor_pot.rad_per_count'),
            a('motor_pot.zero_count'),
            a('motor_pot.direction'),
            p['amplifier_volts'],
            a('voltage_direction'),
            p['duty_full_scale'],
        )


class EmulatedBoard:
    """The board's behaviour, bytes in and bytes out at given times: no I/O, so tests drive it."""

    def __init__(self, plant, x0, model, step, seed=0, log=None):
        self.plant, self.x, self.model, self.step = (
            plant,
            np.asarray(x0, dtype=float),
            model,
            float(step),
        )
        self.n = plant.n
        self.t = 0.0  # device time, s
        self.held = True  # the plant is held until the first sample request
        self.duty = np.zeros(self.n, dtype=int)
        self.watchdog = 0.1
        self.armed = False  # the watchdog runs while a nonzero duty may be applied
        self.last_duty_time = 0.0
        self.last_duty_seq = None
        self.flags = 0
        self.reader = proto.FrameReader(proto.host_frames(self.n))
        self._skipped = 0
        self.rng = np.random.default_rng(seed)
        self.log = log  # callable(event dict) or None
        self.truth = None  # callable(event dict) or None: the true q per reply
        self.replies = 0
        self.faults = {}  # reply number -> fault kind
        self.counts = {'duty_refused_sequence': 0, 'duty_refused_range': 0, 'malformed': 0}
        plant.advance(
            0.0, self.x, np.zeros(self.n), self.step
        )  # build the integrator now, not at the first sample

    # -- physics ---------------------------------------------------------------------------
    def volts(self):
        return (
            self.model.voltage_direction
            * self.duty
            / self.model.duty_full_scale
            * self.model.amplifier_volts
        )

    def advance_to(self, now):
        """Integrate up to `now` (device seconds) with the duty held; the watchdog acts on its
        step."""
        while self.t + self.step <= now + 1e-12:
            if self.armed and self.t - self.last_duty_time > self.watchdog:
                self._set_duty(np.zeros(self.n, dtype=int), 'watchdog')
                self.armed = False
                self.flags |= proto.FLAG_WATCHDOG
            if not self.held:
                self.x = self.plant.advance(self.t, self.x, self.volts(), self.step)
            self.t += self.step

    def counts_now(self):
        q, _, theta_m, _, _ = self.plant.split(self.x)
        m = self.model
        top = 2**m.adc_bits - 1

        def adc(angle, rad_per_count, zero, direction):
            c = zero + direction * angle / rad_per_count
            if m.adc_noise > 0:
                c = c + self.rng.normal(0.0, m.adc_noise, size=c.shape)
            return np.clip(np.rint(c), 0, top).astype(int)

        r = self.plant.motors.gear_ratio
        return (
            adc(r * theta_m, m.motor_rad_per_count, m.motor_zero, m.motor_direction),
            adc(q, m.joint_rad_per_count, m.joint_zero, m.joint_direction),
        )

    def _set_duty(self, duty, cause, seq=None):
        self.duty = np.asarray(duty, dtype=int)
        self.note(cause, seq)

    def note(self, cause, seq=None):
        """Log the duty in effect now, and why (a change, or an event such as an unplugging); a
        DUTY frame's with the sample it answers (`seq`), so that a run can be replayed
        (replay.py)."""
        if self.log:
            event = {
                't': round(self.t, 6),
                'duty': [int(d) for d in self.duty],
                'volts': [float(v) for v in self.volts()],
                'cause': cause,
            }
            if seq is not None:
                event['seq'] = int(seq)
            self.log(event)

    # -- protocol --------------------------------------------------------------------------
    def receive(self, data, now):
        """Handle bytes that arrived at `now`; returns the bytes to send back."""
        self.advance_to(now)
        out = b''
        for frame in self.reader.feed(data):
            try:
                out += self._handle(frame)
            except proto.ProtocolError:
                self.counts['malformed'] += 1
                self.flags |= proto.FLAG_BAD_FRAME
        if self.reader.stats.skipped_bytes != self._skipped:
            self._skipped = self.reader.stats.skipped_bytes
            self.flags |= proto.FLAG_BAD_FRAME
        return out

    def _handle(self, frame):
        m = self.model
        if frame.kind == proto.HELLO:
            watchdog_ms = proto.parse_hello(frame)
            self.watchdog = watchdog_ms / 1000.0
            self.last_duty_seq = None  # a new host session
            self._set_duty(np.zeros(self.n, dtype=int), 'hello')
            self.armed = False
            info = proto.DeviceInfo(
                proto.PROTOCOL_VERSION, self.n, m.adc_bits, m.duty_full_scale, watchdog_ms
            )
            return proto.hello_reply(info)
        if frame.kind == proto.SAMPLE_REQUEST:
            self.held = False
            return self._sample_reply(frame.seq)
        if frame.kind == proto.DUTY:
            duty = proto.parse_duty(frame, self.n)
            if self.last_duty_seq is not None and not proto.seq_newer(
                frame.seq, self.last_duty_seq
            ):
                self.counts['duty_refused_sequence'] += 1
                self.flags |= proto.FLAG_BAD_SEQUENCE
                return b''
            if any(abs(d) > m.duty_full_scale for d in duty):
                self.counts['duty_refused_range'] += 1
                self.flags |= proto.FLAG_DUTY_RANGE
                return b''
            self.last_duty_seq = frame.seq
            self.last_duty_time = self.t
            self.armed = True
            self._set_duty(np.array(duty, dtype=int), 'command', frame.seq)
            return b''
        if frame.kind == proto.STOP:
            self._set_duty(np.zeros(self.n, dtype=int), 'stop')
            self.armed = False
            return b''
        return b''

    def _sample_reply(self, seq):
        motor, joint = self.counts_now()
        if self.truth:
            q = self.plant.split(self.x)[0]
            self.truth({'seq': int(seq), 't': round(self.t, 6), 'q': [float(x) for x in q]})
        self.replies += 1
        fault = self.faults.pop(self.replies, None)
        flags = self.flags | (proto.FLAG_AMPLIFIER if fault == 'amplifier' else 0)
        echoed = self.duty + (1 if fault == 'wrong_duty' else 0)
        reply = proto.sample(
            proto.Sample(
                seq if fault != 'old_seq' else (seq - 1) & 0xFFFF,
                tuple(motor),
                tuple(joint),
                tuple(int(d) for d in echoed),
                flags,
                int(self.t * 1e6),
            )
        )
        self.flags = 0
        if fault == 'garbage':
            return bytes(self.rng.integers(0, 256, size=16, dtype=np.uint8)) + proto.SYNC + reply
        if fault == 'partial':
            return reply[: len(reply) // 2]
        if fault == 'bad_crc':
            return reply[:-1] + bytes([reply[-1] ^ 0xFF])
        if fault == 'duplicate':
            return reply + reply
        return reply


def open_pty():
    master, slave = os.openpty()
    tty.setraw(slave)
    return master, slave, os.ttyname(slave)


def _link(port, target):
    tmp = f'{port}.tmp{os.getpid()}'
    os.symlink(target, tmp)
    os.replace(tmp, port)


def serve(board, port, unplug_seconds, stop, unplug_requests, out=sys.stdout):
    """Serve the board on a pseudo-terminal linked at `port` until `stop` is set."""
    t0 = time.monotonic()
    now = lambda: time.monotonic() - t0  # noqa: E731
    master, slave, name = open_pty()
    _link(port, name)
    print(f'fjedr-rig-emulator: {board.n} channel(s) on {port} -> {name}', file=out, flush=True)
    try:
        while not stop:
            if unplug_requests:
                unplug_requests.clear()
                os.unlink(port)
                os.close(master)
                os.close(slave)
                board.note('unplugged')
                print(
                    f'fjedr-rig-emulator: unplugged for {unplug_seconds:g} s', file=out, flush=True
                )
                back = now() + unplug_seconds
                while now() < back and not stop:
                    board.advance_to(now())  # the plant goes on; the watchdog stops the motor
                    time.sleep(board.step)
                master, slave, name = open_pty()
                _link(port, name)
                board.note('plugged')
                print(
                    f'fjedr-rig-emulator: plugged in again on {port} -> {name}',
                    file=out,
                    flush=True,
                )
            ready, _, _ = select.select([master], [], [], board.step)
            if ready:
                try:
                    data = os.read(master, 4096)
                except OSError:
                    data = b''
                reply = board.receive(data, now())
                if reply:
                    os.write(master, reply)
            board.advance_to(now())
    finally:
        for fd in (master, slave):
            try:
                os.close(fd)
            except OSError:
                pass
        try:
            if os.path.islink(port):
                os.unlink(port)
        except OSError:
            pass


def build_board(paths, seed=None, log=None):
    params = load_parameter_files(paths)
    sections = {}
    for node in (PLANT_NODE, EMULATOR_SECTION):
        values, sources = params.section(node)
        if node not in params.values:
            raise ParameterError(
                node, 'has no section in the parameter files', ', '.join(map(str, paths))
            )
        sections[node] = validate_node(node, values, sources, ament_share)
    p = dict(sections[PLANT_NODE])
    require_command_entry(p, f'{PLANT_NODE}.disturbance.entry')
    p['disturbance.kind'] = 'none'  # a command-entry disturbance is the bridge's to add
    plant = build_plant(p)
    x0 = initial_state(plant, p)
    e = sections[EMULATOR_SECTION]
    return EmulatedBoard(
        plant,
        x0,
        BoardModel.from_parameters(e),
        e['step'],
        e['seed'] if seed is None else seed,
        log,
    )
