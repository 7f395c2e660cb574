"""What every fjedr_ros node shares: parameters from the core's specs, topics, QoS, stamps, main()."""
import array
import math
import os
import signal
import sys
import time

import rclpy
import rclpy.duration
import rclpy.executors
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from ..core.config import node_specs, validate_node
from ..core.errors import ParameterError
from ..core.lifetime import stop_with_the_parent
from ..core.parameters import check_value, load_parameter_files, loosening
from ..core.stamps import fits_time
from ..recording.messages import ns_from_time  # noqa: F401  (the nodes' name for it)
from ..recording.topics import (ACTUATOR, CLOCK, GROUND_TRUTH, INDEXES, JOINT_STATES, MOTOR_STATES,  # noqa: F401
                      REFERENCE, START, applied_voltage_topic, voltage_command_topic)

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
REALTIME_LOOP_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                               history=HistoryPolicy.KEEP_LAST)


def loop_qos(reliability):
    """The loop's readers: DATA_QOS (reliable) or REALTIME_LOOP_QOS (best_effort)."""
    return DATA_QOS if reliability == 'reliable' else REALTIME_LOOP_QOS


# /robot_description as robot_state_publisher offers it: the latest one, to whoever comes later
DESCRIPTION_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)

_ROS_TYPES = {'double': Parameter.Type.DOUBLE, 'integer': Parameter.Type.INTEGER, 'bool': Parameter.Type.BOOL,
              'string': Parameter.Type.STRING, 'double[]': Parameter.Type.DOUBLE_ARRAY,
              'string[]': Parameter.Type.STRING_ARRAY}
# parameters that rclpy itself declares or reads
_ROS_OWN = ('use_sim_time', 'start_type_description_service')


def descriptor(spec, dynamic=False):
    d = ParameterDescriptor(name=spec.name, type=_ROS_TYPES[spec.kind].value, description=spec.describe(),
                            additional_constraints=spec.range_text(), read_only=not dynamic)
    if spec.kind == 'double' and spec.low is not None and spec.high is not None and not spec.low_open:
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high))]
    if spec.kind == 'integer' and spec.low is not None and spec.high is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
    return d


def _plain(value):
    return list(value) if isinstance(value, (array.array, tuple)) else value


def params_file_arguments(argv):
    """The paths given with --params-file."""
    return [argv[i + 1] for i, a in enumerate(argv[:-1]) if a == '--params-file']


def params_files():
    """The --params-file arguments of this process, to name in error messages."""
    return ', '.join(params_file_arguments(sys.argv)) or 'parameter overrides'


def load_parameters(node, node_name, dynamic=(), on_change=None, own=()):
    """Validate this node's parameter overrides with the core's specs, then declare them.

    rclpy keeps the overrides of a node (from --params-file and -p) until they are declared; they
    are read here first, so that an unknown, missing or invalid one stops the node with the same
    message fjedr-sim gives, naming the parameter. The names in `dynamic` may be set while the node
    runs: a new value is checked against the same spec (refused with the reason, the old value
    kept) and then handed to on_change(name, value); every other parameter is read-only. The
    names in `own` are the node's own business (the generic controller's `kind`): not validated
    here, the node declares them.
    """
    overrides = {name: _plain(p.value) for name, p in node._parameter_overrides.items()
                 if name not in _ROS_OWN + tuple(own) and not name.startswith('qos_overrides.')}
    source = params_files()
    # rcl drops an empty list (it cannot tell its type): say that it is empty, not missing
    files = load_parameter_files(params_file_arguments(sys.argv))
    in_files, file_sources = files.section(node_name)
    for name, value in in_files.items():
        if value == [] and overrides.get(name) in (None, []):
            raise ParameterError(f'{node_name}.{name}',
                                 'is an empty list; give at least one value',
                                 file_sources.get(name))
    # each value's own file where a file gave it (a relative robot.urdf is read from beside it)
    sources = {k: file_sources[k] if k in file_sources and in_files.get(k) == v else source
               for k, v in overrides.items()}
    values = validate_node(node_name, overrides, sources)
    specs = {spec.name: spec for spec in node_specs(node_name, values)}
    n = len(values.get('joint_names') or ())
    for spec in specs.values():
        if spec.name in values:
            node.declare_parameter(spec.name, values[spec.name], descriptor(spec, spec.name in dynamic))

    def check(parameters):
        for param in parameters:
            if param.name not in dynamic:
                continue   # read-only ones are refused by rclpy itself
            spec, value = specs[param.name], _plain(param.value)
            try:
                check_value(spec, value, n, f'{node_name}.{param.name}')
                looser = loosening(spec, node.get_parameter(param.name).value, value)
                if looser:
                    raise ParameterError(f'{node_name}.{param.name}', looser)
            except ParameterError as exc:
                node.get_logger().warn(f'refused {param.name} = {value!r}: {exc}')
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def changed(parameters):
        for param in parameters:
            if param.name in dynamic and on_change is not None:
                on_change(param.name, _plain(param.value))

    node.add_on_set_parameters_callback(check)
    node.add_post_set_parameters_callback(changed)
    return values


class WarnEvery:
    """A warning per key (a topic and field) at most once per period: one noisy input cannot hide
    another's warnings, as a per-call-site throttle would."""

    def __init__(self, logger, period=1.0):
        self.logger, self.period, self.last = logger, period, {}

    def __call__(self, key, text):
        import time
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
        self.node, self.topics = node, dict(topics)   # topic -> what its one publisher is
        self.seen = {}
        self.current = {}
        # on the steady clock: a node on sim time would else check only while /clock advances
        node.create_timer(1.0, self.check, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def check(self):
        for topic, what in self.topics.items():
            names = sorted(f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                           for i in self.node.get_publishers_info_by_topic(topic))
            if len(names) > 1:
                listed = ', '.join(names)
                self.current[topic] = (f'{topic} has {len(names)} publishers ({listed}), '
                                       f'where the graph has one ({what})')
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


def time_from_ns(ns):
    """builtin_interfaces/Time of a stamp in ns; ValueError if it does not fit (int32 seconds:
    once a look-ahead past 2**31 s wrapped to a negative stamp)."""
    from builtin_interfaces.msg import Time
    if not fits_time(ns):
        raise ValueError(f'{ns * 1e-9:.9g} s does not fit builtin_interfaces/Time (0 to 2**31 s)')
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def joint_state(stamp, names, position, velocity, effort=()):
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(names)
    msg.position = [float(x) for x in position]
    msg.velocity = [float(x) for x in velocity]
    msg.effort = [float(x) for x in effort]
    return msg


def finite_vector(values, n):
    """The values as floats if there are n of them and all are finite, else None."""
    if len(values) != n:
        return None
    out = [float(x) for x in values]
    return out if all(math.isfinite(x) for x in out) else None


EXECUTORS = ('events', 'single')


def executor_kind():
    """FJEDR_EXECUTOR (events, the default, or single); ValueError naming it otherwise."""
    text = os.environ.get('FJEDR_EXECUTOR', '').strip() or 'events'
    if text not in EXECUTORS:
        raise ValueError(f"environment variable FJEDR_EXECUTOR is '{text}': "
                         f"give one of {', '.join(EXECUTORS)}")
    return text


def make_executor(kind='events'):
    """rclpy's EventsExecutor (experimental in Jazzy, C++): it halves the CPU each message costs a
    node against the SingleThreadedExecutor, which FJEDR_EXECUTOR=single brings back
    (docs/lockstep_graph.md has both, measured)."""
    if kind != 'single':
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:   # an rclpy older than the pinned Jazzy 7.1.6 may lack it
            pass
        else:
            return EventsExecutor()
    return rclpy.executors.SingleThreadedExecutor()


def run_node(make_node, name, args=None):
    """One node in its process (each node executable's main())."""
    return run_nodes([(name, make_node)], args)


# How long a stopping process waits, over all its nodes, for its reliable readers to acknowledge
# what it published (well within the launcher's SIGINT grace period); FJEDR_DELIVERY_TIMEOUT sets it.
DELIVERY_TIMEOUT = 3.0
DELIVERY_TIMEOUT_MAX = 60.0


def delivery_timeout():
    """FJEDR_DELIVERY_TIMEOUT in seconds (0: do not wait), else DELIVERY_TIMEOUT; ValueError naming it."""
    text = os.environ.get('FJEDR_DELIVERY_TIMEOUT', '').strip()
    if not text:
        return DELIVERY_TIMEOUT
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.0 <= value <= DELIVERY_TIMEOUT_MAX:
        raise ValueError(f"environment variable FJEDR_DELIVERY_TIMEOUT is '{text}': give the seconds a stopping "
                         f"node waits for its readers' acknowledgements, from 0 to {DELIVERY_TIMEOUT_MAX:g}")
    return value


def wait_until_delivered(node, deadline, timeout):
    """Before a node's publishers go, wait until every reliable reader has acknowledged what they
    sent. What a reader has not acknowledged can be sent again only while its writer lives: without
    this, a controller that stops first takes its last commands with it and the recorder's bag ends
    early."""
    if timeout <= 0.0:
        return
    for pub in list(node.publishers):
        left = max(0.0, deadline - time.monotonic())
        if not pub.wait_for_all_acked(rclpy.duration.Duration(seconds=left)):
            print(f'{node.get_name()}: not every reader acknowledged {pub.topic_name} within '
                  f'{timeout:g} s of the stop; a recorder may lack its last messages',
                  file=sys.stderr, flush=True)


def run_nodes(makers, args=None):
    """init / try / finally destroy_node() and try_shutdown(), as ros2/demos' demo_nodes_py, for
    the nodes that makers [(name, factory)] build, in one executor.

    SIGINT and SIGTERM only set a flag that the spin loop checks every 0.1 s: the executor is never
    interrupted in the middle of taking a message, so a node can still take what is queued and say
    its last word in on_shutdown() (the plant: zero volts; the recorder: close its bag). The nodes
    stop in the reverse order of makers: the first (a recorder) takes what the others said last.
    Returns the exit status: 2 when a node refused its parameters (the ones made before it stop).
    """
    names = ', '.join(name for name, _ in makers)
    try:
        timeout = delivery_timeout()
        kind = executor_kind()
        # rcl's own reading of a bad file is a traceback: read each one first, naming it
        load_parameter_files(params_file_arguments(sys.argv if args is None else args))
    except (ValueError, ParameterError) as exc:
        print(f'{names}: refusing to start: {exc}', file=sys.stderr, flush=True)
        return 2
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:   # what rcl refuses in the arguments themselves
        print(f'{names}: refusing to start: {exc}', file=sys.stderr, flush=True)
        return 2
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.append(signum))
    stop_with_the_parent()  # a child of fjedr-experiment or ros2 run dies with it (lifetime.py)
    nodes = []
    status = 0
    executor = None
    try:
        executor = make_executor(kind)
        for name, make_node in makers:
            try:
                node = make_node()
            except ParameterError as exc:
                print(f'{name}: refusing to start: {exc}', file=sys.stderr, flush=True)
                status = 2
                break
            nodes.append(node)
            executor.add_node(node)
            node.get_logger().info(f'spinning in {type(executor).__name__}')
        while not stop and status == 0:
            executor.spin_once(timeout_sec=0.1)
            # a node that stops itself (the recorder on a full disk) sets its exit_status
            status = next((n.exit_status for n in nodes if getattr(n, 'exit_status', None)), 0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        deadline = time.monotonic() + timeout
        for node in reversed(nodes):
            if hasattr(node, 'on_shutdown'):
                node.on_shutdown()
            wait_until_delivered(node, deadline, timeout)
            executor.remove_node(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return status
