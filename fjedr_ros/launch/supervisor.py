"""The launcher's own ROS node: checks the graph, starts the plant, follows the indexes."""

import os
import sys
import time
from contextlib import contextmanager
from typing import Any, Callable, Iterator, List, Optional, Tuple

from ..core.config import BRIDGE_NODE, controller_node
from ..messages import ns_from_time
from .plan import RunPlan
from .processes import LaunchError, check_alive, cpu_snapshot

MATCH_TIMEOUT = 60.0
END_QUIET = 3.0  # s without new indexes after a real-time run's end: it is over
STALL_TIMEOUT = 60.0  # s without new indexes: the graph is stuck
RIG_START_TIMEOUT = 5.0  # s: a rig whose bridge reports an error and gives no sample by then

Progress = Callable[[RunPlan, float, float], None]


@contextmanager
def scoped_environment(**values: str) -> Iterator[None]:
    """The environment with `values` set for the block, restored after it."""
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class Supervisor:
    """One rclpy node in the launcher's process, in the graph's domain."""

    def __init__(self, domain_id: int) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
        from std_msgs.msg import Empty

        from fjedr_msgs.msg import Indexes

        from ..nodes import common

        self.rclpy, self.common = rclpy, common
        # rcl reads the discovery range once, in init: set for that call only, as the nodes get it
        with scoped_environment(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST'):
            rclpy.init(
                domain_id=domain_id, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO
            )
        self.node = rclpy.create_node('fjedr_launcher')
        self.start_pub = self.node.create_publisher(Empty, common.START, common.DATA_QOS)
        self.empty = Empty
        self.latest: Any = None
        self.node.create_subscription(Indexes, common.INDEXES, self._on_indexes, common.DATA_QOS)
        self.diagnostic_error = DiagnosticStatus.ERROR  # bytes in rclpy, as the message field
        self.bridge_error: Optional[str] = None
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)

    def _on_indexes(self, msg: Any) -> None:
        self.latest = msg

    def _on_diagnostics(self, msg: Any) -> None:
        """The bridge's ERROR (board not connected), to name when a rig run makes no progress."""
        for status in msg.status:
            if status.name.startswith(BRIDGE_NODE):
                self.bridge_error = (
                    status.message if status.level == self.diagnostic_error else None
                )

    def expected_graph(self, run: RunPlan) -> List[Tuple[str, int, int]]:
        """(topic, publishers, subscribers) once every node is up; the recorder adds one reader."""
        c = self.common
        rec = 0 if run.bag is None else 1
        measured_by_metrics = 1 if run.truth_topic == c.JOINT_STATES else 0
        topics = [
            (c.JOINT_STATES, 1, 1 + measured_by_metrics + rec),
            (c.ACTUATOR, 1, 1 + rec),
            (c.REFERENCE, 1, 2 + rec),
            (c.START, 1, 1),
            (c.INDEXES, 1, 1 + rec),
            (c.CLOCK, 1, 1 + rec),
            (f'/{controller_node(run.controller)}/state', 1, rec),
        ]
        if run.rig == 'simulator':
            topics.append((c.GROUND_TRUTH, 1, 1 - measured_by_metrics + rec))
        topics += [(c.voltage_command_topic(j), 1, 1 + rec) for j in run.joint_names]
        topics += [(c.applied_voltage_topic(j), 1, rec) for j in run.joint_names]
        return topics

    def wait_for_graph(self, run: RunPlan) -> None:
        deadline = time.monotonic() + MATCH_TIMEOUT
        missing: List[Tuple[str, int, int]] = []
        while time.monotonic() < deadline:
            check_alive(run.processes, run.label)
            self.rclpy.spin_once(self.node, timeout_sec=0.1)
            missing = [
                (t, p, s)
                for t, p, s in self.expected_graph(run)
                if self.node.count_publishers(t) < p or self.node.count_subscribers(t) < s
            ]
            if not missing and self.start_pub.get_subscription_count() >= 1:
                return
        what = ', '.join(
            f'{t} (publishers {self.node.count_publishers(t)}/{p}, subscribers '
            f'{self.node.count_subscribers(t)}/{s})'
            for t, p, s in missing
        )
        raise LaunchError(f'the graph did not connect within {MATCH_TIMEOUT:g} s: {what}')

    def follow(self, run: RunPlan, progress: Optional[Progress]) -> Any:
        """Start the plant and spin until the metrics have the last sample; returns its Indexes.

        Never forever: in real time the last samples may be missed (a rig's reply lost), so once
        the run's time is past and the indexes stop coming for END_QUIET s the last ones are taken
        (and said); a graph that makes no progress for STALL_TIMEOUT s is an error."""
        self.latest = None
        last_ns = round(run.duration / run.sample_period) * round(run.sample_period * 1e9)
        cpu_before = cpu_snapshot(run.processes)
        started = time.monotonic()
        next_start, next_report = 0.0, 0.0
        last_change, last_seen = 0.0, None
        while True:
            check_alive(run.processes, run.label)
            now = time.monotonic() - started
            if self.latest is None and now >= next_start:
                self.start_pub.publish(
                    self.empty()
                )  # again until the plant answers; it starts once
                next_start = now + 0.5
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
            if self.latest is not last_seen:
                last_seen, last_change = self.latest, now
            t_ns = ns_from_time(self.latest.header.stamp) if self.latest else 0
            if (
                run.timing == 'realtime'
                and self.latest is not None
                and now > run.duration
                and now - last_change > END_QUIET
            ):
                print(
                    f'\nfjedr-experiment: {run.label}: the run ended at t = {t_ns * 1e-9:g} s '
                    f'of {run.duration:g} s (its last samples were missed); indexes up to there',
                    file=sys.stderr,
                )
                return self._finish(run, started, cpu_before)
            if (
                run.rig != 'simulator'
                and self.latest is None
                and now > RIG_START_TIMEOUT
                and self.bridge_error
            ):
                raise LaunchError(
                    f'{run.label}: no sample after {RIG_START_TIMEOUT:g} s: '
                    f'{BRIDGE_NODE} says: {self.bridge_error}'
                )
            if now - last_change > STALL_TIMEOUT:
                raise LaunchError(
                    f'{run.label}: no progress for {STALL_TIMEOUT:g} s at '
                    f't = {t_ns * 1e-9:g} s; see the node logs in {run.run_dir}'
                )
            if progress and now >= next_report:
                progress(run, t_ns * 1e-9, now)
                next_report = now + 1.0
            if self.latest is not None and t_ns >= last_ns:
                if progress:
                    progress(run, t_ns * 1e-9, now)
                return self._finish(run, started, cpu_before)

    def _finish(self, run: RunPlan, started: float, cpu_before: dict) -> Any:
        """The run's wall time and each node's CPU time over it (for bench/lockstep_graph.py)."""
        run.wall_seconds = time.monotonic() - started
        after = cpu_snapshot(run.processes)
        run.cpu_seconds = {
            name: round(after[name] - cpu_before[name], 3)
            for name in after
            if after[name] is not None and cpu_before.get(name) is not None
        }
        return self.latest

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown()
