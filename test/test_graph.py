"""Topic-level integration tests: real node processes, checked through topics with rclpy."""

import math
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import graph  # noqa: F401  (sets this run's ROS domain before rclpy starts)
from conftest import REPO, SINGLE_LINK, TWO_LINK, UR5E
from graph import nodes, ros_args, run_node, spin_until, until_answered, wait_counts, wait_matched

import rclpy  # noqa: E402  (pinned: a broken wheel fails the suite, never skips it)
from fjedr_msgs.msg import ActuatorState, ControllerState, Reference  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from fjedr_ros.core.config import controller_node, ExperimentConfig  # noqa: E402
from fjedr_ros.core.builders import build_controller  # noqa: E402
from fjedr_ros.core.sensing import Measurement  # noqa: E402
from fjedr_ros.core.simulation import run_experiment  # noqa: E402
from fjedr_ros.core.trajectory import Reference as CoreReference  # noqa: E402
from fjedr_ros.nodes.convert import joint_state, time_from_ns  # noqa: E402
from fjedr_ros.nodes.qos import DATA_QOS, DURABLE_QOS  # noqa: E402
from fjedr_ros.recording.messages import ns_from_time  # noqa: E402
from fjedr_ros.recording.topics import (  # noqa: E402
    ACTUATOR,
    CLOCK,
    GROUND_TRUTH,
    INDEXES,
    JOINT_STATES,
    REFERENCE,
    START,
    applied_voltage_topic,
    voltage_command_topic,
)


def _collector(node, msg_type, topic, qos=DATA_QOS):
    received = []
    sub = node.create_subscription(msg_type, topic, received.append, qos)
    return received, sub


def test_plant_turns_a_20_V_command_into_12_V_applied(ros, tmp_path):
    applied, sub_applied = _collector(ros, Float64, applied_voltage_topic('joint1'))
    actuator, sub_act = _collector(ros, ActuatorState, ACTUATOR)
    states, sub_states = _collector(ros, JointState, JOINT_STATES)
    command = ros.create_publisher(Float64, voltage_command_topic('joint1'), DATA_QOS)
    topic = voltage_command_topic('joint1')
    wait_counts(ros, {topic: (1, 0)})
    with nodes(
        tmp_path, ('plant_simulator', ros_args(SINGLE_LINK, node='plant_simulator', duration=0.05))
    ) as procs:
        wait_counts(ros, {topic: (1, 1)}, processes=procs)
        wait_matched(ros, [sub_applied, sub_act, sub_states, command], processes=procs)
        spin_until(
            ros, lambda: states, processes=procs
        )  # sample 0 (published again until answered)
        command.publish(Float64(data=20.0))
        spin_until(ros, lambda: actuator and applied, processes=procs)
    assert applied[0].data == 12.0
    assert list(actuator[0].command) == [20.0] and list(actuator[0].applied) == [12.0]
    assert list(actuator[0].saturated) == [True]


def test_trajectory_generator_matches_eq_60_at_its_stamped_times(ros, tmp_path):
    refs, sub = _collector(ros, Reference, REFERENCE)
    clock = ros.create_publisher(Clock, CLOCK, DATA_QOS)
    times_ns = [
        0,
        10_000_000,
        1_234_560_000,
        1_500_000_000,
        15_000_000_000,
        15_250_000_000,
        29_990_000_000,
        2**31 * 10**9 - 10_000_000,
        2**31 * 10**9 - 5_000_000,
    ]
    wait_counts(ros, {REFERENCE: (0, 1), CLOCK: (1, 0)})
    with nodes(tmp_path, ('trajectory_generator', ros_args(SINGLE_LINK, sim_time=True))) as procs:
        # its own /clock subscription and its time source's
        wait_counts(ros, {REFERENCE: (1, 1), CLOCK: (1, 2)}, processes=procs)
        wait_matched(ros, [sub], processes=procs)
        # both of the node's /clock readers matched, not only one: a clock sent before its own
        # reader matched is lost (seen under load: a reference missing, the test timed out)
        wait_matched(ros, [clock], processes=procs, at_least=2)
        # and the first clock sent again until its reference comes back: this writer can match
        # the node's reader before that reader matches it (discovery is not symmetric), and a
        # clock sent in between is lost too (seen under load, after the wait above). The node
        # answers each repeat of a clock, as a plant's re-announced sample, with no look-ahead.
        first = Clock(clock=time_from_ns(times_ns[0]))

        def answered():
            clock.publish(first)
            return len(refs) > 0

        spin_until(ros, answered, processes=procs)
        for ns in times_ns[1:] + [times_ns[-1]]:
            clock.publish(Clock(clock=time_from_ns(ns)))
        # each clock's own stamp, and one sample period ahead as well: the shortest interval so
        # far (10 ms, then 5 ms), also after the jumps to 1.23456, 15 and 29.99 s (a stalled
        # plant's next sample: the one after it is a period on), but not after the last two,
        # whose look-ahead would not fit builtin_interfaces/Time (once it wrapped to -4.97 s);
        # the last clock comes twice (a plant re-announcing a sample): its reference goes out
        # again, with no look-ahead
        expected = [
            0,
            10_000_000,
            20_000_000,
            1_234_560_000,
            1_244_560_000,
            1_500_000_000,
            1_510_000_000,
            15_000_000_000,
            15_010_000_000,
            15_250_000_000,
            15_260_000_000,
            29_990_000_000,
            30_000_000_000,
            2**31 * 10**9 - 10_000_000,
            2**31 * 10**9 - 5_000_000,
            2**31 * 10**9 - 5_000_000,
        ]

        def stamps():
            # the first clock's answers, one or more (the repeats above), count as one
            got = [ns_from_time(m.header.stamp) for m in refs]
            repeats = next((i for i, ns in enumerate(got) if ns != expected[0]), len(got))
            return got[max(repeats - 1, 0) :]

        spin_until(ros, lambda: len(stamps()) >= len(expected), processes=procs, heard=stamps)
        time.sleep(0.2)
        rclpy.spin_once(ros, timeout_sec=0.05)
    assert stamps() == expected  # in order
    assert 'does not fit builtin_interfaces/Time' in procs[0].log_path.read_text()
    w = 2 * math.pi / 5
    for msg in refs[
        :-3
    ]:  # (at 2**31 s, sin(w t) has lost its digits: only the stamps count there)
        t = ns_from_time(msg.header.stamp) * 1e-9
        assert msg.position[0] == pytest.approx(1.26 - 0.63 * math.sin(w * t), abs=1e-12)
        assert msg.velocity[0] == pytest.approx(-0.63 * w * math.cos(w * t), abs=1e-12)
        assert msg.acceleration[0] == pytest.approx(0.63 * w * w * math.sin(w * t), abs=1e-12)


@pytest.mark.parametrize('kind', ['dafc', 'fat'])
def test_controller_answers_each_state_with_the_command_its_core_computes(ros, tmp_path, kind):
    config = ExperimentConfig.from_files([SINGLE_LINK])
    core = build_controller(kind, config.controller_params(kind), trajectory=None)
    commands, sub_cmd = _collector(ros, Float64, voltage_command_topic('joint1'))
    internal, sub_state = _collector(ros, ControllerState, f'/{controller_node(kind)}/state')
    pub_state = ros.create_publisher(JointState, JOINT_STATES, DATA_QOS)
    pub_ref = ros.create_publisher(Reference, REFERENCE, DATA_QOS)
    rng = np.random.default_rng(5)
    h_ns, steps = 10_000_000, 60
    expected = []
    topic = voltage_command_topic('joint1')
    graph_before = {topic: (0, 1), JOINT_STATES: (1, 0), REFERENCE: (1, 0)}
    wait_counts(ros, graph_before)
    with nodes(tmp_path, (f'{kind}_controller', ros_args(SINGLE_LINK, sim_time=True))) as procs:
        wait_counts(
            ros,
            {topic: (1, 1), JOINT_STATES: (1, 1), REFERENCE: (1, 1)},
            processes=procs,
        )
        wait_matched(ros, [sub_cmd, sub_state, pub_state, pub_ref], processes=procs)
        for k in range(steps):
            stamp = time_from_ns(k * h_ns)
            q, qd = 1.2 + 0.1 * rng.normal(), 0.3 * rng.normal()
            ref = Reference(
                name=['joint1'], position=[1.26 + 0.01 * k], velocity=[-0.5], acceleration=[0.2]
            )
            ref.header.stamp = stamp
            pub_ref.publish(ref)
            state = joint_state(stamp, ['joint1'], [q], [qd])
            u = core.step(
                k * h_ns * 1e-9,
                h_ns * 1e-9 if k else 0.0,
                CoreReference(
                    np.array(ref.position), np.array(ref.velocity), np.array(ref.acceleration)
                ),
                Measurement(np.array([q]), np.array([qd]), np.zeros(1), np.zeros(1)),
            )
            expected.append(u[0])
            until_answered(
                ros, lambda: pub_state.publish(state), lambda: len(commands) > k, procs
            )  # lock-step
        last = (steps - 1) * h_ns
        spin_until(
            ros,
            lambda: internal and ns_from_time(internal[-1].header.stamp) == last,
            processes=procs,
        )
    np.testing.assert_allclose([c.data for c in commands], expected, rtol=1e-12, atol=1e-12)
    # The state topic's first messages may precede its writer's discovery of our reader (volatile
    # QoS: those are never sent); from there on it is every step, in order, with the command sent.
    got = [ns_from_time(m.header.stamp) // h_ns for m in internal]
    assert got == list(range(steps - len(got), steps)) and len(got) >= steps // 2, got
    assert [m.controller for m in internal] == [kind] * len(got)
    np.testing.assert_allclose(
        [m.command[0] for m in internal], expected[steps - len(got) :], rtol=1e-12, atol=1e-12
    )


# The voltage's bound: the controller's gains turn the round-off left in q (1e-14 rad on the single
# link, 7e-13 rad on the arm) into volts: measured
# 3e-12 V on the single link, 1.4e-9 V on the arm's saturated FAT loop and 9.4e-7 V on the
# UR5e's (its q within 1e-9 rad all the same: its wrists' small inertias make it the most
# sensitive loop).
# A high-gain FAT started 1.26 rad from its reference: its first commands pass 1200 V, beyond the
# plant's command_limit (1000 V). The graph applies them saturated, as the batch simulator does.
BEYOND_THE_LIMIT = (
    'fat_controller:\n  ros__parameters:\n    gamma_p: [1000.0]\n    gamma_d: [60.0]\n'
    'plant_simulator:\n  ros__parameters:\n    initial:\n      positions: [0.0]\n'
)


@pytest.mark.parametrize(
    'params, kind, volts_tol, extra',
    [
        pytest.param(SINGLE_LINK, 'dafc', 1e-9, '', id='single_link-dafc', marks=pytest.mark.slow),
        pytest.param(SINGLE_LINK, 'fat', 1e-9, '', id='single_link-fat'),  # the fast tier's
        # the PID's anti-windup reads the actuator's report of the interval just passed: the node
        # waits for it, as the batch simulator has it (not waiting, it took the one before and
        # differed by 2e-4 rad)
        pytest.param(SINGLE_LINK, 'pid', 1e-9, '', id='single_link-pid', marks=pytest.mark.slow),
        pytest.param(
            SINGLE_LINK,
            'fat',
            1e-9,
            BEYOND_THE_LIMIT,
            id='single_link-fat-beyond-1000V',
            marks=pytest.mark.slow,
        ),
        pytest.param(TWO_LINK, 'fat', 1e-8, '', id='two_link-fat', marks=pytest.mark.slow),
        pytest.param(UR5E, 'fat', 1e-5, '', id='ur5e-fat', marks=pytest.mark.slow),
    ],
)
def test_lockstep_graph_equals_the_batch_simulator(ros, tmp_path, params, kind, volts_tol, extra):
    """The 30 s disturbed experiment through the five nodes: every sample of every joint equal to
    1e-9 rad. The arms are the case where the plant must wait for every joint's command; the UR5e
    is a robot from its URDF (Pinocchio in the plant node, package:// resolved there)."""
    override = tmp_path / 'disturbed.yaml'
    override.write_text(
        'plant_simulator:\n  ros__parameters:\n    disturbance:\n      kind: step\n'
        '    autostart: false\n'
    )
    if extra:
        (tmp_path / 'extra.yaml').write_text(extra)
    files = [params, override] + ([tmp_path / 'extra.yaml'] if extra else [])
    config = ExperimentConfig.from_files(files)
    batch, batch_indexes, _ = run_experiment(config, kind, 30.0)
    beyond = int(np.sum(np.abs(batch.u) > 1000.0))
    assert (beyond >= 10) == bool(extra)  # the case is what it says
    n = batch.q.shape[1]
    # transient local, as the recorder: every sample from the plant's first, whenever this reader
    # matched. A volatile one can match after the first sample went out (the graph still listing
    # the previous test's plant lets the wait below pass early): twice in CI it heard 3000
    # ground-truth states of 3001 and every actuator state (those go out a sample later)
    truth, sub_truth = _collector(ros, JointState, GROUND_TRUTH, DURABLE_QOS)
    actuator, sub_act = _collector(ros, ActuatorState, ACTUATOR, DURABLE_QOS)
    from fjedr_msgs.msg import Indexes
    from std_msgs.msg import Empty

    indexes, sub_idx = _collector(ros, Indexes, INDEXES)
    start = ros.create_publisher(Empty, START, DATA_QOS)
    specs = [
        ('plant_simulator', ros_args(*files)),
        ('trajectory_generator', ros_args(*files, sim_time=True)),
        # the paper's two have their own node; any other plug-in runs in the generic one
        (f'{kind}_controller', ros_args(*files, sim_time=True))
        if kind in ('dafc', 'fat')
        else ('controller', ros_args(*files, node=f'{kind}_controller', sim_time=True, kind=kind)),
        ('metrics', ros_args(*files, sim_time=True)),
    ]
    samples = len(batch.t)
    wait_counts(ros, {START: (1, 0), GROUND_TRUTH: (0, 1)})
    with nodes(tmp_path, *specs) as procs:
        wait_counts(ros, {START: (1, 1), GROUND_TRUTH: (1, 2)}, processes=procs)
        wait_matched(ros, [sub_truth, sub_act, sub_idx, start], processes=procs)
        spin_until(ros, lambda: start.publish(Empty()) or truth, processes=procs)  # it starts once
        spin_until(
            ros,
            lambda: (
                len(actuator) >= samples
                and indexes
                and indexes[-1].complete
                # distinct stamps: a re-announced sample comes twice (once in CI the count was met
                # while the last sample was still on its way)
                and len({ns_from_time(m.header.stamp) for m in truth}) >= samples
            ),
            timeout=240,
            processes=procs,
            heard=lambda: (
                f'{len(actuator)} actuator states, {len(truth)} ground-truth states of {samples}; '
                f'{len(indexes)} indexes, the last complete: '
                f'{bool(indexes and indexes[-1].complete)}'
            ),
        )
    # re-announced samples are duplicates: keep the first of each stamp
    by_stamp = {}
    for m in truth:
        by_stamp.setdefault(ns_from_time(m.header.stamp), m)
    stamps = sorted(by_stamp)
    assert stamps == [k * 10_000_000 for k in range(samples)]
    q = np.array([by_stamp[s].position for s in stamps])
    v = np.array([m.applied for m in actuator[:samples]])
    assert q.shape == v.shape == (samples, n)
    assert [ns_from_time(m.header.stamp) for m in actuator[:samples]] == stamps  # in order
    assert np.max(np.abs(q - batch.q)) <= 1e-9
    assert np.max(np.abs(v - batch.v)) <= volts_tol
    final = indexes[-1]
    assert final.commands_beyond_limit == beyond and not final.stale_command_episodes
    for key, values in batch_indexes.items():
        np.testing.assert_allclose(getattr(final, key), values, rtol=1e-9, atol=1e-12, err_msg=key)
    assert all(
        'spinning in EventsExecutor' in p.log_path.read_text() for p in procs
    )  # the default


def _real_time_plant(tmp_path, params, duration, **extra):
    override = tmp_path / 'realtime.yaml'
    lines = ''.join(
        f'    {k}: {v}\n'
        for k, v in {
            'timing': 'realtime',
            'autostart': 'false',
            'duration': duration,
            'command_timeout': 1.0,
            **extra,
        }.items()
    )
    override.write_text('plant_simulator:\n  ros__parameters:\n' + lines)
    return [params, override]


def _by_stamp(messages, h_ns):
    """Sample index -> the first message with that stamp (in real time, a sample is published
    once)."""
    out = {}
    for m in messages:
        out.setdefault(ns_from_time(m.header.stamp) // h_ns, m)
    return out


def _answered_by(applied, answers):
    """For each sample, which sample's answer the plant applied (None: none yet, 0 V).

    Every answer differs, so a value names its sample. In real time the plant applies at each tick
    the latest command it has (a zero-order hold, as an amplifier does), so this index may lag the
    sample, never lead it, and never goes back."""
    index = {value: j for j, value in enumerate(answers)}
    answer = [index.get(v) if v != 0.0 or 0.0 in index else None for v in applied]
    assert all(a is not None or v == 0.0 for a, v in zip(answer, applied)), 'a voltage nobody sent'
    known = [a for a in answer if a is not None]
    assert all(a <= k for k, a in enumerate(answer) if a is not None), answer
    assert known == sorted(known), answer
    return answer


def _late_count(answer):
    """The samples at whose tick no fresh command had come, while commands were coming: the
    plant's `late` count (before the first command, a sample has none at all: counted apart)."""
    return sum(1 for k, a in enumerate(answer) if a is not None and k > 0 and a == answer[k - 1])


def _without_command(answer):
    return sum(1 for a in answer if a is None)


@pytest.mark.slow
@pytest.mark.realtime
def test_a_late_command_in_real_time_is_counted_and_the_previous_one_held(ros, tmp_path):
    """The test as the controller: each sample k gets its own command 2 V + k mV, and every 20th is
    withheld until the next sample has come (late, by construction): the previous command is held
    for it, and the plant counts every sample whose tick found no fresh command. The first five
    get no answer: samples without a command, counted apart from the late ones."""
    files = _real_time_plant(tmp_path, SINGLE_LINK, 2.0)
    h_ns = 10_000_000
    actuator, sub_act = _collector(ros, ActuatorState, ACTUATOR)
    command = ros.create_publisher(Float64, voltage_command_topic('joint1'), DATA_QOS)
    withheld = []

    def own(k):
        return 2.0 + 1e-3 * k

    def on_state(msg):
        k = ns_from_time(msg.header.stamp) // h_ns
        if k < 5:
            return  # the first five samples get no answer at all: no command, not late
        if withheld and withheld[-1] == k - 1:
            command.publish(Float64(data=own(k - 1)))  # the late answer, after sample k came
        if k % 20 == 10:
            withheld.append(k)
        else:
            command.publish(Float64(data=own(k)))

    states = ros.create_subscription(JointState, JOINT_STATES, on_state, DATA_QOS)
    from std_msgs.msg import Empty

    start = ros.create_publisher(Empty, START, DATA_QOS)
    with nodes(tmp_path, ('plant_simulator', ros_args(*files))) as procs:
        wait_matched(ros, [sub_act, command, states, start], processes=procs)
        spin_until(ros, lambda: start.publish(Empty()) or actuator, processes=procs)
        log = procs[0].log_path
        spin_until(
            ros, lambda: 'finished at t = 2 s' in log.read_text(), timeout=60, processes=procs
        )
        spin_until(ros, lambda: 200 in _by_stamp(actuator, h_ns), timeout=10, processes=procs)
        text = log.read_text()
    applied = {k: m.applied[0] for k, m in _by_stamp(actuator, h_ns).items()}
    assert sorted(applied) == list(range(201))
    late = re.search(r'\(201 samples, (\d+) late, (\d+) without a command', text)
    assert late, text[-2000:]
    answer = _answered_by([applied[k] for k in range(201)], [own(k) for k in range(201)])
    assert all(answer[k] != k for k in withheld if k < 200)  # withheld: never its own
    assert int(late.group(1)) == _late_count(answer) >= len(withheld) - 1
    # the first five samples (or more: an answer late under load) had no command at all, nothing
    # having come yet: counted apart, as the samples show
    assert int(late.group(2)) == _without_command(answer) >= 5


@pytest.mark.realtime
def test_a_real_time_run_is_the_lockstep_run_with_its_late_commands_held(ros, tmp_path):
    """FAT, 3 s with the step at 1 s, in real time: equal (1e-9 rad) to the core's closed loop in
    which each sample applies the answer the plant had at its tick (its own, or an earlier one when
    the answer came late). That is the whole of the deviation from lock-step: with every answer in
    time the run is the lock-step one."""
    # the plant waits for the controller's word that its readers have matched (/fjedr/ready), as
    # fjedr-experiment's does: the controller's best-effort joint-state reader matches some time
    # after the plant's writer has, and once missed samples 0-2 (fresh-clone run 20)
    extra = {'disturbance.kind': 'step', 'disturbance.time': '[1.0]'}
    files = _real_time_plant(tmp_path, SINGLE_LINK, 3.0, start_after="['fat_controller']", **extra)
    config = ExperimentConfig.from_files(files)
    h_ns, steps = 10_000_000, 300
    # transient-local, as the recorder: a writer that matches this reader late still delivers
    truth, sub_truth = _collector(ros, JointState, GROUND_TRUTH, DURABLE_QOS)
    actuator, sub_act = _collector(ros, ActuatorState, ACTUATOR, DURABLE_QOS)
    internal, sub_state = _collector(ros, ControllerState, '/fat_controller/state', DURABLE_QOS)
    from std_msgs.msg import Empty

    start = ros.create_publisher(Empty, START, DATA_QOS)
    specs = [
        ('plant_simulator', ros_args(*files)),
        ('trajectory_generator', ros_args(*files, sim_time=True)),
        ('fat_controller', ros_args(*files, sim_time=True)),
    ]
    with nodes(tmp_path, *specs) as procs:
        wait_matched(ros, [sub_truth, sub_act, sub_state, start], processes=procs)
        wait_counts(ros, {JOINT_STATES: (1, 1), REFERENCE: (1, 1)}, processes=procs)
        spin_until(ros, lambda: start.publish(Empty()) or truth, processes=procs)
        log = procs[0].log_path
        spin_until(
            ros, lambda: 'finished at t = 3 s' in log.read_text(), timeout=60, processes=procs
        )
        spin_until(
            ros,
            lambda: steps in _by_stamp(actuator, h_ns) and steps - 1 in _by_stamp(internal, h_ns),
            timeout=10,
            processes=procs,
        )
        text = log.read_text()
    act, ctrl, q = (_by_stamp(m, h_ns) for m in (actuator, internal, truth))
    assert sorted(act) == sorted(q) == list(range(steps + 1))
    assert all(k in ctrl for k in range(steps)), sorted(set(range(steps)) - set(ctrl))
    answer = _answered_by(
        [act[k].command[0] for k in range(steps)], [ctrl[k].command[0] for k in range(steps)]
    )
    counts = re.search(r'\((\d+) samples, (\d+) late, (\d+) without a command', text)
    assert int(counts.group(2)) == _late_count(answer), (counts.group(0), answer)
    assert int(counts.group(3)) == _without_command(answer), (counts.group(0), answer)

    from fjedr_ros.core.builders import build_plant, build_sensor, build_trajectory
    from fjedr_ros.core.config import PLANT_NODE, TRAJECTORY_NODE
    from fjedr_ros.core.simulation import simulate

    plant_p = config.nodes[PLANT_NODE]
    trajectory = build_trajectory(config.nodes[TRAJECTORY_NODE])
    inner = build_controller('fat', config.controller_params('fat'), trajectory)

    class AsThePlantApplied:
        """The controller as the plant saw it: at sample k, the answer to sample answer[k]."""

        def __init__(self):
            self.answers = []

        def reset(self):
            inner.reset()

        def step(self, t, dt, reference, measurement):
            self.answers.append(inner.step(t, dt, reference, measurement))
            j = answer[len(self.answers) - 1] if len(self.answers) <= steps else steps
            return self.answers[j] if j is not None else np.zeros(1)

        def __getattr__(self, name):
            return getattr(inner, name)

    replay = simulate(
        build_plant(plant_p),
        AsThePlantApplied(),
        trajectory,
        build_sensor(plant_p),
        3.0,
        plant_p['sample_period'],
        np.asarray(plant_p['initial.positions'], dtype=float),
        plant_p['initial.hold_current'],
    )
    graph_q = np.array([q[k].position[0] for k in range(steps + 1)])
    assert np.max(np.abs(graph_q - replay.q[:, 0])) <= 1e-9
    if answer == list(
        range(steps)
    ):  # every answer in time: the real-time run is the lock-step one
        lockstep, _, _ = run_experiment(config, 'fat', 3.0)
        assert np.max(np.abs(graph_q - lockstep.q[:, 0])) <= 1e-9


@pytest.mark.slow
def test_FJEDR_EXECUTOR_single_runs_the_graph_on_the_single_threaded_executor(
    ros, tmp_path, monkeypatch
):
    """The other executor path: the same lock-step run (2 s, FAT) equal to the batch simulator."""
    monkeypatch.setenv('FJEDR_EXECUTOR', 'single')
    override = tmp_path / 'short.yaml'
    override.write_text(
        'plant_simulator:\n  ros__parameters:\n    autostart: false\n    duration: 2.0\n'
    )
    files = [SINGLE_LINK, override]
    batch, _, _ = run_experiment(ExperimentConfig.from_files(files), 'fat', 2.0)
    truth, sub_truth = _collector(ros, JointState, GROUND_TRUTH)
    from std_msgs.msg import Empty

    start = ros.create_publisher(Empty, START, DATA_QOS)
    specs = [
        ('plant_simulator', ros_args(*files)),
        ('trajectory_generator', ros_args(*files, sim_time=True)),
        ('fat_controller', ros_args(*files, sim_time=True)),
    ]
    with nodes(tmp_path, *specs) as procs:
        wait_matched(ros, [sub_truth, start], processes=procs)
        wait_counts(ros, {JOINT_STATES: (1, 1), REFERENCE: (1, 1)}, processes=procs)
        spin_until(ros, lambda: start.publish(Empty()) or truth, processes=procs)
        spin_until(ros, lambda: 200 in _by_stamp(truth, 10_000_000), timeout=60, processes=procs)
    q = _by_stamp(truth, 10_000_000)
    assert sorted(q) == list(range(201))
    assert max(abs(q[k].position[0] - batch.q[k, 0]) for k in q) <= 1e-9
    for p in procs:
        assert 'spinning in SingleThreadedExecutor' in p.log_path.read_text(), p.name


def test_an_unknown_FJEDR_EXECUTOR_is_refused_naming_it(tmp_path):
    p = run_node(
        'trajectory_generator',
        [*ros_args(SINGLE_LINK)],
        env={**os.environ, 'FJEDR_EXECUTOR': 'multi'},
    )
    assert p.returncode == 2
    assert "environment variable FJEDR_EXECUTOR is 'multi': give one of events, single" in p.stderr


@pytest.mark.parametrize(
    'override, timing',
    [('timing:=realtime', 'lockstep'), ('plant_simulator:timing:=realtime', 'realtime')],
    ids=['unqualified-loses-to-the-file', 'node-qualified-wins'],
)
def test_a_nodes_entry_in_a_file_beats_an_unqualified_p(tmp_path, override, timing):
    """README: rcl gives node-specific values precedence over wildcard ones, whatever their
    order."""
    args = [*ros_args(SINGLE_LINK), '-p', override, '-p', 'plant_simulator:autostart:=false']
    with nodes(tmp_path, ('plant_simulator', args)) as procs:
        deadline = time.monotonic() + 30
        while 'joint(s), ' not in procs[0].log_path.read_text():
            assert time.monotonic() < deadline and procs[0].process.poll() is None, procs[
                0
            ].log_tail()
            time.sleep(0.05)
    assert f'1 joint(s), {timing}, h = 0.01 s' in procs[0].log_path.read_text()


def test_node_refuses_an_invalid_parameter_and_names_it(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('plant_simulator:\n  ros__parameters:\n    u_max: -1.0\n')
    p = run_node('plant_simulator', [*ros_args(SINGLE_LINK, bad)])
    assert p.returncode == 2
    assert "'plant_simulator.u_max' must be > 0" in p.stderr and str(bad) in p.stderr


@pytest.mark.slow
@pytest.mark.realtime
def test_launcher_names_a_node_that_dies_and_stops_the_rest(tmp_path):
    out = tmp_path / 'run'
    env = dict(os.environ)
    launcher = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.experiment',
            '--controller',
            'fat',
            '--scenario',
            'nominal',
            '--timing',
            'realtime',
            '--duration',
            '60',
            '--out',
            str(out),
        ],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        # wait until the controller runs, then kill it the hard way
        deadline = time.monotonic() + 90
        victim = None
        while time.monotonic() < deadline and victim is None:
            time.sleep(0.5)
            ps = subprocess.run(
                ['pgrep', '-f', f'fjedr_ros.nodes.controller.*{out}'],
                capture_output=True,
                text=True,
            ).stdout.split()
            log = out / 'logs' / 'nominal_fat' / 'plant_simulator.log'
            if ps and log.exists() and 'starting' in log.read_text():
                victim = int(ps[0])
        assert victim, 'the controller never started'
        time.sleep(1.0)  # mid-run: about 100 samples in
        os.kill(victim, signal.SIGKILL)
        stdout, stderr = launcher.communicate(timeout=60)
    finally:
        if launcher.poll() is None:
            os.killpg(launcher.pid, signal.SIGKILL)
            launcher.wait()
    assert launcher.returncode == 1
    assert 'node fat_controller exited with status -9' in stderr
    # the recorder was stopped cleanly: the bag has its metadata and what came before the death
    from rosbags.highlevel import AnyReader
    from fjedr_ros.recording.bags import typestore

    with AnyReader([out / 'bags' / 'nominal_fat'], default_typestore=typestore()) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts['/fjedr/actuator'] > 10 and counts['/fat_controller/state'] > 10
    leftovers = subprocess.run(
        ['pgrep', '-f', f'fjedr_ros.nodes.*{out}'], capture_output=True, text=True
    ).stdout
    assert leftovers.strip() == '', f'processes left behind: {leftovers}'


def test_launcher_refuses_invalid_parameters_before_starting_nodes(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('fat_controller:\n  ros__parameters:\n    gamma_p: [0.0]\n')
    p = subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.experiment',
            '--params',
            str(SINGLE_LINK),
            '--params',
            str(bad),
            '--out',
            str(tmp_path / 'o'),
        ],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=REPO,
    )
    assert p.returncode == 2 and 'fat_controller.gamma_p[0]' in p.stderr
    assert not list((tmp_path / 'o').glob('*/*.log'))


@pytest.mark.parametrize(
    'case, expected',
    [
        ('malformed', "is not valid YAML"),
        ('missing', "parameter '--params' does not exist"),
        ('directory', "parameter '--params' is a folder: give a parameter file in it"),
        ('sim_time', "'plant_simulator.use_sim_time' is true, but this node is the graph's clock"),
        (
            'joint_name',
            "'plant_simulator.joint_names' holds '../../x y': a joint name is a letter",
        ),
        ('empty_joints', "'plant_simulator.joint_names' is an empty list"),
    ],
)
def test_a_node_given_bad_files_or_arguments_says_why_and_exits_2(tmp_path, case, expected):
    """#15: each of these was once a traceback (rcl's RCLError, InvalidTopicNameException, 'is
    missing' for an empty list), or for use_sim_time a silent wait for ever."""
    extra = []
    if case == 'malformed':
        bad = tmp_path / 'bad.yaml'
        bad.write_text('plant_simulator: [unclosed\n')
        extra = ['--params-file', str(bad)]
    elif case == 'missing':
        extra = ['--params-file', str(tmp_path / 'nowhere.yaml')]
    elif case == 'directory':
        extra = ['--params-file', str(tmp_path)]
    elif case == 'sim_time':
        extra = ['-p', 'use_sim_time:=true']
    elif case == 'joint_name':
        extra = ['-p', 'plant_simulator:joint_names:=[../../x y]']
    else:
        empty = tmp_path / 'empty.yaml'
        empty.write_text('plant_simulator:\n  ros__parameters:\n    joint_names: []\n')
        extra = ['--params-file', str(empty)]
    p = run_node('plant_simulator', [*ros_args(SINGLE_LINK), *extra])
    assert p.returncode == 2, p.stderr[-2000:]
    assert expected in p.stderr and 'Traceback' not in p.stderr, p.stderr[-2000:]


@pytest.mark.slow  # it waits START_MATCH_WAIT (5 s) on purpose
def test_a_start_waits_for_the_readers_the_launcher_names_and_says_which_were_missing(
    ros, tmp_path
):
    """start_readers (what fjedr-experiment gives the plant: the run's readers per topic) counts
    beside the plant's own graph: told of three ground-truth readers where the graph has this
    probe's one, the plant starts only after START_MATCH_WAIT (5 s), by its own log, and names the
    topic; told of one, it starts at once. (Across two machines the plant's graph lacked the
    other machine's metrics reader at the start, and a 4 s lock-step run went by unheard.)"""
    from std_msgs.msg import Empty

    _, sub_truth = _collector(ros, JointState, GROUND_TRUTH, DURABLE_QOS)
    start = ros.create_publisher(Empty, START, DATA_QOS)
    said = {}
    for readers in (3, 1):
        args = ros_args(
            SINGLE_LINK,
            node='plant_simulator',
            autostart='false',
            duration=1.0,
            start_readers=f'[{GROUND_TRUTH}={readers}]',
        )
        folder = tmp_path / str(readers)
        folder.mkdir()
        with nodes(folder, ('plant_simulator', args)) as procs:
            wait_matched(ros, [sub_truth, start], processes=procs)
            log = procs[0].log_path
            spin_until(
                ros,
                lambda: start.publish(Empty()) or 'starting' in log.read_text(),
                timeout=60,
                processes=procs,
            )
            said[readers] = log.read_text()
    waited = re.search(
        r'starting after ([\d.]+) s with readers not yet matched \(topic, '
        r'matched, in the graph\): \[\(\'(\S+)\', 1, 3\)\]',
        said[3],
    )
    assert waited and float(waited.group(1)) >= 5.0 and waited.group(2) == GROUND_TRUTH, said[3]
    assert 'not yet matched' not in said[1] and 'starting' in said[1]


@pytest.mark.slow  # one case waits START_MATCH_WAIT (5 s) on purpose
def test_a_start_waits_until_the_metrics_node_says_its_readers_have_matched(ros, tmp_path):
    """start_after (fjedr-experiment names the controller and the metrics node): the plant starts
    once those nodes have said on /fjedr/ready that their own readers matched, the side of a match
    the plant cannot see. With the metrics node but no trajectory generator, the metrics' reader
    of the reference matches nothing, it never says so, and the plant starts after
    START_MATCH_WAIT naming it; with the generator too, the metrics node says so and the plant,
    by its log, hears it before it starts and waits for nothing else."""
    from std_msgs.msg import Empty

    start = ros.create_publisher(Empty, START, DATA_QOS)
    said = {}
    for case in ('no reference', 'whole'):
        plant = ros_args(
            SINGLE_LINK,
            node='plant_simulator',
            autostart='false',
            duration=1.0,
            start_after='[metrics]',
        )
        specs = [('plant_simulator', plant), ('metrics', ros_args(SINGLE_LINK, sim_time=True))]
        if case == 'whole':
            specs.append(('trajectory_generator', ros_args(SINGLE_LINK, sim_time=True)))
        folder = tmp_path / case.replace(' ', '_')
        folder.mkdir()
        with nodes(folder, *specs) as procs:
            wait_matched(ros, [start], processes=procs)
            log = procs[0].log_path
            spin_until(
                ros,
                lambda: start.publish(Empty()) or 'starting' in log.read_text(),
                timeout=60,
                processes=procs,
            )
            said[case] = (log.read_text(), procs[1].log_path.read_text())
    plant_log, metrics_log = said['no reference']
    waited = re.search(
        r'starting after ([\d.]+) s with readers not yet matched .*'
        r"\('/fjedr/ready', 'not yet from', 'metrics'\)",
        plant_log,
    )
    assert waited and float(waited.group(1)) >= 5.0, plant_log
    assert 'ready:' not in metrics_log and 'metrics is ready' not in plant_log
    plant_log, metrics_log = said['whole']
    assert 'ready: every reader' in metrics_log, metrics_log
    assert 'not yet matched' not in plant_log, plant_log
    assert 0 <= plant_log.index('metrics is ready') < plant_log.index('starting'), plant_log
