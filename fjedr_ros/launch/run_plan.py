"""One planned run of an experiment: its parameter files, its nodes and the processes they run
as, and the endpoints its graph must show before it starts (plan.py plans them)."""

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, NamedTuple, Optional, Sequence, Tuple


from ..core.config import (
    BRIDGE_NODE,
    LIVE_VIEW_NODE,
    METRICS_NODE,
    controller_node,
    PLANT_NODE,
    RECORDER_NODE,
    TRAJECTORY_NODE,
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
from .processes import NodeProcess
from .two_machines import side_of

RIGS = ('simulator', 'emulator', 'firmware', 'serial')
# the rigs whose board this launcher runs too, on a pseudo-terminal: fjedr-rig-emulator, or the
# reference firmware on simavr (fjedr-rig-firmware)
STAND_IN_BOARDS = {'emulator': 'rig_emulator', 'firmware': 'rig_firmware'}
TIMINGS = ('lockstep', 'realtime')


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
            recorded = [*plant_out, REFERENCE, INDEXES, START, *commands, f'/{ctrl}/state']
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
