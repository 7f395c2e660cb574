"""The array types of the core's signatures."""

from typing import Callable, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
Vector = Union[FloatArray, ArrayLike]  # what a signature accepts: anything np.asarray takes
# the net armature voltage over a piece of a period: constant, or a function of time
NetVoltage = Union[FloatArray, Callable[[float], FloatArray]]

__all__ = ['ArrayLike', 'FloatArray', 'NetVoltage', 'Vector', 'read_only']


def read_only(values: Vector) -> FloatArray:
    """A view of `values` that cannot be written through (the caller's array stays writeable):
    what a controller is handed, so that a law cannot rewrite what it is judged by."""
    if type(values) is np.ndarray and values.dtype == np.float64:
        view = values.view()  # the common case, in every sample's step: no conversion
    else:
        view = np.array(values, dtype=float)
    view.setflags(write=False)  # (cheaper than through .flags, in every step)
    return view
