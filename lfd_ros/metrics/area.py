"""The area between a reproduction and the demonstration it reproduces: the swept error
area, SEA (Khansari-Zadeh & Billard 2014)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from lfd_ros.data.demonstration import Demonstration
from lfd_ros.metrics.paths import FloatArray, as_path

__all__ = ["swept_error_area"]


def _triangle_areas(p: FloatArray, u: FloatArray, v: FloatArray) -> FloatArray:
    """Areas of the triangles (p_k, u_k, v_k), shape (K, D) each, in any D >= 2:
    ``½ ‖e ∧ f‖`` with ``e = u − p``, ``f = v − p``, i.e. ``½ sqrt(Σ_{i<j} (e_i f_j −
    e_j f_i)²)`` (Lagrange's identity for ``‖e‖²‖f‖² − (eᵀf)²``, without its cancellation
    for thin triangles)."""
    e, f = u - p, v - p
    first, second = np.triu_indices(p.shape[1], 1)
    wedge = e[:, first] * f[:, second] - e[:, second] * f[:, first]
    return 0.5 * np.sqrt(np.einsum("ij,ij->i", wedge, wedge))


def swept_error_area(reproduction: ArrayLike | Demonstration,
                     demonstration: ArrayLike | Demonstration) -> float:
    """Swept error area, SEA (Khansari-Zadeh & Billard 2014): the area between a
    reproduction and the demonstration it reproduces.

    The reproduction ``x̂`` (T', D) is first resampled to the demonstration's ``T``
    samples *by index* (the paper pairs points of equal time index): linear interpolation
    at the fractional indices ``k (T' − 1) / (T − 1)``, ``k = 0 … T − 1``, per dimension
    (no resampling when T' = T). Then::

        SEA = Σ_{k=0}^{T−2} A(x_k, x_{k+1}, x̂_{k+1}, x̂_k)

    where ``A`` is the area of the quadrilateral, computed as the two triangles
    (x_k, x_{k+1}, x̂_{k+1}) and (x_k, x̂_{k+1}, x̂_k), so it works in any D >= 2 (for a
    non-planar quadrilateral in D >= 3, the area of that folded surface). For a quadrilateral
    that crosses itself (the curves intersect between k and k + 1) the two triangles are
    summed, which over-estimates the enclosed area slightly. 0 for identical curves.

    Khansari-Zadeh, S. M. and Billard, A. (2014), "Learning control Lyapunov function to
    ensure stability of dynamical system-based robot reaching motions", Robotics and
    Autonomous Systems 62(6), 752–765.

    Parameters
    ----------
    reproduction : array_like, shape (T', D), or Demonstration
        The model's trajectory from the demonstration's start, T' >= 1 samples.
    demonstration : array_like, shape (T, D), or Demonstration
        The demonstrated positions, T >= 2 samples.

    Returns
    -------
    float
        Area, in the positions' unit squared (m² for Cartesian positions).

    Raises
    ------
    ValueError
        If D < 2 (an area needs a plane: for one dimension compare with :func:`rmse` or
        :func:`dtw_distance`), the dimensions differ, the demonstration has fewer than 2
        samples, or a value is NaN or inf.
    """
    x_hat = as_path("reproduction", reproduction)
    x = as_path("demonstration", demonstration)
    if x_hat.shape[1] != x.shape[1]:
        raise ValueError(
            f"reproduction has {x_hat.shape[1]} dimensions but demonstration has {x.shape[1]}"
        )
    if x.shape[1] < 2:
        raise ValueError(
            "swept_error_area needs D >= 2 dimensions (an area), got D = 1 for reproduction "
            "and demonstration"
        )
    n = x.shape[0]
    if n < 2:
        raise ValueError(f"demonstration has {n} sample: SEA needs T >= 2")
    if x_hat.shape[0] != n:
        source = np.arange(x_hat.shape[0], dtype=float)
        target = np.linspace(0.0, x_hat.shape[0] - 1.0, n)
        x_hat = np.column_stack([np.interp(target, source, column) for column in x_hat.T])
    first = _triangle_areas(x[:-1], x[1:], x_hat[1:])
    second = _triangle_areas(x[:-1], x_hat[1:], x_hat[:-1])
    return float(np.sum(first) + np.sum(second))
