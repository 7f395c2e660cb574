"""Parameter schema and validation, shared by the batch simulator and the ROS nodes.

Parameter files are ROS 2 YAML: ``node_name: {ros__parameters: {...}}``, nested mappings meaning
dotted names; a ``/**`` section applies to every node. Each node's parameters are described once
here (type, units, range, length); the batch simulator validates files against these specs and the
nodes turn them into ROS parameter descriptors. Types are as strict as ROS's: a double written as
an integer (1500 rather than 1500.0) is refused with a message saying how to write it.
"""

import math
import os
import re
import stat
from dataclasses import KW_ONLY, dataclass, field
from typing import Any, Dict, Iterable, Iterator, Mapping, Optional, Sequence, Tuple

import numpy as np
import yaml

from .errors import ParameterError

__all__ = [
    'WILDCARD',
    'per_joint',
    'Validation',
    'Param',
    'loosening',
    'check_value',
    'ParameterSet',
    'load_parameter_files',
    'validate_section',
]

WILDCARD = '/**'


def per_joint(values: Mapping[str, Any], name: str) -> np.ndarray:
    """A validated per-joint parameter as a float array (what build() functions pass on)."""
    return np.asarray(values[name], dtype=float)


class _RosYamlLoader(yaml.SafeLoader):
    """YAML as ROS reads it: 1e4 and 1.0e4 are doubles (PyYAML's YAML 1.1 makes them strings)."""


_RosYamlLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(
        r'^[-+]?(?:[0-9][0-9_]*\.[0-9_]*|\.[0-9_]+)(?:[eE][-+]?[0-9]+)?$'
        r'|^[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+$'
        r'|^[-+]?\.(?:inf|Inf|INF)$|^\.(?:nan|NaN|NAN)$'
    ),
    list('-+0123456789.'),
)


@dataclass(frozen=True)
class Validation:
    """What a value must satisfy, declared beside it, as ros2_controllers' `validation:` is."""

    gt: Optional[float] = None  # greater than (a strictly positive value: gt=0.0)
    ge: Optional[float] = None  # greater than or equal
    le: Optional[float] = None  # lower than or equal
    one_of: Tuple[str, ...] = ()  # a string's choices
    sign: bool = False  # each element +1.0 or -1.0
    length: Optional[str] = None  # arrays: 'n' (one per joint), '3n', or a fixed count


@dataclass(frozen=True)
class Param:
    """One parameter: its type (double, integer, bool, string, double[], string[]), what it is, its
    units and its validation. `only_for` ('robot.model', 'single_link'): used only when that key
    has that value."""

    name: str
    kind: str
    description: str
    _: KW_ONLY
    units: str = ''
    validation: Validation = Validation()
    only_for: Optional[Tuple[str, str]] = None
    # a safety limit: while a node runs it may be tightened (lowered), never loosened; with
    # zero_means_never, 0 is the loosest value of all (a timeout that never fires)
    tighten_only: bool = False
    zero_means_never: bool = False
    # the value where no file gives one (None: the parameter must be given)
    default: Any = None
    # may be left out altogether (no value, nothing declared): for what ROS cannot default, an
    # empty list
    optional: bool = False

    # what the checks and the ROS descriptors read
    @property
    def low(self) -> Optional[float]:
        return self.validation.gt if self.validation.gt is not None else self.validation.ge

    @property
    def low_open(self) -> bool:
        return self.validation.gt is not None

    @property
    def high(self) -> Optional[float]:
        return self.validation.le

    @property
    def length(self) -> Optional[str]:
        return self.validation.length

    @property
    def choices(self) -> Tuple[str, ...]:
        return self.validation.one_of

    @property
    def is_array(self) -> bool:
        return self.kind.endswith('[]')

    def expected_length(self, n: int) -> Optional[int]:
        length = self.length
        if length is None:
            return None
        if length == 'n':
            return n
        if length.endswith('n'):
            return int(length[:-1]) * n
        return int(length)

    def describe(self) -> str:
        """The text ROS shows for this parameter (units and range included)."""
        parts = [self.description]
        if self.units:
            parts.append(f'[{self.units}]')
        if self.length:
            parts.append('(one per joint)' if self.length == 'n' else f'(length {self.length})')
        return ' '.join(parts)

    def range_text(self) -> str:
        if self.choices:
            return 'one of ' + ', '.join(self.choices)
        if self.validation.sign:
            return '+1.0 or -1.0'
        lo = (
            ''
            if self.low is None
            else (f'> {self.low:g}' if self.low_open else f'>= {self.low:g}')
        )
        hi = '' if self.high is None else f'<= {self.high:g}'
        return ' and '.join(p for p in (lo, hi) if p)


def loosening(param: Param, old: Any, new: Any) -> Optional[str]:
    """None if `new` may replace `old` while a node runs, else why not (a safety limit
    loosened)."""
    if not param.tighten_only:
        return None

    def strictness(value: float) -> float:
        return math.inf if param.zero_means_never and value == 0 else float(value)

    if strictness(new) > strictness(old):
        return (
            f'may only be tightened while the node runs: {new:g} is looser than {old:g}'
            f'{" (0 means never)" if param.zero_means_never else ""}; '
            'restart the node to loosen it'
        )
    return None


def _beside(value: float, bound: float) -> str:
    """A refused value as short as it can be said without looking like the bound it crossed
    (120.0000001 is not 'not 120' beside '<= 120')."""
    short = f'{value:g}'
    return short if short != f'{bound:g}' else repr(value)


def _scalar_ok(param: Param, value: Any) -> Optional[str]:
    """None if value is a valid element for param, else the problem."""
    base = param.kind.rstrip('[]')
    if base == 'double':
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f'must be a floating-point number, not {value!r}'
        if isinstance(value, int):
            return f'is the integer {value}; write it as a floating-point number ({value}.0)'
        if not math.isfinite(value):
            return f'must be finite, not {value}'
        if param.validation.sign and value not in (1.0, -1.0):
            return f'must be +1.0 or -1.0, not {value:g}'
        if param.low is not None and (value <= param.low if param.low_open else value < param.low):
            return f'must be {param.range_text()}, not {_beside(value, param.low)}'
        if param.high is not None and value > param.high:
            return f'must be {param.range_text()}, not {_beside(value, param.high)}'
        return None
    if base == 'integer':
        if isinstance(value, bool) or not isinstance(value, int):
            return f'must be an integer, not {value!r}'
        if param.low is not None and value < param.low:
            return f'must be {param.range_text()}, not {value}'
        if param.high is not None and value > param.high:
            return f'must be {param.range_text()}, not {value}'
        return None
    if base == 'bool':
        return None if isinstance(value, bool) else f'must be true or false, not {value!r}'
    if base == 'string':
        if not isinstance(value, str):
            return f'must be a string, not {value!r}'
        if param.choices and value not in param.choices:
            return f'must be one of {", ".join(param.choices)}, not {value!r}'
        return None
    raise AssertionError(f'unknown parameter kind {param.kind}')


def check_value(
    param: Param,
    value: Any,
    n: int,
    qualified_name: Optional[str] = None,
    source: Optional[str] = None,
) -> Any:
    """Check one value against its spec; return it (lists as lists). Raises ParameterError."""
    name = qualified_name or param.name
    if param.is_array:
        if not isinstance(value, (list, tuple)):
            raise ParameterError(name, f'must be a list ({param.kind}), not {value!r}', source)
        expected = param.expected_length(n)
        if expected is not None and len(value) != expected:
            what = f'{n} joint(s)' if param.length == 'n' else f'{param.length} with n = {n}'
            raise ParameterError(
                name, f'has {len(value)} entries; it needs {expected} ({what})', source
            )
        for i, item in enumerate(value):
            problem = _scalar_ok(param, item)
            if problem:
                raise ParameterError(f'{name}[{i}]', problem, source)
        return list(value)
    problem = _scalar_ok(param, value)
    if problem:
        raise ParameterError(name, problem, source)
    return value


@dataclass
class ParameterSet:
    """Flat parameter values of one or more nodes, with the file each value came from."""

    values: dict = field(default_factory=dict)  # node -> {dotted name: value}
    sources: dict = field(default_factory=dict)  # node -> {dotted name: file}
    shared: dict = field(default_factory=dict)  # '/**' values
    shared_sources: dict = field(default_factory=dict)

    def section(self, node: str) -> Tuple[Dict[str, Any], Dict[str, str]]:
        """The node's values: the shared ('/**') ones overridden by its own."""
        merged = dict(self.shared)
        merged.update(self.values.get(node, {}))
        sources = dict(self.shared_sources)
        sources.update(self.sources.get(node, {}))
        return merged, sources


def _flatten(mapping: Dict[str, Any], prefix: str = '') -> Iterator[Tuple[str, Any]]:
    for key, value in mapping.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            yield from _flatten(value, name + '.')
        else:
            yield name, value


PARAMETER_FILE_LIMIT = 1 << 20  # bytes: the shipped files are a few kB; a URDF is its own file


def _check_readable(path: str) -> None:
    """A parameter file is a regular file of a sane size: a folder, a FIFO (which would block
    the read for ever) or a device such as /dev/zero (endless) is named as what it is."""
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise ParameterError('--params', 'does not exist', path) from None
    except OSError as exc:
        raise ParameterError('--params', f'cannot be read: {exc.strerror}', path) from None
    if stat.S_ISDIR(info.st_mode):
        raise ParameterError('--params', 'is a folder: give a parameter file in it', path)
    if not stat.S_ISREG(info.st_mode):
        raise ParameterError(
            '--params', 'is not a regular file (a FIFO, a socket or a device)', path
        )
    if info.st_size > PARAMETER_FILE_LIMIT:
        raise ParameterError(
            '--params',
            f'is {info.st_size} bytes, more than a parameter file has '
            f'(at most {PARAMETER_FILE_LIMIT})',
            path,
        )


def load_parameter_files(
    paths: Iterable[Any], into: Optional['ParameterSet'] = None
) -> 'ParameterSet':
    """Read ROS 2 parameter files in order, later ones overriding earlier ones."""
    params = into or ParameterSet()
    for path in paths:
        path = str(path)
        _check_readable(path)
        try:
            with open(path, encoding='utf-8') as f:
                doc = yaml.load(f, Loader=_RosYamlLoader)
        except OSError as exc:
            raise ParameterError('--params', f'cannot be read: {exc.strerror}', path) from None
        except yaml.YAMLError as exc:
            raise ParameterError('--params', f'is not valid YAML: {exc}', path) from None
        if not isinstance(doc, dict):
            raise ParameterError(
                '<file>', 'must be a mapping of node names to {ros__parameters: ...}', path
            )
        for node, body in doc.items():
            if not isinstance(body, dict) or set(body) != {'ros__parameters'}:
                raise ParameterError(
                    str(node), "must hold exactly one key, 'ros__parameters'", path
                )
            values = body['ros__parameters'] or {}
            if not isinstance(values, dict):
                raise ParameterError(f'{node}.ros__parameters', 'must be a mapping', path)
            node = str(node).lstrip('/') if node != WILDCARD else WILDCARD
            if node == WILDCARD:
                target, target_sources = params.shared, params.shared_sources
            else:
                target = params.values.setdefault(node, {})
                target_sources = params.sources.setdefault(node, {})
            for name, value in _flatten(values):
                target[name] = value
                target_sources[name] = path
    return params


def validate_section(
    node: str,
    specs: Sequence[Param],
    values: Dict[str, Any],
    sources: Mapping[str, Optional[str]],
    n: int,
) -> Dict[str, Any]:
    """Check a node's values against its specs: every key known, every needed key present.

    Returns {name: value} for the keys that apply.
    """
    by_name = {p.name: p for p in specs}
    checked = {}
    for name, value in values.items():
        spec = by_name.get(name)
        where = sources.get(name)
        if spec is None:
            raise ParameterError(
                f'{node}.{name}', 'is not a parameter of this node (unknown key)', where
            )
        if spec.only_for and values.get(spec.only_for[0]) != spec.only_for[1]:
            raise ParameterError(
                f'{node}.{name}',
                f'is only used when {spec.only_for[0]} is {spec.only_for[1]!r}',
                where,
            )
        checked[name] = check_value(spec, value, n, f'{node}.{name}', where)
    for spec in specs:
        applies = not spec.only_for or values.get(spec.only_for[0]) == spec.only_for[1]
        if applies and spec.name not in checked and spec.default is not None:
            checked[spec.name] = spec.default
        elif applies and spec.name not in checked and not spec.optional:
            file_list = sorted({s for s in sources.values() if s}) or ['(no file)']
            raise ParameterError(f'{node}.{spec.name}', 'is missing', ', '.join(file_list))
    return checked
