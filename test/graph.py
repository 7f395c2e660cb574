"""Helpers for topic-level tests: real node processes in this test run's own ROS domain."""

import os
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from fjedr_ros.launch.processes import NodeProcess, stop_processes


def _claim_domain():
    """One domain per test run, so that parallel runs never hear each other: a lock per domain
    id under /tmp, held while this process lives (a domain taken from the pid alone once put two
    runs on one machine into one graph)."""
    import fcntl

    folder = Path('/tmp/fjedr_test_domains')
    folder.mkdir(exist_ok=True)
    for i in range(101):
        candidate = 1 + (os.getpid() + i) % 101
        lock = open(folder / f'{candidate}.lock', 'w')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        return candidate, lock
    raise RuntimeError('every ROS domain 1-101 is taken by another fjedr_ros test run')


# set before rclpy starts; FJEDR_TEST_DOMAIN_ID chooses one by hand
if os.environ.get('FJEDR_TEST_DOMAIN_ID'):
    DOMAIN_ID = int(os.environ['FJEDR_TEST_DOMAIN_ID'])
else:
    DOMAIN_ID, _DOMAIN_LOCK = _claim_domain()
os.environ['ROS_DOMAIN_ID'] = str(DOMAIN_ID)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


@contextmanager
def nodes(tmp_path, *specs):
    """Start node processes: specs are (module, [args...]); every one is stopped on the way out."""
    started = []
    try:
        for module, args in specs:
            log_path = Path(tmp_path) / f'{module}.log'
            with open(log_path, 'w') as log:
                proc = subprocess.Popen(
                    [sys.executable, '-m', f'fjedr_ros.nodes.{module}', *args],
                    stdout=log,
                    stderr=subprocess.STDOUT,
                    stdin=subprocess.DEVNULL,
                    start_new_session=True,
                )
            started.append(NodeProcess(module, proc, log_path))
        yield started
    finally:
        stop_processes(started)
        for p in started:
            assert p.process.poll() is not None, f'{p.name} was left running'


def ros_args(*param_files, node=None, sim_time=False, **params):
    """--ros-args for a node: parameter files, then `-p node:name:=value` overrides
    (node-qualified, because a node-specific value in a file beats an unqualified -p)."""
    if params and node is None:
        raise ValueError('name the node whose parameters these are')
    args = ['--ros-args']
    for f in param_files:
        args += ['--params-file', str(f)]
    if sim_time:
        args += ['-p', 'use_sim_time:=true']
    for k, v in params.items():
        args += ['-p', f'{node}:{k}:={v}']
    return args


def spin_until(node, condition, timeout=30.0, processes=(), heard=None):
    """Spin until condition() holds; on time-out the nodes' logs, and heard(): what this process
    had received (so that a message lost on the way can be told from a node that stopped)."""
    import rclpy

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.02)
        for p in processes:
            code = p.process.poll()
            assert code is None, f'{p.name} exited with {code}:\n{p.log_tail()}'
        if condition():
            return
    raise AssertionError(
        f'timed out after {timeout} s'
        + (f'; heard: {heard()}' if heard is not None else '')
        + '; node logs:\n'
        + '\n'.join(f'--- {p.name}\n{p.log_tail()}' for p in processes)
    )


def until_answered(node, publish, answered, processes=(), resend_every=1.0, timeout=30.0):
    """publish(), then spin until answered(); publish() again every resend_every s meanwhile, as
    the lock-step plant re-announces a sample. A node's first answers may go out before its writer
    has discovered our reader (volatile QoS: they are never sent), and a node answers a repeated
    sample."""
    deadline = time.monotonic() + timeout
    while True:
        publish()
        try:
            return spin_until(
                node, answered, min(resend_every, deadline - time.monotonic()), processes
            )
        except AssertionError:
            if time.monotonic() >= deadline:
                raise


def wait_matched(node, entities, timeout=30.0, processes=(), at_least=1):
    """Wait until every publisher has `at_least` subscribers and every subscription as many
    publishers (matched: the graph listing them is not enough, a volatile writer sends nothing
    to a reader it has not matched yet)."""

    def ok():
        return all(
            (
                e.get_subscription_count()
                if hasattr(e, 'get_subscription_count')
                else e.get_publisher_count()
            )
            >= at_least
            for e in entities
        )

    spin_until(node, ok, timeout, processes)


def wait_counts(node, expected, timeout=30.0, processes=()):
    """Wait until each topic has exactly (publishers, subscribers) in the graph, this node's own
    endpoints included: stale endpoints of nodes stopped by an earlier test must be gone first."""

    def ok():
        return all(
            (node.count_publishers(t), node.count_subscribers(t)) == counts
            for t, counts in expected.items()
        )

    try:
        spin_until(node, ok, timeout, processes)
    except AssertionError:
        seen = {t: (node.count_publishers(t), node.count_subscribers(t)) for t in expected}
        raise AssertionError(
            f'graph counts (publishers, subscribers) {seen}, expected {expected}'
        ) from None


class ParameterClient:
    """`ros2 param get/set` on a running node, through its parameter services."""

    def __init__(self, ros, node_name, processes=()):
        from rcl_interfaces.srv import GetParameters, SetParameters

        self.ros, self.processes = ros, processes
        self.set_client = ros.create_client(SetParameters, f'/{node_name}/set_parameters')
        self.get_client = ros.create_client(GetParameters, f'/{node_name}/get_parameters')
        spin_until(
            ros,
            lambda: self.set_client.service_is_ready() and self.get_client.service_is_ready(),
            processes=processes,
        )

    def call(self, client, request):
        # a response can be lost while the service's reply path is still being matched (a known
        # DDS discovery race): ask again after a while; these requests are idempotent
        for _ in range(6):
            future = client.call_async(request)
            try:
                spin_until(self.ros, future.done, timeout=5.0, processes=self.processes)
                return future.result()
            except AssertionError:
                client.remove_pending_request(future)
        raise AssertionError(f'{client.srv_name} never answered')

    def set(self, name, value):
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        request = SetParameters.Request(
            parameters=[Parameter(name, value=value).to_parameter_msg()]
        )
        return self.call(self.set_client, request).results[0]

    def get(self, name):
        from rcl_interfaces.srv import GetParameters

        return self.call(self.get_client, GetParameters.Request(names=[name])).values[0]


def experiment_command(out, duration, *extra, controller='fat', scenario='nominal'):
    """fjedr-experiment (the installed command) for one run, with --json and its --out."""
    return [
        str(Path(sys.executable).parent / 'fjedr-experiment'),
        '--controller',
        controller,
        '--scenario',
        scenario,
        '--duration',
        str(duration),
        '--json',
        '--out',
        str(out),
        *extra,
    ]


def run_node(module, args, env=None, timeout=60):
    """A node run to its end (one that is to refuse its input): its status, stdout and stderr."""
    return subprocess.run(
        [sys.executable, '-m', f'fjedr_ros.nodes.{module}', *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )


def real_time_status(code, text):
    """A real-time fjedr-experiment's exit status is 0, or 3 exactly when one of its runs says it
    was degraded (a hold, commands late in more than 5 % of the samples, ...; its --json line):
    returns whether it was. A loaded machine may degrade a real-time run; it must then say so."""
    import json

    line = [row for row in text.splitlines() if row.startswith('{')][-1]
    degraded = [r['degraded'] for r in json.loads(line)['runs'] if r['degraded']]
    assert code == (3 if degraded else 0), (code, degraded, text[-3000:])
    return bool(degraded)
