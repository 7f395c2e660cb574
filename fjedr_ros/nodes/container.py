"""container: several fjedr_ros nodes in one process, as a component container holds them.

    ros2 run fjedr_ros container recorder plant_simulator trajectory_generator fat_controller
    metrics \\
        --ros-args --params-file params/single_link.yaml -p metrics:use_sim_time:=true ...

Each node keeps its name, its parameters (from the files' sections; on the command line qualify
them with the node's name, `-p node:name:=value`), its topics and its behaviour; they share one
executor. Their messages to each other do not leave the process, which is what makes a lock-step
graph fast (docs/lockstep_graph.md: the same nodes in one process need about a third of the CPU
they need as processes). The price: they share one Python interpreter, and an exception in
any node stops them all (the nodes still stop in order: the plant applies zero volts). Run the
nodes as separate processes to test a fault in one of them.

The nodes are made in the order given and stop in the reverse order, so a recorder named first
sees every topic appear and takes what the others said last. A node that refuses its parameters
stops the container with status 2, naming the parameter.
"""

import functools
import sys
from typing import Callable, Dict

from rclpy.utilities import remove_ros_args

from ..core.config import BRIDGE_NODE, LIVE_VIEW_NODE, METRICS_NODE, PLANT_NODE, RECORDER_NODE
from ..core.config import TRAJECTORY_NODE
from ..core.controllers.plugin import registry
from .process import run_nodes

USAGE = 'usage: container NODE [NODE ...] [--ros-args ...]'


def factories():
    """Node name (the same as its executable's; a controller's is `<kind>_controller`, for every
    registered controller) -> what makes it."""
    from .controller import ControllerNode
    from .hardware_bridge import HardwareBridge
    from .live_view import LiveView
    from .metrics import Metrics
    from .plant_simulator import PlantSimulator
    from .recorder import Recorder
    from .trajectory_generator import TrajectoryGenerator

    made: Dict[str, Callable[[], object]] = {
        PLANT_NODE: PlantSimulator,
        BRIDGE_NODE: HardwareBridge,
        TRAJECTORY_NODE: TrajectoryGenerator,
        METRICS_NODE: Metrics,
        RECORDER_NODE: Recorder,
        LIVE_VIEW_NODE: LiveView,
    }
    for kind, plugin in registry().plugins.items():
        made[plugin.node] = functools.partial(ControllerNode, kind)
    return made


def main(args=None):
    argv = sys.argv if args is None else args
    names = remove_ros_args(argv)[1:]
    known = factories()
    problem = None
    if not names:
        problem = f'name the nodes to run, of {sorted(known)}'
    elif set(names) - set(known):
        problem = f'unknown node(s) {sorted(set(names) - set(known))}; it runs {sorted(known)}'
    elif len(set(names)) != len(names):
        problem = f'a node named twice in {names}: each runs once'
    elif {PLANT_NODE, BRIDGE_NODE} <= set(names):
        problem = f'{PLANT_NODE} and {BRIDGE_NODE} both drive the rig\'s topics: run one'
    if problem:
        print(f'container: {problem}\n{USAGE}', file=sys.stderr)
        return 2
    return run_nodes([(name, known[name]) for name in names], argv)


if __name__ == '__main__':
    sys.exit(main())
