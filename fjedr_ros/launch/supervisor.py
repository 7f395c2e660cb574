"""The launcher's own ROS node: checks the graph, starts the plant, follows the indexes."""

import json
import os
import sys
import time
from contextlib import contextmanager
from typing import Any, Callable, Dict, Iterator, List, Mapping, Optional, Set, Tuple

from ..core.config import BRIDGE_NODE
from ..recording.messages import ns_from_time
from ..recording.topics import CLOCK, LAUNCHER_RUN, START
from .indexes_watch import IndexesWatch
from .domain_check import INTRUDER_LOOK, full_name, intruders
from .run_plan import PUBLISHER, SUBSCRIPTION, Endpoint, RunPlan
from .two_machines import describe_endpoints, identity_difference, not_connected, side_of
from .processes import LaunchError, check_alive, cpu_snapshot, raise_if_stopped

MATCH_TIMEOUT = 60.0
END_QUIET = 3.0  # s without new indexes after a real-time run's end: it is over
STALL_TIMEOUT = 60.0  # s without new indexes: the graph is stuck
RIG_START_TIMEOUT = 5.0  # s: a rig whose bridge reports an error and gives no sample by then
PEER_LOST_TIMEOUT = 10.0  # s that the other machine's half may be missing from the graph mid-run
START_RESEND = 10.0  # s: /fjedr/start is sent again for at most this long (follow)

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

    def __init__(
        self,
        domain_id: int,
        discovery: Mapping[str, str],
        side: str = 'all',
        realtime: bool = False,
    ) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
        from std_msgs.msg import Empty, String

        from ..nodes.qos import DATA_QOS, DESCRIPTION_QOS, REALTIME_LOOP_QOS

        self.rclpy, self.side = rclpy, side
        # rcl reads the discovery settings once, in init: set for that call only, as the nodes
        # get them
        with scoped_environment(**discovery):
            rclpy.init(
                domain_id=domain_id, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO
            )
        self.node = rclpy.create_node(
            'fjedr_launcher' if side == 'all' else f'fjedr_launcher_{side}'
        )
        # on two machines only the control side starts the plant, once both halves are up
        self.start_pub = (
            None if side == 'rig' else self.node.create_publisher(Empty, START, DATA_QOS)
        )
        self.empty, self.string = Empty, String
        # each side says which run it is at and what that run computes; the other compares
        self.run_pub = self.node.create_publisher(String, LAUNCHER_RUN, DESCRIPTION_QOS)
        self.other_run: Optional[Dict[str, Any]] = None
        # real time: the plant's progress beside the indexes' (follow), its /clock, best effort
        self.plant_clock_ns = 0
        if realtime:
            from rosgraph_msgs.msg import Clock

            loop_qos = REALTIME_LOOP_QOS
            self.node.create_subscription(Clock, CLOCK, self._on_clock, loop_qos)
        self.node.create_subscription(String, LAUNCHER_RUN, self._on_other_run, DESCRIPTION_QOS)
        self.indexes = IndexesWatch(self.node, DATA_QOS)
        self.diagnostic_error = DiagnosticStatus.ERROR  # bytes in rclpy, as the message field
        self.bridge_error: Optional[str] = None
        self.controller_fault: Optional[str] = None
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)

    def _spin(self, timeout: float) -> None:
        """One turn of the launcher's node; a signal's stop is raised here, in Python
        (processes.stop_on_signals says why)."""
        self.rclpy.spin_once(self.node, timeout_sec=timeout)
        raise_if_stopped()

    def _on_clock(self, msg: Any) -> None:
        self.plant_clock_ns = ns_from_time(msg.clock)

    def _on_other_run(self, msg: Any) -> None:
        try:
            said = json.loads(msg.data)
        except ValueError:
            return
        if isinstance(said, dict) and said.get('side') not in (None, self.side):
            self.other_run = said

    def _on_diagnostics(self, msg: Any) -> None:
        """The bridge's ERROR (board not connected), to name when a rig run makes no progress."""
        for status in msg.status:
            if status.name.startswith(BRIDGE_NODE):
                self.bridge_error = (
                    status.message if status.level == self.diagnostic_error else None
                )
            # a controller's step faulted (controllers/guard.py): it sent no command for a sample
            if status.name.endswith(': controller') and status.level == self.diagnostic_error:
                self.controller_fault = self.controller_fault or status.message

    def _endpoint_infos(self, topic: str, kind: str) -> List[Any]:
        if kind == PUBLISHER:
            return list(self.node.get_publishers_info_by_topic(topic))
        return list(self.node.get_subscriptions_info_by_topic(topic))

    def _missing(self, run: RunPlan) -> List[Endpoint]:
        """The run's endpoints this node's graph does not list yet."""
        seen: Dict[Tuple[str, str], Set[str]] = {}
        missing = []
        for e in run.endpoints():
            if (e.topic, e.kind) not in seen:
                seen[(e.topic, e.kind)] = {
                    info.node_name for info in self._endpoint_infos(e.topic, e.kind)
                }
            if e.node not in seen[(e.topic, e.kind)]:
                missing.append(e)
        return missing

    def wait_for_graph(self, run: RunPlan, index: int = 0, timeout: float = MATCH_TIMEOUT) -> None:
        """Until every topic of the run has its publishers and subscribers, on whichever machine;
        on two machines also until the other side says it is at the same run, computing the same.

        Raises:
            LaunchError: a node died, the graph did not connect in time, or the other machine
                runs another experiment.
        """
        announcement = {'side': self.side, 'run': index, 'label': run.label, **run.identity}
        deadline = time.monotonic() + timeout
        next_say = 0.0
        missing: List[Endpoint] = []
        while time.monotonic() < deadline:
            check_alive(run.processes, run.label)
            if self.side != 'all' and time.monotonic() >= next_say:
                # again each second: a transient-local message can miss a reader matched late
                self.run_pub.publish(self.string(data=json.dumps(announcement)))
                next_say = time.monotonic() + 1.0
            self._spin(0.1)
            # the other side's run first, whatever this side sees of the graph yet: a side that
            # refuses leaves, and its half of the graph with it
            other = self.other_run
            same_run = other is not None and other.get('run') == index
            if other is not None and same_run:
                difference = identity_difference(run.identity, other)
                if difference is not None:
                    self._make_sure_the_other_side_heard(announcement)
                    raise LaunchError(
                        f'{run.label}: the {other.get("side")} side runs another experiment: '
                        f'{difference}; start both sides with the same options and parameter '
                        'files'
                    )
            missing = self._missing(run)
            unstarted = self.start_pub is not None and self.start_pub.get_subscription_count() < 1
            if missing or unstarted:
                continue
            if self.side == 'all' or same_run:
                return
        if not missing and self.side != 'all':
            other_side = 'control' if self.side == 'rig' else 'rig'
            seen = self.other_run
            where = f' (it is at run {seen["run"] + 1}: {seen.get("label")})' if seen else ''
            raise LaunchError(
                f'{run.label}: the graph is connected but the {other_side} side did not say it '
                f'is at run {index + 1} within {timeout:g} s{where}'
            )
        raise LaunchError(not_connected(self.side, run, missing, timeout))

    def _make_sure_the_other_side_heard(self, announcement: Dict[str, Any]) -> None:
        """Before refusing: the other side gets this side's run too (so that it refuses for the
        same reason, not for a graph that stopped connecting), 5 s at most."""
        from rclpy.duration import Duration

        deadline = time.monotonic() + 5.0
        self.run_pub.publish(self.string(data=json.dumps(announcement)))
        while time.monotonic() < deadline:
            self._spin(0.05)
            if self.run_pub.get_subscription_count() >= 2:  # this node's reader and the other's
                left = max(0.0, deadline - time.monotonic())
                self.run_pub.wait_for_all_acked(Duration(seconds=left))
                return

    def other_side_endpoints(self, run: RunPlan) -> Set[bytes]:
        """The endpoints of the other machine's nodes in this run's graph (empty on one machine),
        so that the next run waits until they have left."""
        if self.side == 'all':
            return set()
        found: Set[bytes] = set()
        for topic, kind in {(e.topic, e.kind) for e in run.endpoints()}:
            for info in self._endpoint_infos(topic, kind):
                if (
                    not info.node_name.startswith('fjedr_launcher')
                    and side_of(info.node_name) != self.side
                ):
                    found.add(bytes(info.endpoint_gid))
        return found

    def intruders(self, run: RunPlan, look: float = INTRUDER_LOOK) -> Dict[str, List[str]]:
        """Once the run's nodes are in the graph, after `look` s more: the nodes this launcher did
        not start that would act on `run` (domain_check.py); on two machines the other side's
        launcher and its nodes of the run are the run's."""
        deadline = time.monotonic() + look
        while time.monotonic() < deadline:
            self._spin(0.05)
        # the launchers and every node of the run, on either side (its recorder and live view
        # read the commands too)
        own = {full_name(self.node.get_namespace(), self.node.get_name())}
        own |= {f'/fjedr_launcher_{side}' for side in ('rig', 'control') if self.side != 'all'}
        own |= {f'/{n.node}' for n in run.graph_nodes()}
        topics = sorted({e.topic for e in run.endpoints()})
        publishers = {
            t: [
                full_name(i.node_namespace, i.node_name)
                for i in self._endpoint_infos(t, PUBLISHER)
            ]
            for t in topics
        }
        return intruders(run.endpoints(), publishers, own)

    def wait_until_gone(
        self, endpoints: Set[bytes], run: RunPlan, timeout: float, required: bool = True
    ) -> None:
        """Until none of `endpoints` (the other machine's nodes of a run) is in the graph: a new
        run's recorder must not get the previous plant's samples. Not `required`: at most
        `timeout` s, then on without a word."""
        if not endpoints:
            return
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self._spin(0.1)
            if not endpoints & self.other_side_endpoints(run):
                return
        if not required:
            return
        raise LaunchError(
            f'{run.label}: the other side\'s nodes of the previous run were still in the graph '
            f'after {timeout:g} s'
        )

    def follow(self, run: RunPlan, progress: Optional[Progress]) -> Any:
        """Start the plant and spin until the metrics have the last sample; returns the last
        Indexes the run's own metrics node sent that could be trusted (None: none could; then
        `left_out` says why).

        Never forever: in real time the last samples may be missed (a rig's reply lost), so once
        the run's time is past and the indexes stop coming for END_QUIET s the last ones are taken
        (and said); a graph that makes no progress for STALL_TIMEOUT s is an error."""
        self.controller_fault = None
        self.indexes.begin()
        last_ns = round(run.duration / run.sample_period) * round(run.sample_period * 1e9)
        cpu_before = cpu_snapshot(run.processes)
        started = time.monotonic()
        next_start, next_report, next_check = 0.0, 0.0, 0.0
        last_change, last_seen = 0.0, 0
        self.plant_clock_ns, last_clock, last_tick = 0, 0, 0.0
        lost_since: Optional[float] = None
        self._start_heard = False
        while True:
            check_alive(run.processes, run.label)
            now = time.monotonic() - started
            if next_start <= now < START_RESEND:
                self._send_start(run)
                next_start = now + 0.5
            if now >= next_check:
                next_check = now + 1.0
                self.indexes.look()  # a stranger's quarantine runs from a look
                if self.side != 'all':
                    lost_since = self._check_other_half(run, now, lost_since)
            self._spin(0.05)
            if self.indexes.heard_count != last_seen:
                last_seen, last_change = self.indexes.heard_count, now
            if self.plant_clock_ns != last_clock:
                last_clock, last_tick = self.plant_clock_ns, now
            t_ns = self.indexes.heard_ns
            # over when neither the indexes nor the plant's clock have moved for END_QUIET s: on
            # two machines the indexes may wait seconds for a lost message to be sent again
            # while the plant still runs (its clock is read best effort)
            if (
                run.timing == 'realtime'
                and self.indexes.heard_count
                and now > run.duration
                and now - max(last_change, last_tick) > END_QUIET
            ):
                print(
                    f'\nfjedr-experiment: {run.label}: the run ended at t = {t_ns * 1e-9:g} s '
                    f'of {run.duration:g} s (its last samples were missed); indexes up to there',
                    file=sys.stderr,
                )
                return self._finish(run, started, cpu_before)
            self._check_progress(run, now, now - max(last_change, last_tick), t_ns)
            if progress and now >= next_report:
                progress(run, t_ns * 1e-9, now)
                next_report = now + 1.0
            if self.indexes.heard_count and t_ns >= last_ns:
                if progress:
                    progress(run, t_ns * 1e-9, now)
                return self._finish(run, started, cpu_before)

    def _send_start(self, run: RunPlan) -> None:
        """/fjedr/start, again (every 0.5 s, for START_RESEND s at most) until the plant answers
        and one went out while every reader of it had matched: the recorder's too, for a bag
        without it cannot say when its run began. The plant starts once."""
        if self.start_pub is None or (self.indexes.heard_count and self._start_heard):
            return
        readers = sum(e.topic == START and e.kind == SUBSCRIPTION for e in run.endpoints())
        self._start_heard = self.start_pub.get_subscription_count() >= readers
        self.start_pub.publish(self.empty())

    def _check_other_half(
        self, run: RunPlan, now: float, lost_since: Optional[float]
    ) -> Optional[float]:
        """Since when the other machine's half has been missing from the graph (None: it is
        there); LaunchError once that is more than PEER_LOST_TIMEOUT s."""
        missing = self._missing(run)
        if not missing:
            return None
        lost_since = now if lost_since is None else lost_since
        if now - lost_since > PEER_LOST_TIMEOUT:
            t = self.indexes.heard_ns * 1e-9
            raise LaunchError(
                f'{run.label}: at t = {t:g} s the other machine\'s half left the graph '
                f'for more than {PEER_LOST_TIMEOUT:g} s: {describe_endpoints(missing)}'
            )
        return lost_since

    def _check_progress(self, run: RunPlan, now: float, quiet: float, t_ns: int) -> None:
        """LaunchError when a rig gave no sample and its bridge said why, when a lock-step run's
        controller faulted (its plant waits for the command it did not send), or when neither
        the indexes nor the plant's clock moved for STALL_TIMEOUT s (`quiet`)."""
        if run.timing == 'lockstep' and self.controller_fault:
            raise LaunchError(
                f'{run.label}: the controller sent no command for a sample: '
                f'{self.controller_fault}; in lock-step the plant waits for it, so the run stops '
                f'here (node logs in {run.run_dir})'
            )
        if (
            run.rig != 'simulator'
            and not self.indexes.heard_count
            and now > RIG_START_TIMEOUT
            and self.bridge_error
        ):
            raise LaunchError(
                f'{run.label}: no sample after {RIG_START_TIMEOUT:g} s: '
                f'{BRIDGE_NODE} says: {self.bridge_error}'
            )
        if quiet > STALL_TIMEOUT:
            raise LaunchError(
                f'{run.label}: no progress for {STALL_TIMEOUT:g} s at '
                f't = {t_ns * 1e-9:g} s; see the node logs in {run.run_dir}'
            )

    def _finish(self, run: RunPlan, started: float, cpu_before: dict) -> Any:
        """The run's wall time and each node's CPU time over it (for bench/lockstep_graph.py)."""
        run.wall_seconds = time.monotonic() - started
        after = cpu_snapshot(run.processes)
        run.cpu_seconds = {
            name: round(after[name] - cpu_before[name], 3)
            for name in after
            if after[name] is not None and cpu_before.get(name) is not None
        }
        return self.indexes.latest

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown()
