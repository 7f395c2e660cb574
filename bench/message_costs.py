"""What a sample's messages cost in Python, apart from carrying them: building each as the nodes
build it, serialising it (what rclpy does inside publish) and deserialising it (what a typed
subscription does on each take).

    python bench/message_costs.py [--write docs/message_costs.md]

Side by side in one run, for the single link and the UR5e's six joints: each message type a
lock-step sample sends (the plant's joint states and actuator state, its /clock and applied
voltage, the trajectory's reference, the controller's command), and a JointState built from
array.array rather than lists, as a cheaper way to build it. CPU time per call (process time,
the best of 5 rounds). Issue 34 item 2 asks where a lock-step sample's time goes between
processes: docs/lockstep_graph.md has each node's CPU per sample; this page says how much of it
the messages' Python side can be.
"""

import argparse
import array
import platform
import time

import numpy as np
from builtin_interfaces.msg import Time
from fjedr_msgs.msg import ActuatorState, Reference
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from benchlib import publish  # noqa: E402
from fjedr_ros.nodes.convert import actuator_state, joint_state, reference

CALLS = 5000
ROUNDS = 5


def cpu_us(make):
    """The best of ROUNDS rounds of CALLS calls: CPU microseconds per call."""
    best = float('inf')
    for _ in range(ROUNDS):
        started = time.process_time()
        for _ in range(CALLS):
            make()
        best = min(best, time.process_time() - started)
    return best / CALLS * 1e6


def joint_state_from_arrays(stamp, names, q, qd, ia):
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(names)
    msg.position = array.array('d', q.tolist())
    msg.velocity = array.array('d', qd.tolist())
    msg.effort = array.array('d', ia.tolist())
    return msg


def builders(n):
    """(label, type, build) for each message of a sample with n joints."""
    stamp = Time(sec=12, nanosec=340_000_000)
    names = [f'joint{i + 1}' for i in range(n)]
    q = np.linspace(0.1, 1.0, n)
    return [
        ('JointState (joint or motor states)', JointState,
         lambda: joint_state(stamp, names, q, q, q)),
        ('JointState from array.array', JointState,
         lambda: joint_state_from_arrays(stamp, names, q, q, q)),
        ('ActuatorState', ActuatorState,
         lambda: actuator_state(stamp, names, q, q, q, 12.0)),
        ('Reference', Reference, lambda: reference(stamp, names, q, q, q)),
        ('Clock', Clock, lambda: Clock(clock=stamp)),
        ('Float64 (a command, an applied voltage)', Float64, lambda: Float64(data=1.5)),
    ]  # fmt: skip


def rows(n):
    out = []
    for label, kind, build in builders(n):
        msg = build()
        data = serialize_message(msg)
        made, serialised = cpu_us(build), cpu_us(lambda: serialize_message(msg))
        taken = cpu_us(lambda: deserialize_message(data, kind))
        out.append(
            f'| {n} | {label} | {len(data)} | {made:.1f} | {serialised:.1f} | {taken:.1f} | '
            f'{made + serialised + taken:.1f} |'
        )
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--write', metavar='FILE')
    args = parser.parse_args()
    lines = [
        f'{platform.machine()}, Python {platform.python_version()}, '
        f'{time.strftime("%Y-%m-%d")}; CPU time per call, the best of {ROUNDS} rounds of '
        f'{CALLS}',
        '',
        '| joints | message | bytes | build (us) | serialise (us) | deserialise (us) | '
        'all three (us) |',
        '|---:|---|---:|---:|---:|---:|---:|',
        *rows(1),
        *rows(6),
        '',
        'Each message is built and serialised once by its writer and deserialised once by each '
        'typed reader (the recorder takes them serialised). docs/lockstep_graph.md has what each '
        'node spends per sample in all, middleware included; the difference is the carrying '
        'between processes and the nodes\' own work.',
    ]
    publish(lines, args.write, 'What a message costs in Python', 'message_costs.py')


if __name__ == '__main__':
    main()
