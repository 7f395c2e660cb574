"""The parameter bridge: a node's parameters validated with the core's declarations
(core/declarations/), then declared to ROS with descriptors (units, ranges, read-only), and
run-time changes checked against the same declaration before the node's handler gets them.
The parameter files are read once per process (run_nodes), here as at rcl's reading."""

import array
import sys
from typing import Any, Dict, List, Sequence, Tuple

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.parameter import Parameter

from ..core.config import node_specs, validate_node
from ..recording.packages import ament_share
from ..core.errors import ParameterError
from ..core.parameters import check_value, load_parameter_files, loosening
from .rclpy_private import parameter_overrides

_ROS_TYPES = {
    'double': Parameter.Type.DOUBLE,
    'integer': Parameter.Type.INTEGER,
    'bool': Parameter.Type.BOOL,
    'string': Parameter.Type.STRING,
    'double[]': Parameter.Type.DOUBLE_ARRAY,
    'string[]': Parameter.Type.STRING_ARRAY,
}
# parameters that rclpy itself declares or reads
_ROS_OWN = ('use_sim_time', 'start_type_description_service')


def descriptor(spec, dynamic=False):
    d = ParameterDescriptor(
        name=spec.name,
        type=_ROS_TYPES[spec.kind].value,
        description=spec.describe(),
        additional_constraints=spec.range_text(),
        read_only=not dynamic,
    )
    if (
        spec.kind == 'double'
        and spec.low is not None
        and spec.high is not None
        and not spec.low_open
    ):
        d.floating_point_range = [
            FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high))
        ]
    if spec.kind == 'integer' and spec.low is not None and spec.high is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
    return d


def _plain(value):
    return list(value) if isinstance(value, (array.array, tuple)) else value


def params_file_arguments(argv):
    """The paths given with --params-file."""
    return [argv[i + 1] for i, a in enumerate(argv[:-1]) if a == '--params-file']


# this process's parameter files, read once (run_nodes reads them before rcl does, so that a bad
# file is named, not a traceback), and the paths they came from
_PROCESS: Dict[str, Any] = {'paths': None, 'files': None}


def read_process_files(argv: Sequence[str]) -> None:
    """Read the --params-file files of `argv` (ParameterError naming a bad one) for every node of
    this process."""
    paths = params_file_arguments(list(argv))
    _PROCESS.update(paths=paths, files=load_parameter_files(paths))


def _process_files() -> Tuple[List[str], Any]:
    if _PROCESS['files'] is None:  # a node made outside run_nodes (a test's)
        read_process_files(sys.argv)
    return _PROCESS['paths'], _PROCESS['files']


def process_section(node_name: str) -> Dict[str, Any]:
    """What this process's parameter files give `node_name` (another node's, as the recorder
    reads the metrics' window to keep in its bag)."""
    return dict(_process_files()[1].section(node_name)[0])


def params_files():
    """The --params-file arguments of this process, to name in error messages."""
    return ', '.join(_process_files()[0]) or 'parameter overrides'


def _sources_of(node_name, overrides):
    """{name: the file that gave it}: each value's own file where a file gave it (a relative
    robot.urdf is read from beside it), else the files given together. An empty list in a file,
    which rcl drops (it cannot tell its type), is said to be empty, not missing."""
    source = params_files()
    files = _process_files()[1]
    in_files, file_sources = files.section(node_name)
    for name, value in in_files.items():
        if value == [] and overrides.get(name) in (None, []):
            raise ParameterError(
                f'{node_name}.{name}',
                'is an empty list; give at least one value',
                file_sources.get(name),
            )
    return {
        k: file_sources[k] if k in file_sources and in_files.get(k) == v else source
        for k, v in overrides.items()
    }


def load_parameters(node, node_name, dynamic=(), on_change=None, own=()):
    """Validate this node's parameter overrides with the core's specs, then declare them.

    rclpy keeps the overrides of a node (from --params-file and -p) until they are declared; they
    are read here first, so that an unknown, missing or invalid one stops the node with the same
    message fjedr-sim gives, naming the parameter. The names in `dynamic` may be set while the node
    runs: a new value is checked against the same spec (refused with the reason, the old value
    kept) and then handed to on_change(name, value); every other parameter is read-only. The
    names in `own` are the node's own business (the generic controller's `kind`): not validated
    here, the node declares them.
    """
    overrides = {
        name: _plain(p.value)
        for name, p in parameter_overrides(node).items()
        if name not in _ROS_OWN + tuple(own) and not name.startswith('qos_overrides.')
    }
    sources = _sources_of(node_name, overrides)
    values = validate_node(node_name, overrides, sources, ament_share)
    specs = {spec.name: spec for spec in node_specs(node_name, values)}
    n = len(values.get('joint_names') or ())
    for spec in specs.values():
        if spec.name in values:
            node.declare_parameter(
                spec.name, values[spec.name], descriptor(spec, spec.name in dynamic)
            )

    def check(parameters):
        for param in parameters:
            if param.name not in dynamic:
                continue  # read-only ones are refused by rclpy itself
            spec, value = specs[param.name], _plain(param.value)
            try:
                check_value(spec, value, n, f'{node_name}.{param.name}')
                looser = loosening(spec, node.get_parameter(param.name).value, value)
                if looser:
                    raise ParameterError(f'{node_name}.{param.name}', looser)
            except ParameterError as exc:
                node.get_logger().warn(f'refused {param.name} = {value!r}: {exc}')
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def changed(parameters):
        for param in parameters:
            if param.name in dynamic and on_change is not None:
                on_change(param.name, _plain(param.value))

    node.add_on_set_parameters_callback(check)
    node.add_post_set_parameters_callback(changed)
    return values
