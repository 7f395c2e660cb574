"""Controller plug-ins: what a controller declares to run on the FJEDR benchmark, and the registry
that finds them by Python entry point.

A plug-in is a `ControllerPlugin` object named by an entry point of the group
`fjedr_ros.controllers` (the entry point's name is the controller's kind). The DAFC, the FAT and
the baselines register the same way, in fjedr_ros's own setup.py:

    entry_points={'fjedr_ros.controllers': ['smc = fjedr_smc.plugin:PLUGIN']}

The kind names the ROS node (`<kind>_controller`) and its parameter section, and every command's
`--controller` choice. `build(values, trajectory)` makes the controller from its validated
parameters; it follows the `Controller` protocol (base.py).
"""

import re
from dataclasses import dataclass
from functools import lru_cache
from importlib import metadata
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple


from ..errors import ParameterError
from ..parameters import Param, per_joint
from .base import Controller

__all__ = [
    'ENTRY_POINT_GROUP',
    'KIND',
    'PAPER_KINDS',
    'Values',
    'Sources',
    'Check',
    'Tunable',
    'ControllerPlugin',
    'per_joint',
    'PluginLoadError',
    'Registry',
    'registry',
    'known_kinds',
    'controller_plugin',
    'plugin_of_node',
    'parse_kinds',
]

ENTRY_POINT_GROUP = 'fjedr_ros.controllers'
KIND = re.compile(r'[a-z][a-z0-9_]*')  # a kind is part of a ROS node name
# the paper's two first, then the baselines, then every other plug-in by name
PAPER_KINDS = ('dafc', 'fat')

Values = Dict[str, Any]  # a node's parameters, {name: value}
Sources = Mapping[str, Optional[str]]  # {name: the file that gave it}
# (node, n, values, sources) -> None, raising ParameterError: a node's cross-field check
Check = Callable[[str, int, Values, Sources], None]


@dataclass(frozen=True)
class Tunable:
    """A parameter fjedr-tune may choose (one value for every joint), within [low, high];
    `log`: searched on a logarithmic scale (a gain spanning decades)."""

    name: str
    low: float
    high: float
    log: bool = True


@dataclass(frozen=True)
class ControllerPlugin:
    """A controller the benchmark can run.

    kind: its name (lower case, digits, underscores); the node is `<kind>_controller`.
    label: how tables and figures name it.
    params: its parameter section, beside joint_names (shared_params.py has common ones).
    build: (validated values, the trajectory or None where a node cannot see it) -> Controller.
    dynamic: parameters that may change while its node runs (Controller.set_gain receives them).
    node_overrides: (values, trajectory) -> values its node needs that only the trajectory gives
        (the launcher writes them into the node's parameter file).
    baseline: a baseline the paper does not have (tables say so).
    colour: its colour in figures (None: one of matplotlib's cycle).
    tunable: the parameters fjedr-tune chooses, with their bounds (those a paper does not fix).
    couples_joints: its law makes one joint's command depend on another joint's state or
        reference (a decentralized law, as the DAFC's and the FAT's, does not). Sweeps and the
        tuner run many runs as the joints of one controller, so they refuse such a law rather
        than mix its runs; fjedr-sim, the nodes and the graph run it as any other.
    """

    kind: str
    label: str
    params: Tuple[Param, ...]
    build: Callable[[Values, Optional[Any]], Controller]
    description: str = ''
    dynamic: Tuple[str, ...] = ()
    checks: Tuple[Check, ...] = ()
    node_overrides: Optional[Callable[[Values, Any], Values]] = None
    baseline: bool = False
    colour: Optional[str] = None
    tunable: Tuple[Tunable, ...] = ()
    couples_joints: bool = False

    @property
    def node(self) -> str:
        return f'{self.kind}_controller'


class PluginLoadError(ParameterError):
    """A registered controller that cannot be used: its entry point does not load, or is not a
    ControllerPlugin of its own name."""


@dataclass(frozen=True)
class Registry:
    plugins: Dict[str, ControllerPlugin]  # in the order kinds() gives
    broken: Dict[str, str]  # kind -> why it cannot be loaded

    def kinds(self) -> Tuple[str, ...]:
        return tuple(self.plugins)


def _order(plugin: ControllerPlugin) -> Tuple[int, str]:
    if plugin.kind in PAPER_KINDS:
        return (0, str(PAPER_KINDS.index(plugin.kind)))
    return (1 if plugin.baseline else 2, plugin.kind)


@lru_cache(maxsize=1)
def registry() -> Registry:
    """Every controller registered in this Python environment, loaded once."""
    found: Dict[str, ControllerPlugin] = {}
    where: Dict[str, str] = {}
    broken: Dict[str, str] = {}
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        dist = getattr(ep, 'dist', None)
        origin = f"entry point '{ep.name} = {ep.value}'" + (
            f' of {dist.metadata["Name"]} {dist.version}' if dist is not None else ''
        )
        if ep.name in where:
            if where[ep.name] != origin:  # one distribution seen twice on sys.path is no clash
                broken[ep.name] = f'is registered twice: by {where[ep.name]} and by {origin}'
            continue
        where[ep.name] = origin
        try:
            plugin = ep.load()
        except Exception as exc:  # a plug-in's import may raise anything: say which and why
            broken[ep.name] = f'does not load ({origin}: {type(exc).__name__}: {exc})'
            continue
        if not isinstance(plugin, ControllerPlugin):
            broken[ep.name] = f'is not a ControllerPlugin ({origin} gives {type(plugin).__name__})'
        elif plugin.kind != ep.name:
            broken[ep.name] = f"is named '{plugin.kind}' by its ControllerPlugin ({origin})"
        elif not KIND.fullmatch(plugin.kind):
            broken[ep.name] = f'is not a valid kind (lower case, digits, _): {origin}'
        else:
            found[ep.name] = plugin
    for kind in broken:
        found.pop(kind, None)
    ordered = dict(sorted(((k, p) for k, p in found.items()), key=lambda kp: _order(kp[1])))
    return Registry(ordered, broken)


def known_kinds() -> Tuple[str, ...]:
    return registry().kinds()


def controller_plugin(kind: str, field: str = '--controller') -> ControllerPlugin:
    """The plug-in of `kind`. Raises ParameterError naming `field` and the kinds there are."""
    reg = registry()
    if kind in reg.plugins:
        return reg.plugins[kind]
    if kind in reg.broken:
        raise PluginLoadError(field, f"'{kind}' {reg.broken[kind]}")
    known = (
        ', '.join(reg.kinds()) or 'none (is fjedr_ros installed? pip install . or colcon build)'
    )
    raise ParameterError(
        field, f"is '{kind}', which is not a registered controller; registered: {known}"
    )


def plugin_of_node(node: str) -> Optional[ControllerPlugin]:
    """The plug-in whose node (and parameter section) is `node`, if any."""
    for plugin in registry().plugins.values():
        if plugin.node == node:
            return plugin
    return None


def parse_kinds(text: Sequence[str], field: str = '--controller') -> Tuple[str, ...]:
    """Kinds from command-line words ('fat', 'dafc,pd', 'all' for every registered one), each
    checked, in the order given, without repeats."""
    kinds: List[str] = []
    for word in text:
        for kind in filter(None, (w.strip() for w in word.split(','))):
            for k in known_kinds() if kind == 'all' else (kind,):
                controller_plugin(k, field)
                if k not in kinds:
                    kinds.append(k)
    if not kinds:
        raise ParameterError(field, 'names no controller')
    return tuple(kinds)
