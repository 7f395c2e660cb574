"""The graph on two machines (docs/two_machines.md): which side a node runs on, what a run computes
as the two sides compare it, and what to say when the graph does not connect."""

import json
from typing import TYPE_CHECKING, Any, Dict, List, Optional

from ..core.config import BRIDGE_NODE, PLANT_NODE, ExperimentConfig

if TYPE_CHECKING:  # plan.py imports this module
    from .run_plan import Endpoint, RunPlan

SIDES = ('all', 'rig', 'control')
RIG_SIDE_NODES = (PLANT_NODE, BRIDGE_NODE)


def side_of(node: str) -> str:
    """The machine a node runs on in a two-machine run: 'rig' or 'control'."""
    return 'rig' if node in RIG_SIDE_NODES else 'control'


def describe_endpoints(endpoints: List['Endpoint']) -> str:
    """The first six, and how many more."""
    shown = ', '.join(str(e) for e in endpoints[:6])
    return shown + (f' and {len(endpoints) - 6} more' if len(endpoints) > 6 else '')


def not_connected(side: str, run: 'RunPlan', missing: List['Endpoint'], timeout: float) -> str:
    """Why a run's graph did not connect, and where to look: on two machines a node of this side
    missing from the graph is a local fault (its log says why); only the other side's missing is a
    question of the other machine or the network."""
    text = f'the graph did not connect within {timeout:g} s: {describe_endpoints(missing)}'
    if side == 'all':
        return text
    own = sorted({e.node for e in missing if side_of(e.node) == side})
    said = []
    if len(own) < len({e.node for e in missing}):
        said.append(
            f"this is the {side} side: is the other machine's fjedr-experiment running, in the "
            'same domain, and can the two reach each other? docs/two_machines.md'
        )
    if own:
        logs = ', '.join(str(run.run_dir / f'{node}.log') for node in own)
        too = ' too' if said else ''
        said.append(f"this {side} side's own nodes are missing from the graph{too}: see {logs}")
    return text + f' ({"; ".join(said)})'


def run_identity(
    scenario: str, controller: str, timing: str, duration: float, config: ExperimentConfig
) -> Dict[str, Any]:
    """What a run computes, as JSON-able values: the same on both machines when their parameter
    files say the same (the emulator's port, a path of this machine, left out)."""
    values = json.loads(json.dumps(config.nodes, sort_keys=True, default=str))
    values.get(BRIDGE_NODE, {}).pop('port', None)
    return {
        'scenario': scenario,
        'controller': controller,
        'timing': timing,
        'duration': duration,
        'parameters': values,
    }


def identity_difference(here: Dict[str, Any], there: Dict[str, Any]) -> Optional[str]:
    """The first thing two sides' runs differ in, said as a user fixes it; None if the same."""
    for key in ('scenario', 'controller', 'timing', 'duration'):
        if here.get(key) != there.get(key):
            return f'{key} is {there.get(key)!r} there, {here.get(key)!r} here'
    mine, theirs = here.get('parameters', {}), there.get('parameters', {})
    for node in sorted(set(mine) | set(theirs)):
        a, b = mine.get(node, {}), theirs.get(node, {})
        for name in sorted(set(a) | set(b)):
            if a.get(name) != b.get(name):
                return (
                    f'parameter {node}.{name} is {b.get(name, "not set")!r} there, '
                    f'{a.get(name, "not set")!r} here'
                )
    return None
