"""A smooth motion through waypoints, for the scripted humans' reference (ROS-free, numpy
only).

Between consecutive waypoints ``(t_k, x_k)`` and ``(t_{k+1}, x_{k+1})`` the motion is a
minimum-jerk (quintic) blend, at rest (zero velocity and acceleration) at every waypoint::

    s = (t − t_k) / (t_{k+1} − t_k) ∈ [0, 1]
    x(t) = x_k + (x_{k+1} − x_k) (10 s³ − 15 s⁴ + 6 s⁵)
    ẋ(t) = (x_{k+1} − x_k) (30 s² − 60 s³ + 30 s⁴) / (t_{k+1} − t_k)

:func:`minimum_jerk` samples it on a grid of about ``rate_hz`` samples per second (each
segment evenly, the waypoints themselves included), the input
:class:`lfd_ros.control.scripted_human.ReferenceTrajectory` takes.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.models.inputs import check_positive

FloatArray = NDArray[np.float64]

__all__ = ["check_waypoints", "minimum_jerk", "minimum_jerk_velocity"]


def check_waypoints(times: ArrayLike, positions: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """The waypoints as arrays ``times`` (K,) and ``positions`` (K, D), checked.

    Parameters
    ----------
    times : array_like, shape (K,)
        Strictly increasing, finite, s (K ≥ 2).
    positions : array_like, shape (K, D) or (K,)
        Finite positions (rad or m); (K,) is one axis.

    Raises
    ------
    ValueError
        Naming ``times`` or ``positions`` and, for a time that does not increase, the index.
    """
    t = np.asarray(times, dtype=np.float64)
    x = np.asarray(positions, dtype=np.float64)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"times must be a vector of at least 2 waypoints, got shape {t.shape}")
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[0] != t.size or x.shape[1] < 1:
        raise ValueError(f"positions must have shape ({t.size}, D), got {x.shape}")
    if not np.isfinite(t).all():
        raise ValueError("times must be finite")
    if not np.isfinite(x).all():
        raise ValueError("positions must be finite")
    steps = np.diff(t)
    if (steps <= 0).any():
        k = int(np.flatnonzero(steps <= 0)[0])
        raise ValueError(f"times must increase strictly: times[{k + 1}] = {t[k + 1]} after "
                         f"times[{k}] = {t[k]}")
    return t, x


def _grid(t: FloatArray, rate_hz: float) -> tuple[FloatArray, FloatArray]:
    """Sample times (T,) and the segment index (T,) of each (the last sample: the last
    segment, at s = 1)."""
    pieces, segments = [], []
    for k in range(t.size - 1):
        count = max(1, math.ceil((t[k + 1] - t[k]) * rate_hz - 1e-9))
        pieces.append(np.linspace(t[k], t[k + 1], count + 1)[:-1])
        segments.append(np.full(count, k))
    pieces.append(t[-1:])
    segments.append(np.array([t.size - 2]))
    return np.concatenate(pieces), np.concatenate(segments)


def _phase(t: FloatArray, times: FloatArray, segment: FloatArray) -> FloatArray:
    start, end = times[segment], times[segment + 1]
    return np.clip((t - start) / (end - start), 0.0, 1.0)


def minimum_jerk(times: ArrayLike, positions: ArrayLike, rate_hz: float = 100.0
                 ) -> tuple[FloatArray, FloatArray]:
    """The minimum-jerk motion through the waypoints (the module docstring), sampled.

    Parameters
    ----------
    times : array_like, shape (K,)
        Waypoint times, s, strictly increasing (K ≥ 2).
    positions : array_like, shape (K, D) or (K,)
        Waypoint positions (rad or m).
    rate_hz : float
        Samples per second, > 0: each segment gets ``ceil(duration · rate_hz)`` intervals.

    Returns
    -------
    sample_times : ndarray, shape (T,)
        From ``times[0]`` to ``times[-1]``, every waypoint time included, s.
    sample_positions : ndarray, shape (T, D)
        ``x(t)`` at those times.

    Raises
    ------
    ValueError
        Bad waypoints (:func:`check_waypoints`) or ``rate_hz``.
    """
    t, x = check_waypoints(times, positions)
    rate_hz = check_positive("rate_hz", rate_hz)
    samples, segment = _grid(t, rate_hz)
    s = _phase(samples, t, segment)[:, None]
    blend = 10 * s**3 - 15 * s**4 + 6 * s**5
    return samples, x[segment] + (x[segment + 1] - x[segment]) * blend


def minimum_jerk_velocity(times: ArrayLike, positions: ArrayLike,
                          sample_times: ArrayLike) -> FloatArray:
    """``ẋ(t)`` (T, D) of the motion through the waypoints at ``sample_times`` (T,), s
    (zero before the first waypoint and after the last)."""
    t, x = check_waypoints(times, positions)
    at = np.asarray(sample_times, dtype=np.float64).reshape(-1)
    segment = np.clip(np.searchsorted(t, at, side="right") - 1, 0, t.size - 2)
    s = _phase(at, t, segment)[:, None]
    rate = 30 * s**2 - 60 * s**3 + 30 * s**4
    duration = (t[segment + 1] - t[segment])[:, None]
    velocity = (x[segment + 1] - x[segment]) * rate / duration
    outside = (at < t[0]) | (at > t[-1])
    velocity[outside] = 0.0
    return velocity
