"""The runs of an experiment, planned before any node starts: each run's parameter files (the
user's, then the launcher's overrides, validated once) and the node processes it needs."""

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import yaml

from ..core.config import (BRIDGE_NODE, EMULATOR_SECTION, METRICS_NODE, controller_node,
                           PLANT_NODE, RECORDER_NODE, TRAJECTORY_NODE, ExperimentConfig)
from ..core.builders import build_trajectory
from ..core.controllers.plugin import controller_plugin
from ..core.errors import ParameterError
from ..core.parameters import load_parameter_files
from ..core.simulation import effective_window
from ..rig import require_command_entry
from ..study import (
    SCENARIOS,
    DisturbanceOptions,
    PathLike,
    params_dir,
    scenario_overrides,
)
from .processes import NodeProcess

RIGS = ('simulator', 'emulator', 'serial')
TIMINGS = ('lockstep', 'realtime')


@dataclass(frozen=True)
class ExperimentOptions:
    """What fjedr-experiment is asked to do (its command line, as a library call takes it)."""

    controllers: Optional[Tuple[str, ...]] = None  # None: every one the files give a section
    scenarios: Tuple[str, ...] = SCENARIOS
    params: Tuple[PathLike, ...] = ()  # empty: the shipped params/single_link.yaml
    timing: Optional[str] = None  # None: lockstep with the simulator, realtime on a rig
    rig: str = 'simulator'  # simulator: plant_simulator; emulator, serial: hardware_bridge
    duration: float = 30.0
    disturbance: DisturbanceOptions = DisturbanceOptions()
    record: bool = True
    storage: str = 'mcap'
    container: bool = False  # every node in one process (nodes/container.py)
    domain_id: Optional[int] = None  # None: $ROS_DOMAIN_ID if set, else a random one

    def __post_init__(self) -> None:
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
    storage: str = 'mcap'
    rig: str = 'simulator'
    rig_port: Optional[str] = None  # the emulator's pseudo-terminal link
    truth_topic: str = ''  # what the metrics node measures the error on
    container: bool = False
    processes: List[NodeProcess] = field(default_factory=list)
    wall_seconds: Optional[float] = None  # from the start to the last indexes
    cpu_seconds: Optional[Dict[str, float]] = None  # per node, over the same span

    @property
    def label(self) -> str:
        return f'{self.controller}/{self.scenario}'

    def node_commands(self) -> List[NodeCommand]:
        """The graph's nodes, the recorder first so that it sees every topic appear."""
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
        cmd = [
            sys.executable,
            '-m',
            'fjedr_ros.cli.rig_emulator',
            '--port',
            str(self.rig_port),
            '--log',
            str(self.run_dir / 'rig_emulator_duty.jsonl'),
        ]
        for f in self.param_files:
            cmd += ['--params', f]
        return cmd


def rig_param_files(rig: str, paths: Sequence[PathLike]) -> List[str]:
    """The user's parameter files, with the shipped rig files added where a rig run needs sections
    they lack (hardware_bridge; rig_emulator for the emulator)."""
    files = [str(p) for p in paths]
    sections = set(load_parameter_files(files).values)
    if rig != 'simulator' and BRIDGE_NODE not in sections:
        files.append(str(params_dir() / 'rig.yaml'))
    if rig == 'emulator' and EMULATOR_SECTION not in sections:
        files.append(str(params_dir() / 'rig_emulator.yaml'))
    return files


def bridge_overrides(
    plant: Dict[str, Any], duration: float, port: Optional[str]
) -> Dict[str, Any]:
    """The bridge runs the experiment the plant simulator would: its duration and disturbance."""
    require_command_entry(plant, '--disturbance-entry')
    out = {
        k: plant[k]
        for k in (
            'disturbance.kind',
            'disturbance.amplitude',
            'disturbance.time',
            'disturbance.frequency',
        )
    }
    out.update({'duration': duration, 'autostart': False})
    if port is not None:
        out['port'] = port
    return out


class _PlainDumper(yaml.SafeDumper):
    """YAML without anchors and aliases: rcl's parameter-file parser refuses them."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def _override_file(directory: Path, overrides: Dict[str, Dict[str, Any]]) -> Path:
    path = directory / 'launcher_overrides.yaml'
    doc = {node: {'ros__parameters': values} for node, values in overrides.items() if values}
    path.write_text(yaml.dump(doc, Dumper=_PlainDumper, default_flow_style=None), encoding='utf-8')
    return path


def plan_run(
    options: ExperimentOptions,
    scenario: str,
    controller: str,
    base: ExperimentConfig,
    base_paths: Sequence[str],
    work_dir: Path,
) -> RunPlan:
    """One run's parameter files: the user's, then the launcher's overrides, validated once (here,
    so that a bad parameter stops the launcher before any node starts).

    Raises:
        ParameterError: a parameter, an option, or an existing bag folder.
    """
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
    if ctrl:
        overrides[plugin.node] = ctrl
    run_dir = Path(work_dir) / 'logs' / f'{scenario}_{controller}'
    run_dir.mkdir(parents=True, exist_ok=True)
    port = None
    if options.rig != 'simulator':
        port = str((run_dir / 'rig.pty').resolve()) if options.rig == 'emulator' else None
        overrides[BRIDGE_NODE] = bridge_overrides(
            {**base.nodes[PLANT_NODE], **plant}, float(options.duration), port
        )
        overrides[BRIDGE_NODE]['command_sources'] = sources
    files = [str(p) for p in base_paths] + [str(_override_file(run_dir, overrides))]
    config = base.with_overrides(overrides, files[-1])   # errors name the override file
    p = config.nodes[PLANT_NODE]
    bag = Path(work_dir) / 'bags' / f'{scenario}_{controller}' if options.record else None
    if bag is not None and bag.exists():
        raise ParameterError(
            '--out',
            f'holds a bag {bag} already; the recorder does not overwrite: choose another folder',
        )
    sample_period = (
        config.nodes[BRIDGE_NODE]['sample_period']
        if options.rig != 'simulator'
        else p['sample_period']
    )
    return RunPlan(
        scenario=scenario,
        controller=controller,
        param_files=files,
        timing=options.effective_timing,
        duration=float(options.duration),
        joint_names=list(p['joint_names']),
        sample_period=sample_period,
        run_dir=run_dir,
        bag=bag,
        storage=options.storage,
        rig=options.rig,
        rig_port=port,
        truth_topic=config.nodes[METRICS_NODE]['joint_state_topic'],
        container=options.container,
    )


def plan_experiment(
    options: ExperimentOptions, work_dir: Path, default_params: Sequence[PathLike]
) -> List[RunPlan]:
    """Every (scenario, controller) run of the options, in order."""
    base_paths = rig_param_files(options.rig, options.params or default_params)
    base = ExperimentConfig.from_files(base_paths)
    controllers = options.controllers or base.controllers
    for c in controllers:
        base.controller_params(c)  # a controller without its section stops here, named
    return [
        plan_run(options, s, c, base, base_paths, work_dir)
        for s in options.scenarios
        for c in controllers
    ]
