"""Dynamic time warping with the Euclidean local cost: the reference paper's distance
between a reproduction and a demonstration (Sec. IV.A), which may differ in length.

* :func:`dtw_distance` (alias :func:`dtw`) — exact DTW (Sakoe & Chiba 1978), O(n m) time,
  O(m) memory;
* :func:`fastdtw_distance` / :func:`fastdtw_path` — FastDTW (Salvador & Chan 2007), the
  multi-resolution approximation of the same DTW (an upper bound on it) in O(n·radius)
  time and memory, built on the DTW restricted to a window of cells.

All take arrays of shape (T, D) (a 1-D array is one dimension) or
:class:`~lfd_ros.data.demonstration.Demonstration` objects (their positions). See
``docs/metrics.md``.
"""

from __future__ import annotations

import numbers

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.distance import cdist

from lfd_ros.data.demonstration import Demonstration
from lfd_ros.metrics.paths import FloatArray, check_pair

__all__ = ["dtw", "dtw_distance", "fastdtw_distance", "fastdtw_path"]

#: Rows of the cost matrix computed per block (bounds memory to ~8 MB per block).
_BLOCK_CELLS = 1_000_000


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
    x, y = check_pair(a, b)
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


# ---------------------------------------------------------------------- FastDTW


def _check_radius(radius: object) -> int:
    if isinstance(radius, bool) or not isinstance(radius, numbers.Integral):
        raise ValueError(f"radius must be an integer >= 0, got {radius!r}")
    if radius < 0:
        raise ValueError(f"radius must be an integer >= 0, got {radius}")
    return int(radius)


def _windowed_dtw(x: FloatArray, y: FloatArray, low: NDArray[np.intp], high: NDArray[np.intp]
                  ) -> tuple[float, list[tuple[int, int]]]:
    """DTW of ``x`` (n, D) and ``y`` (m, D) restricted to the cells ``low[i] <= j <=
    high[i]`` of each row ``i`` (same recurrence as :func:`dtw_distance`, cells outside the
    window are +inf); returns the cost and the optimal warp path, (0, 0) to (n−1, m−1).

    ``low``/``high`` must be non-decreasing with ``low[0] = 0``, ``high[-1] = m − 1`` and
    ``low[i+1] <= high[i] + 1`` (a connected window). O(number of window cells).
    """
    n = x.shape[0]
    widths = high - low + 1
    starts = np.zeros(n + 1, dtype=np.intp)
    np.cumsum(widths, out=starts[1:])
    rows = np.repeat(np.arange(n), widths)
    cols = np.arange(starts[-1]) - np.repeat(starts[:-1] - low, widths)
    diff = x[rows] - y[cols]
    costs = np.sqrt(np.einsum("ij,ij->i", diff, diff))  # Euclidean local cost per cell
    table = np.empty(starts[-1])
    # first row: only moves along y
    table[: widths[0]] = np.cumsum(costs[: widths[0]])
    for i in range(1, n):
        lo, hi, plo, phi = low[i], high[i], low[i - 1], high[i - 1]
        cost = costs[starts[i] : starts[i + 1]]
        previous = table[starts[i - 1] : starts[i]]
        best = np.full(hi - lo + 1, np.inf)
        # D[i−1, j] for lo <= j <= min(hi, phi) (lo >= plo since low is non-decreasing)
        top = min(hi, phi)
        if top >= lo:
            best[: top - lo + 1] = previous[lo - plo : top - plo + 1]
        # D[i−1, j−1]: j − 1 from max(lo − 1, plo) to min(hi − 1, phi)
        first, last = max(lo - 1, plo), min(hi - 1, phi)
        if last >= first:
            segment = best[first + 1 - lo : last + 2 - lo]
            np.minimum(segment, previous[first - plo : last - plo + 1], out=segment)
        running = np.cumsum(cost)
        best += cost
        best -= running
        np.minimum.accumulate(best, out=best)
        best += running
        table[starts[i] : starts[i + 1]] = best
    # backtrack (ties: diagonal first, then along x, then along y)
    values = table.tolist()
    low_list, high_list, start_list = low.tolist(), high.tolist(), starts.tolist()

    def value(i: int, j: int) -> float:
        if low_list[i] <= j <= high_list[i]:
            return values[start_list[i] + j - low_list[i]]
        return np.inf

    i, j = n - 1, y.shape[0] - 1
    total = value(i, j)
    path = [(i, j)]
    while i > 0 or j > 0:
        if i == 0:
            j -= 1
        elif j == 0:
            i -= 1
        else:
            diagonal, up, left = value(i - 1, j - 1), value(i - 1, j), value(i, j - 1)
            if diagonal <= up and diagonal <= left:
                i, j = i - 1, j - 1
            elif up <= left:
                i -= 1
            else:
                j -= 1
        path.append((i, j))
    path.reverse()
    return float(total), path


def _halve(x: FloatArray) -> FloatArray:
    """Average adjacent pairs of samples: (n, D) → (⌈n/2⌉, D); an odd last sample is kept
    as it is (the mean of itself)."""
    n = x.shape[0]
    even = n - n % 2
    coarse = 0.5 * (x[0:even:2] + x[1:even:2])
    return np.vstack([coarse, x[even:]]) if n % 2 else coarse


def _expanded_window(path: list[tuple[int, int]], n: int, m: int, radius: int
                     ) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Project a warp path of the halved series to the (n, m) grid (each coarse cell
    (i, j) covers the fine cells {2i, 2i+1} × {2j, 2j+1}) and dilate it by ``radius``
    cells in every direction (a (2r+1) × (2r+1) square); per fine row, the first and
    last column of the window."""
    coarse = np.asarray(path, dtype=np.intp)
    low = np.full(n, m, dtype=np.intp)
    high = np.full(n, -1, dtype=np.intp)
    for offset in (0, 1):
        rows = 2 * coarse[:, 0] + offset
        keep = rows < n
        np.minimum.at(low, rows[keep], 2 * coarse[keep, 1])
        np.maximum.at(high, rows[keep], np.minimum(2 * coarse[keep, 1] + 1, m - 1))
    # low and high are non-decreasing (a monotone path): the min/max over rows i−r … i+r
    # are low[i−r] and high[i+r]
    index = np.arange(n)
    low = np.maximum(low[np.maximum(index - radius, 0)] - radius, 0)
    high = np.minimum(high[np.minimum(index + radius, n - 1)] + radius, m - 1)
    return low, high


def _fastdtw(x: FloatArray, y: FloatArray, radius: int) -> tuple[float, list[tuple[int, int]]]:
    n, m = x.shape[0], y.shape[0]
    shortest = radius + 2
    if n <= shortest or m <= shortest:
        return _windowed_dtw(x, y, np.zeros(n, dtype=np.intp), np.full(n, m - 1, np.intp))
    _, coarse_path = _fastdtw(_halve(x), _halve(y), radius)
    low, high = _expanded_window(coarse_path, n, m, radius)
    return _windowed_dtw(x, y, low, high)


def fastdtw_path(a: ArrayLike | Demonstration, b: ArrayLike | Demonstration,
                 radius: int = 1) -> tuple[float, list[tuple[int, int]]]:
    """FastDTW (Salvador & Chan 2007) with Euclidean local cost: its cost and warp path.

    Multi-resolution approximation of :func:`dtw_distance`:

    1. *coarsen* — if either series has at most ``radius + 2`` samples, return the exact
       DTW; otherwise halve both by averaging adjacent pairs,
       ``a'_k = (a_{2k} + a_{2k+1}) / 2`` (an odd last sample is kept alone);
    2. *project* — solve the halved problem recursively; each cell (k, l) of its warp
       path covers the cells {2k, 2k+1} × {2l, 2l+1} of the full-resolution grid;
    3. *refine* — expand the projected path by ``radius`` cells in every direction and run
       the DTW recurrence ``D[i, j] = ‖a_i − b_j‖ + min(D[i−1, j−1], D[i−1, j],
       D[i, j−1])`` only in that window (+inf outside).

    The cost returned is the total local cost ``Σ_(i,j)∈path ‖a_i − b_j‖`` of the path
    found, on the same definition as :func:`dtw_distance` (both ends aligned, no
    normalisation). It is that of *a* valid warp path, so ``fastdtw_distance(a, b, r) >=
    dtw_distance(a, b)`` for every ``r``, with equality whenever the window contains an
    optimal path (always once ``radius + 2 >= min(n, m)``). O((n + m)·radius) time and
    memory.

    Salvador, S. and Chan, P. (2007), "FastDTW: Toward accurate dynamic time warping in
    linear time and space", Intelligent Data Analysis 11(5), 561–580.

    Parameters
    ----------
    a : array_like, shape (n, D), or Demonstration
    b : array_like, shape (m, D), or Demonstration
    radius : int, default 1
        Window expansion in samples, >= 0. Larger is closer to exact and slower.

    Returns
    -------
    distance : float
        Total aligned distance along the path, in the units of the positions.
    path : list of (int, int)
        The warp path, index pairs (i, j) from (0, 0) to (n − 1, m − 1), each step
        (+1, +1), (+1, 0) or (0, +1).

    Raises
    ------
    ValueError
        If ``radius`` is not an integer >= 0, or the inputs are not (T, D) arrays of the
        same D with finite values.
    """
    size = _check_radius(radius)
    x, y = check_pair(a, b)
    return _fastdtw(x, y, size)


def fastdtw_distance(a: ArrayLike | Demonstration, b: ArrayLike | Demonstration,
                     radius: int = 1) -> float:
    """FastDTW distance (Salvador & Chan 2007) with Euclidean local cost.

    The cost of :func:`fastdtw_path` (see there for the algorithm): the total local cost
    ``Σ ‖a_i − b_j‖`` of the warp path FastDTW finds, an upper bound on
    :func:`dtw_distance` equal to it for a large enough ``radius``.

    Parameters
    ----------
    a : array_like, shape (n, D), or Demonstration
    b : array_like, shape (m, D), or Demonstration
    radius : int, default 1
        Window expansion in samples, >= 0.

    Returns
    -------
    float
        Total aligned distance, in the units of the positions.
    """
    return fastdtw_path(a, b, radius)[0]


#: Short alias of :func:`dtw_distance`.
dtw = dtw_distance
