"""Distances between a reproduced and a demonstrated trajectory.

- :func:`dtw_distance`: exact dynamic time warping (Sakoe & Chiba; the reference paper's
  metric, its [6]) with the Euclidean distance between samples, for trajectories with
  different numbers of samples;
- :func:`rmse`: root-mean-square error between trajectories on the same time grid.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.distance import cdist

FloatArray = NDArray[np.float64]


def _as_trajectory(name: str, values: ArrayLike) -> FloatArray:
    array = np.asarray(values, dtype=np.float64)
    if array.ndim == 1:
        array = array[:, None]
    if array.ndim != 2 or array.shape[0] == 0:
        raise ValueError(f"{name} must have shape (T, D) with T >= 1, got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} has NaN or inf values")
    return array


def dtw_distance(a: ArrayLike, b: ArrayLike) -> float:
    """Exact DTW distance between trajectories ``a`` (N, D) and ``b`` (M, D).

    The accumulated cost ``D(i, j) = c(i, j) + min(D(i−1, j), D(i, j−1), D(i−1, j−1))``
    with ``c(i, j) = ‖a_i − b_j‖₂`` and ``D(0, 0) = c(0, 0)``; returns ``D(N−1, M−1)``
    (units of the positions). Cells on one anti-diagonal ``i + j = k`` depend only on the
    two previous anti-diagonals, so each is computed in one vectorised step:
    O(N·M) work in O(N + M) numpy operations.
    """
    a = _as_trajectory("a", a)
    b = _as_trajectory("b", b)
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"a has {a.shape[1]} dimensions but b has {b.shape[1]}")
    cost = cdist(a, b)
    n, m = cost.shape
    # Diagonal buffers indexed by row + 1; slot 0 stands for row −1 (outside, inf).
    before_last = np.full(n + 1, np.inf)
    last = np.full(n + 1, np.inf)
    last[1] = cost[0, 0]
    for k in range(1, n + m - 1):
        rows = np.arange(max(0, k - m + 1), min(n - 1, k) + 1)
        current = np.full(n + 1, np.inf)
        best = np.minimum(np.minimum(last[rows], last[rows + 1]), before_last[rows])
        current[rows + 1] = cost[rows, k - rows] + best
        before_last, last = last, current
    return float(last[n])


def rmse(a: ArrayLike, b: ArrayLike) -> float:
    """Root-mean-square error ``sqrt(mean_t ‖a_t − b_t‖²)`` of (T, D) trajectories on one grid."""
    a = _as_trajectory("a", a)
    b = _as_trajectory("b", b)
    if a.shape != b.shape:
        raise ValueError(f"a has shape {a.shape} but b has {b.shape}: rmse needs one time grid")
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))
