"""The trajectories every metric takes, checked in one place: an array of shape (T, D)
(a 1-D array is one dimension) or a
:class:`~lfd_ros.data.demonstration.Demonstration` (its positions), with T >= 1 samples
and finite values; a pair must have the same D. And :func:`thin`, which keeps a long path
affordable for the exact O(n m) DTW."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.data.demonstration import Demonstration

__all__ = ["FloatArray", "as_path", "check_pair", "thin"]

FloatArray = NDArray[np.float64]


def as_path(name: str, value: ArrayLike | Demonstration) -> FloatArray:
    """``value`` as a float array of shape (T, D): a Demonstration's positions, a 1-D array
    as one column; ValueError naming ``name`` for another shape, no sample, NaN or inf."""
    array = value.positions if isinstance(value, Demonstration) else np.asarray(value, float)
    if array.ndim == 1:
        array = array[:, None]
    if array.ndim != 2:
        raise ValueError(f"{name} must have shape (T, D), got {array.shape}")
    if array.shape[0] == 0:
        raise ValueError(f"{name} is empty: a trajectory needs T >= 1 samples")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} has a NaN or inf value")
    return array


def check_pair(a: ArrayLike | Demonstration, b: ArrayLike | Demonstration
               ) -> tuple[FloatArray, FloatArray]:
    """Both trajectories by :func:`as_path` (named ``a`` and ``b``); ValueError when their
    numbers of dimensions differ."""
    x, y = as_path("a", a), as_path("b", b)
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"a has {x.shape[1]} dimensions but b has {y.shape[1]}")
    return x, y


def thin(path: FloatArray, most: int) -> FloatArray:
    """Every ``ceil(T / most)``-th sample of ``path`` (T, D), and the last: at most about
    ``most`` samples, both ends kept (for an affordable exact DTW)."""
    step = max(1, int(np.ceil(len(path) / most)))
    return np.vstack([path[::step], path[-1:]]) if (len(path) - 1) % step else path[::step]
