"""The array types of the core's signatures."""

from typing import Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
Vector = Union[FloatArray, ArrayLike]  # what a signature accepts: anything np.asarray takes

__all__ = ['ArrayLike', 'FloatArray', 'Vector']
