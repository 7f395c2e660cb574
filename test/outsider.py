"""Run on a third host: a machine on the lab network that knows the rig's address and tries to
drive it, as a same-named controller publishing 7.77 V at 100 Hz.

    python test/outsider.py NODE_NAME SECONDS

It says, one line each as it happens, every other node it sees in the graph (`seen /name`) and
every change of its command publisher's matched readers (`matched N`); the test reads them to
know whether the outsider joined the graph.
"""

import sys
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import rclpy  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from fjedr_ros.nodes.qos import DATA_QOS  # noqa: E402
from fjedr_ros.recording.topics import voltage_command_topic  # noqa: E402

OUTSIDER_VOLTS = 7.77


def main(argv):
    name, seconds = argv[0], float(argv[1])
    rclpy.init()
    node = rclpy.create_node(name)
    pub = node.create_publisher(Float64, voltage_command_topic('joint1'), DATA_QOS)
    seen = Counter({f'/{name}': 1})  # itself
    matched = 0
    print('started', flush=True)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pub.publish(Float64(data=OUTSIDER_VOLTS))
        names = Counter(
            (ns.rstrip('/') + '/' + n) for n, ns in node.get_node_names_and_namespaces()
        )
        for full in names - seen:
            print(f'seen {full}', flush=True)
        seen |= names
        count = pub.get_subscription_count()
        if count != matched:
            matched = count
            print(f'matched {matched}', flush=True)
        rclpy.spin_once(node, timeout_sec=0.01)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
