"""Safety under bad input and faults, at topic level with real node processes."""

import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import graph  # noqa: F401  (this run's ROS domain)
from conftest import SINGLE_LINK
from graph import (
    ParameterClient,
    experiment_command,
    nodes,
    ros_args,
    spin_until,
    until_answered,
    wait_counts,
    wait_matched,
)

import rclpy  # noqa: E402  (pinned: a broken wheel fails the suite, never skips it)
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from fjedr_msgs.msg import ActuatorState, Reference  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from fjedr_ros.core.config import ExperimentConfig  # noqa: E402
from fjedr_ros.core.builders import build_controller  # noqa: E402
from fjedr_ros.core.sensing import Measurement  # noqa: E402
from fjedr_ros.core.trajectory import Reference as CoreReference  # noqa: E402
from fjedr_ros.recording.messages import ns_from_time  # noqa: E402
from fjedr_ros.nodes.convert import joint_state, time_from_ns  # noqa: E402
from fjedr_ros.nodes.qos import DATA_QOS, DURABLE_QOS  # noqa: E402
from fjedr_ros.recording.topics import (
    ACTUATOR,
    CLOCK,
    GROUND_TRUTH,
    INDEXES,
    JOINT_STATES,
    REFERENCE,
    START,
    applied_voltage_topic,
    voltage_command_topic,
)  # noqa: E402
from fjedr_ros.recording.topics import VOLTAGE_COMMANDS  # noqa: E402

U_MAX = 12.0
JOINT_TOPIC = voltage_command_topic('joint1')


def _sub(ros, msg_type, topic):
    got = []
    return got, ros.create_subscription(msg_type, topic, got.append, DATA_QOS)


def test_bad_commands_are_never_applied_and_are_counted(ros, tmp_path):
    """Non-finite and malformed commands are refused; a finite one beyond command_limit is
    applied saturated, as the amplifier would (eq. 3), and counted."""
    actuator, sub_act = _sub(ros, ActuatorState, ACTUATOR)
    applied, sub_applied = _sub(ros, Float64, applied_voltage_topic('joint1'))
    diagnostics, sub_diag = _sub(ros, DiagnosticArray, '/diagnostics')
    states, sub_states = _sub(ros, JointState, JOINT_STATES)
    single = ros.create_publisher(Float64, JOINT_TOPIC, DATA_QOS)
    multi = ros.create_publisher(JointState, VOLTAGE_COMMANDS, DATA_QOS)
    wait_counts(ros, {JOINT_TOPIC: (1, 0), VOLTAGE_COMMANDS: (1, 0)})
    with nodes(
        tmp_path, ('plant_simulator', ros_args(SINGLE_LINK, node='plant_simulator', duration=0.02))
    ) as procs:
        wait_counts(ros, {JOINT_TOPIC: (1, 1), VOLTAGE_COMMANDS: (1, 1)}, processes=procs)
        wait_matched(ros, [sub_act, sub_applied, sub_states, single, multi], processes=procs)
        spin_until(ros, lambda: states, processes=procs)
        for bad in (math.nan, math.inf, -math.inf):
            single.publish(Float64(data=bad))
        for names, effort in (
            (['joint1', 'joint2'], [1.0, 1.0]),
            (['elbow'], [1.0]),
            (['joint1'], [1.0, 2.0]),
            (['joint1'], [math.nan]),
        ):
            multi.publish(JointState(name=names, effort=effort))
        for pub in (single, multi):
            assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5))
        time.sleep(0.3)
        rclpy.spin_once(ros, timeout_sec=0.1)
        assert actuator == []  # nothing was applied: sample 0 still waits
        multi.publish(JointState(name=['joint1'], effort=[5.0]))  # valid: sample 0
        spin_until(ros, lambda: actuator, processes=procs)
        single.publish(Float64(data=-20.0))  # valid: sample 1, saturated
        spin_until(ros, lambda: len(actuator) >= 2, processes=procs)
        single.publish(Float64(data=1e9))  # finite, beyond command_limit: saturated, counted
        spin_until(ros, lambda: len(actuator) >= 3, processes=procs)
        seen = len(diagnostics)
        spin_until(ros, lambda: len(diagnostics) > seen, timeout=5, processes=procs)  # 1 Hz
        log = procs[0].log_path.read_text()
    assert [list(m.applied) for m in actuator[:3]] == [[5.0], [-U_MAX], [U_MAX]]
    assert [m.commands_beyond_limit for m in actuator[:3]] == [0, 0, 1]
    assert all(abs(m.data) <= U_MAX for m in applied)
    values = {kv.key: kv.value for kv in diagnostics[-1].status[0].values}
    assert values['rejected_non_finite'] == '4'  # nan, inf, -inf on Float64; nan effort
    assert values['commands_beyond_limit'] == '1'  # 1e9 V: applied as 12 V, and said
    assert values['rejected_malformed'] == '3'  # two joints, unknown name, effort length
    assert diagnostics[-1].status[0].level in (1, b'\x01')  # WARN
    assert f'rejected a command on {JOINT_TOPIC}: data is not finite' in log
    assert (
        'a command of 1e+09 V is beyond the command limit of 1000 V: saturated at u_max as any '
        'command; the run is marked (1 so far)'
    ) in log
    assert (
        f"rejected a command on {VOLTAGE_COMMANDS}: name names unknown joint(s) ['joint2']" in log
    )
    assert f'rejected a command on {VOLTAGE_COMMANDS}: effort[0] is not finite' in log


@pytest.mark.slow
@pytest.mark.realtime
def test_a_stale_command_times_out_to_zero_volts_and_resumes(ros, tmp_path):
    # transient local, as the recorder: every sample from the plant's first, whenever it matched
    applied = []
    sub_applied = ros.create_subscription(ActuatorState, ACTUATOR, applied.append, DURABLE_QOS)
    command = ros.create_publisher(Float64, JOINT_TOPIC, DATA_QOS)
    wait_counts(ros, {JOINT_TOPIC: (1, 0)})
    timeout, h = 0.2, 0.01
    args = ros_args(
        SINGLE_LINK,
        node='plant_simulator',
        timing='realtime',
        duration=0.0,
        command_timeout=timeout,
    )

    def volts():
        return [m.applied[0] for m in sorted(applied, key=lambda m: ns_from_time(m.header.stamp))]

    def zeros_after_last_nonzero():
        v = volts()
        nonzero = [i for i, x in enumerate(v) if x != 0.0]
        return len(v) - 1 - nonzero[-1] if nonzero else 0

    with nodes(tmp_path, ('plant_simulator', args)) as procs:
        wait_counts(ros, {JOINT_TOPIC: (1, 1)}, processes=procs)
        wait_matched(ros, [sub_applied, command], processes=procs)

        def send_for(seconds, base):
            # every command its own value, so that each sample says which command it applied
            sent = []
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                sent.append(base + 1e-3 * len(sent))
                command.publish(Float64(data=sent[-1]))
                rclpy.spin_once(ros, timeout_sec=0.01)
            return sent

        first = send_for(1.0, 4.0)
        spin_until(ros, lambda: zeros_after_last_nonzero() >= 60, processes=procs)  # 0.6 s at 0 V
        second = send_for(0.5, 3.0)
        spin_until(ros, lambda: set(volts()) & set(second), processes=procs)  # resumes
        # and times out again: every episode the log reports is then in the samples heard
        spin_until(ros, lambda: zeros_after_last_nonzero() >= 30, processes=procs)
        log = procs[0].log_path.read_text()
    v = volts()
    assert set(v) <= {0.0, *first, *second}  # nothing but the commands sent, or 0 V
    # Judged on the plant's samples, not on when this process stopped sending or heard of them: the
    # last command of the first burst that the plant applied came at or before the sample k2 that
    # first applied it; after that command the plant holds it for the timeout, then 0 V from sample
    # kz on. Ticks are at least a period apart, so kz - k2 <= timeout / h + 1, plus two samples'
    # margin for a tick of the plant's that was itself late.
    resumed = next(i for i, x in enumerate(v) if x in second)
    last = max(i for i, x in enumerate(v[:resumed]) if x != 0.0)
    k2 = v.index(v[last])
    kz = last + 1
    assert v[k2 - 1] != v[last]
    assert kz - k2 <= round(timeout / h) + 3, v[k2 - 1 : kz + 1]
    # and from below: the command is held for the timeout (20 periods) before 0 V; the command came
    # up to a period before k2, and a loaded machine's late ticks put fewer samples into 0.2 s (a
    # margin of 4: a timeout that were half as long, or none, is caught)
    assert kz - k2 >= round(timeout / h) - 5, v[k2 - 1 : kz + 1]
    assert all(x == 0.0 for x in v[kz:resumed])
    assert v[resumed - 1] == 0.0 and all(x in second for x in v[resumed:] if x != 0.0)
    assert v[-1] == 0.0
    # Reported once per episode, not once per sample: each time the commands stopped (twice here,
    # unless this process stalled for 0.2 s while sending: every stop the samples show counts), and
    # at the plant's first sample if no command had come by then (a command can come first when
    # discovery is quick): judged on the samples, from the first.
    nonzero_from = next(i for i, x in enumerate(v) if x != 0.0)
    stops = sum(
        1 for a, b in zip(v[nonzero_from:], v[nonzero_from + 1 :]) if a != 0.0 and b == 0.0
    )
    assert stops >= 2
    assert applied[0].header.stamp.sec == 0 and applied[0].header.stamp.nanosec <= 10_000_000
    before_first = 1 if v[0] == 0.0 else 0
    assert log.count('no valid command for 0.2 s: holding 0 V') == before_first + stops
    # every episode but the last (it lasts to the end) ends with the commands back
    assert log.count('valid commands are back') == before_first + stops - 1
    # each sample says whether it was held for a stale command: exactly the 0 V samples after the
    # first command (the wait for the first is not an episode: no command had gone stale)
    ordered = sorted(applied, key=lambda m: ns_from_time(m.header.stamp))
    held = [m.command_stale for m in ordered]
    assert held == [i >= nonzero_from and x == 0.0 for i, x in enumerate(v)]


# a node under another's name, publishing a constant voltage every 10 ms until it is killed
NAMESAKE = """
import sys, rclpy
from std_msgs.msg import Float64
from fjedr_ros.nodes.qos import DATA_QOS
rclpy.init()
node = rclpy.create_node('fjedr_test_probe')
pub = node.create_publisher(Float64, sys.argv[1], DATA_QOS)
node.create_timer(0.01, lambda: pub.publish(Float64(data=float(sys.argv[2]))))
rclpy.spin(node)
"""


# the fast tier judges strangers in the core (test_command_path); this, through a plant, is slow
@pytest.mark.slow
@pytest.mark.realtime
def test_only_the_named_command_source_drives_the_actuator(ros, tmp_path):
    """command_sources names this test's probe node. Its commands drive; while a stranger (a
    plain node with a Float64 publisher, as a stray `ros2 topic pub`) is on the command topic,
    nothing from the topic is applied, the plant holds 0 V and names the stranger on /diagnostics
    (ERROR); when the stranger leaves, the probe's commands drive again. The stranger's 7.77 V is
    never applied. Nor is a namesake's 5.55 V (a second node named /fjedr_test_probe: a name is
    not an identity), nor the 6.66 V of a stranger that waits until it is matched, publishes 20
    commands and leaves at once, five times over (it is gone before the plant's callbacks run)."""
    applied = []
    sub_applied = ros.create_subscription(ActuatorState, ACTUATOR, applied.append, DURABLE_QOS)
    diagnostics, sub_diag = _sub(ros, DiagnosticArray, '/diagnostics')
    command = ros.create_publisher(Float64, JOINT_TOPIC, DATA_QOS)
    args = ros_args(
        SINGLE_LINK,
        node='plant_simulator',
        timing='realtime',
        duration=0.0,
        command_timeout=0.2,
        command_sources='[/fjedr_test_probe]',
    )
    stranger = rclpy.create_node('stray_publisher')

    def volts():
        return [m.applied[0] for m in sorted(applied, key=lambda m: ns_from_time(m.header.stamp))]

    def send(base, until, also=None, timeout=30.0, stranger_volts=7.77):
        sent = []
        deadline = time.monotonic() + timeout
        while not until(sent):
            assert time.monotonic() < deadline, f'{timeout} s without it; applied: {volts()[-20:]}'
            sent.append(base + 1e-3 * len(sent))
            command.publish(Float64(data=sent[-1]))
            if also is not None:
                also.publish(Float64(data=stranger_volts))
            rclpy.spin_once(ros, timeout_sec=0.01)
        return sent

    def stranger_reported(text='/stray_publisher'):
        return any(
            s.level == DiagnosticStatus.ERROR and text in s.message
            for a in diagnostics
            for s in a.status
            if s.name.startswith('plant_simulator')
        )

    def hit_and_run(volts_sent):
        """Matched, 20 commands, gone. (That the plant's callbacks may run when the graph no
        longer shows it is test_command_path's and test_rclpy_private's: the matched count.)"""
        node = rclpy.create_node('hit_and_run')
        pub = node.create_publisher(Float64, JOINT_TOPIC, DATA_QOS)
        deadline = time.monotonic() + 30.0
        while pub.get_subscription_count() < 1:
            assert time.monotonic() < deadline, 'the hit-and-run writer never matched the plant'
            rclpy.spin_once(ros, timeout_sec=0.01)
        for _ in range(20):
            pub.publish(Float64(data=volts_sent))
        node.destroy_node()

    try:
        with nodes(tmp_path, ('plant_simulator', args)) as procs:
            wait_counts(ros, {JOINT_TOPIC: (1, 1)}, processes=procs)
            wait_matched(ros, [sub_applied, command, sub_diag], processes=procs)
            first = send(4.0, lambda sent: set(volts()) & set(sent) and len(sent) > 30)
            stray = stranger.create_publisher(Float64, JOINT_TOPIC, DATA_QOS)
            second = send(3.0, lambda sent: stranger_reported(), also=stray)
            second += send(3.0 + 1e-3 * len(second), lambda sent: len(sent) > 50, also=stray)
            stranger.destroy_publisher(stray)
            third = send(2.0, lambda sent: set(volts()) & set(sent) and len(sent) > 10)
            # another process, as a hostile user's would be, under the probe's own name
            namesake = subprocess.Popen([sys.executable, '-c', NAMESAKE, JOINT_TOPIC, '5.55'])
            try:
                fourth = send(1.0, lambda sent: stranger_reported('two nodes named'))
            finally:
                namesake.kill()
                namesake.wait()
            fifth = send(1.5, lambda sent: set(volts()) & set(sent) and len(sent) > 10)
            after = []
            for burst in range(5):
                hit_and_run(6.66)
                after += send(0.5 + 0.1 * burst, lambda sent: set(volts()) & set(sent))
            log = procs[0].log_path.read_text()
    finally:
        stranger.destroy_node()
    v = volts()
    assert not {7.77, 5.55, 6.66} & set(v)
    assert set(v) <= {0.0, *first, *second, *third, *fourth, *fifth, *after}
    assert 'two nodes named /fjedr_test_probe publish on' in log
    # each hold has one cause: a stranger's is not also called a stale command's
    held = [m for m in applied if m.held_for_strangers]
    assert held and not any(m.command_stale for m in held)
    assert 'only /fjedr_test_probe drive the actuator' in log
    assert '/stray_publisher publish on /fjedr/joint1/voltage_command' in log
    assert 'no stranger on /fjedr/joint1/voltage_command any more' in log
    assert 'not applied: ' in log and ' from strangers' in log  # the 0 V hold names its cause
    # held at 0 V from the stranger's detection until the probe's commands drove again
    first_third = next(i for i, x in enumerate(v) if x in third)
    held = v[max(i for i, x in enumerate(v[:first_third]) if x != 0.0) + 1 : first_third]
    assert len(held) >= 20 and set(held) == {0.0}


@pytest.mark.slow
@pytest.mark.realtime
def test_a_second_controller_in_the_same_domain_never_drives_the_plant(ros, tmp_path):
    """The FAT drives a real-time plant whose command_sources name it; a second controller (the
    PD, its own process, as someone starting another experiment in the domain) joins with its
    plausible voltages: while it is there nothing is applied (0 V), /diagnostics names
    /pd_controller; none of its commands is ever applied; when it stops, the FAT drives again."""
    from fjedr_msgs.msg import ControllerState

    applied, sub_applied = _sub(ros, ActuatorState, ACTUATOR)
    diagnostics, sub_diag = _sub(ros, DiagnosticArray, '/diagnostics')
    pd_said, sub_pd = _sub(ros, ControllerState, '/pd_controller/state')
    plant = ros_args(
        SINGLE_LINK,
        node='plant_simulator',
        timing='realtime',
        duration=0.0,
        command_timeout=0.05,
        command_sources='[/fat_controller]',
    )
    specs = [
        ('plant_simulator', plant),
        ('trajectory_generator', ros_args(SINGLE_LINK, sim_time=True)),
        ('fat_controller', ros_args(SINGLE_LINK, sim_time=True)),
    ]

    def driving():
        return len(applied) > 50 and all(m.applied[0] != 0.0 for m in applied[-10:])

    def second_reported():
        return any(
            s.level == DiagnosticStatus.ERROR and '/pd_controller' in s.message
            for a in diagnostics
            for s in a.status
            if s.name.startswith('plant_simulator')
        )

    with nodes(tmp_path, *specs) as procs:
        wait_matched(ros, [sub_applied, sub_diag], processes=procs)
        spin_until(ros, driving, processes=procs)
        before = len(applied)
        second = ros_args(SINGLE_LINK, sim_time=True) + ['-p', 'kind:=pd']
        (tmp_path / 'second').mkdir()
        with nodes(tmp_path / 'second', ('controller', second)) as pd:
            spin_until(ros, lambda: second_reported() and len(pd_said) > 100, processes=procs + pd)
            during = len(applied)
        spin_until(ros, lambda: len(applied) > during + 50 and driving(), processes=procs)
        log = procs[0].log_path.read_text()
    pd_commands = {m.command[0] for m in pd_said}
    assert not pd_commands & {m.command[0] for m in applied}
    assert not pd_commands & {m.applied[0] for m in applied}
    # judged on the samples: 0 V from the stranger's detection until it left
    volts = [m.applied[0] for m in applied[before:during]]
    assert volts[-20:] == [0.0] * 20, volts[-30:]
    assert '/pd_controller publish on /fjedr/joint1/voltage_command' in log


@pytest.mark.slow
@pytest.mark.realtime
def test_a_killed_controller_leaves_the_plant_at_zero_volts(ros, tmp_path):
    applied, sub_applied = _sub(ros, ActuatorState, ACTUATOR)
    args = ros_args(
        SINGLE_LINK, node='plant_simulator', timing='realtime', duration=0.0, command_timeout=0.05
    )
    specs = [
        ('plant_simulator', args),
        ('trajectory_generator', ros_args(SINGLE_LINK, sim_time=True)),
        ('fat_controller', ros_args(SINGLE_LINK, sim_time=True)),
    ]
    with nodes(tmp_path, *specs) as procs:
        wait_matched(ros, [sub_applied], processes=procs)
        spin_until(
            ros, lambda: len(applied) > 100 and applied[-1].applied[0] != 0.0, processes=procs
        )
        os.kill(procs[2].process.pid, signal.SIGKILL)
        killed_at = len(applied)

        def zeros_at_the_end():
            volts = [m.applied[0] for m in applied]
            return next((i for i, v in enumerate(reversed(volts)) if v != 0.0), 0)

        # until the plant has applied 20 samples of 0 V (what this process hears may lag the plant
        # by many samples on a loaded machine: once only 5 were heard 30 after the kill)
        spin_until(
            ros,
            lambda: len(applied) > killed_at + 30 and zeros_at_the_end() >= 20,
            processes=procs[:2],
        )
    # Judged on the samples, not on when this process heard of them (it may lag the plant):
    # after the controller's last command the plant holds it at most 50 ms (5 samples, plus the
    # tick in flight)
    # and then applies 0 V to the end.
    volts = [m.applied[0] for m in applied]
    zero_from = len(volts) - zeros_at_the_end()
    assert (
        zero_from >= killed_at and len(volts) - zero_from >= 20
    )  # the last heard before the kill was not 0 V
    # the samples that applied the last command received (ActuatorState.command, u before the
    # limiter): its own sample and those that held it. Not the applied volts: a controller
    # saturated before it died sends -12 V several samples running (run 62: 8 of them)
    commands = [m.command[0] for m in applied]
    last_command = commands[zero_from - 1]
    held = next(i for i, u in enumerate(reversed(commands[:zero_from])) if u != last_command)
    assert held <= 7, (commands[zero_from - 10 : zero_from + 2], volts[zero_from - 10 : zero_from])


@pytest.mark.slow
def test_controller_rejects_bad_states_and_references_without_corrupting_its_weights(
    ros, tmp_path
):
    kind = 'fat'
    config = ExperimentConfig.from_files([SINGLE_LINK])
    core = build_controller(kind, config.controller_params(kind), trajectory=None)
    commands, sub_cmd = _sub(ros, Float64, JOINT_TOPIC)
    pub_state = ros.create_publisher(JointState, JOINT_STATES, DATA_QOS)
    pub_ref = ros.create_publisher(Reference, REFERENCE, DATA_QOS)
    wait_counts(ros, {JOINT_TOPIC: (0, 1), JOINT_STATES: (1, 0)})
    h = 10_000_000

    def ref(k, position=1.3):
        r = Reference(name=['joint1'], position=[position], velocity=[0.1], acceleration=[0.0])
        r.header.stamp = time_from_ns(k * h)
        return r

    def state(k, names=('joint1',), position=(1.2,), velocity=(0.05,)):
        return joint_state(time_from_ns(k * h), names, position, velocity)

    expected = []
    with nodes(tmp_path, (f'{kind}_controller', ros_args(SINGLE_LINK, sim_time=True))) as procs:
        wait_counts(ros, {JOINT_TOPIC: (1, 1), JOINT_STATES: (1, 1)}, processes=procs)
        wait_matched(ros, [sub_cmd, pub_state, pub_ref], processes=procs)

        def good(k):
            pub_ref.publish(ref(k))
            expected.append(
                core.step(
                    k * h * 1e-9,
                    h * 1e-9 if k else 0.0,
                    CoreReference(np.array([1.3]), np.array([0.1]), np.array([0.0])),
                    Measurement(np.array([1.2]), np.array([0.05]), None, None),
                )[0]
            )
            until_answered(
                ros,
                lambda: pub_state.publish(state(k)),
                lambda: len(commands) == len(expected),
                procs,
            )

        for k in range(5):
            good(k)
        pub_state.publish(state(5, position=(math.nan,)))  # NaN position
        pub_state.publish(
            state(5, names=('joint1', 'joint2'), position=(1.0, 1.0), velocity=(0.0, 0.0))
        )
        pub_state.publish(state(5, names=('elbow',)))  # unknown joint
        pub_state.publish(state(2))  # time going backwards
        pub_ref.publish(ref(5, position=math.inf))  # non-finite reference
        time.sleep(0.3)
        rclpy.spin_once(ros, timeout_sec=0.1)
        assert len(commands) == 5  # none answered
        for k in range(5, 10):
            good(k)
        log = procs[0].log_path.read_text()
    np.testing.assert_allclose([c.data for c in commands], expected, rtol=1e-12, atol=1e-12)
    assert all(math.isfinite(c.data) for c in commands)
    assert (
        'rejected a message on /fjedr/joint_states' in log
        and 'rejected a message on /fjedr/reference' in log
    )


def test_parameters_set_while_running_are_checked_and_invalid_ones_refused(ros, tmp_path):
    with nodes(tmp_path, ('fat_controller', ros_args(SINGLE_LINK, sim_time=True))) as procs:
        params = ParameterClient(ros, 'fat_controller', procs)
        set_param, get = params.set, params.get
        bad = set_param('gamma_p', [-5.0])
        assert not bad.successful and "'fat_controller.gamma_p[0]' must be > 0" in bad.reason
        assert list(get('gamma_p').double_array_value) == [150.0]  # kept
        wrong_length = set_param('gamma_p', [1.0, 2.0])
        assert not wrong_length.successful and 'needs 1' in wrong_length.reason
        read_only = set_param('harmonics', 3)
        assert not read_only.successful and 'read-only' in read_only.reason
        good = set_param('gamma_p', [120.0])
        assert good.successful
        assert list(get('gamma_p').double_array_value) == [120.0]
        spin_until(
            ros, lambda: 'gamma_p is now [120.0]' in procs[0].log_path.read_text(), processes=procs
        )


FORGED = 2_000_000_000 * 10**9  # sec = 2,000,000,000: the stamp of the forged pair


def _forged_pair(ros):
    """A JointState and a Reference of joint1, plausible values, stamped far in the future."""
    state = joint_state(time_from_ns(FORGED), ['joint1'], [1.0], [0.0])
    ref = Reference(name=['joint1'], position=[1.3], velocity=[0.0], acceleration=[0.0])
    ref.header.stamp = time_from_ns(FORGED)
    act = ActuatorState(
        name=['joint1'],
        u_max=12.0,
        command=[1.0],
        applied=[1.0],
        disturbance=[0.0],
        saturated=[False],
    )
    act.header.stamp = time_from_ns(FORGED)
    return state, ref, act


@pytest.mark.slow
@pytest.mark.realtime
def test_a_forged_future_stamp_neither_drives_nor_disables_the_controller_or_the_metrics(
    ros, tmp_path
):
    """Reproduces #15: the forged pair sent before the first real sample (it once made a 39 V
    command) and again mid-run, while plant (real time), trajectory, FAT and metrics run (it once
    made the controller refuse every real sample: the link fell)."""
    override = tmp_path / 'short.yaml'
    override.write_text(
        'plant_simulator:\n  ros__parameters:\n    timing: realtime\n    autostart: false\n'
        '    duration: 3.0\n    command_timeout: 0.05\n'
        'metrics:\n  ros__parameters:\n    window_start: 1.0\n    window_end: 3.0\n'
    )
    files = [SINGLE_LINK, override]
    from fjedr_msgs.msg import ControllerState, Indexes
    from std_msgs.msg import Empty

    commands, sub_cmd = _sub(ros, Float64, JOINT_TOPIC)
    internal, sub_internal = _sub(ros, ControllerState, '/fat_controller/state')
    actuator, sub_act = _sub(ros, ActuatorState, ACTUATOR)
    indexes, sub_idx = _sub(ros, Indexes, INDEXES)
    forge_state = ros.create_publisher(JointState, JOINT_STATES, DATA_QOS)
    forge_truth = ros.create_publisher(JointState, GROUND_TRUTH, DATA_QOS)
    forge_ref = ros.create_publisher(Reference, REFERENCE, DATA_QOS)
    forge_act = ros.create_publisher(ActuatorState, ACTUATOR, DATA_QOS)
    start = ros.create_publisher(Empty, START, DATA_QOS)
    specs = [
        ('plant_simulator', ros_args(*files)),
        ('trajectory_generator', ros_args(*files, sim_time=True)),
        ('fat_controller', ros_args(*files, sim_time=True)),
        ('metrics', ros_args(*files, sim_time=True)),
    ]
    state, ref, act = _forged_pair(ros)
    # no reader left from an earlier test: a controller SIGKILLed just before (the test above)
    # stays matched until its lease runs out, and never acknowledges the forgery
    wait_counts(
        ros,
        {JOINT_STATES: (1, 0), GROUND_TRUTH: (1, 0), REFERENCE: (1, 0), ACTUATOR: (1, 1)},
        timeout=60,
    )

    def forge(wait=False):
        forge_ref.publish(ref)
        forge_state.publish(state)
        forge_truth.publish(state)
        forge_act.publish(act)
        for pub in (forge_ref, forge_state, forge_truth, forge_act) if wait else ():
            assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5))

    with nodes(tmp_path, *specs) as procs:
        wait_matched(
            ros,
            [
                sub_cmd,
                sub_internal,
                sub_act,
                sub_idx,
                forge_state,
                forge_truth,
                forge_ref,
                forge_act,
                start,
            ],
            processes=procs,
        )
        # every reader of the forged topics matched before the forgery is sent: one that matched
        # between the publish and the wait for its acknowledgement once failed the wait (the
        # metrics node reads the actuator and the truth, the controller the state, both the
        # reference; this probe the actuator too)
        readers = {forge_act: 2, forge_truth: 1, forge_state: 1, forge_ref: 2}
        spin_until(
            ros,
            lambda: all(p.get_subscription_count() >= n for p, n in readers.items()),
            processes=procs,
        )
        forge(wait=True)  # before the first real sample
        time.sleep(0.3)
        rclpy.spin_once(ros, timeout_sec=0.1)
        assert commands == [] and internal == []  # nothing answered it
        spin_until(ros, lambda: start.publish(Empty()) or actuator, processes=procs)
        spin_until(ros, lambda: len(actuator) > 100, processes=procs)
        forge()  # mid-run
        log = procs[0].log_path
        spin_until(
            ros, lambda: 'finished at t = 3 s' in log.read_text(), timeout=60, processes=procs
        )
        h = 10_000_000
        spin_until(
            ros,
            lambda: (
                indexes
                and indexes[-1].complete
                and 299 * h in {ns_from_time(m.header.stamp) for m in internal}
            ),
            timeout=10,
            processes=procs,
        )
        controller_log = procs[2].log_path.read_text()
        metrics_log = procs[3].log_path.read_text()
    answered = {ns_from_time(m.header.stamp) // h for m in internal}
    assert FORGED // h not in answered
    assert all(abs(c.data) < 1000 for c in commands)
    # the run went on: the controller answered the samples after the mid-run forgery (once, it
    # refused every one of them), all but a few that a loaded machine may leave unanswered
    assert len(answered & set(range(150, 300))) >= 140, sorted(set(range(150, 300)) - answered)
    assert 'is ahead of this node\'s clock' in controller_log
    assert controller_log.count('rejected a message on /fjedr/joint_states') >= 1
    assert controller_log.count('rejected a message on /fjedr/reference') >= 1
    assert 'is ahead of this node\'s clock' in metrics_log
    final = indexes[-1]
    assert final.complete and final.sample_count >= 190
    # the loop held: within 3x of the batch simulator's run of the same files
    from fjedr_ros.core.simulation import run_experiment

    _, batch, _ = run_experiment(ExperimentConfig.from_files(files), 'fat', 3.0)
    assert final.max_abs_e[0] <= 3 * batch['max_abs_e'][0], (final.max_abs_e, batch['max_abs_e'])


@pytest.mark.slow
def test_a_second_clock_state_source_or_controller_is_reported_by_the_nodes_that_use_it(
    ros, tmp_path
):
    """#15: a second plant_simulator made the first hold 0 V for 10 s with only the controller's
    stamp warnings to show why; a second controller on a lock-step plant had 155 commands rejected
    silently. Here the test is the stranger: a publisher of /clock, of the joint states and of a
    command, beside a plant, a trajectory and a controller."""
    from rosgraph_msgs.msg import Clock

    specs = [
        ('plant_simulator', ros_args(SINGLE_LINK)),
        ('trajectory_generator', ros_args(SINGLE_LINK, sim_time=True)),
        ('fat_controller', ros_args(SINGLE_LINK, sim_time=True)),
    ]
    diagnostics, sub_diag = _sub(ros, DiagnosticArray, '/diagnostics')
    with nodes(tmp_path, *specs) as procs:
        wait_counts(ros, {JOINT_TOPIC: (1, 1)}, processes=procs)
        # the plant's own /clock only (a stopped test's plant may linger in discovery a while)
        spin_until(ros, lambda: ros.count_publishers(CLOCK) == 1, processes=procs)
        strangers = [
            ros.create_publisher(Clock, CLOCK, DATA_QOS),
            ros.create_publisher(JointState, JOINT_STATES, DATA_QOS),
            ros.create_publisher(Float64, JOINT_TOPIC, DATA_QOS),
        ]

        def said(proc, text):
            return text in proc.log_path.read_text()

        # the plant's lines with the publishers named: the graph may list this probe's writers
        # before it names their node (rmw's _NODE_NAME_UNKNOWN_; each change is logged again)
        named_command = (
            f'{JOINT_TOPIC} has 2 publishers (/fat_controller, /fjedr_test_probe), '
            'where the graph has one (the controller)'
        )
        named_clock = (
            '/clock has 2 publishers (/fjedr_test_probe, /plant_simulator), '
            'where the graph has one (this node)'
        )
        spin_until(
            ros,
            lambda: (
                said(procs[0], named_command)
                and said(procs[0], named_clock)
                and said(procs[1], '/clock has 2 publishers')
                and said(procs[2], '/fjedr/joint_states has 2 publishers')
            ),
            timeout=60,
            processes=procs,
        )
        spin_until(
            ros,
            lambda: any('has 2 publishers' in s.message for d in diagnostics for s in d.status),
            timeout=5,
            processes=procs,
        )
        for pub in strangers:
            ros.destroy_publisher(pub)
        spin_until(
            ros,
            lambda: said(procs[0], f'{JOINT_TOPIC} has one publisher again'),
            timeout=60,
            processes=procs,
        )


@pytest.mark.slow
def test_the_controller_follows_a_restarted_plant(ros, tmp_path):
    """#15: after a genuine clock reset (a new plant: sim time from 0 again) the nodes
    resynchronise. Two lock-step runs of 1 s, one after the other, with the same trajectory and
    controller: the second plant can only finish if the controller answers every one of its
    samples."""
    override = tmp_path / 'short.yaml'
    override.write_text('plant_simulator:\n  ros__parameters:\n    duration: 1.0\n')
    files = [SINGLE_LINK, override]
    graph_nodes = [
        ('trajectory_generator', ros_args(*files, sim_time=True)),
        ('fat_controller', ros_args(*files, sim_time=True)),
    ]
    with nodes(tmp_path, *graph_nodes) as procs:
        for run in ('first', 'second'):
            run_dir = tmp_path / run
            run_dir.mkdir()
            with nodes(run_dir, ('plant_simulator', ros_args(*files))) as plant:
                spin_until(
                    ros,
                    lambda: 'finished at t = 1 s' in plant[0].log_path.read_text(),
                    timeout=60,
                    processes=[*procs, *plant],
                )
            assert '(101 samples' in (run_dir / 'plant_simulator.log').read_text()
        log = procs[1].log_path.read_text()
    assert 'resynchronised' in log


@pytest.mark.slow
def test_a_lockstep_run_held_by_a_stranger_that_never_delivers_says_so_and_exits_3(ros, tmp_path):
    """A best-effort publisher on the command topic cannot match the lock-step plant's reliable
    reader, so it never delivers; it is still a stranger on the topic: from the plant's sight of
    it the plant holds 0 V to the run's end, which goes on (lock-step does not stall), its
    Table 1 is marked with the cause (not "a stale command") and fjedr-experiment exits 3. It comes
    once the run has started (the plant's first /clock): there before, it is an intruder in the
    domain and the launcher refuses to start (test_a_leftover_in_the_given_domain_...)."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from conftest import REPO
    from fjedr_ros.recording.bags import topic_messages

    ticks = []
    clock = ros.create_subscription(Clock, CLOCK, ticks.append, 10)
    p = subprocess.Popen(
        experiment_command(tmp_path / 'run', 20),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )
    stranger = None
    try:
        spin_until(ros, lambda: bool(ticks) or p.poll() is not None, 120.0)
        stranger = ros.create_publisher(
            Float64, JOINT_TOPIC, QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        )
        stdout, stderr = p.communicate(timeout=300)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
        if stranger is not None:
            ros.destroy_publisher(stranger)
        ros.destroy_subscription(clock)
    assert p.returncode == 3, stdout + stderr
    run = json.loads(stdout.strip().splitlines()[-1])['runs'][0]
    said = [r for r in run['degraded'] if 'nodes not among command_sources' in r]
    assert said and not any('stale command' in r for r in run['degraded']), run['degraded']
    assert f'fjedr-experiment: degraded: FAT (proposed), nominal: {said[0]}' in stderr
    states = topic_messages(tmp_path / 'run' / 'bags' / 'nominal_fat', ACTUATOR)
    held = [m.applied[0] for m in states if m.held_for_strangers]
    # every sample from the plant's first sight of the stranger on is held at 0 V; when that sight
    # comes is discovery's timing, not the plant's, so the count before it is not asserted
    first = next(i for i, m in enumerate(states) if m.held_for_strangers)
    assert len(states) == 2001 and len(held) == len(states) - first >= 1, (first, len(held))
    assert set(held) == {0.0}


def test_a_leftover_in_the_given_domain_is_named_and_the_plant_never_starts(ros, tmp_path):
    """A plant left running by a killed run, in the domain the launcher is given (this test run's
    ROS_DOMAIN_ID): once the run's own nodes are up, and before its plant starts, fjedr-experiment
    stops them and exits 1, naming the leftover and what it publishes (/clock, the joint states,
    and a second /plant_simulator on them); the run's plant never started and no bag is left.
    This test's probe node, which only listens, is no intruder."""
    from conftest import REPO

    leftover = ros_args(SINGLE_LINK, node='plant_simulator', timing='realtime', duration=0.0)
    (tmp_path / 'leftover').mkdir()
    with nodes(tmp_path / 'leftover', ('plant_simulator', leftover)) as procs:
        spin_until(ros, lambda: ros.count_publishers(JOINT_STATES) == 1, 60.0, procs)
        p = subprocess.run(
            experiment_command(tmp_path / 'run', 1),
            capture_output=True,
            text=True,
            cwd=REPO,
            timeout=180,
        )
    assert p.returncode == 1, p.stdout + p.stderr
    said = p.stderr.strip().splitlines()[-1]
    assert said.startswith(
        f'fjedr-experiment: error: ROS domain {graph.DOMAIN_ID} already holds nodes this '
        'launcher did not start that would act on the run: /plant_simulator ('
    ), said
    assert '2 nodes of that name publish /clock' in said and '/fjedr_test' not in said, said
    plant_log = (tmp_path / 'run' / 'logs' / 'nominal_fat' / 'plant_simulator.log').read_text()
    assert 'starting' not in plant_log, plant_log[-2000:]
    assert not (tmp_path / 'run' / 'bags' / 'nominal_fat').exists()


def test_the_plant_applies_no_command_that_was_on_its_way_while_its_samples_went_out():
    """nodes/actuator_sources.late_on_its_way as an actuator node calls it for each command, on
    a stand-in for the node (its clock is the system's, so the command's source stamps are made
    from it): commands 1 ms on their way are applied; one sent 80 ms ago while the node published
    8 samples meanwhile is not, counted and said; one as old whose node published nothing
    meanwhile (its process stopped, its clock with it) is; lock-step judges nothing."""
    import collections
    import types

    from fjedr_ros.core.arrival import ArrivalWatch
    from fjedr_ros.core.command_gate import CommandGate
    from fjedr_ros.nodes.actuator_sources import late_on_its_way

    said = []

    def stand_in(limit):
        return types.SimpleNamespace(
            command_ways={'/fjedr/joint1/voltage_command': ArrivalWatch(limit)},
            published_ns=collections.deque(maxlen=256),
            gate=CommandGate(['joint1'], 12.0, 0.05),
            h=0.01,
            late_commands=0,
            warn=lambda key, text: said.append(text),
        )

    topic = '/fjedr/joint1/voltage_command'
    ms = 10**6
    node = stand_in(0.05)
    for _ in range(20):  # the usual: sent 1 ms ago
        assert not late_on_its_way(node, topic, {'source_timestamp': time.time_ns() - ms})
    now = time.time_ns()
    node.published_ns.extend(now - k * 10 * ms for k in range(8))  # 8 samples in the last 80 ms
    assert late_on_its_way(node, topic, {'source_timestamp': now - 85 * ms})
    assert node.late_commands == 1 and 'not applied (1 so far)' in said[-1], said
    # a 0 V hold that follows names it (actuator_node.command_or_zero logs it)
    assert '1 late on its way' in node.gate.refusals_since_valid()
    stopped = stand_in(0.05)
    for _ in range(20):
        late_on_its_way(stopped, topic, {'source_timestamp': time.time_ns() - ms})
    stopped.published_ns.append(time.time_ns() - 200 * ms)  # the last sample before it stopped
    assert not late_on_its_way(stopped, topic, {'source_timestamp': time.time_ns() - 150 * ms})
    lock_step = stand_in(0.0)
    lock_step.published_ns.extend(now - k * ms for k in range(50))
    assert not late_on_its_way(lock_step, topic, {'source_timestamp': now - 10**9})
