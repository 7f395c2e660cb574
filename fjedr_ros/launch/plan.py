"""The runs of an experiment, planned before any node starts: each run's parameter files (the
user's, then the launcher's overrides, validated once) and the node processes it needs."""

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, NamedTuple, Optional, Sequence, Set, Tuple


from ..recording.packages import ament_share
from ..core.config import (
    BRIDGE_NODE,
    LIVE_VIEW_NODE,
    METRICS_NODE,
    controller_node,
    PLANT_NODE,
    RECORDER_NODE,
    TRAJECTORY_NODE,
    ExperimentConfig,
)
from ..core.builders import build_trajectory
from ..core.controllers.plugin import controller_plugin
from ..core.errors import ParameterError
from ..core.simulation import effective_window
from ..studies.paper import (
    SCENARIOS,
    DisturbanceOptions,
    PathLike,
    scenario_overrides,
)
from ..recording.topics import (
    ACTUATOR,
    CLOCK,
    GROUND_TRUTH,
    INDEXES,
    JOINT_STATES,
    MOTOR_STATES,
    READY,
    REFERENCE,
    START,
    applied_voltage_topic,
    voltage_command_topic,
)
from ..rig import firmware_rig
from .processes import NodeProcess
from .rig_files import bridge_overrides, override_file, rig_param_files
from .two_machines import SIDES, run_identity, side_of

RIGS = ('simulator', 'emulator', 'firmware', 'serial')
# the rigs whose board this launcher runs too, on a pseudo-terminal: fjedr-rig-emulator, or the
# reference firmware on simavr (fjedr-rig-firmware)
STAND_IN_BOARDS = {'emulator': 'rig_emulator', 'firmware': 'rig_firmware'}
TIMINGS = ('lockstep', 'realtime')
# Which half of the graph this launcher runs: every node here (all), or on two machines the rig's
# PC (the plant simulator or the hardware bridge, and the device emulator) and the control
# machine (trajectory, controller, metrics, recorder). docs/two_machines.md


@dataclass(frozen=True)
class ExperimentOptions:
    """What fjedr-experiment is asked to do (its command line, as a library call takes it)."""

    controllers: Optional[Tuple[str, ...]] = None  # None: every one the files give a section
    scenarios: Tuple[str, ...] = SCENARIOS
    params: Tuple[PathLike, ...] = ()  # empty: the shipped params/single_link.yaml
    timing: Optional[str] = None  # None: lockstep with the simulator, realtime on a rig
    rig: str = (
        'simulator'  # simulator: plant_simulator; emulator, firmware, serial: hardware_bridge
    )
    firmware: PathLike = 'firmware/build'  # --rig firmware: the ELF and the simavr harness
    duration: float = 30.0
    disturbance: DisturbanceOptions = DisturbanceOptions()
    record: bool = True
    live: Optional[int] = None  # the live view's port (nodes/live_view.py); None: no live view
    storage: str = 'mcap'
    container: bool = False  # every node in one process (nodes/container.py)
    domain_id: Optional[int] = None  # None: $ROS_DOMAIN_ID if set, else a random one
    side: str = 'all'
    peers: Tuple[str, ...] = ()  # ROS_STATIC_PEERS of a side; empty: multicast on the subnet
    graph_timeout: float = 60.0  # s to wait for the whole graph (on two machines: the other side)

    def __post_init__(self) -> None:
        if self.side not in SIDES:
            raise ParameterError('--side', f'must be one of {", ".join(SIDES)}, not {self.side!r}')
        if self.peers and self.side == 'all':
            raise ParameterError(
                '--peer',
                'names the other machine of a two-machine run: give --side rig or --side control',
            )
        for peer in self.peers:
            if not peer.strip() or ';' in peer or any(c.isspace() for c in peer):
                raise ParameterError(
                    '--peer', f'must be one host name or address per --peer, not {peer!r}'
                )
        if not self.graph_timeout > 0:
            raise ParameterError(
                '--graph-timeout', f'must be positive, not {self.graph_timeout:g}'
            )
        if not self.duration > 0:
            raise ParameterError('--duration', f'must be positive, not {self.duration:g}')
        if self.rig not in RIGS:
            raise ParameterError('--rig', f'must be one of {", ".join(RIGS)}, not {self.rig!r}')
        if self.rig != 'simulator' and self.timing == 'lockstep':
            raise ParameterError(
                '--timing',
                f'lockstep is not possible with --rig {self.rig}: a rig runs in real time',
            )

    @property
    def effective_timing(self) -> str:
        return self.timing or ('lockstep' if self.rig == 'simulator' else 'realtime')


@dataclass(frozen=True)
class NodeCommand:
    """One node of a run: its ROS node name, its module under fjedr_ros.nodes, whether it
    runs on the plant's clock, and its own node-qualified -p arguments."""

    node: str
    module: str
    sim_time: bool = False
    extra_args: Tuple[str, ...] = ()


PUBLISHER, SUBSCRIPTION = 'publisher', 'subscription'


class Endpoint(NamedTuple):
    topic: str
    kind: str  # PUBLISHER or SUBSCRIPTION
    node: str

    def __str__(self) -> str:
        return f"{self.node}'s {self.kind} on {self.topic}"


@dataclass
class RunPlan:
    scenario: str
    controller: str
    param_files: List[str]
    timing: str
    duration: float
    joint_names: List[str]
    sample_period: float
    run_dir: Path
    bag: Optional[Path] = None  # None: not recorded
    live_port: Optional[int] = None  # the live view's port; None: none
    storage: str = 'mcap'
    rig: str = 'simulator'
    rig_port: Optional[str] = None  # the emulator's pseudo-terminal link
    firmware_dir: Optional[Path] = None  # --rig firmware: its build folder
    truth_topic: str = ''  # what the metrics node measures the error on
    container: bool = False
    side: str = 'all'
    identity: Dict[str, Any] = field(default_factory=dict)  # two sides must run the same
    processes: List[NodeProcess] = field(default_factory=list)
    wall_seconds: Optional[float] = None  # from the start to the last indexes
    cpu_seconds: Optional[Dict[str, float]] = None  # per node, over the same span

    @property
    def label(self) -> str:
        return f'{self.controller}/{self.scenario}'

    def node_commands(self) -> List[NodeCommand]:
        """This side's nodes of the graph, the recorder first so that it sees every topic
        appear."""
        return [n for n in self.graph_nodes() if self.side in ('all', side_of(n.node))]

    @property
    def runs_emulator(self) -> bool:
        """This side runs the board as well (the emulator, or the firmware on simavr)."""
        return self.rig in STAND_IN_BOARDS and self.side in ('all', 'rig')

    @property
    def records_here(self) -> bool:
        return self.bag is not None and self.side in ('all', 'control')

    def endpoints(self) -> List[Endpoint]:
        """Every node's publishers and subscriptions that the run needs, named by node: the graph
        is connected when each machine's view has all of them (counts alone were met by one
        side's own readers while the other side had not yet seen them)."""
        plant = PLANT_NODE if self.rig == 'simulator' else BRIDGE_NODE
        ctrl = controller_node(self.controller)
        commands = [voltage_command_topic(j) for j in self.joint_names]
        applied = [applied_voltage_topic(j) for j in self.joint_names]
        truth = [GROUND_TRUTH] if self.rig == 'simulator' else []
        plant_out = [JOINT_STATES, MOTOR_STATES, ACTUATOR, CLOCK, *applied, *truth]
        wanted = [
            (plant, PUBLISHER, plant_out),
            (plant, SUBSCRIPTION, [START, READY, *commands]),
            (TRAJECTORY_NODE, PUBLISHER, [REFERENCE]),
            (TRAJECTORY_NODE, SUBSCRIPTION, [CLOCK]),
            (ctrl, PUBLISHER, [*commands, f'/{ctrl}/state', READY]),
            (ctrl, SUBSCRIPTION, [JOINT_STATES, REFERENCE, CLOCK]),
            (METRICS_NODE, PUBLISHER, [INDEXES, READY]),
            (METRICS_NODE, SUBSCRIPTION, [self.truth_topic, ACTUATOR, REFERENCE, CLOCK]),
        ]
        if self.bag is not None:
            recorded = [*plant_out, REFERENCE, INDEXES, *commands, f'/{ctrl}/state']
            wanted.append((RECORDER_NODE, SUBSCRIPTION, recorded))
        return [Endpoint(t, kind, node) for node, kind, topics in wanted for t in topics]

    def graph_nodes(self) -> List[NodeCommand]:
        """Every node of the run's graph, on whichever side."""
        plant = (
            NodeCommand(PLANT_NODE, 'plant_simulator')
            if self.rig == 'simulator'
            else NodeCommand(BRIDGE_NODE, 'hardware_bridge')
        )
        nodes = [
            plant,
            NodeCommand(TRAJECTORY_NODE, 'trajectory_generator', True),
            # the generic controller node, told its kind (node-qualified: in a container too)
            NodeCommand(
                controller_node(self.controller),
                'controller',
                True,
                ('-p', f'{controller_node(self.controller)}:kind:={self.controller}'),
            ),
            NodeCommand(METRICS_NODE, 'metrics', True),
        ]
        if self.bag is not None:
            # node-qualified: a node's own entry in a params file beats a plain -p
            nodes.insert(
                0,
                NodeCommand(
                    RECORDER_NODE,
                    'recorder',
                    False,
                    (
                        '-p',
                        f'{RECORDER_NODE}:output:={self.bag}',
                        '-p',
                        f'{RECORDER_NODE}:storage:={self.storage}',
                    ),
                ),
            )
        if self.live_port is not None:
            # outside the loop: no endpoint of the run waits for it (endpoints() leaves it out)
            nodes.append(
                NodeCommand(
                    LIVE_VIEW_NODE,
                    'live_view',
                    False,
                    ('-p', f'{LIVE_VIEW_NODE}:port:={self.live_port}'),
                )
            )
        return nodes

    def command(
        self, module: str, positional: Sequence[str], nodes: Sequence[NodeCommand]
    ) -> List[str]:
        """The command line of one process: the module's executable for these nodes, with the run's
        parameter files and each node's own -p arguments."""
        cmd = [sys.executable, '-m', f'fjedr_ros.nodes.{module}', *positional, '--ros-args']
        for f in self.param_files:
            cmd += ['--params-file', f]
        for n in nodes:
            if n.sim_time:  # the plant is the graph's clock in both timings
                cmd += ['-p', f'{n.node}:use_sim_time:=true']
            cmd += list(n.extra_args)
        return cmd

    def emulator_command(self) -> List[str]:
        if self.rig == 'firmware':
            cmd = [
                sys.executable,
                '-m',
                'fjedr_ros.cli.rig_firmware',
                '--port',
                str(self.rig_port),
                '--truth',
                str(self.run_dir / 'rig_firmware_truth.jsonl'),
            ]
            cmd += ['--firmware', str(self.firmware_dir)]
            for f in self.param_files:
                cmd += ['--params', f]
            return cmd
        cmd = [
            sys.executable,
            '-m',
            'fjedr_ros.cli.rig_emulator',
            '--port',
            str(self.rig_port),
            '--log',
            str(self.run_dir / 'rig_emulator_duty.jsonl'),
            '--truth',
            str(self.run_dir / 'rig_emulator_truth.jsonl'),
        ]
        for f in self.param_files:
            cmd += ['--params', f]
        return cmd


def firmware_build(folder: PathLike) -> Path:
    """The firmware's build folder, absolute; ParameterError (naming --firmware) without its ELF
    and harness."""
    missing = firmware_rig.missing_build(folder)
    if missing:
        raise ParameterError('--firmware', missing)
    return Path(folder).resolve()


def plan_run(
    options: ExperimentOptions,
    scenario: str,
    controller: str,
    base: ExperimentConfig,
    base_paths: Sequence[str],
    work_dir: Path,
) -> RunPlan:
    """One run's parameter files: the user's, then the launcher's overrides, validated once (here,
    so that a bad parameter stops the launcher before any node starts); its log folder made.

    Raises:
        ParameterError: a parameter, an option, or an existing bag folder.
    """
    run_dir = Path(work_dir) / 'logs' / f'{scenario}_{controller}'
    run_dir.mkdir(parents=True, exist_ok=True)
    port = str((run_dir / 'rig.pty').resolve()) if options.rig in STAND_IN_BOARDS else None
    overrides = run_overrides(options, scenario, controller, base, port)
    files = [str(p) for p in base_paths] + [str(override_file(run_dir, overrides))]
    config = base.with_overrides(overrides, files[-1])  # errors name the override file
    p = config.nodes[PLANT_NODE]
    bag = Path(work_dir) / 'bags' / f'{scenario}_{controller}' if options.record else None
    if bag is not None and bag.exists() and options.side != 'rig':
        raise ParameterError(
            '--out',
            f'holds a bag {bag} already; the recorder does not overwrite: choose another folder',
        )
    sample_period = (
        config.nodes[BRIDGE_NODE]['sample_period']
        if options.rig != 'simulator'
        else p['sample_period']
    )
    run = RunPlan(
        scenario=scenario,
        controller=controller,
        param_files=files,
        timing=options.effective_timing,
        duration=float(options.duration),
        joint_names=list(p['joint_names']),
        sample_period=sample_period,
        run_dir=run_dir,
        bag=bag,
        live_port=options.live,
        storage=options.storage,
        rig=options.rig,
        rig_port=port,
        firmware_dir=firmware_build(options.firmware) if options.rig == 'firmware' else None,
        truth_topic=config.nodes[METRICS_NODE]['joint_state_topic'],
        container=options.container,
        side=options.side,
        identity=run_identity(
            scenario, controller, options.effective_timing, float(options.duration), config
        ),
    )
    # the readers the plant's (or bridge's) first sample waits for: the run's, which its own
    # graph may not list yet on two machines (core/start_readers.py)
    actuator = PLANT_NODE if options.rig == 'simulator' else BRIDGE_NODE
    overrides[actuator]['start_readers'] = start_readers(run.endpoints())
    # and for the readers' side of those matches, which only the readers' nodes see
    overrides[actuator]['start_after'] = ready_nodes(run.endpoints())
    run.param_files[-1] = str(override_file(run_dir, overrides))
    config = base.with_overrides(overrides, run.param_files[-1])
    run.identity = run_identity(
        scenario, controller, options.effective_timing, float(options.duration), config
    )
    return run


def ready_nodes(endpoints: Sequence[Endpoint]) -> List[str]:
    """The nodes that say on READY when their readers have matched (nodes/readiness.py)."""
    return sorted({e.node for e in endpoints if e.kind == PUBLISHER and e.topic == READY})


def start_readers(endpoints: Sequence[Endpoint]) -> List[str]:
    """TOPIC=COUNT for every topic the run's nodes subscribe to: how many of them do."""
    readers: Dict[str, Set[str]] = {}
    for e in endpoints:
        if e.kind == SUBSCRIPTION:
            readers.setdefault(e.topic, set()).add(e.node)
    return [f'{topic}={len(nodes)}' for topic, nodes in sorted(readers.items())]


def run_overrides(
    options: ExperimentOptions,
    scenario: str,
    controller: str,
    base: ExperimentConfig,
    rig_port: Optional[str],
) -> Dict[str, Dict[str, Any]]:
    """What the launcher sets over the user's files for one run, per node: the plant's timing,
    duration, scenario and command sources, the metrics' window, the controller's and the
    trajectory's real-time settings, the bridge's (on a rig)."""
    plant: Dict[str, Any] = {
        'timing': options.effective_timing,
        'duration': float(options.duration),
        'autostart': False,
    }
    plant.update(scenario_overrides(base, scenario, options.disturbance))
    m = base.nodes[METRICS_NODE]
    start, end = effective_window((m['window_start'], m['window_end']), float(options.duration))
    overrides: Dict[str, Dict[str, Any]] = {
        PLANT_NODE: plant,
        METRICS_NODE: {'window_start': start, 'window_end': end},
    }
    plugin = controller_plugin(controller)
    # only this run's controller drives the actuator (core/command_sources.py)
    sources = [f'/{plugin.node}']
    plant['command_sources'] = sources
    ctrl = _controller_overrides(options, controller, base)
    if options.effective_timing == 'realtime':
        overrides[TRAJECTORY_NODE] = {'loop_reliability': 'best_effort'}
    if ctrl:
        overrides[plugin.node] = ctrl
    if options.rig != 'simulator':
        overrides[BRIDGE_NODE] = bridge_overrides(
            {**base.nodes[PLANT_NODE], **plant}, float(options.duration), rig_port
        )
        overrides[BRIDGE_NODE]['command_sources'] = sources
    return overrides


def _controller_overrides(
    options: ExperimentOptions, controller: str, base: ExperimentConfig
) -> Dict[str, Any]:
    plugin = controller_plugin(controller)
    ctrl: Dict[str, Any] = {}
    if plugin.node_overrides is not None:
        # what only the trajectory gives (the FAT's period 0): the node cannot see it, we can
        ctrl.update(
            plugin.node_overrides(
                base.controller_params(controller), build_trajectory(base.nodes[TRAJECTORY_NODE])
            )
        )
    if options.effective_timing == 'realtime':
        # a command computed later than one sample is never sent (nodes/controller.py)
        clock = BRIDGE_NODE if options.rig != 'simulator' else PLANT_NODE
        ctrl['step_deadline'] = float(base.nodes[clock]['sample_period'])
        # a state later than the plant waits for a command is not answered (core/arrival.py)
        ctrl['arrival_limit'] = float(base.nodes[clock]['command_timeout'])
        ctrl['loop_reliability'] = 'best_effort'  # nodes/qos.py REALTIME_LOOP_QOS says why
    return ctrl


def plan_experiment(
    options: ExperimentOptions, work_dir: Path, default_params: Sequence[PathLike]
) -> List[RunPlan]:
    """Every (scenario, controller) run of the options, in order."""
    base_paths = rig_param_files(options.rig, options.params or default_params)
    base = ExperimentConfig.from_files(base_paths, package_share=ament_share)
    controllers = options.controllers or base.controllers
    for c in controllers:
        base.controller_params(c)  # a controller without its section stops here, named
    return [
        plan_run(options, s, c, base, base_paths, work_dir)
        for s in options.scenarios
        for c in controllers
    ]
