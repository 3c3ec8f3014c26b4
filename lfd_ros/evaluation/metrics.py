"""Distances between a reproduced trajectory and a demonstration.

* :func:`dtw_distance` (alias :func:`dtw`) — exact dynamic time warping (Sakoe & Chiba
  1978) with the Euclidean distance, the reference paper's metric (Sec. IV.A):
  trajectories may differ in length.
* :func:`rmse` — root-mean-square error on a common time grid.

Both take arrays of shape (T, D) (a 1-D array is one dimension) or
:class:`~lfd_ros.data.demonstration.Demonstration` objects (their positions).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.distance import cdist

from lfd_ros.data.demonstration import Demonstration

FloatArray = NDArray[np.float64]

#: Rows of the cost matrix computed per block (bounds memory to ~8 MB per block).
_BLOCK_CELLS = 1_000_000


def _as_path(name: str, value: ArrayLike | Demonstration) -> FloatArray:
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


def _check_pair(a: ArrayLike | Demonstration, b: ArrayLike | Demonstration) -> tuple[
    FloatArray, FloatArray
]:
    x, y = _as_path("a", a), _as_path("b", b)
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"a has {x.shape[1]} dimensions but b has {y.shape[1]}")
    return x, y


def dtw_distance(a: ArrayLike | Demonstration, b: ArrayLike | Demonstration) -> float:
    """Exact DTW distance with Euclidean local cost.

    ``D[i, j] = ‖a_i − b_j‖ + min(D[i−1, j−1], D[i−1, j], D[i, j−1])``, ``D[0, 0] =
    ‖a_0 − b_0‖``; returns ``D[n−1, m−1]``, the smallest total cost of a monotone,
    continuous alignment of both ends (no window, no normalisation).

    Each row is computed at once: with ``b_j = min(D[i−1, j−1], D[i−1, j])`` the row
    recurrence ``D[i, j] = c_j + min(b_j, D[i, j−1])`` is a min-plus prefix scan,
    ``D[i, j] = C_j + min_{k ≤ j} (c_k + b_k − C_k)`` with ``C`` the running sum of ``c``,
    i.e. one ``np.minimum.accumulate``. O(n m) time, O(m) memory.

    Parameters
    ----------
    a : array_like, shape (n, D), or Demonstration
    b : array_like, shape (m, D), or Demonstration

    Returns
    -------
    float
        Total aligned distance, in the units of the positions.
    """
    x, y = _check_pair(a, b)
    n, m = x.shape[0], y.shape[0]
    block = max(1, _BLOCK_CELLS // m)
    previous = np.empty(m)
    shifted = np.empty(m)
    for first in range(0, n, block):
        costs = cdist(x[first : first + block], y)  # (rows, m) Euclidean
        for offset, cost in enumerate(costs):
            running = np.cumsum(cost)
            if first + offset == 0:
                previous = running  # first row: only moves along b
                continue
            shifted[0] = np.inf
            shifted[1:] = previous[:-1]
            best = np.minimum(previous, shifted)  # min(D[i−1, j], D[i−1, j−1])
            best += cost
            best -= running
            np.minimum.accumulate(best, out=best)
            best += running
            previous = best
    return float(previous[-1])


def rmse(a: ArrayLike | Demonstration, b: ArrayLike | Demonstration) -> float:
    """Root-mean-square Euclidean error ``sqrt(mean_t ‖a_t − b_t‖²)`` of two trajectories
    sampled on the same grid, shape (T, D) each."""
    x, y = _check_pair(a, b)
    if x.shape != y.shape:
        raise ValueError(
            f"a has {x.shape[0]} samples but b has {y.shape[0]}: RMSE needs one time grid "
            "(use dtw_distance)"
        )
    return float(np.sqrt(np.mean(np.sum((x - y) ** 2, axis=1))))


#: Short alias of :func:`dtw_distance`.
dtw = dtw_distance
