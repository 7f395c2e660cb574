"""recorder: writes the experiment's topics into a rosbag2 bag with rosbags (MCAP or SQLite3).

Subscribes, raw, to every topic that matches `topics` (names or shell patterns; new topics are
picked up once they have a publisher) with reliable, deep QoS, transient-local where every
publisher offers it (as the fjedr_ros nodes do), and writes the CDR bytes as they came, with the
message definitions (fjedr_msgs included) so that `ros2 bag info/play` and rosbags' AnyReader read
the bag. It refuses an existing output folder. On SIGINT or SIGTERM it takes what DDS still holds,
closes the bag (metadata.yaml) and says how many messages it recorded per topic. Every message also
goes to a write-ahead journal in the bag folder (fjedr_ros/recording/journal.py), removed on a
clean close: after a SIGKILL, `fjedr-bag-recover BAG` rebuilds the bag from it.
"""

import functools
import json
import importlib
import sys
import time
from fnmatch import fnmatch
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy
from rosbags.rosbag2 import StoragePlugin, Writer

from ..core.command_sources import Matched
from ..recording.bags import bag_qos, typestore
from ..recording.provenance import UNTRUSTED_KEY, WINDOW_KEY, TopicProvenance, owners
from ..recording.topics import own_type
from .convert import topic_writers
from ..recording.journal import JOURNAL, Journal, JournalFull
from ..core.config import METRICS_NODE, RECORDER_NODE
from ..core.errors import ParameterError
from .parameter_bridge import load_parameters, params_files, process_section
from .process import run_node
from .qos import DATA_QOS, DURABLE_QOS
from .rclpy_private import MatchedWriters, with_message_info

STORAGE = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
DRAIN_LIMIT = 2.0  # s: the longest a stopping recorder takes what DDS still holds


def message_class(msgtype):
    package, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def recording_qos(offered):
    """The reader's QoS for a topic whose publishers offer these durabilities: transient-local when
    all of them offer it (so that what they sent before the match is recorded too), else volatile,
    which matches any publisher (a transient-local reader would not match a volatile writer)."""
    durable = all(d == DurabilityPolicy.TRANSIENT_LOCAL for d in offered)
    return DURABLE_QOS if durable else DATA_QOS


class Recorder(Node):
    def __init__(self):
        super().__init__(RECORDER_NODE)
        p = load_parameters(self, RECORDER_NODE)
        self.output = Path(p['output'])
        if self.output.exists():
            raise ParameterError(
                f'{RECORDER_NODE}.output',
                f'is {self.output}, which exists: the recorder does '
                'not overwrite a bag; remove it or choose another folder',
                params_files(),
            )
        self.patterns = p['topics']
        self.store = typestore()
        try:
            self.writer = Writer(self.output, version=9, storage_plugin=STORAGE[p['storage']])
            self.writer.open()
            self.journal = Journal(self.output)
            window = planned_window()
            self.window = None if window is None else json.dumps(window)
            if self.window is not None:
                self.journal.custom_data(WINDOW_KEY, self.window)
        except OSError as exc:  # a read-only file system, a path under a file, /proc, a full disk
            raise ParameterError(
                f'{RECORDER_NODE}.output',
                f'is {self.output}: cannot write a bag there '
                f'({exc.strerror or exc}); choose another folder',
                params_files(),
            ) from None
        # set when the recorder stops itself (run_nodes exits with it)
        self.exit_status = None
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.topics = {}  # name -> [connection, count]
        self.recorded_types = {}  # name -> the message type recorded
        self.conflicts = set()  # (topic, other type) reported
        self.joints = p.get('joint_names') or []
        self.provenance = {}  # topic a report reads -> (its TopicProvenance, MatchedWriters)
        self.closed = False
        self.create_timer(0.1, self.discover)
        self.discover()
        self.get_logger().info(f'recording {self.patterns} into {self.output} ({p["storage"]})')

    def discover(self):
        if self.closed:  # the disk filled: nothing more is recorded
            return
        for name, types in self.get_topic_names_and_types():
            if not any(fnmatch(name, pattern) for pattern in self.patterns):
                continue
            own = own_type(name, self.joints)
            if name in self.topics:
                self.note_conflicts(name, types, own)
                continue
            # the project's own topics with their own type, whoever else publishes on them; a
            # stranger's type only on a topic the project does not know
            msgtype = own or types[0]
            self.note_conflicts(name, types, own)
            publishers = [
                info
                for info in self.get_publishers_info_by_topic(name)
                if info.topic_type == msgtype
            ]
            if not publishers:
                continue  # no publisher of that type yet (readers only, or only strangers)
            offered = [info.qos_profile.durability for info in publishers]
            try:
                cls = message_class(msgtype)
                # the bag keeps what the publishers offer, so that a replay offers it too
                connection = self.writer.add_connection(
                    name,
                    msgtype,
                    typestore=self.store,
                    offered_qos_profiles=[bag_qos(info.qos_profile) for info in publishers],
                )
            except Exception as exc:  # a type this process cannot load: say so, record the rest
                self.get_logger().warn(f'cannot record {name} ({msgtype}): {exc}')
                self.topics[name] = None
                continue
            self.topics[name] = [connection, 0]
            self.recorded_types[name] = msgtype
            try:
                self.journal.connection(name, msgtype)
            except JournalFull as exc:
                return self.disk_full(exc)
            allowed = owners(name)
            sub = self.create_subscription(
                cls,
                name,
                with_message_info(functools.partial(self.on_message, name)),
                recording_qos(offered),
                raw=True,
            )
            if allowed is not None:  # a topic a report reads: who sent each message is judged
                self.provenance[name] = (TopicProvenance(name, allowed), MatchedWriters(sub))
                self.look(name)
        for name in self.provenance:
            self.look(name)

    def look(self, name):
        """Judge the writers on a topic a report reads, now (recording/provenance.py)."""
        provenance, matched = self.provenance[name]
        provenance.observe(time.time_ns(), topic_writers(self, name), Matched(*matched.read()))

    def untrusted(self):
        """{topic: its record} of the topics with messages not trusted (provenance.py)."""
        return {n: p.record() for n, (p, _) in self.provenance.items() if p.untrusted}

    def note_conflicts(self, name, types, own):
        """Report, once each, a type on a topic other than the one recorded (or the project's
        own)."""
        expected = self.recorded_types.get(name) or own or types[0]
        for other in types:
            if other != expected and (name, other) not in self.conflicts:
                self.conflicts.add((name, other))
                self.get_logger().warn(
                    f'type conflict on {name}: a publisher of {other}, but {name} is recorded as '
                    f'{expected}; the {other} messages are not recorded'
                )

    def on_message(self, name, data, info):
        if self.closed:
            return
        entry = self.topics[name]
        stamp = time.time_ns()
        if name in self.provenance:
            provenance, matched = self.provenance[name]
            if provenance.needs_a_look(Matched(*matched.read())):
                self.look(name)
            trusted = provenance.message(info['received_timestamp'], stamp)
        try:
            if name in self.provenance and not trusted:  # kept as it stands, for a recovery
                self.journal.custom_data(UNTRUSTED_KEY, json.dumps(self.untrusted()))
            self.journal.message(name, stamp, data)
        except JournalFull as exc:
            return self.disk_full(exc)
        self.writer.write(entry[0], stamp, data)
        entry[1] += 1

    def disk_full(self, exc):
        """No room on the file system: stop recording, close the bag with what it has, say so on
        /diagnostics and in the log, and exit non-zero (the launcher marks the run failed)."""
        if self.closed:
            return
        total = sum(self.counts().values())
        message = (
            f'disk full: recording stopped after {total} messages ({exc.strerror}); the bag '
            f'{self.output} holds them'
        )
        # every message is in the writer's memory as well: the journal's room is what the bag needs
        journal = self.journal.snapshot()
        self.journal.discard()
        try:
            self.writer.close()
        except OSError as close_error:
            message = self.keep_journal(journal, total, close_error)
        self.closed = True
        self.get_logger().error(message)
        status = DiagnosticStatus(
            level=DiagnosticStatus.ERROR,
            name=f'{self.get_name()}: recorder',
            hardware_id='fjedr_recorder',
            message=message,
        )
        self.pub_diagnostics.publish(DiagnosticArray(status=[status]))
        self.exit_status = 1

    def keep_journal(self, journal, total, close_error):
        """The bag could not be closed either: leave the journal, for fjedr-bag-recover."""
        for partial in self.output.iterdir():
            partial.unlink()
        try:
            (self.output / JOURNAL).write_bytes(journal)
        except OSError as exc:
            return (
                f'disk full: the bag could not be closed ({close_error}) '
                f'nor its journal kept ({exc}): '
                f'{total} messages lost'
            )
        return (
            f'disk full: the bag could not be closed ({close_error.strerror}); '
            f'its {total} messages are in '
            f'{self.output / JOURNAL}: free space and run fjedr-bag-recover {self.output}'
        )

    def counts(self):
        return {name: e[1] for name, e in sorted(self.topics.items()) if e is not None}

    def on_shutdown(self):
        if self.closed:
            return
        # take what has arrived but not been handed to us yet: quiet for 0.2 s means nothing is
        # left; a publisher that never pauses (a stranger's `ros2 topic pub`) must not keep the
        # bag open, so 2 s at most
        quiet_since = started = time.monotonic()
        total = sum(self.counts().values())
        # drained alone, in an executor of its own (the node leaves the one it spun in): in a
        # container the shared EventsExecutor once ran a timer of a node already destroyed in this
        # drain (InvalidHandle), and the bag was left unclosed. What is queued for this node's
        # readers stays in their queues and is taken here
        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(self)
        while time.monotonic() - quiet_since < 0.2 and time.monotonic() - started < DRAIN_LIMIT:
            executor.spin_once(timeout_sec=0.02)
            now_total = sum(self.counts().values())
            if now_total != total:
                total, quiet_since = now_total, time.monotonic()
        if self.closed:  # the disk filled while draining: closed already, and said so
            return
        if self.window is not None:  # a report takes the run's window from here, not a topic's
            self.writer.set_custom_data(WINDOW_KEY, self.window)
        untrusted = self.untrusted()
        if untrusted:
            self.writer.set_custom_data(UNTRUSTED_KEY, json.dumps(untrusted))
            for name, record in untrusted.items():
                print(
                    f'recorder: {record["messages"]} message(s) on {name} came while '
                    f'{"; ".join(record["causes"])} was on it: recorded, marked untrusted',
                    flush=True,
                )
        self.writer.close()
        self.journal.discard()
        self.closed = True
        lines = ', '.join(f'{name}: {count}' for name, count in self.counts().items())
        print(f'recorder: wrote {self.output} ({total} messages; {lines})', flush=True)
        if self.conflicts:
            print(
                'recorder: type conflicts, not recorded: '
                + ', '.join(f'{t} on {n}' for n, t in sorted(self.conflicts)),
                flush=True,
            )


def planned_window():
    """The metrics node's window in this process's parameter files (the launcher's plan puts
    the run's there), None when they do not give both ends."""
    section = process_section(METRICS_NODE)
    if 'window_start' not in section or 'window_end' not in section:
        return None
    return [float(section['window_start']), float(section['window_end'])]


def main(args=None):
    return run_node(Recorder, RECORDER_NODE, args)


if __name__ == '__main__':
    sys.exit(main())
