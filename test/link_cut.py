"""Run on the rig's host (its network namespace): cut the link when the plant's clock passes a
given time, for a given time, and say between which plant times it went down and came up.

    python test/link_cut.py HOSTS_JSON PLANT_TIME SECONDS

The plant is on this host, so its /clock reaches this helper within a millisecond or so. Taking
the link down or up runs `ip` (and `ip neigh` after it), which a loaded machine can make last tens
of milliseconds, so each change is bracketed by the plant's time: `down` is the last clock heard
before the change began, `down_by` the first clock the plant published after the change was made
(its source timestamp, this host's clock, says so), and the same for `up` and `up_by`. The test
measures from these (TwoHosts.cut_at).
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
    heard = []  # (published at, ns of this host's clock; plant time, s)

    def on_clock(message, info):
        latest[0] = message.clock.sec + message.clock.nanosec * 1e-9
        heard.append((info['source_timestamp'], latest[0]))

    node.create_subscription(
        Clock, '/clock', on_clock, QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    )

    def changed(up: bool) -> float:
        """The link changed; the plant time of the first clock published after it was."""
        hosts.set_link(up)
        done = time.time_ns()
        give_up = time.monotonic() + 5
        while time.monotonic() < give_up:
            after = [t for stamp, t in heard if stamp >= done]
            if after:
                return after[0]
            rclpy.spin_once(node, timeout_sec=0.002)
        way = 'up' if up else 'down'
        raise RuntimeError(f'no clock published within 5 s of the link going {way}')

    deadline = time.monotonic() + 300
    while latest[0] < at and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.005)
    if latest[0] < at:
        print(json.dumps({'error': f'the plant clock never passed {at} s (last {latest[0]})'}))
        return 1
    down = latest[0]
    end = time.monotonic() + seconds
    down_by = changed(False)
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.002)
    up = latest[0]
    up_by = changed(True)
    bracket = {'down': down, 'down_by': down_by, 'up': up, 'up_by': up_by}
    print(json.dumps({**bracket, 'seconds': seconds}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
