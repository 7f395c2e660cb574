"""fjedr-experiment: the paper's experiment over real topics, each node its own OS process.

    fjedr-experiment                       # both controllers, without and with the disturbance
    fjedr-experiment --controller fat --timing realtime --duration 20
    fjedr-experiment --container           # every node in one process (nodes/container.py)

ROS `launch` is not available here, so this script does its job: it validates the parameters,
starts every node with its parameter files in an isolated ROS_DOMAIN_ID (LOCALHOST discovery),
waits until every topic of the graph is matched, starts the plant, shows progress, and at the end
stops every process (SIGINT, then SIGTERM, then SIGKILL). If a node dies it names it, shows the
tail of its log and exits 1. Every run is recorded by the recorder node into a rosbag2 bag:
<out>/bags/<scenario>_<controller> (out: results/<date-time> unless --out), which fjedr-report
reads. It prints Table 1 beside the paper's values and, last, one JSON line.
"""
import argparse
import json
import os
import random
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from .core.config import (BRIDGE_NODE, CONTROLLER_NODES, EMULATOR_SECTION, FAT_NODE, METRICS_NODE,
                          PLANT_NODE, RECORDER_NODE, STORAGE_FORMATS, TRAJECTORY_NODE, ExperimentConfig,
                          build_trajectory, fourier_periods)
from .core.parameters import load_parameter_files
from .core.errors import ParameterError
from .core.simulation import effective_window
from .sim import CONTROLLERS, SCENARIOS, default_params, disturbance_overrides, params_dir
from .tables import format_table1_markdown

RIGS = ('simulator', 'emulator', 'serial')
GRACE_SIGINT = 5.0
GRACE_SIGTERM = 3.0
MATCH_TIMEOUT = 60.0
END_QUIET = 3.0        # s without new indexes after a real-time run's end: it is over
STALL_TIMEOUT = 60.0   # s without new indexes: the graph is stuck
RIG_START_TIMEOUT = 5.0   # s: a rig whose bridge reports an error and gives no sample by then


class LaunchError(RuntimeError):
    """The graph could not be run: a node died, or the graph did not connect."""


@dataclass
class NodeProcess:
    name: str
    process: subprocess.Popen
    log_path: Path

    def log_tail(self, lines=20):
        try:
            text = self.log_path.read_text(encoding='utf-8', errors='replace').splitlines()
        except OSError:
            return '(no log)'
        return '\n'.join(text[-lines:]) or '(empty log)'


@dataclass
class Run:
    scenario: str
    controller: str
    param_files: list
    timing: str
    duration: float
    joint_names: list
    sample_period: float
    bag: Path = None          # None: not recorded
    storage: str = 'mcap'
    rig: str = 'simulator'    # simulator: plant_simulator; emulator or serial: hardware_bridge
    rig_port: str = None      # the emulator's pseudo-terminal link
    truth_topic: str = None   # what the metrics node measures the error on
    container: bool = False   # every node in one process (fjedr_ros/nodes/container.py)
    processes: list = field(default_factory=list)
    wall_seconds: float = None     # from the start to the last indexes
    cpu_seconds: dict = None       # per node, over the same span


def cpu_seconds(pid):
    """User + system CPU time of a process so far (Linux /proc), or None where there is no /proc."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    except (OSError, ValueError, IndexError):
        return None


def cpu_snapshot(run):
    return {p.name: cpu_seconds(p.process.pid) for p in run.processes}


def stop_processes(processes):
    """SIGINT, then SIGTERM, then SIGKILL, each after a grace period; every process is reaped."""
    for sig, grace in ((signal.SIGINT, GRACE_SIGINT), (signal.SIGTERM, GRACE_SIGTERM), (signal.SIGKILL, 5.0)):
        alive = [p for p in processes if p.process.poll() is None]
        if not alive:
            return
        for p in alive:
            try:
                os.killpg(p.process.pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + grace
        while time.monotonic() < deadline and any(p.process.poll() is None for p in alive):
            time.sleep(0.05)


def _override_file(directory, overrides):
    path = Path(directory) / 'launcher_overrides.yaml'
    doc = {node: {'ros__parameters': values} for node, values in overrides.items() if values}
    path.write_text(yaml.safe_dump(doc, default_flow_style=None), encoding='utf-8')
    return path


def rig_param_files(rig, paths):
    """The user's parameter files, with the shipped rig files added where a rig run needs sections
    they lack (hardware_bridge; rig_emulator for the emulator)."""
    paths = [str(p) for p in paths]
    sections = set(load_parameter_files(paths).values)
    if rig != 'simulator' and BRIDGE_NODE not in sections:
        paths.append(str(params_dir() / 'rig.yaml'))
    if rig == 'emulator' and EMULATOR_SECTION not in sections:
        paths.append(str(params_dir() / 'rig_emulator.yaml'))
    return paths


def bridge_overrides(plant, duration, port):
    """The bridge runs the experiment the plant simulator would: its duration and disturbance."""
    if plant['disturbance.kind'] != 'none' and plant['disturbance.entry'] != 'command':
        raise ParameterError('--disturbance-entry', "is 'armature', which a rig cannot inject; the bridge adds "
                             "the disturbance to the command (entry 'command')")
    out = {k: plant[k] for k in ('disturbance.kind', 'disturbance.amplitude', 'disturbance.time',
                                 'disturbance.frequency')}
    out.update({'duration': duration, 'autostart': False})
    if port is not None:
        out['port'] = port
    return out


def plan_run(scenario, controller, args, base_paths, work_dir):
    """The parameter files of one run: the user's, then the launcher's overrides. Validated here,
    so that a bad parameter stops the launcher before any node starts."""
    base = ExperimentConfig.from_files(base_paths)
    plant = {'timing': args.timing, 'duration': float(args.duration), 'autostart': False}
    if scenario == 'nominal':
        plant['disturbance.kind'] = 'none'
    else:
        volts = args.disturbance if args.disturbance is not None else (
            60.0 if base.nodes[PLANT_NODE]['disturbance.kind'] == 'none' else None)
        plant.update(disturbance_overrides(base.n, volts, args.disturbance_time, args.disturbance_entry))
        plant.setdefault('disturbance.kind', base.nodes[PLANT_NODE]['disturbance.kind'])
    m = base.nodes[METRICS_NODE]
    start, end = effective_window((m['window_start'], m['window_end']), float(args.duration))
    overrides = {PLANT_NODE: plant, METRICS_NODE: {'window_start': start, 'window_end': end}}
    if controller == 'fat':
        # a 0 period means "the trajectory's": the FAT node cannot see the trajectory, we can
        periods = fourier_periods(base.nodes[FAT_NODE], build_trajectory(base.nodes[TRAJECTORY_NODE]))
        overrides[FAT_NODE] = {'fourier_period': [float(x) for x in periods]}
    run_dir = Path(work_dir) / 'logs' / f'{scenario}_{controller}'
    run_dir.mkdir(parents=True, exist_ok=True)
    files = [str(p) for p in base_paths] + [str(_override_file(run_dir, overrides))]
    config = ExperimentConfig.from_files(files)
    port = None
    if args.rig != 'simulator':
        port = str((run_dir / 'rig.pty').resolve()) if args.rig == 'emulator' else None
        overrides[BRIDGE_NODE] = bridge_overrides(config.nodes[PLANT_NODE], float(args.duration), port)
        files[-1] = str(_override_file(run_dir, overrides))
        config = ExperimentConfig.from_files(files)
    p = config.nodes[PLANT_NODE]
    bag = None if args.no_record else Path(work_dir) / 'bags' / f'{scenario}_{controller}'
    if bag is not None and bag.exists():
        raise ParameterError('--out', f'holds a bag {bag} already; the recorder does not overwrite: '
                             'choose another folder')
    sample_period = config.nodes[BRIDGE_NODE]['sample_period'] if args.rig != 'simulator' else p['sample_period']
    return Run(scenario, controller, files, args.timing, float(args.duration), p['joint_names'],
               sample_period, bag, args.storage, rig=args.rig, rig_port=port,
               truth_topic=config.nodes[METRICS_NODE]['joint_state_topic'], container=args.container), run_dir


def start_emulator(run, run_dir, env):
    """The device emulator for a run, a fresh board with the plant at rest; waits for its port."""
    cmd = [sys.executable, '-m', 'fjedr_ros.rig.emulator', '--port', run.rig_port,
           '--log', str(run_dir / 'rig_emulator_duty.jsonl')]
    for f in run.param_files:
        cmd += ['--params', f]
    log_path = run_dir / 'rig_emulator.log'
    with open(log_path, 'w', encoding='utf-8') as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env,
                                start_new_session=True)
    run.processes.append(NodeProcess('rig_emulator', proc, log_path))
    deadline = time.monotonic() + MATCH_TIMEOUT
    while not os.path.islink(run.rig_port):
        check_alive(run)
        if time.monotonic() > deadline:
            raise LaunchError(f'the device emulator did not open {run.rig_port}; its log ({log_path}):\n'
                              f'{run.processes[-1].log_tail()}')
        time.sleep(0.05)


def start_nodes(run, run_dir, env):
    plant = (PLANT_NODE, 'plant_simulator', False, []) if run.rig == 'simulator' else \
        (BRIDGE_NODE, 'hardware_bridge', False, [])
    if run.rig == 'emulator':
        start_emulator(run, run_dir, env)
    nodes = [plant, (TRAJECTORY_NODE, 'trajectory_generator', True, []),
             (CONTROLLER_NODES[run.controller], f'{run.controller}_controller', True, []),
             (METRICS_NODE, 'metrics', True, [])]
    if run.bag is not None:   # first, so that it sees every topic appear
        run.bag.parent.mkdir(parents=True, exist_ok=True)
        nodes.insert(0, (RECORDER_NODE, 'recorder', False,
                         # node-qualified: a node's own entry in a params file beats a plain -p
                         ['-p', f'{RECORDER_NODE}:output:={run.bag}', '-p', f'{RECORDER_NODE}:storage:={run.storage}']))
    if run.container:
        # one process: the recorder first, so that it is the last to stop (common.run_nodes)
        launch(run, run_dir, env, 'container', 'container', [n[0] for n in nodes], nodes)
    else:
        for node in nodes:
            launch(run, run_dir, env, node[0], node[1], [], [node])


def launch(run, run_dir, env, name, module, positional, nodes):
    """Start one process of the graph: the module's executable for these nodes, with the run's
    parameter files and each node's own -p arguments (node-qualified, so that one process can hold
    several nodes)."""
    cmd = [sys.executable, '-m', f'fjedr_ros.nodes.{module}', *positional, '--ros-args']
    for f in run.param_files:
        cmd += ['--params-file', f]
    for node_name, _, sim_time, extra in nodes:
        if sim_time:   # the plant is the graph's clock in both timings
            cmd += ['-p', f'{node_name}:use_sim_time:=true']
        cmd += extra
    log_path = run_dir / f'{name}.log'
    with open(log_path, 'w', encoding='utf-8') as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                env=env, start_new_session=True)
    run.processes.append(NodeProcess(name, proc, log_path))


def check_alive(run):
    for p in run.processes:
        code = p.process.poll()
        if code is not None:
            raise LaunchError(f'node {p.name} exited with status {code} during {run.controller}/{run.scenario}; '
                              f'the end of its log ({p.log_path}):\n{p.log_tail()}')


class Supervisor:
    """The launcher's own ROS node: checks the graph, starts the plant, follows the indexes."""

    def __init__(self):
        import rclpy
        from std_msgs.msg import Empty

        from fjedr_msgs.msg import Indexes

        from .nodes import common
        self.rclpy, self.common = rclpy, common
        rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node('fjedr_launcher')
        self.start_pub = self.node.create_publisher(Empty, common.START, common.DATA_QOS)
        self.empty = Empty
        self.latest = None
        self.node.create_subscription(Indexes, common.INDEXES, self._on_indexes, common.DATA_QOS)
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
        self.diagnostic_error = DiagnosticStatus.ERROR      # bytes in rclpy, as the message field
        self.bridge_error = None
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)

    def _on_indexes(self, msg):
        self.latest = msg

    def _on_diagnostics(self, msg):
        """The bridge's ERROR (its board not connected), to name when a rig run makes no progress."""
        for status in msg.status:
            if status.name.startswith(BRIDGE_NODE):
                self.bridge_error = status.message if status.level == self.diagnostic_error else None

    def expected_graph(self, run):
        """(topic, publishers, subscribers) once every node is up; the recorder adds one reader."""
        c = self.common
        rec = 0 if run.bag is None else 1
        measured_by_metrics = 1 if run.truth_topic == c.JOINT_STATES else 0
        topics = [(c.JOINT_STATES, 1, 1 + measured_by_metrics + rec), (c.ACTUATOR, 1, 1 + rec),
                  (c.REFERENCE, 1, 2 + rec), (c.START, 1, 1), (c.INDEXES, 1, 1 + rec), (c.CLOCK, 1, 1 + rec),
                  (f'/{CONTROLLER_NODES[run.controller]}/state', 1, rec)]
        if run.rig == 'simulator':
            topics.append((c.GROUND_TRUTH, 1, 1 - measured_by_metrics + rec))
        topics += [(c.voltage_command_topic(j), 1, 1 + rec) for j in run.joint_names]
        topics += [(c.applied_voltage_topic(j), 1, rec) for j in run.joint_names]
        return topics

    def wait_for_graph(self, run):
        deadline = time.monotonic() + MATCH_TIMEOUT
        missing = []
        while time.monotonic() < deadline:
            check_alive(run)
            self.rclpy.spin_once(self.node, timeout_sec=0.1)
            missing = [(t, p, s) for t, p, s in self.expected_graph(run)
                       if self.node.count_publishers(t) < p or self.node.count_subscribers(t) < s]
            if not missing and self.start_pub.get_subscription_count() >= 1:
                return
        what = ', '.join(f'{t} (publishers {self.node.count_publishers(t)}/{p}, subscribers '
                         f'{self.node.count_subscribers(t)}/{s})' for t, p, s in missing)
        raise LaunchError(f'the graph did not connect within {MATCH_TIMEOUT:g} s: {what}')

    def follow(self, run, progress):
        """Start the plant and spin until the metrics have the last sample; returns its Indexes.

        Never forever: in real time the last samples may be missed (a rig's reply lost), so once
        the run's time is past and the indexes stop coming for END_QUIET s the last ones are taken
        (and said); a graph that makes no progress for STALL_TIMEOUT s is an error."""
        self.latest = None
        last_ns = round(run.duration / run.sample_period) * round(run.sample_period * 1e9)
        cpu_before = cpu_snapshot(run)
        started = time.monotonic()
        next_start, next_report = 0.0, 0.0
        last_change, last_seen = 0.0, None
        while True:
            check_alive(run)
            now = time.monotonic() - started
            if self.latest is None and now >= next_start:
                self.start_pub.publish(self.empty())   # again until the plant answers; it starts once
                next_start = now + 0.5
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
            if self.latest is not last_seen:
                last_seen, last_change = self.latest, now
            t_ns = self.common.ns_from_time(self.latest.header.stamp) if self.latest else 0
            if run.timing == 'realtime' and self.latest is not None and now > run.duration \
                    and now - last_change > END_QUIET:
                print(f'\nfjedr-experiment: {run.controller}/{run.scenario}: the run ended at t = {t_ns * 1e-9:g} s '
                      f'of {run.duration:g} s (its last samples were missed); indexes up to there',
                      file=sys.stderr)
                return self._finish(run, started, cpu_before)
            if run.rig != 'simulator' and self.latest is None and now > RIG_START_TIMEOUT and self.bridge_error:
                raise LaunchError(f'{run.controller}/{run.scenario}: no sample after {RIG_START_TIMEOUT:g} s: '
                                  f'{BRIDGE_NODE} says: {self.bridge_error}')
            if now - last_change > STALL_TIMEOUT:
                raise LaunchError(f'{run.controller}/{run.scenario}: no progress for {STALL_TIMEOUT:g} s at '
                                  f't = {t_ns * 1e-9:g} s; see the node logs in {run.processes[0].log_path.parent}')
            if progress and now >= next_report:
                progress(run, t_ns * 1e-9, now)
                next_report = now + 1.0
            if self.latest is not None and t_ns >= last_ns:
                if progress:
                    progress(run, t_ns * 1e-9, now)
                return self._finish(run, started, cpu_before)

    def _finish(self, run, started, cpu_before):
        """The run's wall time and each node's CPU time over it (what bench/lockstep_graph.py reads)."""
        run.wall_seconds = time.monotonic() - started
        after = cpu_snapshot(run)
        run.cpu_seconds = {name: round(after[name] - cpu_before[name], 3) for name in after
                           if after[name] is not None and cpu_before.get(name) is not None}
        return self.latest

    def close(self):
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def indexes_from_msg(msg):
    from .core.metrics import INDEX_NAMES
    return {k: [float(x) for x in getattr(msg, k)] for k in INDEX_NAMES}


def _progress(run, t, wall):
    rate = t / wall if wall > 0 else 0.0
    line = f'{run.controller}/{run.scenario}: t = {t:6.2f} / {run.duration:g} s ({rate:6.3g}x real time)'
    done = t >= run.duration - 1e-9
    if sys.stderr.isatty():
        sys.stderr.write('\r' + line + ('\n' if done else ''))
    elif done or int(wall) % 10 == 0:
        sys.stderr.write(line + '\n')
    sys.stderr.flush()


def run_experiments(args, out_dir, progress=_progress):
    """Every (scenario, controller) run in turn; returns {scenario: {controller: indexes}}."""
    base_paths = rig_param_files(args.rig, args.params or default_params())
    # --domain-id, else the caller's ROS_DOMAIN_ID (a test run's own), else a random one
    env_domain = os.environ.get('ROS_DOMAIN_ID', '').strip()
    domain = (args.domain_id if args.domain_id is not None else
              int(env_domain) if env_domain.isdigit() else random.randint(1, 101))
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env = dict(os.environ)
    plans = [plan_run(s, c, args, base_paths, out_dir) for s in args.scenarios for c in args.controllers]
    supervisor = Supervisor()
    results = {}
    try:
        for run, run_dir in plans:
            start_nodes(run, run_dir, env)
            try:
                supervisor.wait_for_graph(run)
                msg = supervisor.follow(run, progress)
                results.setdefault(run.scenario, {})[run.controller] = indexes_from_msg(msg)
            finally:
                # the recorder last, so that it has every message the others sent
                stop_processes([p for p in run.processes if p.name != RECORDER_NODE])
                stop_processes([p for p in run.processes if p.name == RECORDER_NODE])
    finally:
        supervisor.close()
    runs = [{'scenario': run.scenario, 'controller': run.controller, 'wall_seconds': run.wall_seconds,
             'cpu_seconds': run.cpu_seconds} for run, _ in plans]
    return results, domain, [run.bag for run, _ in plans if run.bag is not None], runs


def build_parser():
    p = argparse.ArgumentParser(prog='fjedr-experiment', description=__doc__.split('\n\n')[0])
    p.add_argument('--controller', choices=CONTROLLERS + ('both',), default='both')
    p.add_argument('--params', action='append', metavar='FILE',
                   help='ROS 2 parameter file (repeatable; later files override; default: params/single_link.yaml)')
    p.add_argument('--timing', choices=('lockstep', 'realtime'),
                   help='lockstep (default with the simulator) or realtime (the only timing of a rig)')
    p.add_argument('--rig', choices=RIGS, default='simulator',
                   help='simulator: plant_simulator; emulator: hardware_bridge to fjedr-rig-emulator; '
                        'serial: hardware_bridge to the board on hardware_bridge.port (docs/hardware.md)')
    p.add_argument('--duration', type=float, default=30.0, metavar='S')
    p.add_argument('--scenario', choices=SCENARIOS + ('both',), default='both',
                   help='nominal (no disturbance), disturbance, or both')
    p.add_argument('--disturbance', type=float, metavar='VOLTS', help='step amplitude for the disturbance scenario')
    p.add_argument('--disturbance-time', type=float, metavar='S')
    p.add_argument('--disturbance-entry', choices=('armature', 'command'))
    p.add_argument('--out', metavar='DIR',
                   help='folder for the bags and node logs (default: results/<date-time>)')
    p.add_argument('--no-record', action='store_true', help='do not record bags')
    p.add_argument('--container', action='store_true',
                   help='run every node in one process, as a ROS 2 component container does: the fastest '
                        'lock-step graph; a fault in one node then stops them all (docs/lockstep_graph.md)')
    p.add_argument('--storage', choices=STORAGE_FORMATS, default='mcap', help='bag storage (default: mcap)')
    p.add_argument('--domain-id', type=int, metavar='N',
                   help='ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID if set, else a random one, 1-101)')
    return p


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if not args.duration > 0:
        parser.error('--duration must be positive')
    if args.rig != 'simulator' and args.timing == 'lockstep':
        parser.error(f'--timing lockstep is not possible with --rig {args.rig}: a rig runs in real time')
    args.timing = args.timing or ('lockstep' if args.rig == 'simulator' else 'realtime')
    args.controllers = CONTROLLERS if args.controller == 'both' else (args.controller,)
    args.scenarios = SCENARIOS if args.scenario == 'both' else (args.scenario,)
    out = Path(args.out) if args.out else Path('results') / time.strftime('%Y%m%d-%H%M%S')
    try:
        results, domain, bags, runs = run_experiments(args, out)
    except ParameterError as exc:
        print(f'fjedr-experiment: error: {exc}', file=sys.stderr)
        return 2
    except LaunchError as exc:
        print(f'\nfjedr-experiment: error: {exc}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('\nfjedr-experiment: interrupted; every node stopped', file=sys.stderr)
        return 130
    if set(results) == set(SCENARIOS) and all(set(r) == set(CONTROLLERS) for r in results.values()):
        print(f'Table 1 over the ROS graph ({args.timing}), indexes over the metrics window:')
        print(format_table1_markdown(results))
    print(f'node logs: {out / "logs"}' + (f'; bags: {out / "bags"}' if bags else ''), file=sys.stderr)
    print(json.dumps({'timing': args.timing, 'domain_id': domain, 'bags': [str(b) for b in bags],
                      'results': results, 'runs': runs}))
    return 0


if __name__ == '__main__':
    sys.exit(main())
