"""A recording's write-ahead journal, so that a recorder killed with SIGKILL loses nothing it took.

rosbags' writers keep data in memory until they close. The recorder therefore also appends every
message to `<bag>/fjedr_journal.bin` and removes it when the bag closes cleanly. `fjedr-bag-recover
BAG` turns a journal left behind into a bag.

The journal is a shared memory map of the file: a record copied into it is in the operating
system's page cache at once, so a SIGKILL loses nothing, and it costs no system call per message
(what a write() each would cost a lock-step graph is in the commit that made the map). The file
grows in chunks, zero-filled past the last record; a clean close removes it. Each chunk's blocks
are allocated (posix_fallocate) before the map may store into them: a store through a map onto a
full file system is a SIGBUS that kills the recorder with its bag, while a refused allocation is
JournalFull, an error the recorder can meet (stop, close the bag with what it has, say so).

Records: a marker (4 bytes), the kind byte, the body's length (u32), the body, and a CRC-32 of
kind, length and body. Bodies: b'C' id:u32 topic msgtype (each u16 length + UTF-8), b'M' id:u32
timestamp:u64 data, b'D' key (u16 length + UTF-8) value (u32 length + UTF-8): an entry of the bag's
custom_data (the run's window, the messages not trusted so far), the last of each key standing.
A record's marker is written last, so a record the kill cut short reads as the end. Damage inside
the file (a bad disk block, a stray write) breaks a record's checksum: the reader then looks for
the next marker whose record checks, recovers every valid record after the damage, and says how
many bytes it skipped.
"""

import errno
import mmap
import zlib
from dataclasses import dataclass, field
import os
import shutil
import struct
from pathlib import Path
from typing import Dict, List, Optional, Tuple, Union

JOURNAL = 'fjedr_journal.bin'
BAG_ROOM_FACTOR = 2  # bytes a bag may need per journal byte
_MAGIC = b'FJEDRJ2\n'
_MARKER = b'\xa5FJ\x5a'
_HEAD = struct.Struct('<cI')  # kind, body length
_CRC = struct.Struct('<I')


class JournalFull(OSError):
    """The file system has no room for the journal's next chunk (ENOSPC, or EDQUOT)."""


class Journal:
    CHUNK = 64 << 10  # bytes the file grows by (one posix_fallocate each)

    def __init__(self, bag_dir: Union[str, Path]) -> None:
        self.path = Path(bag_dir) / JOURNAL
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o644)
        self._allocate(self.CHUNK)
        self.map = mmap.mmap(self.fd, self.CHUNK)
        self.map[: len(_MAGIC)] = _MAGIC
        self.end = len(_MAGIC)
        self.ids: Dict[str, int] = {}

    def _allocate(self, size: int) -> None:
        try:
            os.posix_fallocate(self.fd, 0, size)
        except OSError as exc:
            raise JournalFull(
                exc.errno, f'no room for the journal ({exc.strerror})', str(self.path)
            ) from exc
        # the bag is written when the recorder closes, from memory, once the journal is gone: keep
        # room for it (an MCAP takes at most twice the journal's bytes: 43 against 29 for a
        # Float64)
        disk = os.statvfs(self.path)
        room = disk.f_bavail * disk.f_frsize + size
        if room < BAG_ROOM_FACTOR * size + self.CHUNK:
            raise JournalFull(errno.ENOSPC, 'no room left to close the bag', str(self.path))

    def _append(self, record):
        end = self.end + len(record)
        if end > len(self.map):
            self._allocate(end + self.CHUNK)  # blocks first: never a store onto a full disk
            self.map.resize(end + self.CHUNK)
        marker = len(_MARKER)
        self.map[self.end + marker : end] = record[marker:]
        self.map[self.end : self.end + marker] = record[:marker]  # last: whole records only
        self.end = end

    def snapshot(self) -> bytes:
        """The journal's records, as a file of its own would hold them."""
        return bytes(self.map[: self.end])

    def _record(self, kind: bytes, body: bytes) -> None:
        head = _HEAD.pack(kind, len(body))
        self._append(_MARKER + head + body + _CRC.pack(zlib.crc32(body, zlib.crc32(head))))

    def connection(self, topic: str, msgtype: str) -> None:
        cid = len(self.ids)
        self.ids[topic] = cid
        t, m = topic.encode(), msgtype.encode()
        self._record(b'C', struct.pack('<IH', cid, len(t)) + t + struct.pack('<H', len(m)) + m)

    def message(self, topic: str, timestamp: int, data: bytes) -> None:
        self._record(b'M', struct.pack('<IQ', self.ids[topic], timestamp) + bytes(data))

    def custom_data(self, key: str, value: str) -> None:
        """An entry of the bag's custom_data, as it stands now (a later one replaces it)."""
        k, v = key.encode(), value.encode()
        self._record(b'D', struct.pack('<H', len(k)) + k + struct.pack('<I', len(v)) + v)

    def discard(self) -> None:
        """The bag closed cleanly: the journal is not needed."""
        self.map.close()
        os.close(self.fd)
        self.path.unlink(missing_ok=True)


@dataclass
class JournalContents:
    connections: Dict[int, Tuple[str, str]]  # id -> (topic, msgtype)
    messages: List[Tuple[int, int, bytes]]  # (id, timestamp, data)
    skipped_bytes: int = 0  # damage inside the file, passed over
    damaged_stretches: int = 0
    custom_data: Dict[str, str] = field(default_factory=dict)  # the last of each key


def read_journal(path: Union[str, Path]) -> JournalContents:
    """Every valid record of a journal; a cut-off tail ends it, damage inside it is skipped."""
    return parse_journal(Path(path).read_bytes(), path)


def parse_journal(raw: bytes, path: Union[str, Path] = 'the journal') -> JournalContents:
    if not raw.startswith(_MAGIC):
        raise ValueError(f'{path} is not an fjedr_ros journal (or one of an older format)')
    out = JournalContents({}, [])
    pos = len(_MAGIC)
    while pos < len(raw):
        record = _record_at(raw, pos)
        if record is not None:
            kind, body, pos = record
            _take(out, kind, body)
            continue
        if not raw[pos:].strip(b'\0'):
            break  # the zero fill after the last record (or a record cut short by a kill)
        following = _next_record(raw, pos + 1)
        if following is None:  # nothing valid after this: a record the kill cut short
            break
        out.skipped_bytes += following - pos
        out.damaged_stretches += 1
        pos = following
    return out


def _record_at(raw: bytes, pos: int) -> Optional[Tuple[bytes, bytes, int]]:
    """(kind, body, next position) of a whole record with a valid checksum at pos, else None."""
    if raw[pos : pos + len(_MARKER)] != _MARKER:
        return None
    start = pos + len(_MARKER)
    if start + _HEAD.size > len(raw):
        return None
    kind, length = _HEAD.unpack_from(raw, start)
    body_at = start + _HEAD.size
    end = body_at + length + _CRC.size
    if kind not in (b'C', b'M', b'D') or end > len(raw):
        return None
    body = raw[body_at : body_at + length]
    (crc,) = _CRC.unpack_from(raw, body_at + length)
    if crc != zlib.crc32(body, zlib.crc32(raw[start:body_at])):
        return None
    return kind, body, end


def _next_record(raw: bytes, pos: int) -> Optional[int]:
    while True:
        pos = raw.find(_MARKER, pos)
        if pos < 0:
            return None
        if _record_at(raw, pos) is not None:
            return pos
        pos += 1


def _take(out: JournalContents, kind: bytes, body: bytes) -> None:
    try:
        if kind == b'C':
            cid, n = struct.unpack_from('<IH', body)
            (m,) = struct.unpack_from('<H', body, 6 + n)
            out.connections[cid] = (body[6 : 6 + n].decode(), body[8 + n : 8 + n + m].decode())
        elif kind == b'D':
            (n,) = struct.unpack_from('<H', body)
            (m,) = struct.unpack_from('<I', body, 2 + n)
            if 6 + n + m != len(body):
                raise struct.error('custom data of another length')
            out.custom_data[body[2 : 2 + n].decode()] = body[6 + n :].decode()
        else:
            cid, timestamp = struct.unpack_from('<IQ', body)
            out.messages.append((cid, timestamp, body[12:]))
    except (struct.error, UnicodeDecodeError):  # a body that checks but does not parse
        out.damaged_stretches += 1


@dataclass(frozen=True)
class Recovery:
    written: int  # messages in the rebuilt bag
    skipped_bytes: int  # damaged bytes passed over
    damaged_stretches: int
    orphans: int  # valid messages whose topic's record was in the damage

    @property
    def complete(self) -> bool:
        return not (self.skipped_bytes or self.damaged_stretches or self.orphans)


def recover(bag: Union[str, Path], storage: str = 'mcap') -> Recovery:
    """Rebuild `bag` from its journal; the broken files move to `<bag>.partial`. Returns the
    count."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from .bags import typestore

    bag = Path(bag)
    journal = bag / JOURNAL
    if not bag.exists():
        raise FileNotFoundError(f'{bag} does not exist')
    if not journal.is_file():
        raise FileNotFoundError(
            f'{bag} has no {JOURNAL}: nothing to recover (a bag closed cleanly has none)'
        )
    contents = read_journal(journal)
    connections, messages = contents.connections, contents.messages
    partial = bag.with_name(bag.name + '.partial')
    if partial.exists():
        raise FileExistsError(f'{partial} exists: move it away first')
    shutil.move(str(bag), str(partial))
    store = typestore()
    plugin = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}[storage]
    with Writer(bag, version=9, storage_plugin=plugin) as writer:
        conns = {
            cid: writer.add_connection(topic, msgtype, typestore=store)
            for cid, (topic, msgtype) in sorted(connections.items())
        }
        orphans = 0
        for cid, timestamp, data in messages:
            if cid not in conns:  # its connection record was in a damaged stretch
                orphans += 1
                continue
            writer.write(conns[cid], timestamp, data)
        for key, value in contents.custom_data.items():  # what the recorder judged, kept
            writer.set_custom_data(key, value)
    return Recovery(
        len(messages) - orphans, contents.skipped_bytes, contents.damaged_stretches, orphans
    )
