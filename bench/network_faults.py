"""The real-time loop across two hosts under network faults, against the same link without them.

    sudo python bench/network_faults.py [--write docs/network_faults.md] [--duration 30]

Two network namespaces joined by a veth pair (test/two_hosts.py, DDS over UDP only), the plant
simulator on one, the FAT, trajectory, metrics and recorder on the other (`fjedr-experiment
--side`), the disturbed experiment in real time. Side by side in one run: no fault, random loss of
1 % and 10 % of the packets each way (nftables `numgen random`), and the link cut for 0.5 s at
about t = 10 s. For each: the plant's command latency (its joint state out -> every command in)
median, p99 and max; its timer's late periods and the samples it applied no fresh command at
(late: the previous one held; none: 0 V), per minute; the stale-command episodes (0 V held) and
their time; the controller's unanswered late states and the longest pause between states; the
packets dropped; the indexes. Needs root (network namespaces) and nft.
"""

import argparse
import json
import platform
import re
import sys
import tempfile
import time
from pathlib import Path

from benchlib import publish  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / 'test'))
sys.path.insert(0, str(REPO))

from two_hosts import (  # noqa: E402
    TwoHosts,
    nft_unavailable,
    wait_all,
    wait_for_text,
    why_unavailable,
)

CASES = (
    ('no fault', 0.0, False),
    ('1 % loss', 1.0, False),
    ('10 % loss', 10.0, False),
    ('link cut 0.5 s', 0.0, True),
)


def run_case(folder, subnet, duration, loss, cut):
    """One two-host run; its figures."""
    folder.mkdir(parents=True, exist_ok=True)
    hosts = TwoHosts(subnet)
    hosts.create()
    try:
        if loss:
            hosts.drop_randomly(loss)
        options = [
            '--controller',
            'fat',
            '--scenario',
            'disturbance',
            '--timing',
            'realtime',
            '--duration',
            str(duration),
        ]
        procs = []
        for side in ('rig', 'control'):
            argv = hosts.experiment_command(side, folder / side, *options)
            procs.append(
                hosts.start(side, argv, {'PYTHONPATH': str(REPO)}, folder / f'{side}.txt')
            )
        plant_log = folder / 'rig' / 'logs' / 'disturbance_fat' / 'plant_simulator.log'
        if not wait_for_text(plant_log, 'starting', 120):
            raise RuntimeError((folder / 'rig.txt').read_text()[-2000:])
        if cut:
            time.sleep(10.0)
            hosts.set_link(False)
            time.sleep(0.5)
            hosts.set_link(True)
        codes = wait_all(procs, duration + 200)
        if codes != [0, 0]:
            raise RuntimeError(
                f'exit statuses {codes}: ' + (folder / 'control.txt').read_text()[-2000:]
            )
        dropped = hosts.dropped() if loss else {'rig': 0, 'control': 0}
    finally:
        hosts.remove()
    log = plant_log.read_text()
    finished = re.search(r'\((\d+) samples, (\d+) late, (\d+) without a command', log)
    timing = re.search(
        r'latency median (\d+) us, p99 (\d+) us, max (\d+) us.*missed periods (\d+)', log
    )
    control = json.loads(
        [
            line
            for line in (folder / 'control.txt').read_text().splitlines()
            if line.startswith('{')
        ][-1]
    )
    ctrl_log = (folder / 'control' / 'logs' / 'disturbance_fat' / 'fat_controller.log').read_text()
    pauses = [float(g) for g in re.findall(r'no joint state for ([\d.]+) s', ctrl_log)]
    indexes = control['results']['disturbance']['fat']
    run = control['runs'][0]
    minutes = duration / 60.0
    from fjedr_ros.recording.bags import topic_messages

    actuator = topic_messages(folder / 'control' / 'bags' / 'disturbance_fat', '/fjedr/actuator')
    recorded = len({(m.header.stamp.sec, m.header.stamp.nanosec) for m in actuator})
    # the controller's own count, from its /diagnostics (recorded; its log says it once a second)
    said = topic_messages(folder / 'control' / 'bags' / 'disturbance_fat', '/diagnostics')
    late_states = [
        int(v.value)
        for m in said
        for st in m.status
        if st.name.startswith('fat_controller')
        for v in st.values
        if v.key == 'late samples not answered'
    ]
    return {
        'latency': [int(timing.group(i)) / 1000 for i in (1, 2, 3)],
        'late_periods_per_min': int(timing.group(4)) / minutes,
        'late_per_min': int(finished.group(2)) / minutes,
        'without_per_min': int(finished.group(3)) / minutes,
        'episodes': run['stale_command_episodes'],
        'stale_s': run['stale_command_seconds'],
        'late_states': max(late_states, default=0),
        'longest_pause': max(pauses) if pauses else 0.0,
        'dropped': dropped,
        'recorded': recorded,
        'samples': int(finished.group(1)),
        'max_abs_e': indexes['max_abs_e'][0],
        'rms_e': indexes['rms_e'][0],
    }


# a talker at 100 Hz on the rig side and a listener on the control side, reliable or best effort
_PAUSE_PROBE = r"""
import sys, time, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
from std_msgs.msg import Float64
rel = ReliabilityPolicy.RELIABLE if sys.argv[2] == 'reliable' else ReliabilityPolicy.BEST_EFFORT
qos = QoSProfile(depth=10000, reliability=rel, history=HistoryPolicy.KEEP_LAST)
rclpy.init()
node = rclpy.create_node(sys.argv[1])
if sys.argv[1] == 'talker':
    pub = node.create_publisher(Float64, '/probe', qos)
    end = time.monotonic() + 12
    while time.monotonic() < end:
        pub.publish(Float64(data=time.monotonic()))
        time.sleep(0.01)
else:
    last, longest = [None], [0.0]
    def heard(msg):
        now = time.monotonic()
        if last[0] is not None:
            longest[0] = max(longest[0], now - last[0])
        last[0] = now
    node.create_subscription(Float64, '/probe', heard, qos)
    end = time.monotonic() + 14
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
    print(f'longest pause {longest[0]:.3f}')
"""


def reader_pause(folder, subnet, reliability):
    """The longest pause a reader at 100 Hz sees across a 0.5 s link cut."""
    folder.mkdir(parents=True, exist_ok=True)
    probe = folder / 'probe.py'
    probe.write_text(_PAUSE_PROBE)
    hosts = TwoHosts(subnet)
    hosts.create()
    try:
        procs = []
        for side, role in (('rig', 'talker'), ('control', 'listener')):
            env = {
                'ROS_DOMAIN_ID': '7',
                'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
                'ROS_STATIC_PEERS': hosts.address[hosts.other(side)],
            }
            procs.append(
                hosts.start(
                    side,
                    [sys.executable, str(probe), role, reliability],
                    env,
                    folder / f'{role}.txt',
                )
            )
        time.sleep(5.0)
        hosts.set_link(False)
        time.sleep(0.5)
        hosts.set_link(True)
        wait_all(procs, 60)
    finally:
        hosts.remove()
    found = re.search(r'longest pause ([\d.]+)', (folder / 'listener.txt').read_text())
    return float(found.group(1))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--write', metavar='FILE')
    parser.add_argument('--duration', type=float, default=30.0)
    args = parser.parse_args()
    problem = why_unavailable() or nft_unavailable()
    if problem:
        sys.exit(f'network_faults: cannot run here: {problem}')
    base = Path(tempfile.mkdtemp(prefix='fjedr-netfaults-'))
    results = []
    for k, (name, loss, cut) in enumerate(CASES):
        results.append((name, run_case(base / f'case{k}', 10 + k, args.duration, loss, cut)))
        print(f'{name}: done', file=sys.stderr)
    pauses = {
        r: reader_pause(base / f'pause_{r}', 20 + k, r)
        for k, r in enumerate(('reliable', 'best_effort'))
    }
    lines = [
        f'{platform.machine()}, Python {platform.python_version()}, {time.strftime("%Y-%m-%d")}, '
        f'2 cores; the FAT under the 60 V step, real time, {args.duration:g} s per case, one run '
        'each, the plant and the controller on two network namespaces joined by a veth pair '
        '(UDP only)',
        '',
        '| | ' + ' | '.join(name for name, _ in results) + ' |',
        '|---|' + '---:|' * len(results),
    ]

    def row(label, fmt):
        lines.append(f'| {label} | ' + ' | '.join(fmt(r) for _, r in results) + ' |')

    row(
        'command latency median / p99 / max (ms)',
        lambda r: ' / '.join(f'{x:.1f}' for x in r['latency']),
    )
    row('plant timer: late periods per minute', lambda r: f'{r["late_periods_per_min"]:.1f}')
    row('samples with the previous command held, per minute', lambda r: f'{r["late_per_min"]:.1f}')
    row('samples with no command (0 V), per minute', lambda r: f'{r["without_per_min"]:.1f}')
    row(
        'stale-command episodes (0 V held) / their time (s)',
        lambda r: f'{r["episodes"]} / {r["stale_s"]:.2f}',
    )
    row('controller: late states not answered', lambda r: str(r['late_states']))
    row(
        'controller: longest pause between states (s, over 50 ms)',
        lambda r: f'{r["longest_pause"]:.3f}' if r['longest_pause'] else '-',
    )
    row(
        'packets dropped (into the rig / into the control side)',
        lambda r: f'{r["dropped"]["rig"]} / {r["dropped"]["control"]}',
    )
    row(
        'actuator samples in the bag / the plant\'s', lambda r: f'{r["recorded"]} / {r["samples"]}'
    )
    row('max \\|e\\| (rad)', lambda r: f'{r["max_abs_e"]:.4f}')
    row('RMS e (rad)', lambda r: f'{r["rms_e"]:.4f}')
    lines += [
        '',
        'Latency is measured by the plant on its own clock, from publishing a joint state to',
        "having every joint's command; the timer's late periods are periods that came more than",
        'half a period late (the machine, not the network). A command that has not come by the',
        'next period leaves the previous one applied (held); none for command_timeout (50 ms)',
        'brings 0 V and counts an episode, which marks the run in Table 1. The loop reads best',
        'effort in real time (docs/two_machines.md): a lost joint state or command is not waited',
        'for; the recorder and the metrics node read reliable (the bag row: every sample',
        'recorded).',
    ]
    lines += [
        '',
        'Why the loop reads best effort in real time: a talker at 100 Hz on one host, a listener',
        'on the other, the link cut for 0.5 s; the longest pause the listener saw:',
        '',
        '| reader | longest pause (s) |',
        '|---|---:|',
        f'| reliable (waits for the lost messages to be sent again) | {pauses["reliable"]:.3f} |',
        f'| best effort | {pauses["best_effort"]:.3f} |',
    ]
    publish(
        lines,
        args.write,
        'The real-time loop across two hosts under network faults',
        'network_faults.py',
    )


if __name__ == '__main__':
    main()
