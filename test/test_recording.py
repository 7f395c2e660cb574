"""Recording with the recorder node and reporting from its bags."""

import json
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

import graph  # noqa: F401  (this run's ROS domain)
from conftest import REPO
from graph import experiment_command, nodes, ros_args, run_node, spin_until, wait_counts

import rclpy  # noqa: E402  (pinned: a broken wheel fails the suite, never skips it)
from fjedr_msgs.msg import Reference  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from fjedr_ros.recording.bags import typestore  # noqa: E402
from fjedr_ros.nodes.convert import joint_state, time_from_ns  # noqa: E402
from fjedr_ros.nodes.qos import DATA_QOS, DURABLE_QOS  # noqa: E402
from fjedr_ros.recording.topics import applied_voltage_topic  # noqa: E402

# per topic: a recorder that lost one message in a thousand would lose about 9 of these 9000
# (the chance that it loses none: e^-9)
N = 3000
ACK_EVERY = 500  # messages: the publishers wait for the recorder's acknowledgements between


def _record(ros, tmp_path, storage, stop_signal, expect_clean=True, count=N, param_files=()):
    bag = tmp_path / f'bag_{storage}'
    pubs = {
        '/rt/joints': ros.create_publisher(JointState, '/rt/joints', DATA_QOS),
        '/rt/reference': ros.create_publisher(Reference, '/rt/reference', DATA_QOS),
        '/rt/value': ros.create_publisher(Float64, '/rt/value', DATA_QOS),
    }
    args = ros_args(
        *param_files,
        node='recorder',
        output=str(bag),
        storage=storage,
        topics="['/rt/*']",
        joint_names='[a, b]',
    )
    sent = []
    wait_counts(ros, {t: (1, 0) for t in pubs})
    with nodes(tmp_path, ('recorder', args)) as procs:
        wait_counts(ros, {t: (1, 1) for t in pubs}, processes=procs)
        spin_until(
            ros,
            lambda: all(p.get_subscription_count() == 1 for p in pubs.values()),
            processes=procs,
        )
        for k in range(count):
            stamp = time_from_ns(k * 10_000_000)
            js = joint_state(stamp, ['a', 'b'], [k * 0.1, -k * 0.2], [1.0 / (k + 1), 2.0])
            ref = Reference(
                name=['a', 'b'],
                position=[k * 1e-3, 0.5],
                velocity=[1.0, -1.0],
                acceleration=[0.0, 9.0],
            )
            ref.header.stamp = stamp
            pubs['/rt/joints'].publish(js)
            pubs['/rt/reference'].publish(ref)
            pubs['/rt/value'].publish(Float64(data=k + 0.25))
            sent.append((js, ref, k + 0.25))
            if (k + 1) % ACK_EVERY == 0:  # within the writers' history: nothing overwritten
                for pub in pubs.values():
                    assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
        for pub in pubs.values():  # reliable: wait until the recorder has acknowledged everything
            assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
        if stop_signal == signal.SIGKILL:
            # acked means DDS has it; SIGKILL loses what no callback took yet: kill once the
            # journal holds every message (what the recorder did, not how long we waited)
            from fjedr_ros.recording.journal import JOURNAL, read_journal

            spin_until(
                ros,
                lambda: len(read_journal(bag / JOURNAL).messages) >= len(pubs) * count,
                timeout=30,
                processes=procs,
            )
        # SIGINT and SIGTERM right away: the recorder must take what DDS holds before it closes
        procs[0].process.send_signal(stop_signal)
        procs[0].process.wait(timeout=30)
        if expect_clean:
            assert procs[0].process.returncode == 0, procs[0].log_tail()
        log = procs[0].log_path.read_text()
    return bag, sent, log


def fjedr_report(bag, out, *extra):
    """fjedr-report --json on one bag, as a user runs it."""
    return subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.report',
            '--json',
            str(bag),
            *extra,
            '--out',
            str(out),
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=300,
    )


def _read(bag):
    out = {}
    with AnyReader([bag], default_typestore=typestore()) as reader:
        for conn, timestamp, raw in reader.messages():
            out.setdefault(conn.topic, []).append(
                (timestamp, reader.deserialize(raw, conn.msgtype))
            )
    return out


@pytest.mark.slow
@pytest.mark.parametrize(
    'storage, stop_signal',
    [('mcap', signal.SIGINT), ('sqlite3', signal.SIGINT), ('mcap', signal.SIGTERM)],
)
def test_a_bag_read_back_equals_what_was_published(ros, tmp_path, storage, stop_signal):
    bag, sent, log = _record(ros, tmp_path, storage, stop_signal)
    assert (bag / 'metadata.yaml').is_file()
    assert list(bag.glob('*.db3' if storage == 'sqlite3' else '*.mcap'))  # the storage asked for
    assert f"/rt/joints: {N}" in log and f"/rt/reference: {N}" in log and f"/rt/value: {N}" in log
    got = _read(bag)
    assert {t: len(m) for t, m in got.items()} == {
        '/rt/joints': N,
        '/rt/reference': N,
        '/rt/value': N,
    }
    for k, ((_, js), (_, ref), (_, value)) in enumerate(
        zip(got['/rt/joints'], got['/rt/reference'], got['/rt/value'])
    ):
        s_js, s_ref, s_value = sent[k]  # in order, nothing lost, values equal
        assert js.header.stamp.sec * 10**9 + js.header.stamp.nanosec == k * 10_000_000
        assert list(js.name) == ['a', 'b']
        np.testing.assert_array_equal(js.position, s_js.position)
        np.testing.assert_array_equal(js.velocity, s_js.velocity)
        assert list(ref.name) == ['a', 'b']  # the project's own type round-trips
        np.testing.assert_array_equal(ref.position, s_ref.position)
        np.testing.assert_array_equal(ref.acceleration, s_ref.acceleration)
        assert ref.header.stamp.nanosec == s_ref.header.stamp.nanosec
        assert value.data == s_value


@pytest.mark.slow
def test_a_bag_killed_with_sigkill_is_recovered_from_its_journal(ros, tmp_path):
    """Every message, and the custom_data the recorder had (here the run's window from the
    parameter file: a recovered bag's report takes the run's window, not a topic's)."""
    from conftest import SINGLE_LINK
    from fjedr_ros.recording.journal import JOURNAL

    bag, sent, _ = _record(
        ros, tmp_path, 'mcap', signal.SIGKILL, expect_clean=False, param_files=[SINGLE_LINK]
    )
    assert (
        not (bag / 'metadata.yaml').exists() and (bag / JOURNAL).is_file()
    )  # what SIGKILL leaves
    p = subprocess.run(
        [sys.executable, '-m', 'fjedr_ros.cli.bag_recover', str(bag)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr
    assert f'rebuilt with {3 * N} messages' in p.stdout
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert json.loads(info['custom_data']['fjedr.window']) == [15.0, 30.0]
    got = _read(bag)
    assert {t: len(m) for t, m in got.items()} == {
        '/rt/joints': N,
        '/rt/reference': N,
        '/rt/value': N,
    }
    assert [m.data for _, m in got['/rt/value']] == [s[2] for s in sent]
    np.testing.assert_array_equal(
        [m.position[1] for _, m in got['/rt/joints']], [s[0].position[1] for s in sent]
    )


@pytest.mark.slow
def test_a_cleanly_closed_bag_keeps_no_journal(ros, tmp_path):
    from fjedr_ros.recording.journal import JOURNAL

    # a few messages: the round trip of N is the tests' above
    bag, sent, _ = _record(ros, tmp_path, 'mcap', signal.SIGINT, count=50)
    assert not (bag / JOURNAL).exists()
    assert len(_read(bag)['/rt/value']) == len(sent)  # and the bag itself is whole


def test_the_recorder_takes_what_a_node_published_before_their_match(ros, tmp_path):
    """The nodes' publishers offer transient-local, which the recorder asks for: what they
    published before its reader matched is recorded too. A volatile publisher is still matched,
    from then on."""
    bag = tmp_path / 'bag'
    durable = ros.create_publisher(Float64, '/rt/durable', DURABLE_QOS)
    volatile = ros.create_publisher(Float64, '/rt/volatile', DATA_QOS)
    wait_counts(ros, {'/rt/durable': (1, 0), '/rt/volatile': (1, 0)})
    for k in range(5):  # nobody listens yet
        durable.publish(Float64(data=float(k)))
        volatile.publish(Float64(data=float(k)))
    args = ros_args(
        node='recorder', output=str(bag), storage='mcap', topics="['/rt/*']", joint_names='[a]'
    )
    with nodes(tmp_path, ('recorder', args)) as procs:
        spin_until(
            ros,
            lambda: (
                durable.get_subscription_count() == 1 and volatile.get_subscription_count() == 1
            ),
            processes=procs,
        )
        for k in range(5, 10):
            durable.publish(Float64(data=float(k)))
            volatile.publish(Float64(data=float(k)))
        for pub in (durable, volatile):
            assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
        procs[0].process.send_signal(signal.SIGINT)
        procs[0].process.wait(timeout=30)
        assert procs[0].process.returncode == 0, procs[0].log_tail()
    got = _read(bag)
    assert [m.data for _, m in got['/rt/durable']] == [float(k) for k in range(10)]
    assert [m.data for _, m in got['/rt/volatile']] == [float(k) for k in range(5, 10)]
    # the bag keeps each topic's offered QoS, so that `ros2 bag play` offers it again (discovery
    # carries reliability and durability; history and depth are the writer's own: unknown)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    topics = {
        t['topic_metadata']['name']: t['topic_metadata'] for t in info['topics_with_message_count']
    }
    for name, durability in (('/rt/durable', 'transient_local'), ('/rt/volatile', 'volatile')):
        (offered,) = topics[name]['offered_qos_profiles']
        assert (offered['durability'], offered['reliability']) == (durability, 'reliable'), name
        assert offered['liveliness'] == 'automatic', name


def test_the_recorder_refuses_to_overwrite_a_bag(tmp_path):
    existing = tmp_path / 'bag'
    existing.mkdir()
    p = run_node(
        'recorder',
        [
            *ros_args(
                node='recorder',
                output=str(existing),
                storage='mcap',
                topics="['/x']",
                joint_names='[a]',
            )
        ],
    )
    assert p.returncode == 2
    assert "'recorder.output'" in p.stderr and 'does not overwrite' in p.stderr


@pytest.mark.slow
def test_report_from_bags_equals_the_metrics_node_and_the_batch_simulator(tmp_path):
    out = tmp_path / 'exp'
    launch = subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.experiment',
            '--json',
            '--controller',
            'fat',
            '--scenario',
            'disturbance',
            '--duration',
            '20',
            '--disturbance-time',
            '10',
            '--out',
            str(out),
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=300,
    )
    assert launch.returncode == 0, launch.stderr[-3000:]
    metrics_node = json.loads(launch.stdout.strip().splitlines()[-1])['results']['disturbance'][
        'fat'
    ]
    bag = out / 'bags' / 'disturbance_fat'
    rep = fjedr_report(bag, tmp_path / 'report')
    assert rep.returncode == 0, rep.stderr
    run = json.loads(rep.stdout.strip().splitlines()[-1])['runs'][0]
    assert (run['controller'], run['scenario']) == ('fat', 'disturbance')
    sim = subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.sim',
            '--controller',
            'fat',
            '--duration',
            '20',
            '--disturbance',
            '60',
            '--disturbance-time',
            '10',
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=300,
    )
    batch = json.loads(sim.stdout.strip().splitlines()[-1])
    for key, value in run['indexes'].items():
        assert value[0] == pytest.approx(metrics_node[key][0], rel=1e-9, abs=1e-12), key
        assert value[0] == pytest.approx(batch[key][0], rel=1e-9, abs=1e-12), key
    assert len(list((tmp_path / 'report').glob('fig*.png'))) == 4  # the disturbed run's Figs. 8-11

    # the report's window is the run's plan as the recorder kept it, not a topic's last message
    meta = bag / 'metadata.yaml'
    original = meta.read_text()
    info = yaml.safe_load(original)['rosbag2_bagfile_information']
    assert json.loads(info['custom_data']['fjedr.window']) == [15.0, 20.0]

    def report_with_window(text):
        edited = yaml.safe_load(original)
        edited['rosbag2_bagfile_information']['custom_data']['fjedr.window'] = text
        meta.write_text(yaml.safe_dump(edited))
        return fjedr_report(bag, tmp_path / 'edited')

    later = report_with_window('[18.0, 20.0]')
    assert later.returncode == 0, later.stderr
    narrowed = json.loads(later.stdout.strip().splitlines()[-1])['runs'][0]['indexes']
    assert narrowed['max_abs_e'][0] <= run['indexes']['max_abs_e'][0]
    assert narrowed['rms_e'][0] != pytest.approx(run['indexes']['rms_e'][0], rel=1e-6)
    broken = report_with_window('[15, oops')
    assert broken.returncode != 0 and 'Traceback' not in broken.stderr, broken.stderr
    assert "custom_data fjedr.window is not [start, end] in s" in broken.stderr, broken.stderr


@pytest.mark.slow
def test_figures_are_drawn_from_the_bag_data(tmp_path):
    """The curves of Figs. 8 and 10 are the bag's q and v, sample for sample."""
    from fjedr_ros.reports.experiment import read_run, report

    out = tmp_path / 'exp'
    launch = subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.experiment',
            '--json',
            '--controller',
            'dafc',
            '--scenario',
            'disturbance',
            '--duration',
            '4',
            '--disturbance-time',
            '2',
            '--out',
            str(out),
            '--storage',
            'sqlite3',
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=300,
    )
    assert launch.returncode == 0, launch.stderr[-3000:]
    bag = out / 'bags' / 'disturbance_dafc'
    assert list(bag.glob('*.db3'))  # --storage reached the recorder
    run = read_run(bag)
    # whole: the nodes that stop before the recorder wait until it has acknowledged their last
    # messages
    assert len(run.t) == 401 and run.t[-1] == pytest.approx(4.0), (len(run.t), run.t[-1])
    _, _, figures = report([bag], tmp_path / 'report')
    by_name = {f.path.name: f for f in figures}
    x, y = by_name['fig08_disturbance_tracking.png'].lines['DAFC']
    np.testing.assert_array_equal(x, run.t)
    np.testing.assert_array_equal(y, run.q[:, 0])
    _, v = by_name['fig10_disturbance_voltage.png'].lines['DAFC']
    np.testing.assert_array_equal(v, run.v[:, 0])
    assert run.disturbance_time == pytest.approx(2.0)


STRANGER = """
import sys, time
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('stranger')
pubs = [node.create_publisher(String, topic, 10) for topic in sys.argv[1:]]
k = 0
while True:
    for pub in pubs:
        pub.publish(String(data=f'stranger {k}'))
    k += 1
    time.sleep(0.02)
"""


@pytest.mark.slow
def test_a_stranger_on_one_of_the_projects_topics_takes_nothing_from_the_bag(ros, tmp_path):
    """Reproduces #15: a std_msgs/String publisher on /fjedr/joint1/applied_voltage before the
    plant started was once recorded as that topic, and none of the plant's voltages were. A
    stranger's type on a topic the project does not know is recorded, and a conflict there is
    reported too. (One DDS participant cannot hold two types on a topic: the stranger is a
    process of its own.)"""
    applied = applied_voltage_topic('joint1')
    bag = tmp_path / 'bag'
    args = ros_args(
        node='recorder',
        output=str(bag),
        storage='mcap',
        topics="['/fjedr/*']",
        joint_names='[joint1]',
    )
    stranger = subprocess.Popen(
        [sys.executable, '-c', STRANGER, applied, '/fjedr/notes'], start_new_session=True
    )
    try:
        spin_until(
            ros,
            lambda: (
                ros.count_publishers(applied) == 1 and ros.count_publishers('/fjedr/notes') == 1
            ),
        )
        with nodes(tmp_path, ('recorder', args)) as procs:
            spin_until(ros, lambda: ros.count_subscribers('/fjedr/notes') == 1, processes=procs)
            plant = ros.create_publisher(Float64, applied, DURABLE_QOS)
            spin_until(ros, lambda: plant.get_subscription_count() == 1, processes=procs)
            for k in range(50):
                plant.publish(Float64(data=k * 0.1))
            assert plant.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
            other = ros.create_publisher(Float64, '/fjedr/notes', DATA_QOS)  # a conflict there
            spin_until(
                ros,
                lambda: 'type conflict on /fjedr/notes' in procs[0].log_path.read_text(),
                processes=procs,
            )
            procs[0].process.send_signal(signal.SIGINT)
            procs[0].process.wait(timeout=30)
            log = procs[0].log_path.read_text()
            ros.destroy_publisher(other)
            ros.destroy_publisher(plant)
    finally:
        stranger.kill()
        stranger.wait()
    got = _read(bag)
    assert [m.data for _, m in got[applied]] == [
        k * 0.1 for k in range(50)
    ]  # every voltage, nothing else
    notes = [m.data for _, m in got['/fjedr/notes']]
    assert notes and all(n.startswith('stranger ') for n in notes)
    assert (
        f'type conflict on {applied}: a publisher of std_msgs/msg/String, '
        f'but {applied} is recorded as '
        'std_msgs/msg/Float64'
    ) in log
    assert (
        'type conflicts, not recorded: std_msgs/msg/String on /fjedr/joint1/applied_voltage' in log
    )
    assert 'std_msgs/msg/Float64 on /fjedr/notes' in log


@pytest.fixture
def small_disk(tmp_path):
    """A 256 KiB tmpfs (root only: skipped, saying why, where it cannot be mounted)."""
    mount = tmp_path / 'small_disk'
    mount.mkdir()
    done = subprocess.run(
        ['mount', '-t', 'tmpfs', '-o', 'size=256k', 'tmpfs', str(mount)],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        pytest.skip(f'cannot mount a small tmpfs here (needs root): {done.stderr.strip()}')
    try:
        yield mount
    finally:
        subprocess.run(['umount', '-l', str(mount)], check=False)


@pytest.mark.slow
def test_a_full_disk_stops_the_recorder_with_a_readable_bag_and_an_error(
    ros, tmp_path, small_disk
):
    """Reproduces #15: recording onto a 256 KiB tmpfs once died of SIGBUS in the journal (a store
    through the map onto a full file system) with an empty bag and no word."""
    bag = small_disk / 'bag'
    args = ros_args(
        node='recorder', output=str(bag), storage='mcap', topics="['/rt/*']", joint_names='[a]'
    )
    pub = ros.create_publisher(Float64, '/rt/value', DATA_QOS)
    from diagnostic_msgs.msg import DiagnosticArray

    diagnostics = []
    sub = ros.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 10)
    with nodes(tmp_path, ('recorder', args)) as procs:
        spin_until(
            ros,
            lambda: pub.get_subscription_count() == 1 and sub.get_publisher_count() == 1,
            processes=(),
        )
        sent = 0
        while procs[0].process.poll() is None and sent < 200_000:  # far more than 256 KiB holds
            pub.publish(Float64(data=float(sent)))
            sent += 1
            if sent % 100 == 0:
                rclpy.spin_once(ros, timeout_sec=0.001)
        procs[0].process.wait(timeout=30)
        spin_until(ros, lambda: diagnostics, timeout=5)
        log = procs[0].log_path.read_text()
    assert procs[0].process.returncode == 1, log[-2000:]  # the run is marked failed
    assert 'disk full: recording stopped after' in log and 'Bus error' not in log
    assert (
        diagnostics[-1].status[0].level in (2, b'\x02')
        and 'disk full' in diagnostics[-1].status[0].message
    )
    got = _read(bag)  # readable, metadata written
    values = [m.data for _, m in got['/rt/value']]
    # what it had, in order, each once (the test floods a KEEP_LAST publisher, which itself drops
    # what its history cannot hold: gaps are the publisher's, seen idle too)
    assert len(values) > 1000 and values == sorted(set(values))
    recorded = int(log.split('disk full: recording stopped after ')[1].split()[0])
    assert recorded == len(values)


@pytest.mark.parametrize('where', ['under_a_file', 'proc', 'read_only'])
def test_a_bag_folder_that_cannot_be_written_is_refused_naming_it(tmp_path, where):
    """#15: these once ended in an OSError traceback."""
    if where == 'under_a_file':
        (tmp_path / 'a_file').write_text('')
        output = tmp_path / 'a_file' / 'bag'
    elif where == 'proc':
        output = Path('/proc/fjedr_bag')
    else:
        ro = tmp_path / 'ro'
        ro.mkdir()
        mounted = subprocess.run(
            ['mount', '-t', 'tmpfs', '-o', 'ro,size=64k', 'tmpfs', str(ro)],
            capture_output=True,
            text=True,
        )
        if mounted.returncode != 0:
            pytest.skip(
                f'cannot mount a read-only tmpfs here (needs root): {mounted.stderr.strip()}'
            )
        output = ro / 'bag'
    try:
        p = run_node(
            'recorder',
            [
                *ros_args(
                    node='recorder',
                    output=str(output),
                    storage='mcap',
                    topics="['/rt/*']",
                    joint_names='[a]',
                )
            ],
        )
    finally:
        if where == 'read_only':
            subprocess.run(['umount', '-l', str(tmp_path / 'ro')], check=False)
    assert p.returncode == 2, p.stderr[-2000:]
    assert f"'recorder.output' is {output}: cannot write a bag there" in p.stderr
    assert 'Traceback' not in p.stderr


FORGER = """
import sys, time
import rclpy
from fjedr_msgs.msg import Indexes
rclpy.init()
node = rclpy.create_node('forger')
pub = node.create_publisher(Indexes, '/fjedr/indexes', 10)
while True:
    # a window of its own choosing and indexes far from the run's
    pub.publish(Indexes(name=['joint1'], window_start=1.0, window_end=2.0, complete=True,
                        max_abs_e=[1e-6], rms_e=[1e-6]))
    time.sleep(0.01)
"""


@pytest.mark.slow
def test_indexes_forged_by_a_stranger_are_left_out_of_the_report_and_the_run_is_marked(
    ros, tmp_path
):
    """A stranger publishing fjedr_msgs/Indexes on /fjedr/indexes once the run has started (its
    window 1-2 s; fjedr-report once took the last message's window and computed its Table 1 over
    it, and the launcher took whichever came last): the launcher leaves them out of its Table 1
    and marks the run (exit 3); the recorder keeps them, marked untrusted in the bag's metadata
    with the forger named;
    fjedr-report leaves them out, its Table 1 is the metrics node's to 1e-9 over the run's own
    window, and the run is marked (exit 3 without --allow-degraded). /fjedr/start is in the bag."""
    from rosgraph_msgs.msg import Clock

    from fjedr_ros.recording.provenance import untrusted_spans

    ticks = []
    clock = ros.create_subscription(Clock, '/clock', ticks.append, 10)
    out = tmp_path / 'exp'
    launch = subprocess.Popen(
        experiment_command(out, 20),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )
    forger = None
    try:
        spin_until(ros, lambda: bool(ticks) or launch.poll() is not None, 120.0)
        forger = subprocess.Popen([sys.executable, '-c', FORGER], start_new_session=True)
        stdout, stderr = launch.communicate(timeout=300)
    finally:
        for p in (launch, forger):
            if p is not None and p.poll() is None:
                p.kill()
                p.communicate()
        ros.destroy_subscription(clock)
    # the launcher judges the indexes as the recorder does: the forger's are not its Table 1's
    assert launch.returncode == 3, stderr[-3000:]
    said = json.loads(stdout.strip().splitlines()[-1])
    metrics_node = said['results']['nominal']['fat']
    launcher_left_out = [
        r for r in said['runs'][0]['degraded'] if 'on /fjedr/indexes left out' in r
    ]
    assert launcher_left_out and '/forger' in launcher_left_out[0], said['runs'][0]['degraded']
    bag = out / 'bags' / 'nominal_fat'
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    marked = untrusted_spans(info.get('custom_data'))
    assert set(marked) == {'/fjedr/indexes'}, marked
    assert marked['/fjedr/indexes']['messages'] > 0
    assert any('/forger' in c for c in marked['/fjedr/indexes']['causes']), marked
    # the window a report takes is the run's plan (15 s to its 20 s end), kept by the recorder
    assert json.loads(info['custom_data']['fjedr.window']) == [15.0, 20.0]
    assert metrics_node['max_abs_e'][0] > 1e-4  # the run's own error, not the forged 1e-6
    topics = {t['topic_metadata']['name'] for t in info['topics_with_message_count']}
    assert '/fjedr/start' in topics

    def report(*extra):
        return fjedr_report(bag, tmp_path / 'report', *extra)

    marked_run = report()
    assert marked_run.returncode == 3, marked_run.stderr
    # the graph may list the forger's writer before it names its node: then that is a cause too
    left_out = re.search(
        r'\d+ message\(s\) on /fjedr/indexes left out: they came while (.*) was on it',
        marked_run.stderr,
    )
    assert left_out is not None, marked_run.stderr
    assert '/forger' in left_out.group(1), marked_run.stderr
    assert '_UNKNOWN_' not in marked_run.stderr
    run = json.loads(report('--allow-degraded').stdout.strip().splitlines()[-1])['runs'][0]
    for key, value in run['indexes'].items():
        assert value[0] == pytest.approx(metrics_node[key][0], rel=1e-9, abs=1e-12), key
