"""The parameters of each node, declared once (NodeSpec), and the validated experiment.

Node names are the ROS node names; the batch simulator reads the same sections of the same files.
The core objects are built from the validated values in builders.py.
"""

__all__ = [
    'BRIDGE_NODE',
    'EMULATOR_SECTION',
    'FIRMWARE_SECTION',
    'LIVE_VIEW_NODE',
    'METRICS_NODE',
    'NODE_SPECS',
    'PLANT_NODE',
    'RECORDER_NODE',
    'TRAJECTORY_NODE',
    'ExperimentConfig',
    'NodeSpec',
    'Values',
    'controller_node',
    'node_spec',
    'node_specs',
    'validate_node',
]

import copy
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Dict, Optional, Sequence, Tuple

from .command_sources import full_node_name
from .controllers.plugin import (
    Check,
    PluginLoadError,
    Sources,
    Values,
    controller_plugin,
    known_kinds,
    plugin_of_node,
    registry,
)
from .declarations.controller_node import CONTROLLER_NODE_PARAMS
from .declarations.live_view import LIVE_VIEW_NODE, LIVE_VIEW_PARAMS
from .declarations.metrics import METRICS_NODE, METRICS_PARAMS
from .declarations.plant import PLANT_NODE, PLANT_PARAMS
from .declarations.recorder import RECORDER_NODE, RECORDER_PARAMS
from .declarations.rig import (
    BRIDGE_NODE,
    BRIDGE_PARAMS,
    EMULATOR_PARAMS,
    EMULATOR_SECTION,
    FIRMWARE_PARAMS,
    FIRMWARE_SECTION,
)
from .declarations.trajectory import JOINT_REFERENCE_PARAMS, TRAJECTORY_NODE, TRAJECTORY_PARAMS
from .errors import ModelError, ParameterError
from .parameters import Param, ParameterSet, load_parameter_files, validate_section
from .shared_params import JOINT_NAME, JOINT_NAMES
from .urdf_robot import PackageShare, UrdfRobot, own_share, read_urdf, resolve_urdf_path


def joint_count(node: str, values: Values, sources: Sources) -> int:
    names = values.get('joint_names')
    if names is None:
        raise ParameterError(
            f'{node}.joint_names',
            'is missing',
            ', '.join(sorted({s for s in sources.values() if s})),
        )
    names = validate_section(node, (JOINT_NAMES,), {'joint_names': names}, sources, 0)[
        'joint_names'
    ]
    if not names:
        raise ParameterError(
            f'{node}.joint_names', 'is empty; name at least one joint', sources.get('joint_names')
        )
    if len(set(names)) != len(names):
        raise ParameterError(
            f'{node}.joint_names', 'must name each joint once', sources.get('joint_names')
        )
    for name in names:
        # a joint's name is part of its topics' names (/fjedr/<joint>/voltage_command)
        if not JOINT_NAME.fullmatch(name):
            raise ParameterError(
                f'{node}.joint_names',
                f'holds {name!r}: a joint name is a letter, then letters, digits or _ '
                '(it is part of the joint\'s topic names)',
                sources.get('joint_names'),
            )
    return len(names)


# -- the nodes: each one's parameters and its cross-field checks -------------------------------


@dataclass(frozen=True)
class NodeSpec:
    """A node's parameters, declared once: the batch simulator validates files with it and the
    node turns it into ROS parameter descriptors. `per_joint` parameters stand under each joint's
    name (`joint1.offset`); `resolvers` turn checked values into the ones the node uses (a
    URDF's address into its file), `checks` then see them and raise ParameterError."""

    node: str
    params: Tuple[Param, ...]
    per_joint: Tuple[Param, ...] = ()
    checks: Tuple[Check, ...] = ()
    joint_agnostic: bool = False
    resolvers: Tuple['Resolver', ...] = ()

    def specs(self, values: Values) -> Tuple[Param, ...]:
        """The parameters, the per-joint ones named for the joints in `values`."""
        joints = values.get('joint_names') or ()
        return self.params + tuple(
            replace(p, name=f'{j}.{p.name}') for j in joints for p in self.per_joint
        )

    def validate(
        self, values: Values, sources: Sources, package_share: PackageShare = own_share
    ) -> Values:
        """{name: value} of valid values. Raises ParameterError naming the first bad one.
        `package_share` finds the packages that package:// addresses name."""
        if self.joint_agnostic:
            return validate_section(self.node, self.params, values, sources, 0)
        n = joint_count(self.node, values, sources)
        checked = validate_section(self.node, self.specs(values), values, sources, n)
        for resolve in self.resolvers:
            checked = resolve(self.node, checked, sources, package_share)
        for check in self.checks:
            check(self.node, n, checked, sources)
        return checked


def _single_link_has_one_joint(node: str, n: int, p: Values, sources: Sources) -> None:
    if p['robot.model'] == 'single_link' and n != 1:
        raise ParameterError(
            f'{node}.robot.model',
            f"is 'single_link' but joint_names has {n} joints",
            sources.get('robot.model'),
        )


Resolver = Callable[[str, Values, Sources, PackageShare], Values]


def _urdf_path_resolved(
    node: str, p: Values, sources: Sources, package_share: PackageShare
) -> Values:
    """robot.urdf as the absolute path of its file (from a path relative to its parameter file
    or a package:// address)."""
    if p['robot.model'] != 'urdf':
        return p
    source = sources.get('robot.urdf')
    try:
        return {**p, 'robot.urdf': resolve_urdf_path(p['robot.urdf'], source, package_share)}
    except ModelError as exc:
        raise ParameterError(f'{node}.robot.urdf', str(exc), source) from None


def _urdf_serves_as_the_robot(node: str, n: int, p: Values, sources: Sources) -> None:
    """robot.urdf (resolved) is a file that Pinocchio reads, with every joint of joint_names in
    it revolute and every link's inertia sound: refused here, before anything starts."""
    if p['robot.model'] != 'urdf':
        return
    source = sources.get('robot.urdf')
    try:
        UrdfRobot(
            read_urdf(p['robot.urdf']), p['joint_names'], p['robot.gravity'], p['robot.urdf']
        )
    except ModelError as exc:
        raise ParameterError(f'{node}.robot.urdf', str(exc), source) from None


def _command_sources_are_node_names(node: str, n: int, p: Values, sources: Sources) -> None:
    for name in p.get('command_sources', ()):
        full_node_name(name, f'{node}.command_sources')


def _window_is_not_empty(node: str, n: int, p: Values, sources: Sources) -> None:
    if p['window_end'] <= p['window_start']:
        raise ParameterError(
            f'{node}.window_end', 'must be later than window_start', sources.get('window_end')
        )


def _amplifier_gives_u_max(node: str, n: int, p: Values, sources: Sources) -> None:
    if p['u_max'] > p['calibration.amplifier_volts']:
        raise ParameterError(
            f'{node}.u_max',
            f'is {p["u_max"]:g} V, more than the amplifier gives at full duty '
            f'(calibration.amplifier_volts = {p["calibration.amplifier_volts"]:g} V)',
            sources.get('u_max'),
        )


NODE_SPECS = {
    spec.node: spec
    for spec in (
        NodeSpec(
            PLANT_NODE,
            PLANT_PARAMS,
            resolvers=(_urdf_path_resolved,),
            checks=(
                _single_link_has_one_joint,
                _urdf_serves_as_the_robot,
                _command_sources_are_node_names,
            ),
        ),
        NodeSpec(TRAJECTORY_NODE, TRAJECTORY_PARAMS, per_joint=JOINT_REFERENCE_PARAMS),
        NodeSpec(METRICS_NODE, METRICS_PARAMS, checks=(_window_is_not_empty,)),
        NodeSpec(RECORDER_NODE, RECORDER_PARAMS, joint_agnostic=True),
        NodeSpec(LIVE_VIEW_NODE, LIVE_VIEW_PARAMS, joint_agnostic=True),
        NodeSpec(
            BRIDGE_NODE,
            BRIDGE_PARAMS,
            checks=(_amplifier_gives_u_max, _command_sources_are_node_names),
        ),
        NodeSpec(EMULATOR_SECTION, EMULATOR_PARAMS),
        NodeSpec(FIRMWARE_SECTION, FIRMWARE_PARAMS),
    )
}


def controller_node(kind: str) -> str:
    """The node (and parameter section) of a registered controller; ParameterError if unknown."""
    return controller_plugin(kind).node


def node_spec(node: str) -> NodeSpec:
    """The spec of a node of fjedr_ros or of a registered controller's node."""
    if node in NODE_SPECS:
        return NODE_SPECS[node]
    plugin = plugin_of_node(node)
    if plugin is None:
        raise ParameterError(node, 'is not a node of fjedr_ros nor of a registered controller')
    return NodeSpec(
        plugin.node,
        CONTROLLER_NODE_PARAMS + plugin.params,
        checks=plugin.checks,
    )


def node_specs(node: str, values: Values) -> Tuple[Param, ...]:
    """The parameter specs of a node; the trajectory's depend on its joint names."""
    return node_spec(node).specs(values)


def validate_node(
    node: str, values: Values, sources: Sources, package_share: PackageShare = own_share
) -> Values:
    """A node's valid parameters, {name: value}. Raises ParameterError naming the first bad one."""
    return node_spec(node).validate(values, sources, package_share)


@dataclass
class ExperimentConfig:
    """Validated parameters of every node of one experiment, and the files they were read from."""

    nodes: dict  # node name -> {parameter: value}
    raw: Optional[ParameterSet] = None  # the values as read, before validation
    paths: Tuple[str, ...] = ()
    # what finds the packages package:// addresses name (validating again with overrides)
    package_share: PackageShare = field(default=own_share, compare=False, repr=False)

    @classmethod
    def from_files(
        cls,
        paths: Sequence[Any],
        overrides: Optional[Dict[str, Dict[str, Any]]] = None,
        package_share: PackageShare = own_share,
    ) -> 'ExperimentConfig':
        """Load and validate; `overrides` {node: {name: value}} win over every file.
        `package_share` finds the packages that package:// addresses name (the core alone
        knows only fjedr_ros's; recording.packages.ament_share reads the ament index)."""
        config = cls.from_parameter_set(
            load_parameter_files(paths), tuple(map(str, paths)), package_share
        )
        return config.with_overrides(overrides) if overrides else config

    def with_overrides(
        self,
        overrides: Dict[str, Dict[str, Any]],
        source: str = 'command line',
    ) -> 'ExperimentConfig':
        """The same files with `overrides` {node: {name: value}} on top, validated again; no file
        is read again. `source` is what an error names as the values' origin."""
        params = copy.deepcopy(self.raw) if self.raw is not None else ParameterSet()
        for node, values in overrides.items():
            params.values.setdefault(node, {}).update(values)
            params.sources.setdefault(node, {}).update({k: str(source) for k in values})
        return self.from_parameter_set(params, self.paths, self.package_share)

    @classmethod
    def from_parameter_set(
        cls,
        params: ParameterSet,
        paths: Tuple[str, ...],
        package_share: PackageShare = own_share,
    ) -> 'ExperimentConfig':
        nodes = {}
        for node in (PLANT_NODE, TRAJECTORY_NODE, METRICS_NODE):
            values, sources = params.section(node)
            if not values:
                raise ParameterError(
                    node, 'has no section in the parameter files', ', '.join(map(str, paths))
                )
            nodes[node] = validate_node(node, values, sources, package_share)
        # present only where a rig is used, and the sections of the controllers the files tune
        controllers = [p.node for p in registry().plugins.values()]
        for node in (BRIDGE_NODE, EMULATOR_SECTION, FIRMWARE_SECTION, *controllers):
            values, sources = params.section(node)
            if node in params.values:
                nodes[node] = validate_node(node, values, sources, package_share)
        unknown = set(params.values) - set(nodes) - {RECORDER_NODE}  # the recorder's are its own
        if unknown:
            name = sorted(unknown)[0]
            source = next(iter(params.sources[name].values()), None)
            kind = name[: -len('_controller')] if name.endswith('_controller') else None
            if kind in registry().broken:
                raise PluginLoadError(
                    name,
                    f"is the section of controller '{kind}', which {registry().broken[kind]}",
                    source,
                )
            raise ParameterError(
                name,
                'is not a node of fjedr_ros nor of a registered controller (unknown section; '
                f'registered controllers: {", ".join(known_kinds())})',
                source,
            )
        names = nodes[PLANT_NODE]['joint_names']
        for node, values in nodes.items():
            if values['joint_names'] != names:
                raise ParameterError(
                    f'{node}.joint_names',
                    f'{values["joint_names"]} differs from {PLANT_NODE}.joint_names {names}',
                )
        return cls(nodes, params, paths, package_share)

    @property
    def n(self) -> int:
        return len(self.nodes[PLANT_NODE]['joint_names'])

    @property
    def controllers(self) -> Tuple[str, ...]:
        """The registered controllers the files give a section, in the registry's order."""
        return tuple(k for k, p in registry().plugins.items() if p.node in self.nodes)

    def controller_params(self, kind: str) -> Values:
        """The validated section of controller `kind`; ParameterError naming what is missing."""
        node = controller_node(kind)
        if node not in self.nodes:
            raise ParameterError(
                node,
                f"has no section in the parameter files: give controller '{kind}' its parameters "
                'in a file passed with --params',
                ', '.join(map(str, self.paths)) or None,
            )
        return self.nodes[node]
