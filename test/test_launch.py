"""The launcher's library without ROS: planning a run, stopping processes that will not stop."""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

import graph  # noqa: F401  (this run's ROS domain)
from conftest import SINGLE_LINK
from fjedr_ros.core.errors import ParameterError
from fjedr_ros.launch import processes
from fjedr_ros.launch.plan import ExperimentOptions, plan_experiment
from fjedr_ros.launch.run_plan import PUBLISHER, Endpoint
from fjedr_ros.launch.two_machines import not_connected, side_of
from fjedr_ros.studies.paper import DisturbanceOptions

STUBBORN = (
    'import signal, sys, time\n'
    'signal.signal(signal.SIGINT, signal.SIG_IGN)\n'
    'signal.signal(signal.SIGTERM, signal.SIG_IGN)\n'
    'print("ready", flush=True)\n'
    'time.sleep(120)\n'
)


@pytest.mark.slow
def test_a_child_that_ignores_sigint_and_sigterm_is_killed_and_reaped(tmp_path, monkeypatch):
    """SIGINT, then SIGTERM, then SIGKILL: a node that ignores the first two is still stopped; one
    that stops on SIGINT gets nothing more."""
    monkeypatch.setattr(processes, 'GRACE_SIGTERM', 0.5)
    stubborn = processes.start_process(
        'stubborn', [sys.executable, '-c', STUBBORN], tmp_path / 'log', {}
    )
    # as a node (run_nodes): its own SIGINT handler, whatever this process inherited (a shell's
    # `cmd &` starts it with SIGINT ignored, and a plain interpreter would keep it so); it exits at
    # once with status 7 (once on a loaded machine an interpreter's way out after KeyboardInterrupt
    # took longer than the 5 s grace, and SIGTERM ended it); its handler writes with os.write, as
    # print there can land inside the main line's own print of "ready" and raise (run 80)
    polite_code = (
        'import os, signal, time\n'
        'def stop(*_):\n'
        '    os.write(1, b"SIGINT\\n")\n'
        '    os._exit(7)\n'
        'signal.signal(signal.SIGINT, stop)\n'
        'print("ready", flush=True)\n'
        'time.sleep(120)\n'
    )
    polite = processes.start_process(
        'polite',
        [sys.executable, '-c', polite_code],
        tmp_path / 'log2',
        {},
    )
    deadline = time.monotonic() + 30
    # both are running their own code (a SIGINT while the interpreter still starts up ends it
    # with status 1, not by KeyboardInterrupt: seen once on a loaded machine)
    for log in (tmp_path / 'log', tmp_path / 'log2'):
        while 'ready' not in log.read_text():
            assert time.monotonic() < deadline, f'{log.name}: not started in 30 s'
            time.sleep(0.02)
    processes.stop_processes([stubborn, polite])
    # both reaped (a return code is only known once the child is waited for)
    assert stubborn.process.returncode == -9  # it took SIGKILL
    assert polite.process.returncode == 7, (tmp_path / 'log2').read_text()  # SIGINT was enough


def test_a_plan_validates_once_and_names_what_is_wrong(tmp_path):
    options = ExperimentOptions(
        controllers=('fat',),
        scenarios=('disturbance',),
        params=(SINGLE_LINK,),
        duration=20.0,
        disturbance=DisturbanceOptions(volts=30.0, time=5.0),
    )
    (run,) = plan_experiment(options, tmp_path, [SINGLE_LINK])
    assert (run.controller, run.scenario, run.timing, run.duration) == (
        'fat',
        'disturbance',
        'lockstep',
        20.0,
    )
    override = (tmp_path / 'logs' / 'disturbance_fat' / 'launcher_overrides.yaml').read_text()
    assert '&' not in override and '*' not in override  # no YAML aliases: rcl refuses them
    assert [c.node for c in run.node_commands()][
        0
    ] == 'recorder'  # first, to see every topic appear
    with pytest.raises(ParameterError, match='--timing'):
        ExperimentOptions(rig='emulator', timing='lockstep')
    with pytest.raises(ParameterError, match='--duration'):
        ExperimentOptions(duration=0.0)
    with pytest.raises(ParameterError, match='--disturbance-entry'):
        plan_experiment(
            ExperimentOptions(
                rig='emulator',
                scenarios=('disturbance',),
                params=(SINGLE_LINK,),
                disturbance=DisturbanceOptions(entry='armature'),
            ),
            tmp_path / 'r',
            [],
        )


def test_a_graph_that_did_not_connect_says_which_machine_to_look_at(tmp_path):
    """On two machines a missing node of this side is a local fault, named with its log; only a
    missing node of the other side asks about the other machine and the network."""
    options = ExperimentOptions(
        controllers=('fat',), scenarios=('nominal',), params=(SINGLE_LINK,)
    )
    (run,) = plan_experiment(options, tmp_path, [SINGLE_LINK])
    plant = Endpoint('/fjedr/joint_states', PUBLISHER, 'plant_simulator')
    controller = Endpoint('/fjedr/voltage', PUBLISHER, 'fat_controller')
    assert side_of(plant.node) == 'rig' and side_of(controller.node) == 'control'
    on_control = not_connected('control', run, [plant], 60.0)
    assert "plant_simulator's publisher on /fjedr/joint_states" in on_control
    assert "is the other machine's fjedr-experiment running" in on_control
    on_rig = not_connected('rig', run, [plant], 60.0)
    assert "this rig side's own nodes are missing" in on_rig
    assert str(run.run_dir / 'plant_simulator.log') in on_rig and 'other machine' not in on_rig
    both = not_connected('rig', run, [plant, controller], 60.0)  # both asked about, each once
    assert "is the other machine's fjedr-experiment running" in both
    assert 'plant_simulator.log' in both and 'fat_controller.log' not in both
    assert 'side' not in not_connected('all', run, [plant], 60.0)


# `ros2 run` as Jazzy's ros2run runs an executable: a child it waits for, through every
# KeyboardInterrupt, forwarding no signal (ros2cli's ros2run/api run_executable, re-written here:
# no ros2cli on PyPI)
FAKE_ROS2 = '''#!{python}
import os, subprocess, sys
package, executable, argv = sys.argv[2], sys.argv[3], sys.argv[4:]
path = os.path.join(sys.prefix, 'lib', package, executable)
process = subprocess.Popen([path] + argv)
while process.returncode is None:
    try:
        process.communicate()
    except KeyboardInterrupt:
        pass
sys.exit(process.returncode)
'''


@pytest.mark.parametrize(
    'how',
    [
        'SIGINT to the group',
        'SIGTERM to the group',
        'SIGTERM to the wrapper',
        'SIGINT to the node',
        'SIGTERM to the node',
    ],
)
def test_a_node_started_by_ros2_run_stops_however_it_is_signalled(tmp_path, how):
    """#15: a `ros2 run` wrapper once outlived SIGINT, and a node under one needed SIGKILL; a
    SIGTERM to the wrapper alone leaves its node an orphan unless the node stops with its
    parent."""
    import os
    import signal
    import subprocess

    wrapper = tmp_path / 'ros2'
    wrapper.write_text(FAKE_ROS2.format(python=sys.executable))
    wrapper.chmod(0o755)
    log = tmp_path / 'run.log'
    with open(log, 'w') as out:
        proc = subprocess.Popen(
            [
                str(wrapper),
                'run',
                'fjedr_ros',
                'plant_simulator',
                '--ros-args',
                '--params-file',
                str(SINGLE_LINK),
            ],
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    try:
        deadline = time.monotonic() + 60
        while 'spinning in' not in log.read_text():
            assert time.monotonic() < deadline and proc.poll() is None, log.read_text()
            time.sleep(0.05)
        node = int(
            subprocess.run(
                ['pgrep', '-P', str(proc.pid)], capture_output=True, text=True
            ).stdout.split()[0]
        )
        started = _start_time(node)
        assert started is not None, log.read_text()
        sig = signal.SIGINT if how.startswith('SIGINT') else signal.SIGTERM
        if how.endswith('group'):
            os.killpg(proc.pid, sig)
        elif how.endswith('wrapper'):
            os.kill(proc.pid, sig)
        else:
            os.kill(node, sig)
        # within the node's delivery-wait bound (3 s), with room for a loaded machine; the node
        # known by its start time too, as its pid can be another's a moment after it is gone
        # (pid_max is 32768 here, and DDS's threads take pids: run 87 found one in use again)
        deadline = time.monotonic() + 15
        while _alive(node, started) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(node, started), f'the node outlived {how}: {_state(node)}'
        assert 'stopping: 0 V applied' in log.read_text()  # the clean way out
        proc.wait(15)  # and the wrapper is gone too
    finally:
        try:  # the wrapper's group holds the node too, orphaned or not
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()


def _state(pid):
    from fjedr_ros.launch.processes import process_state

    return process_state(pid)


def _start_time(pid):
    """When process `pid` started (clock ticks since boot, /proc/<pid>/stat's 22nd field), or
    None when there is none."""
    try:
        with open(f'/proc/{pid}/stat', encoding='utf-8') as f:
            return int(f.read().rsplit(')', 1)[1].split()[19])
    except (OSError, IndexError, ValueError):
        return None


def _alive(pid, started):
    """Whether the process that started at `started` is still `pid` and not a zombie."""
    return _start_time(pid) == started and _state(pid) != 'Z'


def _processes_of(folder):
    """The live processes whose command line names `folder` (a run's nodes name its files)."""
    from fjedr_ros.launch.processes import processes_naming

    return processes_naming(str(folder))


# slow, but not judged by the wall clock: it runs beside other tests (not `realtime`)
@pytest.mark.slow
@pytest.mark.parametrize('sig', ['SIGTERM', 'SIGHUP', 'SIGKILL'])
def test_a_launcher_stopped_by_any_signal_leaves_no_process_of_its_run(tmp_path, sig):
    """A `timeout`, a `kill`, an ssh connection that drops: SIGTERM and SIGHUP to fjedr-experiment
    alone (not its group) stop every node as Ctrl-C does (exit 128 + the signal), and after
    SIGKILL, which it cannot catch, its nodes and the device emulator stop by themselves
    (core/lifetime.py): no process of the run is left, none drives."""
    import os
    import signal
    import subprocess

    out = tmp_path / 'run'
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
            '--rig',
            'emulator',
            '--duration',
            '60',
            '--out',
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        log = out / 'logs' / 'nominal_fat' / 'hardware_bridge.log'
        deadline = time.monotonic() + 90
        while not (log.exists() and 'starting' in log.read_text()):
            assert time.monotonic() < deadline and launcher.poll() is None, launcher.stderr
            time.sleep(0.1)
        assert len(_processes_of(out)) >= 6  # the five nodes and the emulator
        os.kill(launcher.pid, getattr(signal, sig))
        _, stderr = launcher.communicate(timeout=60)
        number = getattr(signal, sig)
        assert launcher.returncode == (-number if sig == 'SIGKILL' else 128 + number), stderr
        if sig != 'SIGKILL':
            assert f'interrupted ({sig}); every node stopped' in stderr
        deadline = time.monotonic() + 30  # the nodes' own stop: 0 V, the board's STOP, the bag
        while _processes_of(out) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _processes_of(out), _processes_of(out)
        assert 'stopping: 0 V applied' in log.read_text()  # the bridge's own way out
    finally:
        if launcher.poll() is None:
            os.killpg(launcher.pid, signal.SIGKILL)
            launcher.wait()
        for pid, _ in _processes_of(out):  # whatever a failure left
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def test_the_closed_networks_rules_cover_the_domains_rtps_ports_and_name_a_bad_peer():
    """The RTPS specification's ports with Fast DDS's defaults: domain d owns 7400 + 250 d to
    7400 + 250 d + 249; the table admits loopback and the named peers there and drops the rest.
    A peer that does not resolve, no peer, or a domain beyond 232 is named. Where nft runs (root),
    it checks the rule set's syntax without loading it."""
    import shutil
    import subprocess

    from fjedr_ros.launch.closed_network import ClosedNetwork, resolve_peers, rtps_ports
    from fjedr_ros.launch.processes import LaunchError

    assert rtps_ports(0) == (7400, 7649) and rtps_ports(7) == (9150, 9399)
    assert rtps_ports(232) == (65400, 65535)
    with pytest.raises(LaunchError, match='--domain-id must be 0..232, not 233'):
        rtps_ports(233)
    with pytest.raises(LaunchError, match='--peer no-such-host.invalid: cannot resolve'):
        resolve_peers(['no-such-host.invalid'])
    with pytest.raises(LaunchError, match='--peer: a closed network needs the other machine'):
        resolve_peers([])
    assert resolve_peers(['10.9.0.2', '10.9.0.2']) == (['10.9.0.2'], [])
    rules = ClosedNetwork(7, ('10.9.0.2',), ('fd00::2',)).ruleset()
    assert 'elements = { 10.9.0.2 }' in rules and 'elements = { fd00::2 }' in rules
    assert 'udp dport != 9150-9399 accept' in rules and rules.rstrip().endswith('}')
    if (
        shutil.which('nft')
        and subprocess.run(['nft', '-c', '-f', '-'], input='', capture_output=True).returncode == 0
    ):
        checked = subprocess.run(
            ['nft', '-c', '-f', '-'], input=rules, capture_output=True, text=True
        )
        assert checked.returncode == 0, checked.stderr


def test_the_plan_tells_the_plant_how_many_readers_each_topic_of_the_run_has(tmp_path):
    """launcher_overrides.yaml gives the plant start_readers from the run's graph: the ground
    truth has the metrics node and the recorder, /clock those two, the trajectory generator and
    the controller; a bad item is named with its parameter. And start_after: the controller and
    the metrics node, which say when their readers have matched."""
    import yaml

    from fjedr_ros.core.errors import ParameterError as CoreParameterError
    from fjedr_ros.core.start_readers import parse_start_readers

    options = ExperimentOptions(controllers=('fat',), scenarios=('nominal',), duration=1.0)
    (run,) = plan_experiment(options, tmp_path, [SINGLE_LINK])
    written = yaml.safe_load(Path(run.param_files[-1]).read_text())
    readers = parse_start_readers(written['plant_simulator']['ros__parameters']['start_readers'])
    assert readers['/fjedr/ground_truth/joint_states'] == 2 and readers['/clock'] == 4
    assert readers['/fjedr/joint_states'] == 2  # the controller and the recorder
    # and the nodes whose readers' side of the match it waits for: those that say so
    assert written['plant_simulator']['ros__parameters']['start_after'] == [
        'fat_controller',
        'metrics',
    ]
    with pytest.raises(CoreParameterError, match="plant_simulator.start_readers.*not '/clock'"):
        parse_start_readers(['/clock'], 'plant_simulator.start_readers')
    with pytest.raises(CoreParameterError, match="not 'clock=2'"):
        parse_start_readers(['clock=2'])


def test_the_nodes_get_the_shipped_dds_profile_unless_the_user_names_one_and_fast_dds_reads_it():
    """fjedr-experiment gives its nodes params/fastdds_profile.xml: a participant announced every
    0.5 s and a reliable writer's heartbeat every 0.1 s (the two timings it sets); a profile the
    environment names is kept, under either variable. Fast DDS reads ours without a word: a
    profile it cannot parse is reported on standard error, and the defaults taken instead."""
    import xml.etree.ElementTree as ET

    from fjedr_ros.launch.experiment import dds_environment
    from fjedr_ros.studies.paper import dds_profile

    env = dds_environment({})
    assert env == {'FASTRTPS_DEFAULT_PROFILES_FILE': str(dds_profile())}
    for name in ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE'):
        assert dds_environment({name: '/lab/own.xml'}) == {}
    ns = {'p': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    root = ET.parse(dds_profile()).getroot()
    lease = root.find('.//p:participant//p:leaseAnnouncement', ns)
    heartbeat = root.find('.//p:data_writer//p:heartbeatPeriod', ns)
    assert [lease.find('p:sec', ns).text, lease.find('p:nanosec', ns).text] == ['0', '500000000']
    assert [heartbeat.find('p:sec', ns).text, heartbeat.find('p:nanosec', ns).text] == [
        '0',
        '100000000',
    ]
    probe = (
        'import rclpy; rclpy.init(); n = rclpy.create_node("profile_probe"); '
        'n.create_publisher(__import__("std_msgs.msg").msg.Empty, "/p", 10); '
        'n.destroy_node(); rclpy.shutdown(); print("ok")'
    )
    broken = Path(__file__).parent / 'no_such_profile.xml'
    for profile, clean in ((dds_profile(), True), (broken, False)):
        p = subprocess.run(
            [sys.executable, '-c', probe],
            capture_output=True,
            text=True,
            timeout=60,
            env={**os.environ, 'FASTRTPS_DEFAULT_PROFILES_FILE': str(profile)},
        )
        said = p.stdout + p.stderr
        assert p.stdout.strip().endswith('ok'), said
        # the check can fail: Fast DDS does speak of a profile it cannot read (on stdout)
        assert ('XMLPARSER' not in said) == clean, said


def test_a_node_that_publishes_what_the_run_reads_is_an_intruder_and_a_listener_is_not(tmp_path):
    """A leftover plant (its /clock, its joint states), a stray controller's command, or a second
    node under one of the run's names makes an intruder; a node that only listens (a probe, RViz,
    a recorder) is none, nor are the run's own nodes and its launcher."""
    from fjedr_ros.launch.domain_check import describe_intruders, intruders

    options = ExperimentOptions(controllers=('fat',), scenarios=('nominal',), duration=1.0)
    (run,) = plan_experiment(options, tmp_path, [SINGLE_LINK])
    own = {f'/{n.node}' for n in run.graph_nodes()} | {'/fjedr_launcher'}
    command = '/fjedr/joint1/voltage_command'
    ours = {
        '/clock': ['/plant_simulator'],
        command: ['/fat_controller'],
        '/fjedr/start': ['/fjedr_launcher'],
    }
    assert intruders(run.endpoints(), ours, own) == {}
    leftovers = {
        '/clock': ['/plant_simulator', '/lab/plant_simulator', '/plant_simulator'],
        command: ['/fat_controller', '/stray'],
        '/fjedr/joint_states': ['/plant_simulator'],
    }
    assert intruders(run.endpoints(), leftovers, own) == {
        '/lab/plant_simulator': ['publishes /clock'],
        '/stray': [f'publishes {command}'],
        '/plant_simulator': ['2 nodes of that name publish /clock'],
    }
    said = describe_intruders(7, {'/stray': [f'publishes {command}']})
    assert said.startswith(
        f'ROS domain 7 already holds nodes this launcher did not start that would act on the '
        f'run: /stray (publishes {command}).'
    )
    assert 'give another --domain-id' in said


def test_a_domain_the_launcher_chose_that_is_taken_is_swapped_and_a_given_one_refused(
    monkeypatch, tmp_path
):
    """Domain 13 holds a leftover (the run there raises DomainTaken, as the supervisor's look
    does): a domain the launcher chose is swapped for another, and the bag the refused start
    began is removed; a domain the caller gave (--domain-id or ROS_DOMAIN_ID) is refused."""
    from fjedr_ros.launch import experiment

    tried = []

    def run_in(options, plans, domain, progress):
        tried.append(domain)
        if domain == 13:
            plans[0].bag.mkdir(parents=True)  # as the recorder does when it starts
            raise experiment.DomainTaken(f'ROS domain {domain} already holds /plant_simulator')
        return domain

    monkeypatch.setattr(experiment, '_run_in_domain', run_in)
    monkeypatch.delenv('ROS_DOMAIN_ID', raising=False)
    monkeypatch.setattr(experiment.random, 'randint', lambda a, b: 13)
    options = ExperimentOptions(controllers=('fat',), scenarios=('nominal',), duration=1.0)
    assert experiment.run_experiments(options, tmp_path / 'chosen') != 13
    assert tried[0] == 13 and len(tried) == 2
    assert not (tmp_path / 'chosen' / 'bags' / 'nominal_fat').exists()
    given = ExperimentOptions(
        controllers=('fat',), scenarios=('nominal',), duration=1.0, domain_id=13
    )
    with pytest.raises(experiment.DomainTaken, match='ROS domain 13 already holds'):
        experiment.run_experiments(given, tmp_path / 'given')
    monkeypatch.setenv('ROS_DOMAIN_ID', '13')  # the caller's, as given
    with pytest.raises(experiment.DomainTaken, match='ROS domain 13 already holds'):
        experiment.run_experiments(options, tmp_path / 'environment')


def test_a_run_whose_recorder_left_its_bag_unclosed_is_an_error_naming_the_process(tmp_path):
    """Its indexes may be right, but a bag without metadata.yaml is no readable result (CI run 38:
    the container's recorder died draining, the launcher said 0): the launcher says which process
    ended how, and where the messages are."""
    from fjedr_ros.launch.experiment import check_bag_closed

    options = ExperimentOptions(controllers=('fat',), scenarios=('nominal',), duration=1.0)
    (run,) = plan_experiment(options, tmp_path, [SINGLE_LINK])
    run.bag.mkdir(parents=True)
    (run.bag / 'fjedr_journal.bin').write_bytes(b'')
    log = tmp_path / 'container.log'
    log.write_text('rclpy._rclpy_pybind11.InvalidHandle: cannot use Destroyable\n')
    died = subprocess.Popen([sys.executable, '-c', 'raise SystemExit(1)'])
    died.wait()
    run.processes = [processes.NodeProcess('container', died, log)]
    with pytest.raises(processes.LaunchError) as raised:
        check_bag_closed(run)
    text = str(raised.value)
    assert f'the recorder did not close its bag {run.bag}' in text
    assert f'fjedr-bag-recover {run.bag}' in text and 'fjedr_journal.bin' in text
    assert 'node container exited with status 1' in text and 'InvalidHandle' in text
    (run.bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}\n')
    check_bag_closed(run)  # closed: nothing to say
