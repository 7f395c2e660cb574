"""Run on the rig's host (its network namespace): cut the link when the plant's clock passes a
given time, for a given time, and say at which plant times it went down and came up.

    python test/link_cut.py HOSTS_JSON PLANT_TIME SECONDS

The plant is on this host, so its /clock reaches this helper within a millisecond or so: the cut
is made at a known instant of the run, which the test measures from (TwoHosts.cut_at).
"""

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import rclpy  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from two_hosts import TwoHosts  # noqa: E402


def main(argv):
    hosts, at, seconds = TwoHosts.described(argv[0]), float(argv[1]), float(argv[2])
    rclpy.init()
    node = rclpy.create_node('fjedr_link_cut')
    latest = [-1.0]
    node.create_subscription(
        Clock,
        '/clock',
        lambda m: latest.__setitem__(0, m.clock.sec + m.clock.nanosec * 1e-9),
        QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT),
    )
    deadline = time.monotonic() + 300
    while latest[0] < at and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.005)
    if latest[0] < at:
        print(json.dumps({'error': f'the plant clock never passed {at} s (last {latest[0]})'}))
        return 1
    down = latest[0]
    hosts.set_link(False)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.002)
    up = latest[0]
    hosts.set_link(True)
    print(json.dumps({'down': down, 'up': up, 'seconds': seconds}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
