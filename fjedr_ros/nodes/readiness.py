"""A node that reads the plant's samples says on /fjedr/ready when its readers have matched (and a
controller, its command writers).

The plant starts once its writers have matched every reader (nodes/actuator_node.py), but that is
the writer's side of each match. The reader's side can come later: DDS discovery is not
symmetric, and until a reader has matched a writer it drops what that writer sends, and a
volatile reader never gets it again. Seen in fresh-clone runs: a 3 s lock-step run ended before
the metrics node's readers had matched, no index came and the launcher stalled (the tests issue,
#28). Only the reader's node can see its side (`Subscription.get_publisher_count`), so it says
so, once, on a transient-local topic; a plant whose `start_after` names it waits for that.
"""

from rclpy.clock import Clock, ClockType
from std_msgs.msg import String

from ..recording.topics import READY
from .qos import READY_QOS

__all__ = ['ReadyWhenMatched']

CHECK_PERIOD = 0.01  # s between looks at the readers' matches


class ReadyWhenMatched:
    """Publishes the node's name on /fjedr/ready once every one of `subscriptions` has matched at
    least one writer and every one of `publishers` at least one reader (a controller's commands:
    the plant sees its reader's side of that match, not the writer's, and a lock-step run's first
    command once went to nobody and the plant waited a second to ask again); checked on the
    steady clock (a node on sim time has no /clock before the plant starts, and the plant waits
    for this)."""

    def __init__(self, node, subscriptions, publishers=()):
        self.node = node
        self.subscriptions = list(subscriptions)
        self.publishers = list(publishers)
        self.ready = False
        self.pub = node.create_publisher(String, READY, READY_QOS)
        self.timer = node.create_timer(
            CHECK_PERIOD, self.check, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )

    def unmatched(self):
        """The topics of the readers that have matched no writer yet, and of the writers that
        have matched no reader."""
        return [s.topic_name for s in self.subscriptions if s.get_publisher_count() == 0] + [
            p.topic_name for p in self.publishers if p.get_subscription_count() == 0
        ]

    def check(self):
        if self.ready or self.unmatched():
            return
        self.ready = True
        self.node.destroy_timer(self.timer)
        # logged before it is published: whoever heard it finds it in this node's log already
        self.node.get_logger().info(
            'ready: every reader of the plant\'s samples has matched a writer '
            f'({", ".join(s.topic_name for s in self.subscriptions)})'
            + (
                f' and every writer of its commands a reader '
                f'({", ".join(p.topic_name for p in self.publishers)})'
                if self.publishers
                else ''
            )
        )
        self.pub.publish(String(data=self.node.get_name()))
