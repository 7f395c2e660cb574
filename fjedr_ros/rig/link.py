"""The host side of the serial link to the motor-controller board (pyserial).

One exchange per sample: SAMPLE_REQUEST(seq) out, SAMPLE(seq) back within reply_timeout; then
DUTY(seq) when the controller has answered. A reply with another sequence number is refused and
counted (it belongs to an earlier request); bytes that are not a valid frame are skipped and
counted by the frame reader. Any failure of the port itself raises DeviceError: the caller
treats the port as lost, and a new DeviceLink opens it again.
"""

import termios
import time
from dataclasses import dataclass

import serial

from . import protocol as proto


WRITE_TIMEOUT = 1.0  # s: a board that takes no byte for this long is lost


class DeviceError(RuntimeError):
    """The board cannot be talked to: the port is missing or failed, or the board does not answer
    as the protocol says. The message says what to check."""


@dataclass
class LinkStats:
    samples: int = 0
    missed_replies: int = 0  # no valid reply with the awaited sequence number in time
    out_of_order: int = 0  # a valid reply with another sequence number
    malformed_payloads: int = 0  # a valid frame whose payload has the wrong size


class DeviceLink:
    def __init__(self, port, baud, channels, watchdog_s, reply_timeout):
        self.port_name, self.channels, self.reply_timeout = port, channels, reply_timeout
        try:
            # write_timeout: pyserial raises it when the whole write() took longer, even when every
            # byte went out; a preempted process must not mistake that for a lost board
            self.port = serial.Serial(
                port, baud, timeout=0, write_timeout=WRITE_TIMEOUT, exclusive=True
            )
        except (serial.SerialException, OSError, ValueError) as exc:
            raise DeviceError(f'cannot open the board on {port}: {exc}') from None
        self.reader = proto.FrameReader(proto.device_frames(channels))
        self.stats = LinkStats()
        self._queue = []
        try:
            self.port.reset_input_buffer()
            self._write(proto.hello(max(1, round(watchdog_s * 1000))))
            frame = self._read_frame(lambda f: f.kind == proto.HELLO_REPLY, 1.0)
        except DeviceError:
            self.close()
            raise
        if frame is None:
            self.close()
            raise DeviceError(
                f'the board on {port} did not answer HELLO within 1 s: is it powered, and is this '
                'its port and baud rate?'
            )
        self.info = proto.parse_hello_reply(frame)
        if self.info.version != proto.PROTOCOL_VERSION or self.info.channels != channels:
            self.close()
            raise DeviceError(
                f'the board on {port} speaks protocol {self.info.version} with '
                f'{self.info.channels} channel(s); this bridge needs protocol '
                f'{proto.PROTOCOL_VERSION} with {channels} (one per entry of joint_names)'
            )

    def _write(self, data):
        try:
            self.port.write(data)
        except (serial.SerialException, OSError) as exc:
            raise DeviceError(f'writing to {self.port_name} failed: {exc}') from None

    def _read_frame(self, wanted, timeout):
        """The first frame for which wanted(frame) is true, within timeout. Frames read after it
        wait for the next call; frames before it that are not wanted go to _passed_over."""
        deadline = time.monotonic() + timeout
        while True:
            while self._queue:
                frame = self._queue.pop(0)
                if wanted(frame):
                    return frame
                self._passed_over(frame)
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            try:
                self.port.timeout = remaining
                data = self.port.read(1)
                if data and self.port.in_waiting:
                    data += self.port.read(self.port.in_waiting)
            except (serial.SerialException, OSError, TypeError) as exc:
                raise DeviceError(f'reading from {self.port_name} failed: {exc}') from None
            self._queue.extend(self.reader.feed(data))

    def _passed_over(self, frame):
        if frame.kind == proto.SAMPLE:
            self.stats.out_of_order += 1

    def sample(self, seq):
        """Request sample seq and wait for it; None if it did not come in time (counted)."""
        seq &= 0xFFFF
        self._write(proto.encode(proto.SAMPLE_REQUEST, seq))
        frame = self._read_frame(
            lambda f: f.kind == proto.SAMPLE and f.seq == seq, self.reply_timeout
        )
        if frame is None:
            self.stats.missed_replies += 1
            # a frame begun and never finished would only poison the next
            self.reader.discard_partial()
            return None
        try:
            reply = proto.parse_sample(frame, self.channels)
        except proto.ProtocolError:
            self.stats.malformed_payloads += 1
            self.stats.missed_replies += 1
            return None
        self.stats.samples += 1
        return reply

    def send_duty(self, seq, duties):
        self._write(proto.duty(seq & 0xFFFF, duties))

    def stop(self):
        """Zero duty on every channel; best effort (the board's watchdog is the backstop). A port
        whose other end is gone fails in tcdrain with termios.error, not an OSError: once that
        traceback ended a bridge whose emulator had been stopped first."""
        try:
            self._write(proto.encode(proto.STOP, 0))
            self.port.flush()
        except (DeviceError, serial.SerialException, OSError, termios.error):
            pass

    def counters(self):
        return {**self.reader.stats.as_dict(), **self.stats.__dict__}

    def close(self):
        try:
            self.port.close()
        except (serial.SerialException, OSError):
            pass
