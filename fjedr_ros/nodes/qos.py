"""The QoS profiles of the graph's topics, and why each."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# Reliable and deep: in lock-step every message is a step, and the metrics node and the recorder,
# which are outside the loop and may fall behind under load, must lose nothing. Keep-last with a
# depth of 10,000 samples (100 s at 100 Hz) keeps what a slow reader has not acknowledged, and
# unlike keep-all it never makes publish() block and then fail, which would stop the plant.
_DATA = dict(depth=10000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
DATA_QOS = QoSProfile(**_DATA)
# What the nodes' publishers offer: the same, and transient-local. A writer can match a reader some
# milliseconds after the reader's node saw the writer (discovery is not symmetric), and a volatile
# writer never sends what it published before: the recorder, which asks for transient-local, gets
# those first samples all the same. Every node's own subscription stays volatile (DATA_QOS): a
# restarted plant must never act on old commands.
DURABLE_QOS = QoSProfile(**_DATA, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# The control loop's readers in real time (the controller's joint states, the plant's commands):
# a sample that is late is of no use, and reliable delivery holds every later sample back until a
# lost one is sent again (well beyond the end of a 0.5 s link cut: bench/network_faults.py):
# best effort, as sensor data in ROS 2. Lock-step stays reliable (each message is a step); the
# recorder and the metrics node, outside the loop, stay reliable in both timings.
REALTIME_LOOP_QOS = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST
)
# The live view's readers (nodes/live_view.py): best effort, so that no writer of the loop ever
# keeps a sample for it or resends one; a viewer that misses a sample loses nothing of the run.
LIVE_QOS = REALTIME_LOOP_QOS


def loop_qos(reliability):
    """The loop's readers: DATA_QOS (reliable) or REALTIME_LOOP_QOS (best_effort)."""
    return DATA_QOS if reliability == 'reliable' else REALTIME_LOOP_QOS


# /fjedr/ready: each node's one announcement, to a plant that comes later or hears it late
READY_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)

# /robot_description as robot_state_publisher offers it: the latest one, to whoever comes later
DESCRIPTION_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
