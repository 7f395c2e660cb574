"""hardware_bridge through the device emulator, at topic level: the port vanishing and coming back,
faults on the line, the board's watchdog, bad parameters, and the paper's experiment end to end."""

import json
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import graph  # noqa: F401  (this run's ROS domain)
from emulator import RIG_FILES, Emulator
from graph import (
    ParameterClient,
    nodes,
    real_time_status,
    ros_args,
    run_node,
    spin_until,
    wait_matched,
)

import rclpy  # noqa: E402,F401  (pinned: a broken wheel fails the suite, never skips it)
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from fjedr_msgs.msg import ActuatorState  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from fjedr_ros.recording.bags import topic_messages  # noqa: E402
from fjedr_ros.nodes.qos import DATA_QOS  # noqa: E402
from fjedr_ros.recording.topics import ACTUATOR, JOINT_STATES, START, voltage_command_topic  # noqa: E402
from fjedr_ros.rig.replay import replay  # noqa: E402

# every test here runs a real-time graph: `make test` runs them one after another on one worker
pytestmark = pytest.mark.realtime

BRIDGE = 'hardware_bridge'
FULL_SCALE = 10000  # rig_emulator.yaml
AMPLIFIER_VOLTS = 12.0
LONGER_THAN_A_TEST = 30.0  # s: a command timeout that no test here waits out


class Answerer:
    """The test as the controller: answers every joint state with a fixed voltage while `on`."""

    def __init__(self, ros, volts):
        self.on, self.volts = True, volts
        self.states, self.actuator, self.diagnostics = [], [], []
        self.pub = ros.create_publisher(Float64, voltage_command_topic('joint1'), DATA_QOS)
        self.subs = [
            ros.create_subscription(JointState, JOINT_STATES, self._state, DATA_QOS),
            ros.create_subscription(ActuatorState, ACTUATOR, self.actuator.append, DATA_QOS),
            ros.create_subscription(DiagnosticArray, '/diagnostics', self._diag, 10),
        ]

    def _state(self, msg):
        self.states.append(msg)
        if self.on:
            self.pub.publish(Float64(data=self.volts))

    def _diag(self, msg):
        for status in msg.status:
            if status.name.startswith(BRIDGE):
                self.diagnostics.append(status)

    def start(self, ros, procs):
        """Start a bridge run with autostart false once the test is connected to it: its first
        samples are then answered, however slow discovery is on a loaded machine."""
        from std_msgs.msg import Empty

        start = ros.create_publisher(Empty, START, DATA_QOS)
        wait_matched(ros, [self.pub, *self.subs[:2], start], processes=procs)
        spin_until(ros, lambda: start.publish(Empty()) or self.actuator, processes=procs)

    def values(self):
        return {kv.key: kv.value for kv in self.diagnostics[-1].values} if self.diagnostics else {}


def _bridge_args(emulator, **params):
    params = {'port': emulator.port, 'autostart': 'true', 'duration': 0.0, **params}
    return ros_args(*RIG_FILES, node=BRIDGE, **params)


def _ns(msg):
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


def _duty(volts):
    return round(volts / AMPLIFIER_VOLTS * FULL_SCALE)


def test_the_port_vanishing_holds_zero_volts_and_recovers_with_zero_until_a_fresh_command(
    ros, tmp_path
):
    emulator = Emulator(tmp_path, '--unplug-seconds', '1.0')
    a = Answerer(ros, 4.0)
    try:
        # a command timeout longer than the test: what keeps zero volts after the reconnect is the
        # bridge's rule "fresh command first", not the stale-command timeout
        with nodes(
            tmp_path,
            ('hardware_bridge', _bridge_args(emulator, command_timeout=LONGER_THAN_A_TEST)),
        ) as procs:
            wait_matched(ros, [a.pub, *a.subs[:2]], processes=procs)
            spin_until(ros, lambda: len(a.states) > 50, processes=procs)
            a.on = False  # the controller goes quiet, then the port goes
            emulator.proc.send_signal(signal.SIGUSR1)
            spin_until(
                ros, lambda: a.values().get('connected') == 'False', timeout=5, processes=procs
            )
            lost = a.diagnostics[-1]
            spin_until(
                ros, lambda: a.values().get('reconnects') == '1', timeout=10, processes=procs
            )
            back = len(a.states)
            spin_until(
                ros, lambda: len(a.states) > back + 30, processes=procs
            )  # sampling, nobody answering
            a.on = True
            resumed = len(a.actuator)
            spin_until(
                ros, lambda: any(m.applied[0] > 0 for m in a.actuator[resumed:]), processes=procs
            )
            log = procs[0].log_path.read_text()
    finally:
        emulator.stop()
    assert lost.level in (2, b'\x02') and 'board not connected' in lost.message  # ERROR, named
    assert 'lost the board' in log and 'the board is back' in log
    events = emulator.events()
    causes = [e['cause'] for e in events]
    unplugged = causes.index('unplugged')
    assert events[unplugged]['duty'] == [_duty(4.0)]  # the held command, until ...
    trip = events[unplugged + 1]
    assert trip['cause'] == 'watchdog' and trip['duty'] == [0]
    assert trip['t'] - events[unplugged]['t'] <= 0.05 + 0.003  # ... the board's 50 ms watchdog
    plugged = causes.index('plugged')
    after = events[plugged + 1 :]
    first_nonzero = next(i for i, e in enumerate(after) if e['duty'] != [0])
    assert after[0]['cause'] == 'hello' and first_nonzero >= 1
    # zero until the test answered again: the first nonzero duty is 4 V, after the resumption
    assert after[first_nonzero]['duty'] == [_duty(4.0)]
    zero_samples = [
        m for m in a.actuator[:resumed] if m.header.stamp.sec * 1e9 + m.header.stamp.nanosec > 0
    ][-20:]
    assert len(zero_samples) == 20 and all(list(m.applied) == [0.0] for m in zero_samples)


@pytest.mark.parametrize('how', ['kill', 'interrupt'])
def test_the_board_stops_the_motor_when_the_bridge_stops_talking(ros, tmp_path, how):
    emulator = Emulator(tmp_path)
    a = Answerer(ros, 6.0)
    try:
        with nodes(tmp_path, ('hardware_bridge', _bridge_args(emulator))) as procs:
            wait_matched(ros, [a.pub, *a.subs[:2]], processes=procs)
            spin_until(
                ros, lambda: any(list(m.applied) == [6.0] for m in a.actuator), processes=procs
            )
            procs[0].process.send_signal(signal.SIGKILL if how == 'kill' else signal.SIGINT)
            procs[0].process.wait(10)
            time.sleep(0.3)
    finally:
        emulator.stop()
    events = emulator.events()
    last_command = max(e['t'] for e in events if e['cause'] == 'command')
    assert events[-1]['duty'] == [0]
    if how == 'kill':  # nobody said stop: the watchdog did, 50 ms after the last duty frame
        assert events[-1]['cause'] == 'watchdog'
        assert (
            0.05 - 1e-6 <= events[-1]['t'] - last_command <= 0.05 + 0.003
        )  # the board's 1 ms steps
    else:  # a clean shutdown says STOP itself, after the last duty frame
        # Judged by the board's own event order, not by a wall-clock bound: a bridge stalled for
        # 50 ms after SIGINT may see the watchdog first, and still must say STOP.
        after = [e for e in events if e['t'] >= last_command][1:]
        assert after[-1]['cause'] == 'stop', after
        assert {e['cause'] for e in after} <= {'watchdog', 'stop'} and all(
            e['duty'] == [0] for e in after
        ), after


def test_the_board_is_stopped_when_the_run_reaches_its_duration(ros, tmp_path):
    emulator = Emulator(tmp_path)
    a = Answerer(ros, 5.0)
    try:
        args = _bridge_args(
            emulator, duration=1.0, autostart='false', command_timeout=LONGER_THAN_A_TEST
        )
        with nodes(tmp_path, ('hardware_bridge', args)) as procs:
            a.start(ros, procs)
            log = procs[0].log_path
            spin_until(
                ros, lambda: 'finished at t = 1 s' in log.read_text(), timeout=30, processes=procs
            )
            # read before the node is stopped: its own shutdown STOP would hide the one at the end
            deadline = time.monotonic() + 5
            while emulator.events()[-1]['cause'] != 'stop' and time.monotonic() < deadline:
                time.sleep(0.05)
            events = emulator.events()
    finally:
        emulator.stop()
    commands = [i for i, e in enumerate(events) if e['cause'] == 'command']
    assert events[commands[-1]]['duty'] == [_duty(5.0)]  # the run was driving when it ended
    assert [e['cause'] for e in events[commands[-1] + 1 :]] == ['stop'] and events[-1]['duty'] == [
        0
    ]
    assert '(101 samples' in log.read_text()


def test_board_faults_are_counted_and_reported(ros, tmp_path):
    emulator = Emulator(tmp_path, '--inject', 'amplifier@40', '--inject', 'wrong_duty@150')
    a = Answerer(ros, 3.0)
    try:
        # a long command timeout and a 50 ms reply timeout: as in the line-fault test, only the
        # injected faults may count
        args = _bridge_args(
            emulator, command_timeout=LONGER_THAN_A_TEST, reply_timeout=0.05, autostart='false'
        )
        with nodes(tmp_path, ('hardware_bridge', args)) as procs:
            a.start(ros, procs)
            # reply 150 is a second or so after the answers began: the duty echoed is then the
            # test's, one count off
            spin_until(ros, lambda: len(a.states) > 200, processes=procs)
            seen = len(a.diagnostics)
            spin_until(ros, lambda: len(a.diagnostics) > seen, timeout=5, processes=procs)
            values = a.values()
            log = procs[0].log_path.read_text()
    finally:
        emulator.stop()
    assert values['board_amplifier'] == '1'
    assert values['duty_mismatches'] == '1'
    assert a.diagnostics[-1].level in (1, b'\x01')
    assert "board flags {'amplifier': 1}, duty mismatches 1" in a.diagnostics[-1].message
    assert 'the board reports amplifier (1 so far)' in log
    mismatch = re.findall(r'the board applies duty \[(-?\d+)\], the bridge sent \[(-?\d+)\]', log)
    assert [int(echoed) - int(sent) for echoed, sent in mismatch] == [1]  # the injected one, once
    commanded = [e['duty'] for e in emulator.events() if e['cause'] == 'command']
    assert set(map(tuple, commanded[commanded.index([_duty(3.0)]) :])) == {
        (_duty(3.0),)
    }  # nothing else sent


def test_a_stalled_bridge_counts_the_samples_it_missed_and_stamps_each_at_its_instant(
    ros, tmp_path
):
    """The bridge stopped for 0.3 s mid-run (SIGSTOP): the board ran on with its duty held (then
    its watchdog's zero), so those samples were missed, and the samples after the stall are
    stamped with their own instants on the timer's grid, not 0.3 s early. Judged by the board's
    own clock: a sample reply's device time minus its stamp is, in the median, the same after the
    stall as before it, within a period (unchanged, it would be 0.3 s more); the stamps skip the
    stall's periods, and the summary, the actuator's reports and the stamps missing from the
    joint states agree on how many were missed. (Medians: a stop that falls between a tick and
    its request makes that one sample's request late, whatever its stamp.)"""
    truth = tmp_path / 'truth.jsonl'
    emulator = Emulator(tmp_path, '--truth', str(truth))
    a = Answerer(ros, 3.0)
    h, pause = 0.01, 0.3
    try:
        # command timeout and reply timeout as in the fault tests: only the stall may count
        args = _bridge_args(
            emulator,
            duration=3.0,
            autostart='false',
            command_timeout=LONGER_THAN_A_TEST,
            reply_timeout=0.05,
        )
        with nodes(tmp_path, ('hardware_bridge', args)) as procs:
            a.start(ros, procs)
            spin_until(ros, lambda: len(a.states) > 50, processes=procs)
            procs[0].process.send_signal(signal.SIGSTOP)
            time.sleep(pause)
            procs[0].process.send_signal(signal.SIGCONT)
            log = procs[0].log_path
            spin_until(
                ros, lambda: 'finished at t = 3 s' in log.read_text(), timeout=30, processes=procs
            )
            # the last sample taken answered (its actuator report out)
            spin_until(ros, lambda: _ns(a.actuator[-1]) >= _ns(a.states[-1]), processes=procs)
            text = log.read_text()
    finally:
        emulator.stop()
    summary = re.search(r'finished at t = 3 s \(301 samples, (\d+) missed', text)
    assert summary, text[-2000:]
    missed = int(summary.group(1))
    k = sorted({round(_ns(m) * 1e-9 / h) for m in a.states})
    assert missed == 301 - len(k), (missed, len(k), k[-1])
    gaps = np.diff(k)
    assert gaps.max() >= pause / h - 5, gaps.max()  # the stall's samples: missed, not renumbered
    stall = int(np.argmax(gaps))
    # what the metrics node counts the run by: every miss up to the last sample taken
    assert a.actuator[-1].missed_samples == missed - (300 - k[-1]) >= pause / h - 5
    replies = {}
    for line in truth.read_text().splitlines():
        event = json.loads(line)
        replies.setdefault(event['seq'], event['t'])  # the reply the bridge took: the first
    offset = np.array([replies[s] - s * h for s in k])
    before, after = np.median(offset[: stall + 1]), np.median(offset[stall + 1 :])
    assert abs(after - before) <= h, (before, after, k[stall], k[stall + 1])


@pytest.mark.parametrize(
    'emulator_args',
    [
        (
            '--inject',
            'garbage@40',
            '--inject',
            'partial@50',
            '--inject',
            'bad_crc@60',
            '--inject',
            'old_seq@70',
            '--inject',
            'duplicate@80',
        )
    ],
)
def test_line_faults_are_counted_reported_and_never_a_wrong_voltage(ros, tmp_path, emulator_args):
    emulator = Emulator(tmp_path, *emulator_args)
    a = Answerer(ros, 3.0)
    try:
        # a command timeout longer than the test (a rig refuses 0, never): a test process slow to
        # answer for 50 ms would otherwise see the stale-command zero (test_safety's subject), and
        # every duty frame must be the one commanded. reply_timeout 50 ms, not the rig's 4 ms: on a
        # loaded machine a stall of a few ms would make a late reply one more out-of-order frame;
        # only the injected faults count
        args = _bridge_args(emulator, command_timeout=LONGER_THAN_A_TEST, reply_timeout=0.05)
        with nodes(tmp_path, ('hardware_bridge', args)) as procs:
            wait_matched(ros, [a.pub, *a.subs[:2]], processes=procs)
            spin_until(ros, lambda: len(a.states) > 150, processes=procs)
            seen = len(a.diagnostics)
            spin_until(ros, lambda: len(a.diagnostics) > seen, timeout=5, processes=procs)
            values = a.values()
            assert procs[0].process.poll() is None  # no crash
    finally:
        emulator.stop()
    assert int(values['link_bad_checksums']) >= 1
    assert int(values['link_out_of_order']) == 2  # the old sequence number and the duplicate
    assert int(values['link_skipped_bytes']) >= 16
    assert int(values['missed_samples']) >= 3  # partial, bad checksum, old sequence number
    assert a.diagnostics[-1].level in (1, b'\x01') and 'link faults' in a.diagnostics[-1].message
    assert {tuple(m.applied) for m in a.actuator} <= {(0.0,), (3.0,)}
    commanded = [e['duty'] for e in emulator.events() if e['cause'] == 'command']
    first = commanded.index([_duty(3.0)])  # zero volts before the first valid command, then:
    assert set(map(tuple, commanded[:first])) <= {(0,)}  # (while the graph was connecting)
    assert set(map(tuple, commanded[first:])) == {
        (_duty(3.0),)
    }  # every duty frame the one commanded
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in a.states]
    assert stamps == sorted(set(stamps))  # each sample once, in order


def test_a_rig_refuses_to_disable_its_command_timeout_at_start(tmp_path):
    p = run_node('hardware_bridge', [*ros_args(*RIG_FILES, node=BRIDGE, command_timeout=0.0)])
    assert p.returncode == 2
    assert "'hardware_bridge.command_timeout' must be > 0 and <= 60, not 0" in p.stderr


def test_the_rigs_safety_limits_can_only_be_tightened_while_it_runs(ros, tmp_path):
    """Reproduces `ros2 param set /hardware_bridge command_timeout 0.0` during a run (once
    accepted: the board then held 6 V for as long as it was fed), then a 6 V command and silence:
    the duty goes to zero after the timeout in effect."""
    emulator = Emulator(tmp_path)
    a = Answerer(ros, 6.0)
    a.on = False
    try:
        with nodes(
            tmp_path, ('hardware_bridge', _bridge_args(emulator, command_timeout=0.05))
        ) as procs:
            wait_matched(ros, [a.pub, *a.subs[:2]], processes=procs)
            params = ParameterClient(ros, BRIDGE, procs)
            refused = [
                (name, value, params.set(name, value))
                for name, value in [
                    ('command_timeout', 0.0),
                    ('command_timeout', 1.0),
                    ('command_limit', 5000.0),
                    ('u_max', 24.0),
                    ('calibration.amplifier_volts', 24.0),
                ]
            ]
            tightened = [
                params.set(name, value)
                for name, value in [('command_timeout', 0.04), ('command_limit', 500.0)]
            ]
            assert params.get('command_timeout').double_value == 0.04
            spin_until(ros, lambda: len(a.states) > 20, processes=procs)
            a.on = True  # one answer ...
            spin_until(
                ros, lambda: any(list(m.applied) == [6.0] for m in a.actuator), processes=procs
            )
            a.on = False  # ... then silence
            spin_until(
                ros, lambda: list(a.actuator[-1].applied) == [0.0], timeout=10, processes=procs
            )
            log = procs[0].log_path.read_text()
    finally:
        emulator.stop()
    assert not any(result.successful for _, _, result in refused)
    reasons = [result.reason for _, _, result in refused]
    assert "'hardware_bridge.command_timeout' must be > 0 and <= 60, not 0" in reasons[0]
    assert (
        "'hardware_bridge.command_timeout' may only be tightened while the node runs: 1 is looser "
        "than 0.05 (0 means never)"
    ) in reasons[1]
    assert (
        "'hardware_bridge.command_limit' may only be tightened while the node runs: "
        "5000 is looser than 1000" in reasons[2]
    )
    assert all('read-only' in reason for reason in reasons[3:])
    assert log.count('refused command_timeout') == 2 and log.count('refused command_limit') == 1
    assert all(result.successful for result in tightened)
    # the board: 6 V held, then zero duty frames from the bridge (its timeout, still in force),
    # and zero from then on (how soon: test_safety's subject, on samples). The board's watchdog
    # only where the bridge sent no frame for its 50 ms (a bridge stalled on a loaded machine:
    # seen beside the suite), judged by the board's own clock
    events = emulator.events()
    driven = next(i for i, e in enumerate(events) if e['duty'] == [_duty(6.0)])
    after = events[driven:]
    sent = [e['duty'] for e in after if e['cause'] == 'command']
    zero = sent.index([0])
    assert sent[:zero] == [[_duty(6.0)]] * zero and sent[zero:] == [[0]] * (len(sent) - zero)
    assert after[-1]['duty'] == [0]
    for i, e in enumerate(after):
        if e['cause'] == 'watchdog':
            quiet = e['t'] - max(f['t'] for f in after[:i] if f['cause'] == 'command')
            assert quiet >= 0.05 - 0.002, (quiet, after[: i + 2])


def test_the_bridge_refuses_to_start_on_a_bad_calibration(tmp_path):
    p = run_node(
        'hardware_bridge',
        [*ros_args(*RIG_FILES, node=BRIDGE, **{'calibration.voltage_direction': '[0.0]'})],
    )
    assert p.returncode == 2
    assert (
        "'hardware_bridge.calibration.voltage_direction[0]' must be +1.0 or -1.0, not 0"
        in p.stderr
    )


@pytest.mark.slow
def test_the_papers_experiment_through_the_bridge_equals_its_replay(tmp_path):
    """fjedr-experiment --rig emulator, the FAT with the disturbance, then fjedr-report.

    The reference is the run replayed (fjedr_ros/rig/replay.py): a fresh emulated board driven
    through its protocol at the instants the run's board logged, the controller computed anew in
    the core from the bridge's joint state, and, per sample, the command the run's bridge chose
    (its own, an earlier one when late, 0 V when held), with the controller node's freeze over
    holds. Whatever the machine's timing did (late ticks, missed samples, holds), the replay has
    it, so the comparison is made in every run and exactly: the true link angle at every sample
    within 1e-9 rad, the indexes within 1e-9. It fails on a controller node that computes other
    than the core, a bridge limiter, disturbance or duty off, a sample lost or applied to the
    wrong sample; a calibration that is off is caught against the emulator's true angle below.
    How far the rig is from the lock-step simulator (the latency's share) is measured by
    bench/rig_vs_simulator.py, not asserted: it depends on how the machine kept time."""
    out = tmp_path / 'run'
    launcher = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.experiment',
            '--json',
            '--rig',
            'emulator',
            '--controller',
            'fat',
            '--scenario',
            'disturbance',
            '--out',
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        stdout, stderr = launcher.communicate(timeout=300)
    except subprocess.TimeoutExpired:
        launcher.send_signal(signal.SIGINT)  # it stops its nodes, which must not outlive the test
        launcher.communicate(timeout=60)
        raise
    real_time_status(launcher.returncode, stdout + stderr)
    summary = json.loads(stdout.strip().splitlines()[-1])
    got = summary['results']['disturbance']
    health = {r['controller']: r for r in summary['runs'] if r['scenario'] == 'disturbance'}
    summaries = {}
    taken = {}  # the samples the bridge says it took: 3001 less those it missed
    # the FAT's run: the DAFC's is the same controller node and bridge with another core (the
    # graph's lock-step test checks the DAFC node against the core), and it was 40 s of this tier
    for controller in ('fat',):
        log = (out / 'logs' / f'disturbance_{controller}' / 'hardware_bridge.log').read_text()
        finished = re.search(r'finished at t = 30 s \(3001 samples, (\d+) missed', log)
        assert finished, log[-2000:]
        assert 'lost the board' not in log, log[-2000:]
        taken[controller] = 3001 - int(finished.group(1))
        summaries[controller] = '\n'.join(
            line for line in log.splitlines() if 'finished at' in line or 'timing:' in line
        )
    _check_the_report(out)  # the bags agree with the metrics node, however the machine kept time
    for controller in ('fat',):
        _check_the_measured_angle_is_the_true_one(out, controller, taken[controller])
        # the run's health counts the samples the bridge missed (up to its last one taken: the
        # metrics node hears of a miss in the next sample's actuator report)
        bag = out / 'bags' / f'disturbance_{controller}'
        last = max(_ns(m) for m in topic_messages(bag, '/fjedr/joint_states')) // 10**7
        missed = 3001 - taken[controller] - (3000 - last)
        assert health[controller]['missed_samples'] == missed, (health, summaries[controller])
        run_dir = out / 'logs' / f'disturbance_{controller}'
        replayed, indexes = replay(
            run_dir,
            out / 'bags' / f'disturbance_{controller}',
            [*RIG_FILES, run_dir / 'launcher_overrides.yaml'],
            controller,
        )
        truth = _true_angles(run_dir)
        # every sample the bridge took, and no other (a sample it missed has no joint state)
        assert len(replayed.k) == taken[controller], (len(replayed.k), summaries[controller])
        # (the replay is the run at its first reply of each sample)
        drift = np.max(np.abs(replayed.q_true[:, 0] - [truth[k][0] for k in replayed.k]))
        assert drift <= 1e-9, (controller, drift, summaries[controller])
        for index in ('max_abs_e', 'rms_e', 'iae'):
            assert got[controller][index][0] == pytest.approx(indexes[index][0], rel=1e-9), (
                controller,
                index,
                summaries[controller],
            )


RAD_PER_COUNT = 0.0014487  # params/rig_emulator.yaml's joint potentiometer


def _check_the_measured_angle_is_the_true_one(out, controller, taken):
    """The bridge's joint angle of each sample against the emulator's true one at that reply
    (rig_emulator_truth.jsonl): they differ by the ADC's rounding and noise (0.5 count), never by
    a calibration that is off. Indexes computed on the measured angle alone passed with the joint
    zero 30 counts off; the true angle catches it, and the mean difference catches even 1 count.
    `taken`: the samples the bridge's summary says it took (a loaded machine misses some: their
    reply came after reply_timeout; CI's run missed 102), each in the bag and replied to."""
    run_dir = out / 'logs' / f'disturbance_{controller}'
    truth = _true_angles(run_dir)
    bag = out / 'bags' / f'disturbance_{controller}'
    measured = {
        (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) // 10**7: m.position[0]
        for m in topic_messages(bag, '/fjedr/joint_states')
    }
    both = sorted(set(truth) & set(measured))
    assert len(measured) == taken and len(both) == taken, (taken, len(both), len(truth))
    # not vacuous: a run that missed most of its samples compares too few to catch an offset
    assert taken >= 1500, (taken, len(truth))
    # against the reply the bridge took its sample from: the one nearest its angle, where the
    # board replied twice (asked again on a loaded machine, it replies at another instant: once
    # 5.6 counts away from the first reply)
    difference = (
        np.array([min((measured[k] - q for q in truth[k]), key=abs) for k in both]) / RAD_PER_COUNT
    )  # counts
    # beyond 4 counts: say which samples, their replies and their neighbours' presence, so that a
    # failure tells a stale angle (a neighbour missing) from an off calibration (everywhere)
    far = [
        (k, round(float(d), 2), len(truth[k]), k - 1 in measured, k + 1 in measured)
        for k, d in zip(both, difference)
        if abs(d) > 4.0
    ]
    assert not far, (np.max(np.abs(difference)), '(sample, counts, replies, k-1, k+1)', far[:20])
    assert abs(np.mean(difference)) <= 0.3, np.mean(difference)


def _true_angles(run_dir):
    """The emulator's true link angle at each of a sample's replies (more than one where the
    bridge asked again)."""
    truth = {}
    for line in (run_dir / 'rig_emulator_truth.jsonl').read_text().splitlines():
        event = json.loads(line)
        truth.setdefault(event['seq'], []).append(event['q'][0])
    return truth


def _check_the_report(out):
    """fjedr-report on a run's bags: Table 1 and figures, and indexes equal to its metrics
    node's."""
    r = subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.report',
            '--json',
            *sorted(str(b) for b in (out / 'bags').iterdir()),
            '--out',
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    real_time_status(r.returncode, r.stdout + r.stderr)  # 3 exactly when a run was degraded
    runs = json.loads(r.stdout.strip().splitlines()[-1])['runs']
    for run in runs:  # the report, from the bags, agrees with the metrics node of the run
        for index in ('max_abs_e', 'rms_e', 'iae'):
            assert run['indexes'][index][0] == pytest.approx(
                run['metrics_node'][index][0], rel=1e-9
            )
    assert (out / 'table1.md').is_file() and len(list(out.glob('*.png'))) >= 4


@pytest.mark.slow
def test_a_rig_run_whose_board_is_absent_fails_naming_the_port(tmp_path):
    """fjedr-experiment --rig serial with no board on the port: exit 1 within seconds, with the
    bridge's own words, not a silent wait."""
    absent = tmp_path / 'no_board'
    override = tmp_path / 'port.yaml'
    override.write_text(f'hardware_bridge:\n  ros__parameters:\n    port: {absent}\n')
    started = time.monotonic()
    p = subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.experiment',
            '--json',
            '--rig',
            'serial',
            '--controller',
            'fat',
            '--scenario',
            'nominal',
            '--duration',
            '2',
            '--no-record',
            '--out',
            str(tmp_path / 'run'),
            '--params',
            str(RIG_FILES[0]),
            '--params',
            str(RIG_FILES[1]),
            '--params',
            str(override),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 1, p.stderr[-2000:]
    assert (
        f'hardware_bridge says: board not connected (cannot open the board on {absent}' in p.stderr
    )
    assert time.monotonic() - started < 60
