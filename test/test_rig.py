"""The rig without ROS: the protocol, the calibration, the emulated board, and the serial link to
the emulator on a real pseudo-terminal (faults injected, counted, never a wrong duty)."""

import re
import subprocess
import sys
import time

import numpy as np
import pytest

from emulator import RIG_FILES, Emulator
from fjedr_ros.core.config import BRIDGE_NODE, ExperimentConfig
from fjedr_ros.core.errors import ParameterError
from fjedr_ros.rig import protocol as proto
from fjedr_ros.rig.calibration import Calibration
from fjedr_ros.rig.emulator import build_board


# -- protocol -------------------------------------------------------------------------------------
def _sample(seq=7, duty=(1234,)):
    return proto.Sample(seq, (3000,), (1024,), duty, proto.FLAG_WATCHDOG, 123456)


def test_a_frame_read_back_equals_what_was_sent_whatever_the_chunking():
    data = proto.sample(_sample()) + proto.duty(8, [-500]) + proto.encode(proto.SAMPLE_REQUEST, 9)
    reader = proto.FrameReader({**proto.host_frames(1), **proto.device_frames(1)})
    frames = [f for byte in data for f in reader.feed(bytes([byte]))]  # one byte at a time
    assert [f.kind for f in frames] == [proto.SAMPLE, proto.DUTY, proto.SAMPLE_REQUEST]
    assert proto.parse_sample(frames[0], 1) == _sample()
    assert proto.parse_duty(frames[1], 1) == [-500]
    assert reader.stats.skipped_bytes == 0 and reader.stats.bad_checksums == 0


def test_garbage_and_bad_checksums_are_skipped_and_counted_and_the_next_frame_is_read():
    good = proto.sample(_sample())
    corrupt = bytearray(good)
    corrupt[8] ^= 0x01  # a payload bit flipped in transit
    garbage = bytes([0x00, 0xA5, 0x13, 0xA5, 0x5A, 0xFF])  # includes a false sync pair
    reader = proto.FrameReader(proto.device_frames(1))
    frames = reader.feed(garbage + bytes(corrupt) + good)
    assert [proto.parse_sample(f, 1) for f in frames] == [_sample()]
    assert reader.stats.bad_checksums >= 1
    assert reader.stats.skipped_bytes == len(garbage) + len(corrupt)


def test_a_partial_frame_waits_for_the_rest_and_is_dropped_when_the_line_goes_quiet():
    good = proto.sample(_sample())
    reader = proto.FrameReader(proto.device_frames(1))
    assert reader.feed(good[:10]) == []
    assert len(reader.feed(good[10:])) == 1
    assert reader.feed(good[:10]) == [] and reader.discard_partial()
    assert reader.stats.partial_frames == 1
    assert len(reader.feed(good)) == 1


def test_payloads_of_the_wrong_size_are_refused_naming_the_frame():
    frame = proto.Frame(proto.DUTY, 1, b'\x00\x00\x00')
    with pytest.raises(proto.ProtocolError, match='DUTY payload has 3 bytes, not 2'):
        proto.parse_duty(frame, 1)


def test_sequence_numbers_compare_across_the_16_bit_wrap():
    assert proto.seq_newer(1, 0) and proto.seq_newer(0, 0xFFFF) and not proto.seq_newer(0xFFFF, 0)
    assert not proto.seq_newer(5, 5)


# -- calibration ----------------------------------------------------------------------------------
def test_calibration_turns_counts_into_radians_and_volts_into_duty_within_full_scale():
    p = ExperimentConfig.from_files(RIG_FILES).nodes[BRIDGE_NODE]
    cal = Calibration.from_parameters(p)
    theta_m, q = cal.positions([3000 - 100], [1024 + 100])
    assert q[0] == pytest.approx(100 * 0.0014487, rel=1e-12)
    assert theta_m[0] == pytest.approx(100 * 0.043461, rel=1e-12)  # motor pot direction -1
    assert cal.duty([6.0], 10000).tolist() == [5000]
    assert cal.duty([100.0], 10000).tolist() == [10000]  # never beyond full scale
    assert cal.volts(cal.duty([-3.3337], 10000), 10000)[0] == pytest.approx(-3.3336, abs=1e-12)


@pytest.mark.parametrize(
    'name, value, message',
    [
        (
            'calibration.joint_direction',
            [0.5],
            "'hardware_bridge.calibration.joint_direction[0]' must be +1.0 or -1.0",
        ),
        ('u_max', 24.0, "'hardware_bridge.u_max' is 24 V, more than the amplifier gives"),
        (
            'calibration.joint_gain',
            [0.0],
            "'hardware_bridge.calibration.joint_gain[0]' must be > 0",
        ),
    ],
)
def test_bad_bridge_parameters_are_refused_naming_them(name, value, message):
    with pytest.raises(ParameterError, match=re.escape(message)):
        ExperimentConfig.from_files(RIG_FILES, {BRIDGE_NODE: {name: value}})


# -- the emulated board, driven with bytes and a fake clock ---------------------------------------
@pytest.fixture
def board():
    events = []
    b = build_board(RIG_FILES, log=events.append)
    b.events = events
    b.receive(proto.hello(50), 0.0)
    return b


def _exchange(board, now, seq, duty=None):
    """A sample request at `now` (then a duty); returns the parsed sample."""
    reader = proto.FrameReader(proto.device_frames(1))
    out = board.receive(proto.encode(proto.SAMPLE_REQUEST, seq), now)
    if duty is not None:
        board.receive(proto.duty(seq, duty), now)
    (frame,) = reader.feed(out)
    return proto.parse_sample(frame, board.n)


def test_the_board_samples_its_adc_applies_duty_and_echoes_it(board):
    s = _exchange(board, 0.0, 0, [5000])
    q0 = 1.26  # the plant's initial position, held until now
    assert abs(s.joint_counts[0] - (1024 + q0 / 0.0014487)) <= 3  # rounding and 0.5-count noise
    assert _exchange(board, 0.01, 1).applied_duty == (5000,)
    assert board.volts()[0] == pytest.approx(6.0)


def test_the_plant_is_held_until_the_first_sample_request(board):
    x = board.x.copy()
    board.advance_to(5.0)
    np.testing.assert_array_equal(board.x, x)


def test_the_board_refuses_old_sequence_numbers_and_out_of_range_duties(board):
    _exchange(board, 0.0, 10, [1000])
    board.receive(proto.duty(9, [7000]), 0.001)  # older than the one applied
    board.receive(proto.duty(11, [20000]), 0.002)  # beyond full scale
    s = _exchange(board, 0.003, 12)
    assert s.applied_duty == (1000,)
    assert s.flags & proto.FLAG_BAD_SEQUENCE and s.flags & proto.FLAG_DUTY_RANGE
    assert board.counts['duty_refused_sequence'] == 1 and board.counts['duty_refused_range'] == 1
    assert _exchange(board, 0.004, 13).flags == 0  # flags are latched until reported once


def test_garbage_to_the_board_is_flagged_and_changes_nothing(board):
    _exchange(board, 0.0, 1, [1000])
    bad = bytearray(proto.duty(2, [9000]))
    bad[-1] ^= 0xFF
    board.receive(b'\x01\x02\xa5' + bytes(bad), 0.001)
    s = _exchange(board, 0.002, 3)
    assert s.applied_duty == (1000,) and s.flags & proto.FLAG_BAD_FRAME


def test_the_watchdog_zeroes_the_duty_when_the_host_stops_talking(board):
    _exchange(board, 0.0, 1, [4000])
    board.advance_to(0.049)
    assert board.duty.tolist() == [4000]
    board.advance_to(0.060)
    assert board.duty.tolist() == [0]
    trip = [e for e in board.events if e['cause'] == 'watchdog']
    assert len(trip) == 1 and 0.050 <= trip[0]['t'] <= 0.050 + 2 * board.step
    assert _exchange(board, 0.07, 2).flags & proto.FLAG_WATCHDOG


# -- the link to the emulator process, on a pseudo-terminal ---------------------------------------
@pytest.fixture
def emulator(tmp_path, request):
    args = getattr(request, 'param', ())
    e = Emulator(tmp_path, *args)
    yield e
    e.stop()


@pytest.mark.parametrize(
    'emulator',
    [
        (
            '--inject',
            'garbage@20',
            '--inject',
            'partial@30',
            '--inject',
            'bad_crc@40',
            '--inject',
            'old_seq@50',
            '--inject',
            'duplicate@60',
        )
    ],
    indirect=True,
)
def test_link_faults_are_refused_counted_and_never_change_the_duty(emulator):
    from fjedr_ros.rig.link import DeviceLink

    # reply timeout 50 ms (not 10): the emulator is another process, and a stall of a loaded
    # machine must not count as a lost reply; only the injected faults are counted
    link = DeviceLink(emulator.port, 115200, 1, 0.2, 0.05)
    answered = []  # (the request's sequence number, the sample that answered it)
    for k in range(80):
        s = link.sample(k)
        if s is not None:
            answered.append((k, s))
            link.send_duty(k, [2500])
        time.sleep(0.002)
    samples = [s for _, s in answered]
    c = link.counters()
    link.stop()
    link.close()
    emulator.stop()
    assert all(s.seq == k for k, s in answered)  # each answers its own request
    assert len({s.seq for s in samples}) == len(samples)  # each sample once, in order
    assert [s.seq for s in samples] == sorted(s.seq for s in samples)
    # partial, bad_crc and old_seq each lose their sample; garbage and duplicate lose none
    assert len(samples) == 77 and c['missed_replies'] == 3
    assert c['bad_checksums'] >= 1 and c['partial_frames'] + c['bad_checksums'] >= 2
    assert c['out_of_order'] == 2  # the old seq, and the duplicate
    assert c['skipped_bytes'] >= 16
    duties = {tuple(e['duty']) for e in emulator.events() if e['cause'] == 'command'}
    assert duties == {(2500,)}  # never another voltage


@pytest.mark.slow
def test_calibration_finds_a_differently_mounted_board(tmp_path):
    """Zeros and directions come from the board, not from the defaults."""
    mounted = tmp_path / 'mounted.yaml'
    mounted.write_text(
        'plant_simulator:\n  ros__parameters:\n    initial:\n      positions: [0.2]\n'
        'rig_emulator:\n  ros__parameters:\n    joint_pot:\n      zero_count: [2500.0]\n'
        '      direction: [-1.0]\n    motor_pot:\n      zero_count: [700.0]\n      direction: '
        '[1.0]\n'
    )
    e = Emulator(tmp_path, params=[mounted])
    out = tmp_path / 'calibration.yaml'
    try:
        p = subprocess.run(
            [sys.executable, '-m', 'fjedr_ros.cli.calibrate', '--port', e.port, '--out', str(out)],
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        e.stop()
    assert p.returncode == 0, p.stderr
    files = RIG_FILES + [out]
    cal = ExperimentConfig.from_files(files).nodes[BRIDGE_NODE]
    assert cal['calibration.joint_zero'][0] == pytest.approx(2500.0, abs=1.0)
    assert cal['calibration.motor_zero'][0] == pytest.approx(700.0, abs=1.0)
    assert cal['calibration.joint_direction'] == [-1.0] and cal['calibration.motor_direction'] == [
        1.0
    ]
    assert cal['calibration.joint_gain'][0] == pytest.approx(0.0014487, rel=1e-3)
    assert cal['calibration.motor_gain'][0] == pytest.approx(0.043461, rel=1e-3)


def test_stopping_a_board_whose_port_is_gone_is_best_effort():
    """tcdrain on a pseudo-terminal whose other end closed raises termios.error, which is not an
    OSError: the bridge's stop at the end of a run must not die of it (the board's watchdog is
    the backstop)."""
    import termios

    from fjedr_ros.rig.link import DeviceLink

    class GonePort:
        written = b''

        def write(self, data):
            self.written += data

        def flush(self):
            raise termios.error(5, 'Input/output error')

    link = DeviceLink.__new__(DeviceLink)
    link.port, link.port_name = GonePort(), '/dev/pts/gone'
    link.stop()
    assert link.port.written == proto.encode(proto.STOP, 0)


@pytest.mark.parametrize('start_us', [0, 2**32 - 3000], ids=['from zero', 'across the wrap'])
def test_calibrations_pulse_lasts_its_seconds_on_the_boards_clock_however_fast_the_wall(start_us):
    """A board whose clock advances 250 us per sample however fast the host asks (a simulated rig
    behind real time): a 10 ms pulse is 40 of its samples, each sent the duty, also where its
    32-bit clock wraps; on the wall's clock (no sleep between samples) it would have been
    thousands."""
    from fjedr_ros.rig.calibrate import _collect
    from fjedr_ros.rig.protocol import Sample

    class SlowBoard:
        channels = 1

        def __init__(self):
            self.t, self.duties = start_us, []

        def sample(self, seq):
            self.t = (self.t + 250) & 0xFFFFFFFF
            return Sample(seq, (100,), (200,), (0,), 0, self.t)

        def send_duty(self, seq, duty):
            self.duties.append(list(duty))

    board = SlowBoard()
    motor, joint, seq = _collect(board, 0.01, 0.0, duty=[250], seq0=7)
    assert len(motor) == len(joint) == 40 and board.duties == [[250]] * 40
    assert seq == 7 + 41  # the 41st sample, 10 ms on, ends the pulse unanswered
