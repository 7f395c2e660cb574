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

Records: b'C' id:u32 topic msgtype (each u16 length + UTF-8), b'M' id:u32 timestamp:u64 length:u32
data. A record's kind byte is written last, so a record the kill cut short reads as the end.
"""

import errno
import mmap
import os
import shutil
import struct
from pathlib import Path
from typing import Dict, List, Tuple, Union

JOURNAL = 'fjedr_journal.bin'
BAG_ROOM_FACTOR = 2  # bytes a bag may need per journal byte
_MAGIC = b'FJEDRJ1\n'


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
        self.map[self.end + 1 : end] = record[1:]
        self.map[self.end] = record[0]  # last: only a whole record is ever visible
        self.end = end

    def snapshot(self) -> bytes:
        """The journal's records, as a file of its own would hold them."""
        return bytes(self.map[: self.end])

    def connection(self, topic: str, msgtype: str) -> None:
        cid = len(self.ids)
        self.ids[topic] = cid
        t, m = topic.encode(), msgtype.encode()
        self._append(b'C' + struct.pack('<IH', cid, len(t)) + t + struct.pack('<H', len(m)) + m)

    def message(self, topic: str, timestamp: int, data: bytes) -> None:
        self._append(
            b'M' + struct.pack('<IQI', self.ids[topic], timestamp, len(data)) + bytes(data)
        )

    def discard(self) -> None:
        """The bag closed cleanly: the journal is not needed."""
        self.map.close()
        os.close(self.fd)
        self.path.unlink(missing_ok=True)


def read_journal(
    path: Union[str, Path],
) -> Tuple[Dict[int, Tuple[str, str]], List[Tuple[int, int, bytes]]]:
    """(connections {id: (topic, msgtype)}, messages [(id, timestamp, data)]), a cut-off tail
    ignored."""
    return parse_journal(Path(path).read_bytes(), path)


def parse_journal(
    raw: bytes, path: Union[str, Path] = 'the journal'
) -> Tuple[Dict[int, Tuple[str, str]], List[Tuple[int, int, bytes]]]:
    if not raw.startswith(_MAGIC):
        raise ValueError(f'{path} is not an fjedr_ros journal')
    pos, connections, messages = len(_MAGIC), {}, []
    try:
        while pos < len(raw):
            kind = raw[pos : pos + 1]
            if kind == b'C':
                cid, n = struct.unpack_from('<IH', raw, pos + 1)
                (m,) = struct.unpack_from('<H', raw, pos + 7 + n)
                end = pos + 9 + n + m
                if len(raw) < end:
                    break
                connections[cid] = (
                    raw[pos + 7 : pos + 7 + n].decode(),
                    raw[pos + 9 + n : end].decode(),
                )
                pos = end
            elif kind == b'M':
                cid, timestamp, n = struct.unpack_from('<IQI', raw, pos + 1)
                if len(raw) < pos + 17 + n:
                    break
                messages.append((cid, timestamp, raw[pos + 17 : pos + 17 + n]))
                pos += 17 + n
            else:
                break  # the zero fill after the last record, or a record not yet complete
    except (struct.error, UnicodeDecodeError):
        pass  # the record the kill cut short
    return connections, messages


def recover(bag: Union[str, Path], storage: str = 'mcap') -> int:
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
    connections, messages = read_journal(journal)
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
        for cid, timestamp, data in messages:
            writer.write(conns[cid], timestamp, data)
    return len(messages)
