"""The commands' JSON lines, strict: standard JSON only (no NaN or Infinity, which json.dumps
writes by default and strict readers refuse). A non-finite number is written as null and its place
is listed under "non_finite", so that a diverged run cannot pass for a number."""

import json
import math
from typing import Any, List, Tuple

import numpy as np

__all__ = ['NON_FINITE', 'strict_json', 'finite_only']

NON_FINITE = 'non_finite'  # the key that lists where a non-finite number was


def finite_only(value: Any, path: str = '') -> Tuple[Any, List[str]]:
    """`value` with numpy scalars and arrays as Python ones and every non-finite float as None;
    and the places (`results.fat.max_abs_e[0]`) where one was."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return (value, []) if math.isfinite(value) else (None, [path or '.'])
    if isinstance(value, dict):
        out, where = {}, []
        for key, item in value.items():
            out[key], places = finite_only(item, f'{path}.{key}' if path else str(key))
            where += places
        return out, where
    if isinstance(value, (list, tuple)):
        items = [finite_only(item, f'{path}[{i}]') for i, item in enumerate(value)]
        return [item for item, _ in items], [p for _, places in items for p in places]
    return value, []


def strict_json(record: dict) -> Tuple[str, List[str]]:
    """One JSON line of `record` (non-finite numbers as null, listed under "non_finite"), and
    that list (empty: every number was finite)."""
    clean, where = finite_only(record)
    if where:
        clean[NON_FINITE] = where
    return json.dumps(clean, allow_nan=False), where
