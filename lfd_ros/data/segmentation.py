"""Cutting one recording into demonstrations: on time gaps, or on start/stop markers.

Both functions work on sample times (seconds, sorted) and return index slices into them.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import ArrayLike


def split_on_gaps(times: ArrayLike, max_gap: float) -> list[slice]:
    """Split where consecutive samples are more than ``max_gap`` seconds apart.

    Parameters
    ----------
    times : array_like, shape (T,)
        Sorted sample times, s.
    max_gap : float
        Largest pause (s) that still belongs to one demonstration; must be > 0.

    Returns
    -------
    list of slice
        One slice per demonstration, in time order.
    """
    if not max_gap > 0:
        raise ValueError(f"max_gap must be > 0 s, got {max_gap}")
    times = np.asarray(times, dtype=np.float64)
    if times.size == 0:
        return []
    cuts = np.flatnonzero(np.diff(times) > max_gap) + 1
    bounds = np.concatenate([[0], cuts, [times.size]])
    return [slice(int(a), int(b)) for a, b in itertools.pairwise(bounds)]


def split_on_markers(
    times: ArrayLike, marker_times: ArrayLike, marker_values: ArrayLike
) -> list[slice]:
    """Keep the samples between each ``True`` (start) and the next ``False`` (stop) marker.

    Repeated starts while recording and stops while idle are ignored; a start with no stop
    runs to the last sample.

    Parameters
    ----------
    times : array_like, shape (T,)
        Sorted sample times, s.
    marker_times : array_like, shape (M,)
        Marker times, s (same clock as ``times``), sorted.
    marker_values : array_like of bool, shape (M,)
        True = demonstration starts, False = it stops.

    Returns
    -------
    list of slice
        Samples with ``start <= t <= stop``, one slice per start/stop pair, empty ones
        dropped.
    """
    times = np.asarray(times, dtype=np.float64)
    marker_times = np.asarray(marker_times, dtype=np.float64)
    values = np.asarray(marker_values, dtype=bool)
    spans: list[tuple[float, float]] = []
    start: float | None = None
    for when, value in zip(marker_times, values):
        if value and start is None:
            start = float(when)
        elif not value and start is not None:
            spans.append((start, float(when)))
            start = None
    if start is not None:
        spans.append((start, np.inf))
    slices = []
    for begin, end in spans:
        first = int(np.searchsorted(times, begin, side="left"))
        last = int(np.searchsorted(times, end, side="right"))
        if last > first:
            slices.append(slice(first, last))
    return slices
