"""The recorder's write-ahead journal (fjedr_ros/recording/journal.py), without ROS."""

import os
import signal
import subprocess
import sys

from fjedr_ros.recording.journal import JOURNAL, Journal, read_journal, recover


def test_records_read_back_across_the_files_growth(tmp_path, monkeypatch):
    monkeypatch.setattr(Journal, 'CHUNK', 256)  # grow many times
    j = Journal(tmp_path)
    j.connection('/a', 'std_msgs/msg/Float64')
    j.connection('/b', 'sensor_msgs/msg/JointState')
    sent = [(k % 2, 1000 + k, bytes([k % 256]) * (k % 37)) for k in range(300)]
    for cid, stamp, data in sent:
        j.message(('/a', '/b')[cid], stamp, data)
    got = read_journal(tmp_path / JOURNAL)
    connections, messages = got.connections, got.messages
    assert got.skipped_bytes == 0
    assert connections == {
        0: ('/a', 'std_msgs/msg/Float64'),
        1: ('/b', 'sensor_msgs/msg/JointState'),
    }
    assert messages == sent
    assert os.path.getsize(tmp_path / JOURNAL) >= j.end > 300 * 25
    j.discard()
    assert not (tmp_path / JOURNAL).exists()


def test_a_record_whose_marker_is_not_written_is_the_end(tmp_path):
    j = Journal(tmp_path)
    j.connection('/a', 'std_msgs/msg/Float64')
    j.message('/a', 1, b'one')
    start = j.end
    j.message('/a', 2, b'two')
    j.map[start : start + 4] = bytes(4)  # as if killed between copying the record and its marker
    got = read_journal(tmp_path / JOURNAL)
    assert got.messages == [(0, 1, b'one')] and got.skipped_bytes == 0  # the end, not damage


def test_a_writer_killed_with_sigkill_loses_no_record(tmp_path):
    """The map is shared: what was copied in is in the page cache, with no write() or flush."""
    code = (
        'import os, signal, sys; from fjedr_ros.recording.journal import Journal; '
        'j = Journal(sys.argv[1]); '
        'j.connection("/a", "std_msgs/msg/Float64"); '
        '[j.message("/a", k, k.to_bytes(4, "little")) for k in range(5000)]; '
        'os.kill(os.getpid(), signal.SIGKILL)'
    )
    p = subprocess.run([sys.executable, '-c', code, str(tmp_path)], timeout=60)
    assert p.returncode == -signal.SIGKILL
    messages = read_journal(tmp_path / JOURNAL).messages
    assert [(stamp, data) for _, stamp, data in messages] == [
        (k, k.to_bytes(4, 'little')) for k in range(5000)
    ]


def test_damage_inside_the_journal_is_skipped_and_every_valid_record_after_it_recovered(tmp_path):
    """#15: 400 corrupted bytes once made fjedr-bag-recover rebuild 299 messages, exit 0, and drop
    some 4,200 valid records after the damage."""
    bag = tmp_path / 'bag'
    bag.mkdir()
    j = Journal(bag)
    j.connection('/a', 'std_msgs/msg/Float64')
    for k in range(4500):
        j.message('/a', k, (k + 0.5).hex().encode().ljust(24)[:24])  # 24 bytes each
    size = 4 + 5 + 12 + 24 + 4  # marker, kind and length, id and stamp, data, CRC
    start = len(b'FJEDRJ2\n') + 300 * size + 10  # inside the 300th message or so
    j.map[start : start + 400] = bytes((7 * i + 13) % 256 for i in range(400))
    got = read_journal(bag / JOURNAL)
    stamps = [stamp for _, stamp, _ in got.messages]
    assert got.damaged_stretches == 1 and 400 <= got.skipped_bytes < 400 + 2 * size
    lost = set(range(4500)) - set(stamps)
    assert len(lost) <= 400 // size + 2 and stamps == sorted(stamps)  # only what the damage hit
    assert max(lost) < 320 and len(stamps) >= 4490
    p = subprocess.run(
        [sys.executable, '-m', 'fjedr_ros.cli.bag_recover', str(bag)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 1, p.stderr  # not a clean recovery: it says so
    assert f'rebuilt with {len(stamps)} messages' in p.stdout
    assert f'{got.skipped_bytes} bytes skipped in 1 stretch(es)' in p.stderr
    done = [m for m in (tmp_path / 'bag').iterdir() if m.suffix == '.mcap']
    assert done and (tmp_path / 'bag' / 'metadata.yaml').is_file()


def test_a_clean_journal_recovers_with_status_0(tmp_path):
    bag = tmp_path / 'bag'
    bag.mkdir()
    j = Journal(bag)
    j.connection('/a', 'std_msgs/msg/Float64')
    for k in range(10):
        j.message('/a', k, b'\x00\x01\x00\x00' + bytes(8))
    done = recover(bag)
    assert done.complete and done.written == 10


def test_the_bags_custom_data_is_journaled_and_a_recovered_bag_keeps_the_last_of_each_key(
    tmp_path,
):
    """What the recorder judged (the run's window, the messages it did not trust) is in the
    bag's custom_data; a bag rebuilt after a SIGKILL keeps it, or its report would trust what
    the recorder had marked."""
    import yaml

    bag = tmp_path / 'bag'
    bag.mkdir()
    j = Journal(bag)
    j.custom_data('fjedr.window', '[15.0, 30.0]')
    j.connection('/a', 'std_msgs/msg/Float64')
    j.message('/a', 1, bytes(12))
    j.custom_data('fjedr.untrusted', '{"/a": 1}')
    j.custom_data('fjedr.untrusted', '{"/a": 2}')
    j.map.flush()
    assert read_journal(bag / JOURNAL).custom_data == {
        'fjedr.window': '[15.0, 30.0]',
        'fjedr.untrusted': '{"/a": 2}',
    }
    recover(bag)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['custom_data'] == {'fjedr.window': '[15.0, 30.0]', 'fjedr.untrusted': '{"/a": 2}'}
