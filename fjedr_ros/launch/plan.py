"""The runs of an experiment, planned before any node starts: each run's parameter files (the
user's, then the launcher's overrides, validated once) and the node processes it needs."""

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Set, Tuple


from ..recording.packages import ament_share
from ..core.config import (
    BRIDGE_NODE,
    METRICS_NODE,
    PLANT_NODE,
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
    READY,
)
from ..rig import firmware_rig
from .rig_files import bridge_overrides, override_file, rig_param_files
from .two_machines import SIDES, run_identity
from .run_plan import PUBLISHER, RIGS, STAND_IN_BOARDS, SUBSCRIPTION, Endpoint, RunPlan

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
    bag = _new_bag(options, Path(work_dir), scenario, controller)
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
    _wait_for_the_runs_readers(run, options, base, overrides)
    return run


def _new_bag(
    options: ExperimentOptions, work_dir: Path, scenario: str, controller: str
) -> Optional[Path]:
    """Where the run's bag goes (None: not recorded); ParameterError if one is there."""
    if not options.record:
        return None
    bag = work_dir / 'bags' / f'{scenario}_{controller}'
    if bag.exists() and options.side != 'rig':
        raise ParameterError(
            '--out',
            f'holds a bag {bag} already; the recorder does not overwrite: choose another folder',
        )
    return bag


def _wait_for_the_runs_readers(
    run: RunPlan, options: ExperimentOptions, base: ExperimentConfig, overrides: Dict[str, Any]
) -> None:
    """The plant's (or bridge's) first sample waits for the run's readers, which its own graph
    may not list yet on two machines (core/start_readers.py), and for the readers' side of those
    matches, which only the readers' nodes see: written into the run's override file."""
    actuator = PLANT_NODE if options.rig == 'simulator' else BRIDGE_NODE
    overrides[actuator]['start_readers'] = start_readers(run.endpoints())
    overrides[actuator]['start_after'] = ready_nodes(run.endpoints())
    run.param_files[-1] = str(override_file(run.run_dir, overrides))
    config = base.with_overrides(overrides, run.param_files[-1])
    run.identity = run_identity(
        run.scenario, run.controller, options.effective_timing, float(options.duration), config
    )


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
