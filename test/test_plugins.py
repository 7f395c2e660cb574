"""Controller plug-ins: the registry, the baselines' known results, the example plug-in through
every command and the graph, and a faulting plug-in that never drives the plant."""

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import graph  # noqa: F401  (this run's ROS domain, before rclpy starts)
import rclpy
from conftest import REPO, SINGLE_LINK
from plugin_site import EXAMPLE, FAULTY, faulty_experiment, faulty_params, install_plugin
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from fjedr_msgs.msg import Reference
from graph import nodes, ros_args, until_answered, wait_counts, wait_matched
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from fjedr_ros.core.config import ExperimentConfig
from fjedr_ros.core.controllers.base import ControllerState
from fjedr_ros.core.controllers.baselines import PIDController
from fjedr_ros.core.tuning import TUNING_SET
from fjedr_ros.core.controllers.plugin import known_kinds
from fjedr_ros.core.errors import ParameterError
from fjedr_ros.core.sensing import Measurement
from fjedr_ros.core.simulation import run_experiment
from fjedr_ros.core.trajectory import Reference as CoreReference
from fjedr_ros.nodes.convert import joint_state, time_from_ns
from fjedr_ros.nodes.qos import DATA_QOS
from fjedr_ros.recording.topics import JOINT_STATES, REFERENCE, voltage_command_topic

SMC_PARAMS = EXAMPLE / 'params' / 'smc.yaml'
BIN = Path(sys.executable).parent
JOINT_TOPIC = voltage_command_topic('joint1')


@pytest.fixture(scope='module')
def plugin_path(tmp_path_factory):
    """The example and the test plug-ins, installed outside the venv (nothing to uninstall)."""
    root = tmp_path_factory.mktemp('plugins')
    sites = [install_plugin(src, root / src.name) for src in (EXAMPLE, FAULTY)]
    return ':'.join(map(str, sites))


@pytest.fixture
def with_plugins(plugin_path, monkeypatch):
    """Every process started from here on finds the plug-ins."""
    monkeypatch.setenv('PYTHONPATH', plugin_path)
    return plugin_path


def _command(name, *args, timeout=300):
    return subprocess.run(
        [str(BIN / name), *args], capture_output=True, text=True, cwd=REPO, timeout=timeout
    )


def test_the_shipped_controllers_register_as_plug_ins_in_the_papers_order():
    assert known_kinds()[:4] == ('dafc', 'fat', 'pd', 'pid')


def test_an_unknown_controller_stops_every_command_with_the_registered_names(tmp_path):
    for name, args in (
        ('fjedr-sim', ('--controller', 'nope')),
        ('fjedr-sim', ('--compare', '--controller', 'fat,nope')),
        ('fjedr-sweep', ('--controller', 'nope', '--runs', '2')),
        ('fjedr-experiment', ('--controller', 'nope', '--out', str(tmp_path / 'x'))),
        ('fjedr-report', (str(tmp_path), '--reference', 'nope')),
    ):
        p = _command(name, *args, timeout=120)
        assert p.returncode == 2, (name, p.stderr)
        assert (
            "'nope', which is not a registered controller; registered: dafc, fat, pd, pid"
            in p.stderr
        )
        assert 'Traceback' not in p.stderr
    p = graph.run_node('controller', ['--ros-args', '-p', 'kind:=nope'])
    assert p.returncode == 2 and "parameter 'kind' is 'nope'" in p.stderr
    p = graph.run_node('controller', ['--ros-args', '--params-file', str(SINGLE_LINK)])
    assert (
        p.returncode == 2 and 'run the controller node with --ros-args -p kind:=NAME' in p.stderr
    )


def test_a_controller_without_its_section_is_named():
    config = ExperimentConfig.from_files([SINGLE_LINK])
    with pytest.raises(ParameterError, match="'pid_controller' has no section"):
        ExperimentConfig.from_files([REPO / 'params' / 'two_link.yaml']).controller_params('pid')
    assert config.controllers == ('dafc', 'fat', 'pd', 'pid')


def test_pd_is_the_fat_with_adaptation_off_and_zero_weights():
    """The known result: eq. (36) with W = 0 is the PD baseline, over the disturbed closed loop."""
    base = ExperimentConfig.from_files([SINGLE_LINK])
    over = {
        'plant_simulator': {'disturbance.kind': 'step'},
        'fat_controller': {'adapt': False, 'initial_weight': [0.0]},
    }
    config = base.with_overrides(over)
    fat, _, _ = run_experiment(config, 'fat', 20.0)
    pd, _, _ = run_experiment(config, 'pd', 20.0)
    np.testing.assert_allclose(pd.u, fat.u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pd.q, fat.q, rtol=0, atol=1e-12)


def _pid(output_limit=1000.0):
    return PIDController(
        1, kp=[150.0], ki=[150.0], kd=[24.45], u_limit=[12.0], output_limit=[output_limit]
    )


def _hold_error(pid, e, seconds, applied=None, h=0.01):
    """Steps with a constant error e (reference e, measurement 0, no rates), the actuator
    reporting `applied` volts for every interval (None: no report); the commands."""
    ref = CoreReference(np.array([e]), np.zeros(1), np.zeros(1))
    report = None if applied is None else np.array([applied])
    us = []
    for k in range(int(round(seconds / h)) + 1):
        meas = Measurement(np.zeros(1), np.zeros(1), None, None, report if k else None)
        us.append(pid.step(k * h, h if k else 0.0, ref, meas)[0])
    return np.array(us)


def test_pid_integrates_by_forward_euler_while_unsaturated():
    us = _hold_error(_pid(), 0.01, 0.5, applied=3.0)  # 1.5 V + 1.5 V/s, far inside both limits
    k = np.arange(len(us))
    np.testing.assert_allclose(us, 150 * 0.01 + 150 * 0.01 * 0.01 * k, rtol=1e-12)


def test_pid_integral_stops_only_towards_the_limit_the_actuator_reports():
    """Conditional integration: the actuator reporting +12 V (its limit) while e > 0 would drive
    the integral further into it: it stays at 0; reporting -12 V (the paper's disturbance pulling
    the applied voltage down while the command is inside its range) it grows, as rejecting the
    step needs; just inside the limit, or with no report, it grows alike."""
    e = 0.5
    assert np.all(_hold_error(_pid(), e, 5.0, applied=12.0) == 150 * e)  # kp e alone
    grows = _hold_error(_pid(), e, 5.0, applied=-12.0)
    assert grows[-1] == pytest.approx(150 * e + 150 * e * 5.0, rel=1e-12)
    np.testing.assert_array_equal(_hold_error(_pid(), e, 5.0), grows)
    np.testing.assert_array_equal(_hold_error(_pid(), e, 5.0, applied=12.0 - 1e-6), grows)


def test_pid_output_is_bounded_by_output_limit_and_its_integral_stops_there():
    pid = _pid(output_limit=100.0)
    us = _hold_error(pid, 0.5, 20.0, applied=5.0)
    assert np.max(us) == 100.0 and us[-1] == 100.0
    # kp e = 75 V: the integral stops within a step (0.75 V) of the 25 V that reach the limit,
    # where it would be ki e t = 1500 V
    assert 25.0 <= pid.integral[0] <= 25.0 + 0.75 + 1e-9


def _pid_run(plant_overrides, output_limit=1000.0):
    config = ExperimentConfig.from_files(
        [SINGLE_LINK],
        {'plant_simulator': plant_overrides, 'pid_controller': {'output_limit': [output_limit]}},
    )
    result, indexes, _ = run_experiment(config, 'pid', 30.0)
    return result, indexes


def test_the_pid_commands_beyond_u_max_and_rejects_the_papers_step():
    """The paper's 60 V step enters the command before the limiter (v = sat(u - phi)): a PID
    bounded at u_max = 12 V cannot command the ~65 V that rejecting it takes (measured: 58 rad,
    the link falls away), one bounded by the plant's command_limit can (measured: max |e|
    0.318 rad over 15-30 s, 0.014 rad over its last 5 s)."""
    disturbed = {'disturbance.kind': 'step'}
    result, indexes = _pid_run(disturbed)
    assert indexes['max_abs_e'][0] < 0.5
    assert np.max(np.abs(result.e[result.t >= 25.0])) < 0.03
    assert np.max(result.u) > 60.0
    _, bounded = _pid_run(disturbed, output_limit=12.0)
    assert bounded['max_abs_e'][0] > 10.0


def test_the_pid_given_the_applied_voltage_does_not_wind_up_where_the_actuator_saturates(
    monkeypatch,
):
    """A 14 V sine at the armature (0.2 Hz), beyond what the 12 V actuator can cancel at its
    peaks: the actuator saturates for most of the run. Given the actuator's reports the integral
    stops towards the limit (measured: max |e| 0.91 rad); judged by its own command alone it winds
    up to its 1000 V output limit (5.8 rad)."""
    disturbed = {
        'disturbance.kind': 'sine',
        'disturbance.entry': 'armature',
        'disturbance.amplitude': [14.0],
        'disturbance.frequency': 0.2,
    }
    _, given = _pid_run(disturbed)
    monkeypatch.setattr(PIDController, 'uses_applied', False)
    result, blind = _pid_run(disturbed)
    assert np.max(np.abs(result.u)) == 1000.0  # wound up to its output limit
    assert given['max_abs_e'][0] < 1.5
    assert blind['max_abs_e'][0] > 3.0 * given['max_abs_e'][0]


def test_the_example_plugin_runs_through_fjedr_sim(with_plugins):
    args = ('--params', str(SINGLE_LINK), '--params', str(SMC_PARAMS), '--duration', '20')
    p = _command('fjedr-sim', '--controller', 'smc', '--disturbance', '60', *args)
    assert p.returncode == 0, p.stderr
    run = json.loads(p.stdout.strip().splitlines()[-1])
    # measured 0.363 rad (a deterministic run): about 1.4x of it
    assert run['controller'] == 'smc' and run['max_abs_e'][0] < 0.5
    p = _command('fjedr-sim', '--compare', '--controller', 'fat,smc', '--reference', 'fat', *args)
    assert p.returncode == 0, p.stderr
    assert 'SMC (example plug-in) vs FAT (proposed)' in p.stdout
    assert set(json.loads(p.stdout.strip().splitlines()[-1])['results']['nominal']) == {
        'fat',
        'smc',
    }


@pytest.mark.slow
def test_the_example_plugin_runs_through_fjedr_sweep_and_fjedr_tune(with_plugins, tmp_path):
    """The sweep widens the plug-in's per-joint parameters like any controller's, and the tuner
    searches its declared tunables: its runs equal fjedr-sim's."""
    params = ('--params', str(SINGLE_LINK), '--params', str(SMC_PARAMS))
    p = _command(
        'fjedr-sweep',
        '--controller',
        'smc',
        '--runs',
        '3',
        '--duration',
        '16',
        '--disturbance',
        '60',
        '--vary',
        'smc_controller.eta=5:20',
        '--csv',
        str(tmp_path / 'sweep.csv'),
        *params,
    )
    assert p.returncode == 0, p.stderr
    rows = [r.split(',') for r in (tmp_path / 'sweep.csv').read_text().splitlines()]
    assert rows[0][:3] == ['run', 'controller', 'smc_controller.eta'] and len(rows) == 4
    eta, max_e = rows[1][2], float(rows[1][3])
    override = tmp_path / 'eta.yaml'
    override.write_text(f'smc_controller:\n  ros__parameters:\n    eta: [{eta}]\n')
    single = _command(
        'fjedr-sim',
        '--controller',
        'smc',
        '--duration',
        '16',
        '--disturbance',
        '60',
        *params,
        '--params',
        str(override),
    )
    assert json.loads(single.stdout.strip().splitlines()[-1])['max_abs_e'][0] == pytest.approx(
        max_e, rel=1e-8
    )
    p = _command(
        'fjedr-tune',
        '--controller',
        'smc',
        '--population',
        '5',
        '--generations',
        '1',
        '--out',
        str(tmp_path / 'tune'),
        *params,
    )
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout.strip().splitlines()[-1])
    assert set(summary['tuned']['smc']) == {'lambda', 'k', 'eta'}
    # 5 members x 2 (the first population, one generation), each one run a scenario and plant
    assert summary['simulations']['smc'] == 10 * sum(s.runs for s in TUNING_SET) == 50
    assert 'smc_controller' in (tmp_path / 'tune' / 'tuned.yaml').read_text()


@pytest.mark.slow
def test_the_example_plugin_runs_over_the_lockstep_graph_and_in_the_report(with_plugins, tmp_path):
    """The launcher starts the generic node for the plug-in; its indexes equal fjedr-sim's, and
    fjedr-report finds its bags and gives it a column."""
    params = ('--params', str(SINGLE_LINK), '--params', str(SMC_PARAMS), '--duration', '5')
    p = _command(
        'fjedr-experiment',
        '--controller',
        'smc',
        '--scenario',
        'nominal',
        '--json',
        '--out',
        str(tmp_path / 'run'),
        *params,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr + p.stdout
    outcome = json.loads(p.stdout.strip().splitlines()[-1])
    graph_run = outcome['results']['nominal']['smc']
    # lock-step: the plant waits for every command, so it never holds 0 V for a stale one
    assert outcome['runs'][0]['stale_command_episodes'] == 0 and 'stale command' not in p.stdout
    sim = _command('fjedr-sim', '--controller', 'smc', *params)
    core = json.loads(sim.stdout.strip().splitlines()[-1])
    for index in ('max_abs_e', 'rms_e', 'rms_v'):
        assert graph_run[index][0] == pytest.approx(core[index][0], rel=1e-9, abs=1e-12), index
    r = _command(
        'fjedr-report',
        str(tmp_path / 'run' / 'bags' / 'nominal_smc'),
        '--out',
        str(tmp_path / 'report'),
    )
    assert r.returncode == 0, r.stderr
    rows = (tmp_path / 'report' / 'table1.csv').read_text().splitlines()
    assert rows[0] == 'joint,scenario,index,smc'
    assert float(rows[1].split(',')[3]) == pytest.approx(core['max_abs_e'][0], rel=1e-6)


def test_a_plugin_that_does_not_load_is_named(with_plugins):
    p = _command('fjedr-sim', '--controller', 'broken')
    assert p.returncode == 2
    assert "'broken' does not load (entry point 'broken = fjedr_faulty:NOT_THERE'" in p.stderr


def _sub(ros, msg_type, topic, qos=DATA_QOS):
    received = []
    return received, ros.create_subscription(msg_type, topic, received.append, qos)


class _Samples:
    """A stand-in plant's side of the loop: sample k's reference (q_d = 1.3 rad) and joint state
    (q = 1.2 rad, at rest), stamped k h."""

    def __init__(self, ros, h):
        self.h = h
        self.state = ros.create_publisher(JointState, JOINT_STATES, DATA_QOS)
        self.reference = ros.create_publisher(Reference, REFERENCE, DATA_QOS)

    def publish(self, k):
        stamp = time_from_ns(k * self.h)
        r = Reference(name=['joint1'], position=[1.3], velocity=[0.0], acceleration=[0.0])
        r.header.stamp = stamp
        self.reference.publish(r)
        self.state.publish(joint_state(stamp, ['joint1'], [1.2], [0.0]))


def _faulty_node(fault, fault_from, **more):
    """The generic controller node running the faulty plug-in with the PD's gains."""
    extra = {
        'fault': fault,
        'fault_from': fault_from,
        'step_deadline': 0.1,
        'kind': 'faulty',
        'gamma_p': '[150.0]',
        'gamma_d': '[24.45]',
        **more,
    }
    return ('controller', ros_args(SINGLE_LINK, node='faulty_controller', sim_time=True, **extra))


@pytest.mark.parametrize(
    'fault, says',
    [
        # the fast tier: the non-finite one; each other fault in the whole suite
        pytest.param(
            'raise', 'the step raised RuntimeError: injected fault', marks=pytest.mark.slow
        ),
        ('non_finite', 'the step returned a non-finite command [nan]'),
        pytest.param(
            'shape', 'the step returned a command of shape (2,), not (1,)', marks=pytest.mark.slow
        ),
        pytest.param(
            'slow',
            'longer than step_deadline (100 ms): its command is late',
            marks=pytest.mark.slow,
        ),
    ],
)
def test_a_faulting_plugin_sends_no_command_and_reports_it(
    ros, tmp_path, with_plugins, fault, says
):
    """From fault_from = 0.5 s on, each sample's step faults: the node sends no command for it
    (the plant's timeout brings 0 V: test_safety) and /diagnostics names the controller and the
    fault; the samples before are answered as the PD would."""
    commands, sub_cmd = _sub(ros, Float64, JOINT_TOPIC)
    diagnostics, sub_diag = _sub(ros, DiagnosticArray, '/diagnostics', 10)
    samples = _Samples(ros, 100_000_000)  # 0.1 s apart: the good steps far within the deadline
    with nodes(tmp_path, _faulty_node(fault, 0.5)) as procs:
        wait_counts(ros, {JOINT_TOPIC: (1, 1), JOINT_STATES: (1, 1)}, processes=procs)
        wait_matched(ros, [sub_cmd, samples.state, samples.reference], processes=procs)
        for k in range(5):  # t = 0 to 0.4 s: answered
            until_answered(ros, lambda: samples.publish(k), lambda: len(commands) == k + 1, procs)
        for k in range(5, 8):  # t = 0.5 s on: every step faults
            samples.publish(k)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not any(
            s.level == DiagnosticStatus.ERROR and says in s.message
            for m in diagnostics
            for s in m.status
        ):
            rclpy.spin_once(ros, timeout_sec=0.1)
        log = procs[0].log_path.read_text()
    assert [c.data for c in commands] == pytest.approx([150.0 * 0.1] * 5, rel=1e-12)
    status = next(
        s
        for m in diagnostics
        for s in m.status
        if s.level == DiagnosticStatus.ERROR and says in s.message
    )
    assert status.name == 'faulty_controller: controller' and status.message.startswith('faulty: ')
    faulted = {kv.key: kv.value for kv in status.values}
    assert faulted['kind'] == 'faulty' and int(faulted['faulted samples']) >= 1
    assert says in log and 'no command sent for this sample' in log
    assert all(math.isfinite(c.data) for c in commands)
    sub_cmd.destroy(), sub_diag.destroy()


def test_an_answer_ready_too_late_is_not_sent_and_is_reported(ros, tmp_path, with_plugins):
    """Real-time judgement (arrival_limit 30 ms): states come at the pace of their stamps, 0.1 s
    apart; from fault_from = 0.6 s each step takes 60 ms, within its 100 ms deadline but leaving
    the answer more than arrival_limit beyond the states' usual delay however the machine runs (a
    slower machine only makes it later). No such answer is sent: the node's own record
    (ControllerState.command_sent) says so for each, the commands heard are exactly the ones it
    says it sent, and /diagnostics counts the answers ready too late."""
    from fjedr_msgs.msg import ControllerState as ControllerStateMsg

    from fjedr_ros.nodes.qos import DURABLE_QOS
    from fjedr_ros.recording.messages import ns_from_time

    commands, sub_cmd = _sub(ros, Float64, JOINT_TOPIC)
    states, sub_states = _sub(ros, ControllerStateMsg, '/faulty_controller/state', DURABLE_QOS)
    diagnostics, sub_diag = _sub(ros, DiagnosticArray, '/diagnostics', 10)
    h, samples = 100_000_000, 14  # ns; within the 2 s a stamp may run ahead of a node's clock
    loop = _Samples(ros, h)
    with nodes(tmp_path, _faulty_node('sluggish', 0.6, arrival_limit=0.03)) as procs:
        wait_counts(ros, {JOINT_TOPIC: (1, 1), JOINT_STATES: (1, 1)}, processes=procs)
        wait_matched(ros, [sub_cmd, sub_states, loop.state, loop.reference], processes=procs)
        start = time.monotonic()
        for k in range(samples):  # each at its stamp's instant of this process's clock
            while time.monotonic() < start + k * h * 1e-9:
                rclpy.spin_once(ros, timeout_sec=0.005)
            loop.publish(k)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and (
            len(states) < samples or len(commands) < sum(m.command_sent for m in states)
        ):
            rclpy.spin_once(ros, timeout_sec=0.1)
        # the node reports once a second (its steady clock): one report after the last step
        heard_after = len(diagnostics)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and len(diagnostics) < heard_after + 2:
            rclpy.spin_once(ros, timeout_sec=0.1)
        log = procs[0].log_path.read_text()
    sent = {round(ns_from_time(m.header.stamp) / h): m.command_sent for m in states}
    assert sorted(sent) == list(range(samples)), sent
    faulty = [k for k in sent if k * h >= 600_000_000]
    assert faulty and not any(sent[k] for k in faulty), sent
    assert len(commands) == sum(sent.values())  # nothing sent that it says it withheld
    assert 'was answered (its lateness and the step together) more than arrival_limit' in log
    counted = [
        int(kv.value)
        for m in diagnostics
        for st in m.status
        for kv in st.values
        if kv.key == 'answers ready too late'
    ]
    assert counted and max(counted) >= len(faulty), counted
    sub_cmd.destroy(), sub_states.destroy(), sub_diag.destroy()


def test_a_lock_step_pid_whose_actuator_report_was_lost_steps_when_the_state_comes_again(
    ros, tmp_path
):
    """The PID's node waits, in lock-step, for the actuator's report of the interval before each
    step. No plant here sends one: the second state waits, unanswered, until it is published
    again (as the plant does after a second without commands); then the node steps with what it
    has and says so, rather than never answering."""
    commands, sub_cmd = _sub(ros, Float64, JOINT_TOPIC)
    samples = _Samples(ros, 10_000_000)
    args = ros_args(SINGLE_LINK, node='pid_controller', sim_time=True, kind='pid')
    with nodes(tmp_path, ('controller', args)) as procs:
        wait_counts(ros, {JOINT_TOPIC: (1, 1), JOINT_STATES: (1, 1)}, processes=procs)
        wait_matched(ros, [sub_cmd, samples.state, samples.reference], processes=procs)
        until_answered(ros, lambda: samples.publish(0), lambda: len(commands) == 1, procs)
        samples.publish(1)
        waited = time.monotonic() + 1.0  # answered now, it would not have waited
        while time.monotonic() < waited:
            rclpy.spin_once(ros, timeout_sec=0.05)
        assert len(commands) == 1
        until_answered(ros, lambda: samples.publish(1), lambda: len(commands) == 2, procs)
        log = procs[0].log_path.read_text()
    assert 'no actuator report of t = 0 s came before the plant published t = 0.01 s again' in log
    # kp e, then kp e plus the integral over the 10 ms between (no report: no clamp)
    assert [c.data for c in commands] == pytest.approx([15.0, 15.0 + 0.01 * 150.0 * 0.1])
    sub_cmd.destroy()


class _Step:
    """A controller whose step does what it is told, for the guard."""

    def __init__(self, result, state=True, takes=0.0):
        self.result, self.takes = result, takes
        one = np.zeros(1)
        shaped = ControllerState(one, one, one, one, np.zeros((1, 0)))
        if state == '0-d estimate':
            shaped = ControllerState(one, one, one, np.float64(0.0), np.zeros((1, 0)))
        self.state = shaped if state else None

    def step(self, t, dt, reference, measurement):
        if isinstance(self.result, Exception):
            raise self.result
        return self.result


@pytest.mark.parametrize(
    'controller, kind',
    [
        (_Step(ValueError('bad')), 'raised'),
        (_Step(np.zeros(2)), 'shape'),
        (_Step(np.array([np.inf])), 'non_finite'),
        (_Step(np.ones(1), takes=0.2), 'late'),
        (_Step(np.ones(1), state=False), 'no_state'),
        (_Step(np.ones(1), state='0-d estimate'), 'state'),
    ],
)
def test_the_guard_names_each_fault_and_passes_a_good_step(controller, kind):
    from fjedr_ros.core.controllers.guard import guarded_step

    ticks = iter([0.0, controller.takes])
    ref = CoreReference(np.zeros(1), np.zeros(1), np.zeros(1))
    meas = Measurement(np.zeros(1), np.zeros(1), None, None)
    u, fault = guarded_step(controller, 1, 0.1, 0.0, 0.0, ref, meas, clock=lambda: next(ticks))
    assert fault.kind == kind
    # a late step's command is kept (the controller's record of it), never any other fault's
    assert (u is not None) == (kind == 'late')
    good = _Step(np.array([3.0]), takes=0.05)
    ticks = iter([0.0, good.takes])
    u, fault = guarded_step(good, 1, 0.1, 0.0, 0.0, ref, meas, clock=lambda: next(ticks))
    assert fault is None and u.tolist() == [3.0]


@pytest.mark.slow
@pytest.mark.realtime
@pytest.mark.slow
@pytest.mark.parametrize(
    'fault, said_fault',
    [
        ('non_finite', 'non-finite command'),
        ('scalar_estimate', 'a state whose estimate has shape (), not (1,)'),
    ],
)
def test_a_lockstep_run_whose_controller_faults_stops_naming_the_fault(
    with_plugins, tmp_path, fault, said_fault
):
    """In lock-step the plant waits for each sample's command, so a controller whose step returns
    NaN from 1 s on, or leaves a 0-d estimate (which once killed the controller node), sends no
    command and stops the run: fjedr-experiment exits 1 naming the controller's fault as its node
    said it on /diagnostics, within seconds of plant time, not after 60 s of "no progress"."""
    params = faulty_params(tmp_path / 'faulty.yaml', fault, 1.0)
    p = _command(
        'fjedr-experiment',
        *faulty_experiment(tmp_path / 'run', [SINGLE_LINK, params]),
        timeout=600,
    )
    assert p.returncode == 1, p.stderr + p.stdout
    said = p.stderr.strip().splitlines()[-1]
    assert 'the controller sent no command for a sample: faulty: ' in said, said
    assert said_fault in said and 'no progress' not in p.stderr, said


def test_a_run_whose_plant_held_zero_volts_for_stale_commands_says_so(with_plugins, tmp_path):
    """In real time, the faulty plug-in raises at every step from 3 s on: no command comes, the
    plant holds 0 V after command_timeout until the run ends at 5 s. The metrics node counts the
    episode, fjedr-experiment's Table 1 marks the run and says how long, and fjedr-report finds
    the same from the bag's samples."""
    params = faulty_params(tmp_path / 'faulty.yaml', 'raise', 3.0)
    options = ('--timing', 'realtime', '--json')
    p = _command(
        'fjedr-experiment',
        *faulty_experiment(tmp_path / 'run', [SINGLE_LINK, params], *options),
        timeout=600,
    )
    assert p.returncode == 3, p.stderr + p.stdout  # a degraded run says so in its exit status
    run = json.loads(p.stdout.strip().splitlines()[-1])['runs'][0]
    episodes, seconds = run['stale_command_episodes'], run['stale_command_seconds']
    # at least the fault's: from 3 s + command_timeout (0.05 s) to 5 s, within a few samples (the
    # plant's clock in real time judges staleness; a loaded machine may add short episodes)
    assert episodes >= 1 and 1.95 - 0.05 <= seconds <= 2.0 + 0.2, run
    said = (
        f'Faulty (test), nominal: the plant held 0 V for a stale command: {episodes} '
        f'episode(s), {seconds:.3g} s in all'
    )
    assert said in p.stdout  # under Table 1
    assert f'fjedr-experiment: degraded: {said}' in p.stderr.splitlines()  # a line per reason
    r = _command(
        'fjedr-report',
        str(tmp_path / 'run' / 'bags' / 'nominal_faulty'),
        '--out',
        str(tmp_path / 'report'),
        '--json',
    )
    assert r.returncode == 3, r.stderr
    allowed = _command(
        'fjedr-report',
        str(tmp_path / 'run' / 'bags' / 'nominal_faulty'),
        '--out',
        str(tmp_path / 'report'),
        '--allow-degraded',
    )
    assert allowed.returncode == 0 and 'degraded: Faulty (test)' in allowed.stderr
    from_bag = json.loads(r.stdout.strip().splitlines()[-1])['runs'][0]
    assert from_bag['stale_command_episodes'] == episodes
    assert from_bag['stale_command_seconds'] == pytest.approx(seconds, abs=0.021)  # 2 samples
    assert 'for a stale command' in (tmp_path / 'report' / 'table1.md').read_text()


@pytest.mark.parametrize(
    'fault, said',
    [
        (
            'write_reference',
            'raised ValueError at t = 1.000 s: assignment destination is read-only (a controller '
            'may not write into its reference or measurement',
        ),
        ('raise', 'raised RuntimeError at t = 1.000 s: injected fault'),
        ('non_finite', 'returned the non-finite command [nan] at t = 1.000 s'),
        ('shape', 'returned a command of shape (2,) at t = 1.000 s, not (1,)'),
        ('scalar_estimate', 'left a state whose estimate has shape (), not (1,) at t = 1.000 s'),
    ],
)
def test_fjedr_sim_stops_at_a_plug_ins_fault_and_names_it(with_plugins, tmp_path, fault, said):
    """A plug-in that rewrites its reference (so that its error would read 0), raises, or returns
    a non-finite or wrongly shaped command: fjedr-sim stops at that sample, exit 1, naming the
    controller, the time and the fault, without a traceback (it once reported max|e| = 0 for the
    first and applied 0 V silently for the third)."""
    params = faulty_params(tmp_path / 'faulty.yaml', fault, 1.0)
    p = _command(
        'fjedr-sim',
        '--controller',
        'faulty',
        '--duration',
        '2',
        '--params',
        str(SINGLE_LINK),
        '--params',
        str(params),
    )
    assert p.returncode == 1, p.stdout + p.stderr
    assert f'fjedr-sim: error: the controller FaultyController {said}' in p.stderr, p.stderr
    assert 'Traceback' not in p.stderr and p.stdout == ''
