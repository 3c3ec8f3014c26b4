"""Pointwise error of two trajectories sampled on one time grid."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from lfd_ros.data.demonstration import Demonstration
from lfd_ros.metrics.paths import check_pair

__all__ = ["rmse"]


def rmse(a: ArrayLike | Demonstration, b: ArrayLike | Demonstration) -> float:
    """Root-mean-square Euclidean error ``sqrt(mean_t ‖a_t − b_t‖²)`` of two trajectories
    sampled on the same grid, shape (T, D) each."""
    x, y = check_pair(a, b)
    if x.shape != y.shape:
        raise ValueError(
            f"a has {x.shape[0]} samples but b has {y.shape[0]}: RMSE needs one time grid "
            "(use dtw_distance)"
        )
    return float(np.sqrt(np.mean(np.sum((x - y) ** 2, axis=1))))
