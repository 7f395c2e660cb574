"""The recorder's write-ahead journal (fjedr_ros/journal.py), without ROS."""
import os
import signal
import subprocess
import sys

from fjedr_ros.journal import JOURNAL, Journal, read_journal


def test_records_read_back_across_the_files_growth(tmp_path, monkeypatch):
    monkeypatch.setattr(Journal, 'CHUNK', 256)   # grow many times
    j = Journal(tmp_path)
    j.connection('/a', 'std_msgs/msg/Float64')
    j.connection('/b', 'sensor_msgs/msg/JointState')
    sent = [(k % 2, 1000 + k, bytes([k % 256]) * (k % 37)) for k in range(300)]
    for cid, stamp, data in sent:
        j.message(('/a', '/b')[cid], stamp, data)
    connections, messages = read_journal(tmp_path / JOURNAL)
    assert connections == {0: ('/a', 'std_msgs/msg/Float64'), 1: ('/b', 'sensor_msgs/msg/JointState')}
    assert messages == sent
    assert os.path.getsize(tmp_path / JOURNAL) >= j.end > 300 * 17
    j.discard()
    assert not (tmp_path / JOURNAL).exists()


def test_a_record_whose_kind_byte_is_not_written_is_the_end(tmp_path):
    j = Journal(tmp_path)
    j.connection('/a', 'std_msgs/msg/Float64')
    j.message('/a', 1, b'one')
    start = j.end
    j.message('/a', 2, b'two')
    j.map[start] = 0   # as if killed between copying the record and its kind byte
    _, messages = read_journal(tmp_path / JOURNAL)
    assert messages == [(0, 1, b'one')]


def test_a_writer_killed_with_sigkill_loses_no_record(tmp_path):
    """The map is shared: what was copied in is in the page cache, with no write() or flush."""
    code = ('import os, signal, sys; from fjedr_ros.journal import Journal; j = Journal(sys.argv[1]); '
            'j.connection("/a", "std_msgs/msg/Float64"); '
            '[j.message("/a", k, k.to_bytes(4, "little")) for k in range(5000)]; '
            'os.kill(os.getpid(), signal.SIGKILL)')
    p = subprocess.run([sys.executable, '-c', code, str(tmp_path)], timeout=60)
    assert p.returncode == -signal.SIGKILL
    _, messages = read_journal(tmp_path / JOURNAL)
    assert [(stamp, data) for _, stamp, data in messages] == [(k, k.to_bytes(4, 'little')) for k in range(5000)]
