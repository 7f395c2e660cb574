"""The serial protocol between the host (hardware_bridge) and the motor-controller board.

Every frame, both ways (docs/hardware.md has the table):

    0xA5 0x5A | type u8 | seq u16 | length u8 | payload (length bytes) | crc u16

little-endian; crc is CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over type..payload, the
checksum XMODEM-style boards compute in hardware. A reader resynchronises on the next sync pair
after garbage, a bad checksum or a partial frame; what it skipped is counted, never guessed at.
"""

import binascii
import struct
from dataclasses import dataclass, field
from typing import List

SYNC = b'\xa5\x5a'
HEADER = struct.Struct('<BHB')  # type, seq, length
CRC = struct.Struct('<H')
MAX_PAYLOAD = 255
PROTOCOL_VERSION = 1

# host -> device
HELLO = 0x01  # payload: watchdog_ms u16
SAMPLE_REQUEST = 0x02  # no payload: sample every ADC now
DUTY = 0x03  # payload: duty i16 per channel; seq = the sample it answers
STOP = 0x04  # no payload: zero duty on every channel until the next DUTY
# device -> host
HELLO_REPLY = 0x81  # version u8, channels u8, adc_bits u8, duty_full_scale u16, watchdog_ms u16
SAMPLE = 0x82  # per channel: motor u16, joint u16, applied duty i16; flags u8; device time us u32


# SAMPLE flags: each latched on the device until the SAMPLE that reports it
FLAG_WATCHDOG = 0x01  # no valid DUTY for watchdog_ms: the duty went to zero
FLAG_BAD_FRAME = 0x02  # the device skipped bytes (garbage, bad checksum, partial frame)
FLAG_BAD_SEQUENCE = 0x04  # a DUTY older than the last one applied was refused
FLAG_DUTY_RANGE = 0x08  # a DUTY beyond full scale was refused
FLAG_AMPLIFIER = 0x10  # the amplifier reports a fault (over-current, over-temperature)
FLAG_NAMES = {
    FLAG_WATCHDOG: 'watchdog',
    FLAG_BAD_FRAME: 'bad_frame',
    FLAG_BAD_SEQUENCE: 'bad_sequence',
    FLAG_DUTY_RANGE: 'duty_range',
    FLAG_AMPLIFIER: 'amplifier',
}

_HELLO_REPLY = struct.Struct('<BBBHH')
_CHANNEL = struct.Struct('<HHh')
_SAMPLE_TAIL = struct.Struct('<BI')
_I16 = struct.Struct('<h')


def host_frames(channels):
    """What a board accepts: each host frame type with its payload length."""
    return {HELLO: 2, SAMPLE_REQUEST: 0, DUTY: channels * _I16.size, STOP: 0}


def device_frames(channels):
    """What a host accepts: each board frame type with its payload length."""
    return {HELLO_REPLY: _HELLO_REPLY.size, SAMPLE: channels * _CHANNEL.size + _SAMPLE_TAIL.size}


class ProtocolError(ValueError):
    """A frame or payload that does not follow the protocol; the message says which field."""


def crc16(data):
    return binascii.crc_hqx(data, 0xFFFF)


def encode(kind, seq, payload=b''):
    if len(payload) > MAX_PAYLOAD:
        raise ProtocolError(f'payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}')
    body = HEADER.pack(kind, seq & 0xFFFF, len(payload)) + payload
    return SYNC + body + CRC.pack(crc16(body))


def seq_newer(a, b):
    """a is later than b in 16-bit sequence arithmetic (RFC 1982 style)."""
    return 0 < ((a - b) & 0xFFFF) < 0x8000


@dataclass
class Frame:
    kind: int
    seq: int
    payload: bytes


@dataclass
class ReaderStats:
    frames: int = 0
    skipped_bytes: int = 0  # bytes that were not part of a valid frame
    bad_checksums: int = 0
    unknown_types: int = 0  # a sync pair followed by a header of no expected type or length
    partial_frames: int = 0

    def as_dict(self):
        return dict(self.__dict__)


@dataclass
class FrameReader:
    """Bytes in, whole valid frames out. Partial frames wait for the rest; anything else that is
    not a valid frame of an expected type is skipped and counted.

    accept maps each expected type to its payload length (None: any): a header with another type
    or length is known to be no frame at once, so a false sync pair in garbage cannot make the
    reader wait for bytes that would swallow the next real frame."""

    accept: dict
    buffer: bytearray = field(default_factory=bytearray)
    stats: ReaderStats = field(default_factory=ReaderStats)

    def feed(self, data):
        self.buffer += data
        frames: List[Frame] = []
        while True:
            start = self.buffer.find(SYNC)
            if start < 0:
                # keep a trailing 0xA5: it may be the first half of a sync pair
                keep = 1 if self.buffer[-1:] == SYNC[:1] else 0
                self.stats.skipped_bytes += len(self.buffer) - keep
                del self.buffer[: len(self.buffer) - keep]
                return frames
            if start:
                self.stats.skipped_bytes += start
                del self.buffer[:start]
            if len(self.buffer) < len(SYNC) + HEADER.size:
                return frames
            kind, seq, length = HEADER.unpack_from(self.buffer, len(SYNC))
            if kind not in self.accept or self.accept[kind] not in (None, length):
                self.stats.unknown_types += 1
                self.stats.skipped_bytes += len(SYNC)
                del self.buffer[: len(SYNC)]
                continue
            end = len(SYNC) + HEADER.size + length + CRC.size
            if len(self.buffer) < end:
                return frames
            body = bytes(self.buffer[len(SYNC) : end - CRC.size])
            (crc,) = CRC.unpack_from(self.buffer, end - CRC.size)
            if crc != crc16(body):
                # not a frame: skip this sync pair only, a real frame may start inside it
                self.stats.bad_checksums += 1
                self.stats.skipped_bytes += len(SYNC)
                del self.buffer[: len(SYNC)]
                continue
            del self.buffer[:end]
            self.stats.frames += 1
            frames.append(Frame(kind, seq, body[HEADER.size :]))

    def discard_partial(self):
        """Drop a frame begun but never finished (the line went quiet mid-frame); True if there
        was one."""
        if not self.buffer:
            return False
        self.stats.skipped_bytes += len(self.buffer)
        self.stats.partial_frames += 1
        self.buffer.clear()
        return True


# -- payloads --------------------------------------------------------------------------------
@dataclass(frozen=True)
class DeviceInfo:
    version: int
    channels: int
    adc_bits: int
    duty_full_scale: int
    watchdog_ms: int


@dataclass(frozen=True)
class Sample:
    seq: int
    motor_counts: tuple
    joint_counts: tuple
    applied_duty: tuple
    flags: int
    device_time_us: int

    def flag_names(self):
        return [name for bit, name in FLAG_NAMES.items() if self.flags & bit]


def hello(watchdog_ms):
    if not 1 <= watchdog_ms <= 0xFFFF:
        raise ProtocolError(f'watchdog_ms {watchdog_ms} must be 1..65535')
    return encode(HELLO, 0, struct.pack('<H', watchdog_ms))


def parse_hello(frame):
    """The watchdog period a HELLO asks for, in ms."""
    if len(frame.payload) != 2:
        raise ProtocolError(
            f'HELLO payload has {len(frame.payload)} bytes, not 2 (watchdog_ms u16)'
        )
    (watchdog_ms,) = struct.unpack('<H', frame.payload)
    if watchdog_ms == 0:
        raise ProtocolError('HELLO watchdog_ms is 0; it must be 1..65535')
    return watchdog_ms


def hello_reply(info):
    return encode(
        HELLO_REPLY,
        0,
        _HELLO_REPLY.pack(
            info.version, info.channels, info.adc_bits, info.duty_full_scale, info.watchdog_ms
        ),
    )


def parse_hello_reply(frame):
    if len(frame.payload) != _HELLO_REPLY.size:
        raise ProtocolError(
            f'HELLO_REPLY payload has {len(frame.payload)} bytes, not {_HELLO_REPLY.size}'
        )
    return DeviceInfo(*_HELLO_REPLY.unpack(frame.payload))


def duty(seq, duties):
    return encode(DUTY, seq, b''.join(_I16.pack(int(d)) for d in duties))


def parse_duty(frame, channels):
    if len(frame.payload) != channels * _I16.size:
        raise ProtocolError(
            f'DUTY payload has {len(frame.payload)} bytes, not {channels * _I16.size} '
            f'for {channels} channel(s)'
        )
    return [_I16.unpack_from(frame.payload, i * _I16.size)[0] for i in range(channels)]


def sample(s):
    channels = b''.join(
        _CHANNEL.pack(m, j, d) for m, j, d in zip(s.motor_counts, s.joint_counts, s.applied_duty)
    )
    return encode(
        SAMPLE, s.seq, channels + _SAMPLE_TAIL.pack(s.flags, s.device_time_us & 0xFFFFFFFF)
    )


def parse_sample(frame, channels):
    expected = channels * _CHANNEL.size + _SAMPLE_TAIL.size
    if len(frame.payload) != expected:
        raise ProtocolError(
            f'SAMPLE payload has {len(frame.payload)} bytes, not {expected} for {channels} '
            'channel(s)'
        )
    rows = [_CHANNEL.unpack_from(frame.payload, i * _CHANNEL.size) for i in range(channels)]
    flags, time_us = _SAMPLE_TAIL.unpack_from(frame.payload, channels * _CHANNEL.size)
    return Sample(
        frame.seq,
        tuple(r[0] for r in rows),
        tuple(r[1] for r in rows),
        tuple(r[2] for r in rows),
        flags,
        time_us,
    )
