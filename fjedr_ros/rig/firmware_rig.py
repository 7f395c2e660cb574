"""The core plant on the pins of the reference firmware, run on simavr (the library of
fjedr-rig-firmware).

`firmware/build/fjedr-simavr` runs the unchanged firmware ELF on simavr's ATmega328P with its UART
on a pseudo-terminal (the port hardware_bridge opens) and models no physics: each step of the
chip's time (`rig_firmware.step`) it asks this process for the potentiometers' wiper voltages and
tells it how long each H-bridge input was driven. Here the core's plant, the one every other path
uses, integrates that step with the armature voltage the pins gave:

    v = voltage_direction * amplifier_volts * (forward - reverse) / step     (driver enabled)

and the wipers follow the link and the gearbox output: V = zero_volts + direction *
volts_per_rad * angle, clipped to the reference. Until the firmware sends its first SAMPLE the link
rests at its initial position (on its support), as on the emulator: an experiment then starts
where the simulator's does. The step records are fixed little-endian structs (fjedr_simavr.c).
"""

import functools
import os
import struct
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..recording.packages import ament_share
from ..core.parameters import per_joint
from ..core.config import FIRMWARE_SECTION, PLANT_NODE, validate_node
from ..core.builders import build_plant, initial_state
from ..core.errors import ParameterError
from ..core.parameters import load_parameter_files
from ..core.plant import FJEDRPlant
from . import require_command_entry

ANALOG = struct.Struct('<2IB3x')  # wiper microvolts per ADC input, amplifier fault line
# cycle, step cycles, forward, reverse, awake, enabled, state, samples, the seq of SAMPLE frame
# number seq_of, seq_of
REPORT = struct.Struct('<Q4IBBHHH')
CPU_HZ = 16_000_000  # the ATmega328P's clock, as the harness sets it
CPU_RUNNING_STATES = (2, 3)  # simavr: cpu_Running, cpu_Sleeping
ELF = 'fjedr_board.elf'
HARNESS = 'fjedr-simavr'


class FirmwareRigError(RuntimeError):
    """The firmware or its harness cannot run, or stopped: the message says which file or what
    the chip did."""


@dataclass(frozen=True)
class AnalogSide:
    """What the chip's pins are wired to, per joint: potentiometers and the H-bridge."""

    reference_volts: float
    joint_volts_per_rad: np.ndarray
    joint_zero_volts: np.ndarray
    joint_direction: np.ndarray
    motor_volts_per_rad: np.ndarray
    motor_zero_volts: np.ndarray
    motor_direction: np.ndarray
    amplifier_volts: float
    voltage_direction: np.ndarray

    @classmethod
    def from_parameters(cls, p):
        a = functools.partial(per_joint, p)
        return cls(
            p['reference_volts'],
            a('joint_pot.volts_per_rad'),
            a('joint_pot.zero_volts'),
            a('joint_pot.direction'),
            a('motor_pot.volts_per_rad'),
            a('motor_pot.zero_volts'),
            a('motor_pot.direction'),
            p['amplifier_volts'],
            a('voltage_direction'),
        )

    def wipers(self, q, r_theta_m):
        """(joint, motor) wiper volts for the link angle q and the gearbox output r theta_m."""
        joint = self.joint_zero_volts + self.joint_direction * self.joint_volts_per_rad * q
        motor = self.motor_zero_volts + self.motor_direction * self.motor_volts_per_rad * r_theta_m
        return (
            np.clip(joint, 0.0, self.reference_volts),
            np.clip(motor, 0.0, self.reference_volts),
        )

    def armature(self, forward, reverse):
        """The armature voltage of a step whose inputs were driven these fractions of it."""
        return self.voltage_direction * self.amplifier_volts * (forward - reverse)


# The firmware's budget (docs/firmware.md), checked on simavr by test_firmware.py and measured by
# bench/firmware_budget.py: an Uno's 32 KiB of flash less its 512-byte bootloader; 2 KiB of RAM
# less 512 bytes kept for the stack (the deepest path, a SAMPLE reply inside the ADC's interrupt,
# needs under 100); at the paper's h = 10 ms (160,000 cycles) the protocol's exchange may take at
# most a tenth of the period, and the idle loop (the ADC's 16-fold oversampling) a quarter of the
# CPU.
FLASH_BUDGET = 32 * 1024 - 512
RAM_BUDGET = 2048 - 512
CYCLES_PER_EXCHANGE_BUDGET = 16_000
IDLE_LOAD_BUDGET = 0.25


@dataclass
class StepRecord:
    t: float  # chip time at the step's end, s
    volts: float  # the armature voltage over the step
    awake_cycles: int
    step_cycles: int
    samples: int  # SAMPLE frames sent so far


@dataclass(frozen=True)
class ExchangeBudget:
    exchanges: int  # SAMPLE frames sent over the steps measured
    idle_load: float  # the median step's awake fraction: the loop with nothing to say
    cycles_per_exchange: float  # awake cycles beyond idle, per exchange
    busiest_step_load: float


def exchange_budget(steps: Sequence[StepRecord], since: float = 0.0) -> ExchangeBudget:
    """What the CPU spent on the exchanges of the steps after chip time `since` (simavr's
    count)."""
    chosen = [s for s in steps if s.t > since]
    if len(chosen) < 2:
        raise ValueError(f'{len(chosen)} step(s) after t = {since} s: too few to measure')
    awake = np.array([s.awake_cycles for s in chosen], dtype=float)
    cycles = np.array([s.step_cycles for s in chosen], dtype=float)
    idle = float(np.median(awake))
    exchanges = chosen[-1].samples - chosen[0].samples
    extra = float(np.sum(awake - idle))
    return ExchangeBudget(
        exchanges,
        idle / float(np.median(cycles)),
        extra / max(exchanges, 1),
        float(np.max(awake / cycles)),
    )


def image_size(elf: Path, size_tool: str = 'avr-size') -> Tuple[int, int]:
    """(flash, static RAM) bytes of a firmware ELF: .text + .data, and .data + .bss + .noinit."""
    try:
        out = subprocess.run(
            [size_tool, '-A', str(elf)], capture_output=True, text=True, check=True
        ).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        raise FirmwareRigError(f'{size_tool} -A {elf} failed: {exc}') from None
    sections = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith('.') and parts[1].isdigit():
            sections[parts[0]] = int(parts[1])
    data = sections.get('.data', 0)
    return sections.get('.text', 0) + data, data + sections.get('.bss', 0) + sections.get(
        '.noinit', 0
    )


@dataclass
class FirmwareRig:
    """The plant behind the harness's pipe. `exchange` is one step; `run` loops until stopped."""

    plant: FJEDRPlant
    x: np.ndarray
    side: AnalogSide
    step: float
    amplifier_fault: bool = False  # the fault line (tests set it)
    held: bool = True
    t: float = 0.0
    steps: List[StepRecord] = field(default_factory=list)
    keep_steps: bool = False
    # called with {'sample': n, 'seq': the request's, 't': s, 'q': [rad], 'qd': [rad/s]}, the link
    # at the step the chip began its n-th SAMPLE, once the frame's seq is out
    truth: Optional[Callable[[dict], None]] = None
    _samples: int = 0
    _awaiting_seq: Dict[int, dict] = field(default_factory=dict)  # SAMPLE number -> its truth

    def analog(self):
        q, _, theta_m, _, _ = self.plant.split(self.x)
        joint, motor = self.side.wipers(q, self.plant.motors.gear_ratio * theta_m)
        volts = [joint[0], motor[0]]  # ADC0 the joint, ADC1 the motor (one channel)
        return ANALOG.pack(*(int(round(v * 1e6)) for v in volts), int(self.amplifier_fault))

    def advance(self, report):
        cycle, step_cycles, forward, reverse, awake, enabled, state, samples, seq, seq_of = report
        if state not in CPU_RUNNING_STATES:
            raise FirmwareRigError(f'the chip stopped (simavr state {state}) at {cycle} cycles')
        v = (
            self.side.armature(forward / step_cycles, reverse / step_cycles)
            if enabled
            else np.zeros(1)
        )
        if self.held and samples:
            self.held = False  # the first sample was sent: the run began
        if self.truth and samples != self._samples:
            q, qd = self.plant.split(self.x)[:2]
            self._awaiting_seq[samples] = {
                'sample': samples,
                't': round(self.t, 7),
                'q': [float(x) for x in q],
                'qd': [float(x) for x in qd],
            }
        if self.truth and seq_of in self._awaiting_seq:
            self.truth({**self._awaiting_seq.pop(seq_of), 'seq': seq})
        self._samples = samples
        dt = step_cycles / CPU_HZ  # the step's own length: its grid's, to an instruction
        if not self.held:
            self.x = self.plant.advance(self.t, self.x, v, dt)
        self.t += dt
        if self.keep_steps:
            self.steps.append(StepRecord(self.t, float(v[0]), awake, step_cycles, samples))


def missing_build(firmware_dir) -> Optional[str]:
    """What the firmware's build folder lacks, said with how to make it; None when it is whole."""
    missing = [name for name in (ELF, HARNESS) if not (Path(firmware_dir) / name).is_file()]
    if not missing:
        return None
    return (
        f'{Path(firmware_dir).resolve()} has no {" or ".join(missing)}: run `make firmware` '
        '(it needs '
        "Debian's gcc-avr, avr-libc and libsimavr-dev; `make system-packages` installs them)"
    )


def harness_command(
    firmware_dir: Path, port: str, step: float, noise_volts: float, seed: int
) -> List[str]:
    firmware_dir = Path(firmware_dir)
    missing = missing_build(firmware_dir)
    if missing:
        raise FirmwareRigError(missing)
    return [
        str(firmware_dir / HARNESS),
        '--elf',
        str(firmware_dir / ELF),
        '--port',
        port,
        '--step-us',
        str(int(round(step * 1e6))),
        '--noise-mv',
        repr(noise_volts * 1e3),
        '--seed',
        str(seed),
    ]


def serve(rig: FirmwareRig, command: Sequence[str], stop, log=None):
    """Run the harness and answer its steps until `stop` is set or it ends; its exit status."""
    # its own session: a launcher's SIGINT to this process group stops this loop, which then ends
    # the harness by closing its stdin (as this process dying would)
    process = subprocess.Popen(
        list(command),
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=log,
        bufsize=0,
        start_new_session=True,
    )
    assert process.stdin is not None and process.stdout is not None  # both are pipes, asked above
    to_chip, from_chip = process.stdin.fileno(), process.stdout.fileno()
    try:
        while not stop:
            os.write(to_chip, rig.analog())
            data = b''
            while len(data) < REPORT.size:
                # PEP 475: a signal to this process resumes the read; `stop` ends the loop after it
                chunk = os.read(from_chip, REPORT.size - len(data))
                if not chunk:
                    raise FirmwareRigError(
                        f'the harness ended (status {process.wait()}); see its log'
                    )
                data += chunk
            rig.advance(REPORT.unpack(data))
    finally:
        try:
            process.stdin.close()  # EOF: the harness removes its port and ends
        except OSError:
            pass
        try:
            status = process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            process.kill()
            status = process.wait()
    return status


def build_rig(paths, seed=None):
    """The plant of plant_simulator and the wiring of rig_firmware from the parameter files;
    also the section (for the harness's noise, step and seed)."""
    params = load_parameter_files(paths)
    sections = {}
    for node in (PLANT_NODE, FIRMWARE_SECTION):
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
    if plant.n != 1:
        raise ParameterError(
            f'{PLANT_NODE}.joint_names',
            f'has {plant.n} joints; the reference firmware drives one '
            '(an ATmega328P has one 16-bit timer for an H-bridge pair)',
        )
    f = dict(sections[FIRMWARE_SECTION])
    if seed is not None:
        f['seed'] = seed
    return FirmwareRig(plant, initial_state(plant, p), AnalogSide.from_parameters(f), f['step']), f


class RigThread:
    """A FirmwareRig served in a thread of this process (the tests' and the benchmarks' board):
    started, it waits for the harness's port; `wait_chip` lets the chip's own time pass."""

    def __init__(self, rig: FirmwareRig, command: Sequence[str], port: str, log_path: Path):
        import threading
        import time

        self.rig, self.port, self.log_path = rig, port, Path(log_path)
        self._log = open(self.log_path, 'w')
        self._stop: list = []
        self.status: Optional[int] = None
        self.error: Optional[BaseException] = None
        self._thread = threading.Thread(target=self._serve, args=(list(command),), daemon=True)
        self._thread.start()
        deadline = time.monotonic() + 20
        while not os.path.islink(port):
            if not self._thread.is_alive() or time.monotonic() > deadline:
                self._log.flush()
                raise FirmwareRigError(
                    f'the harness did not open {port}: {self.error}; {self.log_path.read_text()}'
                )
            time.sleep(0.01)

    def _serve(self, command):
        try:
            self.status = serve(self.rig, command, self._stop, self._log)
        except BaseException as exc:  # noqa: BLE001 - raised again by stop()
            self.error = exc

    def wait_chip(self, seconds: float) -> None:
        """Return once `seconds` of the chip's time have passed (the harness trails the wall clock
        on a busy machine: the chip's time is what its watchdog counts)."""
        import time

        until = self.rig.t + seconds
        deadline = time.monotonic() + 60 + 20 * seconds
        while self.rig.t < until:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise FirmwareRigError(
                    f'the chip\'s time stood still at {self.rig.t} s: {self.error}'
                )
            time.sleep(0.002)

    def stop(self) -> Optional[int]:
        """Stop the harness; its exit status. Raises what stopped the loop, if anything did."""
        self._stop.append(1)
        self._thread.join(30)
        self._log.close()
        if self.error is not None:
            raise FirmwareRigError(f'{self.error}; {self.log_path.read_text()}') from self.error
        return self.status


def start_in_thread(paths, firmware_dir: Path, port: str, log_path: Path) -> RigThread:
    """The rig of these parameter files on the firmware in firmware_dir, its steps kept."""
    rig, section = build_rig(paths)
    rig.keep_steps = True
    command = harness_command(
        firmware_dir, port, section['step'], section['analog_noise'], section['seed']
    )
    return RigThread(rig, command, port, log_path)
