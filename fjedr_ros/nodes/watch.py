"""What a node watches and says about its inputs: warnings throttled per input, and topics with
more publishers than the graph has."""

import time

from rclpy.clock import Clock, ClockType


class WarnEvery:
    """A warning per key (a topic and field) at most once per period: one noisy input cannot hide
    another's warnings, as a per-call-site throttle would."""

    def __init__(self, logger, period=1.0):
        self.logger, self.period, self.last = logger, period, {}

    def __call__(self, key, text):
        now = time.monotonic()
        if now - self.last.get(key, -1e9) >= self.period:
            self.last[key] = now
            self.logger.warn(text)


class PublisherWatch:
    """Reports a topic that has more than one publisher where the graph has one: a second plant
    (a second /clock: the first plant's controller then got two timelines), a second controller on
    a command topic, a stray joint-state source. Checked every second from the graph; each change
    of a topic's publishers is logged once, and `problems()` says what holds now."""

    def __init__(self, node, topics):
        self.node, self.topics = node, dict(topics)  # topic -> what its one publisher is
        self.seen = {}
        self.current = {}
        # on the steady clock: a node on sim time would else check only while /clock advances
        node.create_timer(1.0, self.check, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def check(self):
        for topic, what in self.topics.items():
            names = sorted(
                f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                for i in self.node.get_publishers_info_by_topic(topic)
            )
            if len(names) > 1:
                listed = ', '.join(names)
                self.current[topic] = (
                    f'{topic} has {len(names)} publishers ({listed}), '
                    f'where the graph has one ({what})'
                )
            else:
                self.current.pop(topic, None)
            if self.seen.get(topic) != names:
                if len(names) > 1:
                    self.node.get_logger().warn(self.current[topic])
                elif len(self.seen.get(topic, ())) > 1:
                    self.node.get_logger().info(f'{topic} has one publisher again')
                self.seen[topic] = names

    def problems(self):
        return list(self.current.values())
