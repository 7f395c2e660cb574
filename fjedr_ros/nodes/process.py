"""A node process's life: its executor, init and shutdown as ros2/demos' demo_nodes_py, its
signals, the wait for its readers' acknowledgements, and dying with its launcher."""

import math
import os
import signal
import sys
import time

import rclpy
import rclpy.duration
import rclpy.executors
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions

from ..core.errors import ParameterError
from ..core.lifetime import stop_with_the_parent
from .parameter_bridge import read_process_files
from .rclpy_private import RCLError

EXECUTORS = ('events', 'single')


def executor_kind():
    """FJEDR_EXECUTOR (events, the default, or single); ValueError naming it otherwise."""
    text = os.environ.get('FJEDR_EXECUTOR', '').strip() or 'events'
    if text not in EXECUTORS:
        raise ValueError(
            f"environment variable FJEDR_EXECUTOR is '{text}': give one of {', '.join(EXECUTORS)}"
        )
    return text


def make_executor(kind='events'):
    """rclpy's EventsExecutor (experimental in Jazzy, C++): it halves the CPU each message costs a
    node against the SingleThreadedExecutor, which FJEDR_EXECUTOR=single brings back
    (docs/lockstep_graph.md has both, measured)."""
    if kind != 'single':
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:  # an rclpy older than the pinned Jazzy 7.1.6 may lack it
            pass
        else:
            return EventsExecutor()
    return rclpy.executors.SingleThreadedExecutor()


def run_node(make_node, name, args=None):
    """One node in its process (each node executable's main())."""
    return run_nodes([(name, make_node)], args)


# How long a stopping process waits, over all its nodes, for its reliable readers to acknowledge
# what it published (well within the launcher's SIGINT grace period); FJEDR_DELIVERY_TIMEOUT
# sets it.
DELIVERY_TIMEOUT = 3.0
DELIVERY_TIMEOUT_MAX = 60.0


def delivery_timeout():
    """FJEDR_DELIVERY_TIMEOUT in seconds (0: do not wait), else DELIVERY_TIMEOUT; ValueError
    naming it."""
    text = os.environ.get('FJEDR_DELIVERY_TIMEOUT', '').strip()
    if not text:
        return DELIVERY_TIMEOUT
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.0 <= value <= DELIVERY_TIMEOUT_MAX:
        raise ValueError(
            f"environment variable FJEDR_DELIVERY_TIMEOUT is '{text}': give the seconds a "
            "stopping node waits for its readers' acknowledgements, from 0 to "
            f'{DELIVERY_TIMEOUT_MAX:g}'
        )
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
            print(
                f'{node.get_name()}: not every reader acknowledged {pub.topic_name} within '
                f'{timeout:g} s of the stop; a recorder may lack its last messages',
                file=sys.stderr,
                flush=True,
            )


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
        read_process_files(sys.argv if args is None else args)
    except (ValueError, ParameterError) as exc:
        print(f'{names}: refusing to start: {exc}', file=sys.stderr, flush=True)
        return 2
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:  # what rcl refuses in the arguments themselves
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
            if executor is not None:
                executor.remove_node(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return status
