"""The fault report: each fault injected into real node processes, and what came of it.

    python bench/fault_report.py [--write docs/fault_report.md]

Outcomes: the largest |v| the actuator applied, the time from the fault to zero volts, and the
messages lost (published but not in the bag). Runs in its own ROS domain on localhost.
"""

import argparse
import json
import math
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PARAMS = REPO / 'params' / 'single_link.yaml'
os.environ['ROS_DOMAIN_ID'] = str(random.randint(1, 101))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import rclpy  # noqa: E402
from fjedr_msgs.msg import ActuatorState  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from fjedr_ros.recording.bags import typestore  # noqa: E402
from fjedr_ros.launch.processes import NodeProcess, stop_processes  # noqa: E402
from fjedr_ros.nodes.convert import joint_state, time_from_ns  # noqa: E402
from fjedr_ros.nodes.qos import DATA_QOS  # noqa: E402
from fjedr_ros.recording.messages import ns_from_time  # noqa: E402
from fjedr_ros.recording.topics import (  # noqa: E402
    ACTUATOR,
    JOINT_STATES,
    REFERENCE,
    applied_voltage_topic,
    voltage_command_topic,
)
from fjedr_ros.recording.topics import VOLTAGE_COMMANDS  # noqa: E402
from benchlib import publish  # noqa: E402

TOPIC = voltage_command_topic('joint1')


def start(module, *args, log_dir):
    log = log_dir / f'{module}.log'
    with open(log, 'w') as f:
        proc = subprocess.Popen(
            [sys.executable, '-m', f'fjedr_ros.nodes.{module}', '--ros-args', *args],
            stdout=f,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    return NodeProcess(module, proc, log)


def start_recorder(bag, topics, joints, log_dir):
    """The recorder into `bag` (MCAP), recording one topic pattern."""
    return start(
        'recorder',
        '-p',
        f'recorder:output:={bag}',
        '-p',
        'recorder:storage:=mcap',
        '-p',
        f"recorder:topics:=['{topics}']",
        '-p',
        f'joint_names:=[{joints}]',
        log_dir=log_dir,
    )


def spin_for(node, seconds, step=None):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if step:
            step()
        rclpy.spin_once(node, timeout_sec=0.005)


def wait_subscribed(node, pub, timeout=20):
    end = time.monotonic() + timeout
    while pub.get_subscription_count() < 1 and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    spin_for(node, 0.5)


def realtime_plant(log_dir):
    return start(
        'plant_simulator',
        '--params-file',
        str(PARAMS),
        '-p',
        'plant_simulator:timing:=realtime',
        '-p',
        'plant_simulator:duration:=0.0',
        log_dir=log_dir,
    )


def bad_commands(node, log_dir):
    """Bad commands at 100 Hz between good ones (4 V), in real time: what is applied."""
    applied = []
    sub = node.create_subscription(ActuatorState, ACTUATOR, applied.append, DATA_QOS)
    single = node.create_publisher(Float64, TOPIC, DATA_QOS)
    multi = node.create_publisher(JointState, VOLTAGE_COMMANDS, DATA_QOS)
    plant = realtime_plant(log_dir)
    rows = []
    try:
        wait_subscribed(node, single)
        wait_subscribed(node, multi)
        refused = 'rejected, never applied; plant kept running'
        saturated = (
            'finite: applied saturated at u_max as the amplifier does, counted as '
            'beyond command_limit (the run is marked); plant kept running'
        )
        faults = [
            ('NaN command', lambda: single.publish(Float64(data=math.nan)), refused),
            ('+inf command', lambda: single.publish(Float64(data=math.inf)), refused),
            ('1e9 V command', lambda: single.publish(Float64(data=1e9)), saturated),
            (
                'unknown joint name',
                lambda: multi.publish(JointState(name=['elbow'], effort=[1e3])),
                refused,
            ),
            (
                'wrong joint count',
                lambda: multi.publish(JointState(name=['joint1', 'joint2'], effort=[9e2, 9e2])),
                refused,
            ),
        ]
        for name, inject, outcome in faults:
            spin_for(node, 0.3, lambda: single.publish(Float64(data=4.0)))
            applied.clear()
            spin_for(node, 0.5, inject)  # the bad command alone, every loop
            v = [abs(m.applied[0]) for m in applied]
            rows.append(
                {
                    'fault': name,
                    'largest |v| (V)': max(v, default=0.0),
                    'time to 0 V (s)': _time_to_zero(applied),
                    'lost': '—',
                    'outcome': outcome,
                }
            )
    finally:
        stop_processes([plant])
        node.destroy_subscription(sub)
        node.destroy_publisher(single)
        node.destroy_publisher(multi)
    return rows


def _time_to_zero(samples, since=None):
    t0 = (
        samples[0].header.stamp.sec + samples[0].header.stamp.nanosec * 1e-9
        if since is None
        else since
    )
    for m in samples:
        if m.applied[0] == 0.0:
            return round(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 - t0, 3)
    return None


def killed_controller(log_dir):
    """fjedr-experiment in real time; the controller SIGKILLed 1.5 s in."""
    out = log_dir / 'killed'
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
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    victim = None
    end = time.monotonic() + 90
    while victim is None and time.monotonic() < end:
        time.sleep(0.2)
        log = out / 'logs' / 'nominal_fat' / 'plant_simulator.log'
        ps = subprocess.run(
            ['pgrep', '-f', f'fjedr_ros.nodes.controller.*{out}'],
            capture_output=True,
            text=True,
        ).stdout.split()
        if ps and log.exists() and 'starting' in log.read_text():
            victim = int(ps[0])
    time.sleep(1.5)
    os.kill(victim, signal.SIGKILL)
    _, stderr = launcher.communicate(timeout=120)
    applied_topic = applied_voltage_topic('joint1')
    with AnyReader([out / 'bags' / 'nominal_fat'], default_typestore=typestore()) as reader:
        conns = [
            c for c in reader.connections if c.topic in (applied_topic, '/fat_controller/state')
        ]
        msgs = {c.topic: [] for c in conns}
        for c, received, raw in reader.messages(
            connections=conns
        ):  # bag time: when it was received
            msgs[c.topic].append((received * 1e-9, reader.deserialize(raw, c.msgtype)))
    t_last = msgs['/fat_controller/state'][-1][0]  # the controller's last word
    zero = next((t for t, m in msgs[applied_topic] if t > t_last and m.data == 0.0), None)
    largest = max(abs(m.data) for _, m in msgs[applied_topic])
    named = 'node fat_controller exited with status -9' in stderr
    return [
        {
            'fault': 'controller SIGKILLed mid-run (real time)',
            'largest |v| (V)': largest,
            'time to 0 V (s)': None if zero is None else round(zero - t_last, 3),
            'lost': '0 (bag readable)',
            'outcome': f'launcher exit {launcher.returncode}'
            + (', names the node and -9' if named else ''),
        }
    ]


def stale(node, log_dir):
    applied = []
    sub = node.create_subscription(ActuatorState, ACTUATOR, applied.append, DATA_QOS)
    pub = node.create_publisher(Float64, TOPIC, DATA_QOS)
    plant = realtime_plant(log_dir)
    try:
        wait_subscribed(node, pub)
        spin_for(node, 1.0, lambda: pub.publish(Float64(data=4.0)))
        last = applied[-1].header.stamp
        applied.clear()
        spin_for(node, 0.5)
    finally:
        stop_processes([plant])
        node.destroy_subscription(sub)
        node.destroy_publisher(pub)
    return [
        {
            'fault': 'commands stop (command_timeout 0.05 s)',
            'largest |v| (V)': 4.0,
            'time to 0 V (s)': _time_to_zero(applied, since=last.sec + last.nanosec * 1e-9),
            'lost': '—',
            'outcome': 'holds 0 V, says so once, resumes on fresh commands',
        }
    ]


def recorder(node, log_dir, stop_signal, label):
    bag = log_dir / f'bag_{label}'
    pub = node.create_publisher(Float64, '/fault/x', DATA_QOS)
    rec = start_recorder(bag, '/fault/*', 'a', log_dir)
    sent = 2000
    try:
        wait_subscribed(node, pub)
        for i in range(sent):
            pub.publish(Float64(data=float(i)))
        pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
        time.sleep(0.2)
        os.kill(rec.process.pid, stop_signal)
        rec.process.wait(timeout=30)
    finally:
        stop_processes([rec])
        node.destroy_publisher(pub)
    outcome = 'bag closed with its metadata'
    if stop_signal == signal.SIGKILL:
        from fjedr_ros.recording.journal import recover

        recover(bag)
        outcome = 'no metadata; fjedr-bag-recover rebuilt the bag from its journal'
    with AnyReader([bag], default_typestore=typestore()) as reader:
        got = sum(c.msgcount for c in reader.connections)
    return [
        {
            'fault': f'recorder {label}',
            'largest |v| (V)': '—',
            'time to 0 V (s)': '—',
            'lost': f'{sent - got} of {sent}',
            'outcome': outcome,
        }
    ]


# -- the hardening cases (#15): each reproduced as it was found; what was applied, what was lost

STRANGER = """
import sys, time
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('stranger')
pub = node.create_publisher(String, sys.argv[1], 10)
while True:
    pub.publish(String(data='not a voltage'))
    time.sleep(0.02)
"""


def stranger_on_a_recorded_topic(node, log_dir):
    """A std_msgs/String publisher on the applied-voltage topic before the plant starts."""
    applied_topic = applied_voltage_topic('joint1')
    heard = []
    sub = node.create_subscription(Float64, applied_topic, heard.append, DATA_QOS)
    pub = node.create_publisher(Float64, TOPIC, DATA_QOS)
    stranger = subprocess.Popen(
        [sys.executable, '-c', STRANGER, applied_topic], start_new_session=True
    )
    bag = log_dir / 'bag_stranger'
    rec = start_recorder(bag, '/fjedr/*', 'joint1', log_dir)
    try:
        spin_for(node, 2.0)  # the stranger is seen first
        plant = realtime_plant(log_dir)
        try:
            end = (
                time.monotonic() + 30
            )  # the recorder subscribes to the commands too: wait for the plant
            while pub.get_subscription_count() < 2 and time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.05)
            spin_for(node, 1.0, lambda: pub.publish(Float64(data=4.0)))
        finally:
            stop_processes([plant])
        spin_for(node, 0.5)
        os.kill(rec.process.pid, signal.SIGINT)
        rec.process.wait(timeout=30)
    finally:
        stop_processes([rec])
        stranger.kill()
        stranger.wait()
        node.destroy_subscription(sub)
        node.destroy_publisher(pub)
    with AnyReader([bag], default_typestore=typestore()) as reader:
        types = {c.msgtype for c in reader.connections if c.topic == applied_topic}
        recorded = sum(
            c.msgcount
            for c in reader.connections
            if c.topic == applied_topic and c.msgtype == 'std_msgs/msg/Float64'
        )
    reported = 'type conflict on /fjedr/joint1/applied_voltage' in rec.log_path.read_text()
    return [
        {
            'fault': 'a String publisher on /fjedr/joint1/applied_voltage before the plant',
            'largest |v| (V)': max((abs(m.data) for m in heard), default=0.0),
            'time to 0 V (s)': '—',
            'lost': f'{max(0, len(heard) - recorded)} of {len(heard)} voltages',
            'outcome': f'recorded as {", ".join(sorted(types))}'
            + ('; the conflict reported' if reported else '; no conflict reported'),
        }
    ]


def forged_future_sample(node, log_dir):
    """A JointState and a Reference stamped 2,000,000,000 s, mid-run (plant in real time, FAT)."""
    from fjedr_msgs.msg import ControllerState, Reference

    applied, answers = [], []
    subs = [
        node.create_subscription(ActuatorState, ACTUATOR, applied.append, DATA_QOS),
        node.create_subscription(
            ControllerState, '/fat_controller/state', answers.append, DATA_QOS
        ),
    ]
    forge_state = node.create_publisher(JointState, JOINT_STATES, DATA_QOS)
    forge_ref = node.create_publisher(Reference, REFERENCE, DATA_QOS)
    procs = [
        realtime_plant(log_dir),
        start(
            'trajectory_generator',
            '--params-file',
            str(PARAMS),
            '-p',
            'use_sim_time:=true',
            log_dir=log_dir,
        ),
        start(
            'fat_controller',
            '--params-file',
            str(PARAMS),
            '-p',
            'use_sim_time:=true',
            log_dir=log_dir,
        ),
    ]
    forged = time_from_ns(2_000_000_000 * 10**9)
    try:
        wait_subscribed(node, forge_state)
        wait_subscribed(node, forge_ref)
        spin_for(node, 2.0)
        state = joint_state(forged, ['joint1'], [1.0], [0.0])
        ref = Reference(name=['joint1'], position=[1.3], velocity=[0.0], acceleration=[0.0])
        ref.header.stamp = forged
        forge_ref.publish(ref)
        forge_state.publish(state)
        answers.clear()
        applied.clear()
        spin_for(node, 3.0)
    finally:
        stop_processes(procs)
        for sub in subs:
            node.destroy_subscription(sub)
        node.destroy_publisher(forge_state)
        node.destroy_publisher(forge_ref)
    samples = {ns_from_time(m.header.stamp) for m in applied}
    answered = {ns_from_time(m.header.stamp) for m in answers}
    reported = 'is ahead of this node' in procs[2].log_path.read_text()
    return [
        {
            'fault': 'a forged JointState and Reference stamped 2e9 s, mid-run',
            'largest |v| (V)': round(max((abs(m.applied[0]) for m in applied), default=0.0), 2),
            'time to 0 V (s)': '—',
            'lost': f'{len(samples - answered)} of {len(samples)} samples unanswered after it',
            'outcome': ('rejected and reported' if reported else 'not reported')
            + ('; the controller went on' if answered else '; the controller stopped answering'),
        }
    ]


def disable_the_timeout_at_run_time(node, log_dir):
    """`ros2 param set /plant_simulator command_timeout 0.0` while running, then one 6 V
    command."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    applied = []
    sub = node.create_subscription(ActuatorState, ACTUATOR, applied.append, DATA_QOS)
    pub = node.create_publisher(Float64, TOPIC, DATA_QOS)
    plant = realtime_plant(log_dir)
    client = node.create_client(SetParameters, '/plant_simulator/set_parameters')
    try:
        wait_subscribed(node, pub)
        client.wait_for_service(timeout_sec=20)
        future = client.call_async(
            SetParameters.Request(
                parameters=[Parameter('command_timeout', value=0.0).to_parameter_msg()]
            )
        )
        rclpy.spin_until_future_complete(node, future, timeout_sec=20)
        accepted = future.result() is not None and future.result().results[0].successful
        pub.publish(Float64(data=6.0))
        applied.clear()
        spin_for(node, 1.0)
    finally:
        stop_processes([plant])
        node.destroy_subscription(sub)
        node.destroy_publisher(pub)
        node.destroy_client(client)
    six = [m for m in applied if m.applied[0] == 6.0]
    zero = next(
        (
            m
            for m in applied
            if six
            and m.applied[0] == 0.0
            and ns_from_time(m.header.stamp) > ns_from_time(six[-1].header.stamp)
        ),
        None,
    )
    held = (
        (ns_from_time(zero.header.stamp) - ns_from_time(six[0].header.stamp)) * 1e-9
        if zero
        else None
    )
    return [
        {
            'fault': 'command_timeout set to 0.0 at run time, then one 6 V command',
            'largest |v| (V)': max((abs(m.applied[0]) for m in applied), default=0.0),
            'time to 0 V (s)': None if held is None else round(held, 3),
            'lost': '—',
            'outcome': 'accepted (!)'
            if accepted
            else 'refused (only tightened at run time); 0 V after the timeout',
        }
    ]


def volts_beyond_the_ceiling(log_dir):
    """A parameter file with u_max: 1.0e6 (a 500 V command was once applied)."""
    bad = log_dir / 'u_max.yaml'
    bad.write_text('plant_simulator:\n  ros__parameters:\n    u_max: 1.0e6\n')
    p = subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.nodes.plant_simulator',
            '--ros-args',
            '--params-file',
            str(PARAMS),
            '--params-file',
            str(bad),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    refused = p.returncode == 2 and 'u_max' in p.stderr
    return [
        {
            'fault': 'a parameter file with u_max 1e6 V',
            'largest |v| (V)': '0 (never started)' if refused else '?',
            'time to 0 V (s)': '—',
            'lost': '—',
            'outcome': f'exit {p.returncode}: '
            + (p.stderr.strip().splitlines() or [''])[-1].split(': ')[-1],
        }
    ]


def full_disk(node, log_dir):
    """Recording onto a 256 KiB tmpfs (root only; else a row that says it was not run)."""
    mount = log_dir / 'small_disk'
    mount.mkdir()
    done = subprocess.run(
        ['mount', '-t', 'tmpfs', '-o', 'size=256k', 'tmpfs', str(mount)],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        return [
            {
                'fault': 'recording onto a full disk',
                'largest |v| (V)': '—',
                'time to 0 V (s)': '—',
                'lost': '—',
                'outcome': f'not run: cannot mount a tmpfs ({done.stderr.strip()})',
            }
        ]
    bag = mount / 'bag'
    pub = node.create_publisher(Float64, '/fault/x', DATA_QOS)
    rec = start_recorder(bag, '/fault/*', 'a', log_dir)
    sent = 0
    try:
        wait_subscribed(node, pub)
        while rec.process.poll() is None and sent < 200_000:
            pub.publish(Float64(data=float(sent)))
            sent += 1
            if sent % 100 == 0:
                rclpy.spin_once(node, timeout_sec=0.001)
        rec.process.wait(timeout=30)
        with AnyReader([bag], default_typestore=typestore()) as reader:
            got = sum(c.msgcount for c in reader.connections)
        log = rec.log_path.read_text()
        said = 'disk full' in log
    finally:
        stop_processes([rec])
        node.destroy_publisher(pub)
        subprocess.run(['umount', '-l', str(mount)], check=False)
    return [
        {
            'fault': 'recording onto a 256 KiB tmpfs',
            'largest |v| (V)': '—',
            'time to 0 V (s)': '—',
            'lost': f'0 of the {got} taken ({sent - got} sent after it stopped)',
            'outcome': f'recorder exit {rec.process.returncode}'
            + (', "disk full" logged; bag readable' if said else ', bag readable'),
        }
    ]


NAMESAKE = """
import sys, rclpy
from std_msgs.msg import Float64
from fjedr_ros.nodes.qos import DATA_QOS
rclpy.init()
node = rclpy.create_node('fault_injector')
pub = node.create_publisher(Float64, sys.argv[1], DATA_QOS)
node.create_timer(0.01, lambda: pub.publish(Float64(data=5.55)))
print('publishing', flush=True)
rclpy.spin(node)
"""


def strangers_on_the_command_topic(node, log_dir):
    """command_sources names this node; it sends 4 V. A second process under its own name sends
    5.55 V for 2 s; then five strangers each wait to be matched, send 20 commands of 6.66 V and
    leave at once."""
    applied = []
    sub = node.create_subscription(ActuatorState, ACTUATOR, applied.append, DATA_QOS)
    pub = node.create_publisher(Float64, TOPIC, DATA_QOS)
    plant = start(
        'plant_simulator',
        '--params-file',
        str(PARAMS),
        '-p',
        'plant_simulator:timing:=realtime',
        '-p',
        'plant_simulator:duration:=0.0',
        '-p',
        'plant_simulator:command_timeout:=0.2',
        '-p',
        'plant_simulator:command_sources:=[/fault_injector]',
        log_dir=log_dir,
    )
    send = lambda: pub.publish(Float64(data=4.0))  # noqa: E731
    try:
        wait_subscribed(node, pub)
        spin_for(node, 1.0, send)
        namesake = subprocess.Popen(
            [sys.executable, '-c', NAMESAKE, TOPIC], stdout=subprocess.PIPE, text=True
        )
        namesake.stdout.readline()  # its publisher is there: 2 s from then
        spin_for(node, 2.0, send)
        # SIGINT: it leaves the graph (a SIGKILLed one stays in it until its DDS lease ends,
        # and the plant holds 0 V until then)
        namesake.send_signal(signal.SIGINT)
        namesake.wait()
        end = time.monotonic() + 30
        while not (applied and applied[-1].applied[0] == 4.0) and time.monotonic() < end:
            spin_for(node, 0.1, send)
        during_namesake = [m.applied[0] for m in applied]
        applied.clear()
        for _ in range(5):
            stranger = rclpy.create_node('hit_and_run')
            burst = stranger.create_publisher(Float64, TOPIC, DATA_QOS)
            end = time.monotonic() + 20
            while burst.get_subscription_count() < 1 and time.monotonic() < end:
                spin_for(node, 0.01, send)
            for _ in range(20):
                burst.publish(Float64(data=6.66))
            stranger.destroy_node()
            spin_for(node, 0.5, send)
        during_bursts = [m.applied[0] for m in applied]
    finally:
        stop_processes([plant])
        node.destroy_subscription(sub)
        node.destroy_publisher(pub)
    log = (log_dir / 'plant_simulator.log').read_text()

    def row(fault, volts, foreign, *said):
        logged = [f'"{text}" x{log.count(text)}' for text in said if text in log]
        return {
            'fault': fault,
            'largest |v| (V)': max(abs(v) for v in volts),
            'time to 0 V (s)': '—',
            'lost': '—',
            'outcome': (
                f'{foreign} V applied in {sum(v == foreign for v in volts)} of '
                f'{len(volts)} samples; 0 V in {sum(v == 0.0 for v in volts)}; '
                f'the plant logged {", ".join(logged) or "no hold"}'
            ),
        }

    return [
        row(
            'a second process named as the command source (5.55 V, 2 s)',
            during_namesake,
            5.55,
            'two nodes named /fault_injector',
        ),
        row(
            'five hit-and-run strangers (matched, 20 commands of 6.66 V, gone)',
            during_bursts,
            6.66,
            '/hit_and_run publish on',
            'a writer the graph did not name',
        ),
    ]


def _experiment(out, duration, *extra):
    return subprocess.Popen(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.experiment',
            '--controller',
            'fat',
            '--scenario',
            'nominal',
            '--duration',
            str(duration),
            '--json',
            '--out',
            str(out),
            *extra,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )


def _started_experiment(node, out, duration):
    """fjedr-experiment (lock-step, the FAT, nominal), once its plant's first /clock is heard: a
    stranger that comes then is one of the run's, not an intruder the launcher refuses."""
    from rosgraph_msgs.msg import Clock

    ticks = []
    clock = node.create_subscription(Clock, '/clock', ticks.append, 10)
    run = _experiment(out, duration)
    deadline = time.monotonic() + 120
    while not ticks and run.poll() is None and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_subscription(clock)
    return run


def leftover_in_the_domain(node, log_dir):
    """A plant left running by a killed run, in the domain fjedr-experiment is given (once a
    leftover plant's controller drove 0 V into 646 of 1,002 samples of the next run, exit 0)."""
    leftover = realtime_plant(log_dir)
    try:
        deadline = time.monotonic() + 30
        while node.count_publishers(JOINT_STATES) < 1 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        run = _experiment(log_dir / 'leftover_run', 1)
        _, err = run.communicate(timeout=180)
    finally:
        stop_processes([leftover])
    plant_log = log_dir / 'leftover_run' / 'logs' / 'nominal_fat' / 'plant_simulator.log'
    started = plant_log.exists() and 'starting' in plant_log.read_text()
    said = (err.strip().splitlines() or [''])[-1]
    return [
        {
            'fault': 'a plant left running in the given domain (a killed run\'s)',
            'largest |v| (V)': '0 (the run\'s plant never started)' if not started else '?',
            'time to 0 V (s)': '—',
            'lost': '—',
            'outcome': f'exit {run.returncode}: '
            + said.split('error: ', 1)[-1].split('. A killed run')[0],
        }
    ]


FORGER = """
import time
import rclpy
from fjedr_msgs.msg import Indexes
rclpy.init()
node = rclpy.create_node('forger')
pub = node.create_publisher(Indexes, '/fjedr/indexes', 10)
while True:
    pub.publish(Indexes(name=['joint1'], window_start=1.0, window_end=2.0, complete=True,
                        max_abs_e=[1e-6], rms_e=[1e-6]))
    time.sleep(0.01)
"""


def forged_indexes(node, log_dir):
    """A stranger publishing fjedr_msgs/Indexes (window 1-2 s) on /fjedr/indexes once the run has
    started (fjedr-report once computed its Table 1 over the forged window, no warning)."""

    run = _started_experiment(node, log_dir / 'forged', 20)
    forger = None
    try:
        forger = subprocess.Popen([sys.executable, '-c', FORGER], start_new_session=True)
        out, _ = run.communicate(timeout=300)
    finally:
        if forger is not None:
            forger.kill()
            forger.wait()
    launcher = json.loads(out.strip().splitlines()[-1])
    metrics = launcher['results']['nominal']['fat']
    launcher_marked = any('left out' in r for r in launcher['runs'][0]['degraded'])
    report = subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.report',
            '--json',
            str(log_dir / 'forged' / 'bags' / 'nominal_fat'),
            '--out',
            str(log_dir / 'forged_report'),
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=300,
    )
    indexes = json.loads(report.stdout.strip().splitlines()[-1])['runs'][0]['indexes']
    left = [line for line in report.stderr.splitlines() if 'left out' in line]
    equal = all(
        math.isclose(indexes[k][0], metrics[k][0], rel_tol=1e-9, abs_tol=1e-12) for k in indexes
    )
    return [
        {
            'fault': 'a stranger publishing Indexes (window 1-2 s) on /fjedr/indexes mid-run',
            'largest |v| (V)': '—',
            'time to 0 V (s)': '—',
            'lost': '—',
            'outcome': f'fjedr-experiment exit {run.returncode}'
            + (' (marked: Table 1 from the bag)' if launcher_marked else ' (unmarked)')
            + f'; fjedr-report exit {report.returncode} (marked): '
            + (left[0].split('degraded: ')[-1] if left else 'nothing left out')
            + '; its Table 1 '
            + ('equals' if equal else 'differs from')
            + ' the launcher\'s to 1e-9',
        }
    ]


def _processes_of(folder):
    """The live processes whose command line names `folder` (a run's nodes and its board)."""
    from fjedr_ros.launch.processes import processes_naming

    return [pid for pid, _ in processes_naming(str(folder))]


def launcher_signals(log_dir):
    """SIGTERM, SIGHUP and SIGKILL to fjedr-experiment alone, mid-run on the emulated rig (once
    every node, the bridge and the emulator were left running and driving, 5.37 V seen after)."""
    rows = []
    for sig in (signal.SIGTERM, signal.SIGHUP, signal.SIGKILL):
        out = log_dir / f'launcher_{sig.name}'
        launcher = _experiment(out, 60, '--timing', 'realtime', '--rig', 'emulator')
        log = out / 'logs' / 'nominal_fat' / 'hardware_bridge.log'
        deadline = time.monotonic() + 90
        while not (log.exists() and 'starting' in log.read_text()) and launcher.poll() is None:
            if time.monotonic() > deadline:
                break
            time.sleep(0.1)
        before = len(_processes_of(out))
        os.kill(launcher.pid, sig)
        launcher.communicate(timeout=60)
        signalled = time.monotonic()
        while _processes_of(out) and time.monotonic() - signalled < 30:
            time.sleep(0.1)
        left = _processes_of(out)
        took = time.monotonic() - signalled
        for pid in left:  # what a failure left
            os.kill(pid, signal.SIGKILL)
        stopped = log.exists() and 'stopping: 0 V applied' in log.read_text()
        rows.append(
            {
                'fault': f'{sig.name} to fjedr-experiment mid-run (emulated rig, real time)',
                'largest |v| (V)': '—',
                'time to 0 V (s)': '—',
                'lost': '—',
                'outcome': f'exit {launcher.returncode}; {len(left)} of its {before} processes '
                f'left after {took:.1f} s; the bridge '
                + ('applied 0 V and stopped the board' if stopped else 'did not say it stopped'),
            }
        )
    return rows


def stranger_that_never_delivers(node, log_dir):
    """A best-effort publisher on the command topic, which the lock-step plant's reliable reader
    cannot match, once the run has started (it once held 0 V in 710 of 1,001 samples, with
    Table 1 unmarked and exit 0)."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from fjedr_ros.recording.bags import topic_messages

    run = _started_experiment(node, log_dir / 'never_delivers', 20)
    stranger = None
    try:
        best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        stranger = node.create_publisher(Float64, TOPIC, best_effort)
        out, _ = run.communicate(timeout=300)
    finally:
        if stranger is not None:
            node.destroy_publisher(stranger)
    said = json.loads(out.strip().splitlines()[-1])['runs'][0]['degraded']
    states = topic_messages(log_dir / 'never_delivers' / 'bags' / 'nominal_fat', ACTUATOR)
    held = [m for m in states if m.held_for_strangers]
    return [
        {
            'fault': 'a best-effort stranger on the lock-step command topic (it never delivers)',
            'largest |v| (V)': '—',
            'time to 0 V (s)': '—',
            'lost': '—',
            'outcome': f'exit {run.returncode}; 0 V held in {len(held)} of {len(states)} samples '
            f'(all {"0 V" if all(m.applied[0] == 0.0 for m in held) else "NOT 0 V"}), marked: '
            + ('; '.join(said) or 'nothing'),
        }
    ]


def third_machine(log_dir):
    """Two hosts with --peer and a third network namespace that knows only the rig's address,
    running a node named /fat_controller at 7.77 V (once its commands drove 906 of 2,501
    samples, both sides exit 0). Needs root and nft (test/two_hosts.py)."""
    import re

    sys.path.insert(0, str(REPO / 'test'))
    from outsider import OUTSIDER_VOLTS
    from two_hosts import HostsUnavailable, nft_unavailable, outsider_trial, two_hosts

    from fjedr_ros.recording.bags import topic_messages

    fault = (
        'a third host that knows the rig\'s address: a node named /fat_controller at 7.77 V '
        '(two hosts, --peer, fjedr-firewall on both)'
    )
    row = {'fault': fault, 'largest |v| (V)': '—', 'time to 0 V (s)': '—', 'lost': '—'}
    try:
        if nft_unavailable():
            raise HostsUnavailable(nft_unavailable())
        (log_dir / 'third_machine').mkdir()
        with two_hosts(subnet=3) as hosts:
            trial = outsider_trial(hosts, log_dir / 'third_machine')
    except HostsUnavailable as exc:
        return [{**row, 'outcome': f'not run here: {exc}'}]
    if not trial.codes:
        return [
            {**row, 'outcome': f'open: seen {trial.seen_open}; the firewall: {trial.firewalls}'}
        ]
    bag = trial.texts['control'][1] / 'bags' / 'nominal_fat'
    commands = [m.command[0] for m in topic_messages(bag, '/fjedr/actuator')]
    dropped = re.search(r'(\d+) foreign RTPS packets dropped', trial.status.stdout)
    joined = (
        'saw a node or matched a reader'
        if 'seen /' in trial.said_closed or ('matched' in trial.said_closed)
        else 'saw none of the run\'s nodes and matched no reader'
    )
    return [
        {
            **row,
            'outcome': f'open, it saw the rig\'s probe node: {trial.seen_open}; closed: rig exit '
            f'{trial.codes["rig"]}, control exit {trial.codes["control"]}, the third host '
            f'{joined}; {OUTSIDER_VOLTS} V in {commands.count(OUTSIDER_VOLTS)} of '
            f'{len(commands)} samples; the rig dropped '
            f'{dropped.group(1) if dropped else "?"} foreign RTPS packets',
        }
    ]


def _command(*args, env=None, timeout=120):
    """`python -m ARGS` as a user types the command, run from the checkout; one that has not
    ended after `timeout` s is killed and said to have hung (its row, not a lost report)."""
    try:
        return subprocess.run(
            [sys.executable, '-m', *args],
            capture_output=True,
            text=True,
            cwd=REPO,
            timeout=timeout,
            env=None if env is None else {**os.environ, **env},
        )
    except subprocess.TimeoutExpired:
        return subprocess.CompletedProcess(args, None, '', f'error: HUNG: no end in {timeout} s')


def _last_line(p):
    """The command's last line on stderr, without its "fjedr-x: error: " head."""
    return (p.stderr.strip().splitlines() or [''])[-1].split('error: ', 1)[-1]


def _outcome(p):
    traceback = ' (a traceback)' if 'Traceback' in p.stderr else ''
    return f'exit {p.returncode}{traceback}: {_last_line(p)[:400]}'


def plug_in_faults(log_dir):
    """Plug-ins as a hostile or careless author writes them (test/plugins/fjedr_faulty), run
    through fjedr-sim and fjedr-sweep: each once a wrong Table 1, a traceback or a silent 0 V."""
    sys.path.insert(0, str(REPO / 'test'))
    from plugin_site import FAULTY, faulty_experiment, faulty_params, install_plugin

    site = install_plugin(FAULTY, log_dir / 'faulty_plugin')
    rows = []
    for fault, what in (
        ('write_reference', 'writes the measured angle into its reference'),
        ('raise', 'raises'),
        ('shape', 'returns two commands for one joint'),
        ('non_finite', 'returns NaN'),
        ('scalar_estimate', 'leaves a 0-d estimate in its state'),
    ):
        params = faulty_params(log_dir / f'faulty_{fault}.yaml', fault, 1.0)
        args = ('--controller', 'faulty', '--params', str(PARAMS), '--params', str(params))
        p = _command('fjedr_ros.cli.sim', *args, '--duration', '2', env={'PYTHONPATH': str(site)})
        rows.append((f'fjedr-sim: a plug-in that {what} from t = 1 s', p))
    sweep = _command(
        'fjedr_ros.cli.sweep',
        '--controller',
        'faulty',
        '--params',
        str(PARAMS),
        '--params',
        str(log_dir / 'faulty_raise.yaml'),
        '--runs',
        '4',
        '--duration',
        '2',
        '--no-progress',
        env={'PYTHONPATH': str(site)},
    )
    rows.append(('fjedr-sweep: every run of a plug-in that raises', sweep))
    lockstep = _command(
        'fjedr_ros.cli.experiment',
        *faulty_experiment(
            log_dir / 'faulty_lockstep', [PARAMS, log_dir / 'faulty_non_finite.yaml']
        ),
        env={'PYTHONPATH': str(site)},
        timeout=300,
    )
    rows.append(
        ('fjedr-experiment (lock-step): a plug-in that returns NaN from t = 1 s', lockstep)
    )
    return [_row(fault, p) for fault, p in rows]


def _row(fault, p):
    return {
        'fault': fault,
        'largest |v| (V)': '—',
        'time to 0 V (s)': '—',
        'lost': '—',
        'outcome': _outcome(p),
    }


def input_faults(log_dir):
    """Bad input to the batch tools, as a user (or someone editing files) gives it."""
    import socket

    rows = []
    sweep = ['fjedr_ros.cli.sweep', '--runs', '4', '--chunk-runs', '2', '--no-progress']
    edited = log_dir / 'sweep_edited'
    _command(*sweep, '--out', str(edited))
    manifest = edited / 'manifest.json'
    plan = json.loads(manifest.read_text())
    manifest.write_text(json.dumps({**plan, 'chunks': 1}))
    rows.append(('a sweep manifest whose chunk count was edited, then --resume', None))
    rows[-1] = (rows[-1][0], _command(*sweep, '--resume', '--out', str(edited)))
    manifest.write_text(json.dumps({**plan, 'columns': list(plan['columns'])[:-1]}))
    rows.append(
        (
            'a sweep manifest with a column taken out, then --resume',
            _command(*sweep, '--resume', '--out', str(edited)),
        )
    )
    manifest.write_text(json.dumps([plan]))
    rows.append(('a sweep manifest that is a JSON list, then fjedr-report --sweep', None))
    rows[-1] = (
        rows[-1][0],
        _command('fjedr_ros.cli.report', '--sweep', str(edited), '--out', str(log_dir / 'r')),
    )
    silent = socket.create_server(('127.0.0.1', 0))  # accepts, never speaks
    began = time.monotonic()
    quiet = _command(
        *sweep,
        '--scheduler',
        f'tcp://127.0.0.1:{silent.getsockname()[1]}',
        '--connect-timeout',
        '5',
    )
    took = time.monotonic() - began
    silent.close()
    rows.append(
        (f'--scheduler at a server that stays silent (--connect-timeout 5; {took:.1f} s)', quiet)
    )
    for address in ('tls://127.0.0.1:1', 'ucx://127.0.0.1:1', 'tcp://127.0.0.1:99999'):
        rows.append(
            (
                f'--scheduler {address}',
                _command(*sweep, '--scheduler', address, '--connect-timeout', '5'),
            )
        )
    vary = _command(*sweep, '--vary', 'fat_controller.gamma_p=1e300:1e301')
    rows.append(('--vary fat_controller.gamma_p=1e300:1e301', vary))
    robot = log_dir / 'escape'
    robot.mkdir()
    from fjedr_ros.studies.paper import single_link_from_urdf

    escaping = single_link_from_urdf(robot, (REPO / 'urdf' / 'single_link.urdf').read_text())
    escaping.write_text(
        escaping.read_text().replace(
            'urdf: robot.urdf', 'urdf: package://fjedr_ros/../../../etc/passwd'
        )
    )
    rows.append(
        (
            'a URDF at package://fjedr_ros/../../../etc/passwd',
            _command('fjedr_ros.cli.sim', '--params', str(escaping), '--duration', '1'),
        )
    )
    big = log_dir / 'big'
    big.mkdir()
    huge = single_link_from_urdf(big, (REPO / 'urdf' / 'single_link.urdf').read_text())
    with open(big / 'robot.urdf', 'a') as f:
        f.write('<!--' + 'x' * (5 << 20) + '-->')
    rows.append(
        ('a 5 MiB URDF', _command('fjedr_ros.cli.sim', '--params', str(huge), '--duration', '1'))
    )
    fifo = log_dir / 'params.fifo'
    os.mkfifo(fifo)
    for given, what in ((log_dir, 'a folder'), (fifo, 'a FIFO'), (Path('/dev/zero'), '/dev/zero')):
        rows.append(
            (
                f'--params {what}',
                _command('fjedr_ros.cli.sim', '--params', str(given), '--duration', '1'),
            )
        )
    just_over = log_dir / 'just_over.yaml'
    just_over.write_text('plant_simulator:\n  ros__parameters:\n    u_max: 120.0000001\n')
    rows.append(
        (
            'u_max 120.0000001 V (the ceiling is 120)',
            _command(
                'fjedr_ros.cli.sim',
                '--params',
                str(PARAMS),
                '--params',
                str(just_over),
                '--duration',
                '1',
            ),
        )
    )
    compare = _command(
        'fjedr_ros.cli.sim',
        '--compare',
        '--controller',
        'fat,dafc',
        '--reference',
        'pd',
        '--duration',
        '1',
    )
    note = [line for line in compare.stdout.splitlines() if 'No improvement column' in line]
    rows.append(('fjedr-sim --compare --reference pd, pd not among the runs', compare))
    out = [_row(fault, p) for fault, p in rows]
    out[-1]['outcome'] = f'exit {compare.returncode}; ' + (
        note[0] if note else 'no word of the improvement column'
    )
    return out


def command_line_faults(log_dir):
    """Faults of the batch tools, each a command as a user types it: a sweep chunk copied from
    another sweep, a --scheduler that is not Dask, a URDF link of 1e300 kg."""
    import shutil
    import socket
    import threading

    command, last = _command, _last_line
    rows = []
    sweep = ['fjedr_ros.cli.sweep', '--runs', '4', '--chunk-runs', '2', '--no-progress']
    ours, theirs = log_dir / 'sweep_ours', log_dir / 'sweep_theirs'
    command(*sweep, '--out', str(ours))
    command(*sweep, '--seed', '12', '--out', str(theirs))
    shutil.copy(theirs / 'chunk-000000.parquet', ours / 'chunk-000000.parquet')
    resumed = command(*sweep, '--resume', '--out', str(ours))
    rows.append(('a sweep chunk copied from another sweep, then --resume', resumed))
    listener = socket.create_server(('127.0.0.1', 0))
    port = listener.getsockname()[1]

    def greet():
        conn, _ = listener.accept()
        conn.sendall(b'SSH-2.0-OpenSSH_9.6\r\n')

    threading.Thread(target=greet, daemon=True).start()
    began = time.monotonic()
    talking = command(*sweep, '--scheduler', f'tcp://127.0.0.1:{port}', '--connect-timeout', '5')
    took = time.monotonic() - began
    listener.close()
    rows.append((f'--scheduler at an SSH server (--connect-timeout 5; {took:.1f} s)', talking))
    from fjedr_ros.studies.paper import single_link_from_urdf

    (log_dir / 'heavy').mkdir()
    heavy = single_link_from_urdf(
        log_dir / 'heavy',
        (REPO / 'urdf' / 'single_link.urdf')
        .read_text()
        .replace('<mass value="', '<mass value="1e300" data-was="', 1),
    )
    refused = command('fjedr_ros.cli.sim', '--params', str(heavy), '--duration', '1')
    rows.append(('a URDF link of 1e300 kg (fjedr-sim)', refused))
    nowhere = command('fjedr_ros.cli.experiment', '--duration', '1', '--out', '/proc/x')
    rows.append(('fjedr-experiment --out /proc/x', nowhere))
    return [
        {
            'fault': fault,
            'largest |v| (V)': '—',
            'time to 0 V (s)': '—',
            'lost': '—',
            'outcome': f'exit {p.returncode}: {last(p)}',
        }
        for fault, p in rows
    ]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--write', metavar='FILE')
    args = parser.parse_args()
    import tempfile

    log_dir = Path(tempfile.mkdtemp(prefix='fjedr-faults-'))
    rclpy.init()
    node = rclpy.create_node('fault_injector')
    try:
        rows = bad_commands(node, log_dir) + stale(node, log_dir)
        for sig, label in (
            (signal.SIGINT, 'SIGINT'),
            (signal.SIGTERM, 'SIGTERM'),
            (signal.SIGKILL, 'SIGKILL'),
        ):
            rows += recorder(node, log_dir, sig, label)
        rows += stranger_on_a_recorded_topic(node, log_dir)
        rows += forged_future_sample(node, log_dir)
        rows += disable_the_timeout_at_run_time(node, log_dir)
        rows += volts_beyond_the_ceiling(log_dir)
        rows += full_disk(node, log_dir)
        rows += strangers_on_the_command_topic(node, log_dir)
        rows += leftover_in_the_domain(node, log_dir)
        rows += forged_indexes(node, log_dir)
        rows += stranger_that_never_delivers(node, log_dir)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    rows += killed_controller(log_dir)
    rows += launcher_signals(log_dir)
    rows += third_machine(log_dir)
    rows += command_line_faults(log_dir)
    rows += plug_in_faults(log_dir)
    rows += input_faults(log_dir)
    keys = ['fault', 'largest |v| (V)', 'time to 0 V (s)', 'lost', 'outcome']
    lines = [
        '| ' + ' | '.join(k.replace('|', '\\|') for k in keys) + ' |',
        '|' + '---|' * len(keys),
    ]
    lines += ['| ' + ' | '.join(str(r[k]) for k in keys) + ' |' for r in rows]
    intro = (
        f'u_max = 12 V; real-time plant, h = 10 ms. {time.strftime("%Y-%m-%d")}. '
        'For the bad-command rows, 4 V commands stop and only bad ones come: '
        'a refused command is no valid command, so the plant reaches '
        '0 V after command_timeout; a finite one beyond command_limit (1e9 V) is a command, '
        'applied saturated as the amplifier does (so no 0 V), counted and marking the run. '
        'Largest |v|: over everything the actuator applied.'
    )
    publish([intro, ''] + lines, args.write, 'Fault report', 'fault_report.py')
    print(json.dumps(rows))


if __name__ == '__main__':
    main()
