"""The reference firmware (firmware/), built here and run unchanged on simavr's ATmega328P: the
protocol round trip, the watchdog, the faults the emulator's tests inject, its budget.

Every check of time is made in the chip's time (the harness's steps, the SAMPLE's device time),
never by how fast this process heard of it: the harness trails the wall clock on a busy machine.
The host's side is the project's own DeviceLink and protocol module, so a frame the firmware gets
wrong fails here as it would fail hardware_bridge."""

import struct

import numpy as np
import pytest

from conftest import REPO
from firmware import RIG_FILES, Chip, build
from fjedr_ros.core.config import BRIDGE_NODE, ExperimentConfig
from fjedr_ros.rig import firmware_rig
from fjedr_ros.rig import protocol as proto
from fjedr_ros.rig.calibration import Calibration
from fjedr_ros.rig.link import DeviceLink

FULL_SCALE = 1000
STEP = 0.001  # rig_firmware.step: the chip's time per exchange with the plant
LONG_WATCHDOG = 2.0  # s: the tests of faults must not trip it when this process is slow
ONE_CYCLE = 12.0 / 16000  # V: one clock cycle of full drive in a step of 16,000
REPLY_TIMEOUT = 0.5  # s: a lost reply here is a firmware fault, not a busy machine


@pytest.fixture(scope='module')
def firmware_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp('firmware_build')
    made = build(folder)
    assert made.returncode == 0, made.stdout + made.stderr
    return folder, made


@pytest.fixture
def chip(tmp_path, firmware_dir):
    c = Chip(tmp_path, firmware_dir[0])
    yield c
    c.stop()


def _link(chip, watchdog=LONG_WATCHDOG):
    return DeviceLink(chip.port, 115200, 1, watchdog, REPLY_TIMEOUT)


def _sample(link, seq):
    s = link.sample(seq)
    assert s is not None, (
        f'sample {seq} was not answered within {REPLY_TIMEOUT} s: {link.counters()}'
    )
    return s


def _volts_since(chip, t0):
    """The armature voltage of every whole step after chip time t0."""
    times, volts = chip.volts()
    return np.array([v for t, v in zip(times, volts) if t - STEP > t0])


# -- the build ------------------------------------------------------------------------------------
def test_the_firmware_builds_without_a_warning_within_its_flash_and_ram(firmware_dir):
    folder, made = firmware_dir
    assert 'warning' not in (made.stdout + made.stderr).lower(), made.stderr
    assert (
        '-Werror' in (REPO / 'firmware' / 'Makefile').read_text()
    )  # a warning would fail the build
    flash, ram = firmware_rig.image_size(folder / firmware_rig.ELF)
    assert 1000 < flash <= firmware_rig.FLASH_BUDGET and 50 < ram <= firmware_rig.RAM_BUDGET, (
        flash,
        ram,
    )
    assert (folder / 'fjedr_board.hex').read_text().startswith(':')


# -- the protocol --------------------------------------------------------------------------------
# the first 12-bit reading of every input: 16 conversions of each of the 2 at 13 ADC clocks of 8 us
# (the first 25), from the reset
FIRST_READING_US = (25 + (2 * 16 - 1) * 13) * 8


def test_a_sample_asked_for_at_the_reset_reports_a_reading_made(tmp_path, firmware_dir):
    """A SAMPLE_REQUEST sent the moment the chip starts, before its first reading of every input
    is made, is answered once it is, with the rig's angle: never with the 0 counts of no reading.
    (A loaded machine once let the first request come that early; the board said -1.48 rad for
    1.26.)"""
    import os
    import threading
    import time

    import serial

    port, asked = str(tmp_path / 'rig.pty'), {}

    def ask_at_once():
        deadline = time.monotonic() + 30
        while not os.path.islink(port) and time.monotonic() < deadline:
            time.sleep(0.0002)
        asked['port'] = serial.Serial(port, 115200, timeout=0)
        asked['port'].write(proto.encode(proto.SAMPLE_REQUEST, 7))

    asker = threading.Thread(target=ask_at_once, daemon=True)
    asker.start()
    chip = Chip(tmp_path, firmware_dir[0])
    try:
        asker.join(30)
        reader, frames = proto.FrameReader(proto.device_frames(1)), []
        until = chip.chip_time() + 0.5  # of the chip's time: it trails a busy machine's clock
        while not frames and chip.chip_time() < until:
            frames += [f for f in reader.feed(asked['port'].read(64)) if f.kind == proto.SAMPLE]
            chip.wait_chip(0.001)
        assert frames, 'no SAMPLE within 0.5 s of the chip\'s time'
        first = proto.parse_sample(frames[0], 1)
    finally:
        asked['port'].close()
        chip.stop()
    assert first.seq == 7 and first.device_time_us >= FIRST_READING_US, first
    rest = ExperimentConfig.from_files(RIG_FILES).nodes['plant_simulator']['initial.positions']
    cal = Calibration.from_parameters(ExperimentConfig.from_files(RIG_FILES).nodes[BRIDGE_NODE])
    _, q = cal.positions(first.motor_counts, first.joint_counts)
    assert abs(q[0] - rest[0]) < 3 * cal.joint_gain[0], (first, q, rest)


def test_hello_sample_and_duty_round_trip_and_the_pins_give_the_duty_reported(chip):
    link = _link(chip)
    assert link.info == proto.DeviceInfo(
        version=1,
        channels=1,
        adc_bits=12,
        duty_full_scale=FULL_SCALE,
        watchdog_ms=round(LONG_WATCHDOG * 1000),
    )
    # the plant rests on its support until the first SAMPLE leaves the chip (then it falls)
    q_true, _, theta_true, _, _ = chip.rig.plant.split(chip.rig.x.copy())
    first = _sample(link, 0)
    assert first.applied_duty == (0,) and first.flags == 0
    # the readings, through the bridge's calibration in params/rig_firmware.yaml, are the plant's
    # angles at rest to within 3 counts (noise of 0.5 count, rounding)
    cal = Calibration.from_parameters(ExperimentConfig.from_files(RIG_FILES).nodes[BRIDGE_NODE])
    theta_m, q = cal.positions(first.motor_counts, first.joint_counts)
    assert abs(q[0] - q_true[0]) < 3 * cal.joint_gain[0], (q, q_true)
    assert abs(theta_m[0] - theta_true[0]) < 3 * cal.motor_gain[0], (theta_m, theta_true)

    for seq, duty, volts in ((1, 250, 3.0), (2, -FULL_SCALE, -12.0), (3, FULL_SCALE, 12.0)):
        link.send_duty(seq - 1, [duty])
        chip.wait_chip(0.003)  # the frame's 10 bytes take 1 ms on the line
        t0 = chip.chip_time()
        chip.wait_chip(0.01)
        s = _sample(link, seq)
        assert s.applied_duty == (duty,) and s.flags == 0, s
        # the pins were driven the duty every whole step, to the clock cycle (the harness reports
        # whole cycles of a step that may end an instruction's cycles late): 16 kHz PWM, integrated
        assert np.all(np.abs(_volts_since(chip, t0) - volts) <= ONE_CYCLE), _volts_since(chip, t0)
    t0 = chip.chip_time()
    link.stop()
    chip.wait_chip(0.003)
    assert _sample(link, 4).applied_duty == (0,)
    assert np.all(_volts_since(chip, t0 + 0.002) == 0.0)
    # the device's clock is the chip's: the SAMPLE's time lies between the chip's times before the
    # request and after the reply (each known to the end of a 1 ms step)
    before = chip.chip_time()
    device = _sample(link, 5).device_time_us / 1e6
    assert before - STEP <= device <= chip.chip_time() + STEP, (before, device, chip.chip_time())
    link.close()


def test_the_watchdog_zeroes_the_duty_50_ms_after_the_last_duty_frame(chip):
    link = _link(chip, watchdog=0.05)
    _sample(link, 0)
    link.send_duty(0, [500])
    chip.wait_chip(0.2)
    s = _sample(link, 1)
    assert s.applied_duty == (0,) and s.flags & proto.FLAG_WATCHDOG, s
    # 6 V for the watchdog's 50 ms of chip time, from the frame's arrival to the trip
    # volts, integrated over each step's own cycles: the pins read after every instruction, the
    # loop checking the watchdog at every wake-up (the ADC's interrupt, every 104 us)
    _, volts = chip.volts()
    cycles = np.array([s.step_cycles for s in chip.rig.steps])
    on = np.sum(np.array(volts) * cycles) / firmware_rig.CPU_HZ / 6.0
    assert 0.050 <= on <= 0.050 + 1.2e-4, on
    v = np.array(volts)
    between = (np.abs(v) > ONE_CYCLE) & (np.abs(v - 6.0) > ONE_CYCLE)
    assert np.sum(between) <= 2, v[between]  # the steps of the two edges only
    assert _sample(link, 2).flags == 0  # latched until reported once
    link.close()


def test_link_faults_are_flagged_and_never_change_the_duty(chip):
    link = _link(chip)
    _sample(link, 0)
    link.send_duty(10, [250])
    chip.wait_chip(0.003)
    t0 = chip.chip_time()
    faults = {
        'garbage': (b'\x00\xff\xa5\x13not a frame\xa5', proto.FLAG_BAD_FRAME),
        'bad crc': (proto.duty(11, [900])[:-1] + b'\x00', proto.FLAG_BAD_FRAME),
        'old sequence': (proto.duty(9, [900]), proto.FLAG_BAD_SEQUENCE),
        'repeated sequence': (proto.duty(10, [900]), proto.FLAG_BAD_SEQUENCE),
        'beyond full scale': (
            proto.encode(proto.DUTY, 12, struct.pack('<h', FULL_SCALE + 1)),
            proto.FLAG_DUTY_RANGE,
        ),
        'far beyond, negative': (
            proto.encode(proto.DUTY, 13, struct.pack('<h', -32768)),
            proto.FLAG_DUTY_RANGE,
        ),
        'a wrong length': (proto.encode(proto.DUTY, 14, b'\x10\x00\x00'), proto.FLAG_BAD_FRAME),
        'a stalled line': (
            proto.duty(15, [900])[:5],
            proto.FLAG_BAD_FRAME,
        ),  # then the line is quiet
    }
    for seq, (name, (data, flag)) in enumerate(faults.items(), start=1):
        link.port.write(data)
        chip.wait_chip(0.02)
        s = _sample(link, seq)
        assert s.flags == flag and s.applied_duty == (250,), (name, s)
    s = _sample(link, 99)
    assert s.flags == 0, s  # each flag reported once
    volts = _volts_since(chip, t0)
    assert len(volts) > 100 and np.all(np.abs(volts - 3.0) <= ONE_CYCLE), sorted(
        set(volts)
    )  # never another voltage
    c = link.counters()
    assert c['missed_replies'] == 0 and c['out_of_order'] == 0, c
    link.close()


def test_an_amplifier_fault_zeroes_the_duty_refuses_more_and_is_flagged(chip):
    link = _link(chip)
    _sample(link, 0)
    link.send_duty(0, [250])
    chip.wait_chip(0.005)
    chip.rig.amplifier_fault = True  # the H-bridge pulls its fault line (PD2) low
    chip.wait_chip(0.003)
    t0 = chip.chip_time()
    s = _sample(link, 1)
    assert s.applied_duty == (0,) and s.flags & proto.FLAG_AMPLIFIER, s
    link.send_duty(1, [250])  # refused while the fault lasts
    chip.wait_chip(0.01)
    assert _sample(link, 2).applied_duty == (0,)
    assert np.all(_volts_since(chip, t0) == 0.0)
    chip.rig.amplifier_fault = False
    chip.wait_chip(0.003)
    _sample(link, 3)
    link.send_duty(3, [250])
    chip.wait_chip(0.005)
    s = _sample(link, 4)
    assert s.applied_duty == (250,) and s.flags == 0, s
    link.close()


# -- the budget ----------------------------------------------------------------------------------
def test_cycles_per_exchange_and_the_idle_load_are_within_the_budget(chip):
    """The cost of one exchange (SAMPLE_REQUEST in, SAMPLE out, DUTY in) in the CPU's awake cycles,
    beyond what it spends idle (the ADC's oversampling, the clock), counted by simavr."""
    link = _link(chip)
    exchanges = 100
    t0 = chip.chip_time()
    for seq in range(exchanges):
        _sample(link, seq)
        link.send_duty(seq, [(-1) ** seq * 300])
        chip.wait_chip(0.01)
    budget = firmware_rig.exchange_budget(chip.rig.steps, t0)
    link.close()
    assert budget.exchanges >= exchanges
    assert 0.05 < budget.idle_load <= firmware_rig.IDLE_LOAD_BUDGET, budget
    assert 500 < budget.cycles_per_exchange <= firmware_rig.CYCLES_PER_EXCHANGE_BUDGET, budget
    assert budget.busiest_step_load < 0.9, budget


# -- the paper's experiment through hardware_bridge and the firmware ------------------------------
@pytest.mark.slow
@pytest.mark.realtime
def test_the_papers_experiment_runs_through_the_bridge_and_the_firmware(tmp_path, firmware_dir):
    """fjedr-experiment --rig firmware: hardware_bridge -> the firmware on simavr -> the core's
    plant, the FAT with the disturbance, 30 s. The bridge's joint angle of every sample against the
    plant's true one in the step the chip began that SAMPLE (rig_firmware_truth.jsonl): the
    reading is the mean of a block of 3.4 ms of conversions, so the two differ by the link's motion
    since that block began (up to 8 counts after the 60 V step) besides the ADC's noise, but on
    the mean by less than a count, which a calibration off by 2 counts would not be. How far
    Table 1 is from the batch simulation is measured by bench/rig_vs_simulator.py --rig firmware
    (docs/rig_vs_firmware.md), not asserted: it depends on how the machine kept time."""
    import json
    import subprocess
    import sys

    from graph import real_time_status
    from fjedr_ros.recording.bags import topic_messages

    out = tmp_path / 'run'
    command = [
        sys.executable,
        '-m',
        'fjedr_ros.cli.experiment',
        '--json',
        '--rig',
        'firmware',
        '--firmware',
        str(firmware_dir[0]),
        '--controller',
        'fat',
        '--scenario',
        'disturbance',
        '--out',
        str(out),
    ]
    p = subprocess.run(command, capture_output=True, text=True, timeout=300, cwd=REPO)
    real_time_status(p.returncode, p.stdout + p.stderr)
    run_dir = out / 'logs' / 'disturbance_fat'
    bridge = (run_dir / 'hardware_bridge.log').read_text()
    assert 'finished at t = 30 s (3001 samples' in bridge, bridge[-2000:]
    assert 'harness status 0' in (run_dir / 'rig_firmware.log').read_text()
    truth_log = (run_dir / 'rig_firmware_truth.jsonl').read_text()
    replies = [json.loads(line) for line in truth_log.splitlines()]
    # every SAMPLE the chip sent, in order, each with the seq of the sample k it answers (a
    # bridge that stalled skipped the ks of the periods its timer skipped: missed, never
    # renumbered); the angle of a sample's first reply
    assert [e['sample'] for e in replies] == list(range(1, len(replies) + 1))
    seqs = [e['seq'] for e in replies]
    assert seqs[0] == 0 and seqs == sorted(seqs), seqs[:5]
    truth = {}
    for e in replies:
        truth.setdefault(e['seq'], e['q'][0])
    measured = {
        (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) // 10**7: m.position[0]
        for m in topic_messages(out / 'bags' / 'disturbance_fat', '/fjedr/joint_states')
    }
    # every sample the bridge answered is in the bag with its truth; a loaded machine may make the
    # chip's replies late (missed, and said: the run is then degraded), never a wrong angle
    import re

    missed = int(re.search(r'finished at t = 30 s \(3001 samples, (\d+) missed', bridge).group(1))
    both = sorted(set(truth) & set(measured))
    assert len(measured) == 3001 - missed and len(both) == len(measured), (len(both), missed)
    assert len(both) >= 1000, (len(both), missed)  # enough for the mean below to mean much
    count = ExperimentConfig.from_files(RIG_FILES).nodes[BRIDGE_NODE]['calibration.joint_gain'][0]
    off = np.array([measured[k] - truth[k] for k in both]) / count
    # the reading is a block of 16 conversions that ended at most one block before the SAMPLE: its
    # angles are from up to two blocks (6.8 ms) back, so it is off by the link's motion over
    # that, at the faster of the speeds of this sample and the one before (bracketing it), and
    # by the ADC's noise after oversampling (0.5 count rms) and its truncation, 3 counts at most.
    # A degraded run moves faster (a stale command held), still within this; a reading one sample
    # old would be off by 10 ms of motion
    speed = {}
    for e in replies:
        speed.setdefault(e['seq'], abs(e['qd'][0]))
    order = sorted(speed)
    before = dict(zip(order[1:], order))
    motion = np.array([max(speed[k], speed[before.get(k, k)]) for k in both]) * 6.8e-3 / abs(count)
    worst = int(np.argmax(np.abs(off) - motion))
    assert np.all(np.abs(off) <= motion + 3.0) and abs(np.mean(off)) < 1.0, (
        both[worst],
        off[worst],
        motion[worst],
        np.mean(off),
    )
    got = json.loads(p.stdout.strip().splitlines()[-1])['results']['disturbance']['fat']
    assert 0.1 < got['max_abs_e'][0] < 1.0 and got['peak_abs_v'][0] <= 12.0, got


@pytest.mark.slow
def test_fjedr_calibrate_on_the_firmware_finds_the_zeros_the_shipped_file_gives(tmp_path, chip):
    """fjedr-calibrate against the chip, the link let hang: the zeros it finds are the ones
    params/rig_firmware.yaml gives the bridge (worked out from the wiring) within a count, the
    directions the same. Its gains assume 4096 counts over the travel where the firmware's full
    scale is 4 x 1023: they differ by 0.1 %, which the shipped file's gains do not."""
    import subprocess
    import sys

    out = tmp_path / 'calibration.yaml'
    p = subprocess.run(
        [sys.executable, '-m', 'fjedr_ros.cli.calibrate', '--port', chip.port, '--out', str(out)],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert p.returncode == 0, p.stdout + p.stderr
    shipped = ExperimentConfig.from_files(RIG_FILES).nodes[BRIDGE_NODE]
    found = ExperimentConfig.from_files([*RIG_FILES, out]).nodes[BRIDGE_NODE]
    for name in ('joint_zero', 'motor_zero'):
        key = f'calibration.{name}'
        assert abs(found[key][0] - shipped[key][0]) <= 1.0, (name, found[key], shipped[key])
    for name in ('joint_direction', 'motor_direction', 'voltage_direction'):
        key = f'calibration.{name}'
        assert found[key] == shipped[key], (name, found[key], shipped[key])
    for name in ('joint_gain', 'motor_gain'):
        key = f'calibration.{name}'
        assert found[key][0] == pytest.approx(shipped[key][0] * 4092 / 4096, rel=2e-4), name
