"""Distances between a reproduced trajectory and a demonstration, and errors of a
dynamical system's velocities.

* :func:`dtw_distance` (alias :func:`dtw`) — exact dynamic time warping (Sakoe & Chiba
  1978) with the Euclidean distance, the reference paper's metric (Sec. IV.A):
  trajectories may differ in length.
* :func:`fastdtw_distance` / :func:`fastdtw_path` — FastDTW (Salvador & Chan 2007), the
  multi-resolution approximation of the same DTW (an upper bound on it) in O(n·radius)
  time and memory.
* :func:`rmse` — root-mean-square error on a common time grid.
* :func:`edot` — the velocity error measure of SEDS (Khansari-Zadeh & Billard 2011).
* :func:`swept_error_area` — the swept error area, SEA (Khansari-Zadeh & Billard 2014).

All take arrays of shape (T, D) (a 1-D array is one dimension) or
:class:`~lfd_ros.data.demonstration.Demonstration` objects (their positions; for
:func:`edot`, velocity arrays). See ``docs/metrics.md``.
"""

from __future__ import annotations

import numbers

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.distance import cdist

from lfd_ros.data.demonstration import Demonstration

__all__ = [
    "dtw",
    "dtw_distance",
    "edot",
    "fastdtw_distance",
    "fastdtw_path",
    "rmse",
    "swept_error_area",
]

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
    x, y = _check_pair(a, b)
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


# ---------------------------------------------------------------------- dynamical systems


def _check_weight(name: str, value: float) -> float:
    number = float(value)
    if not np.isfinite(number) or number < 0.0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return number


def edot(velocities: ArrayLike, predicted: ArrayLike, r: float = 0.6, q: float = 0.4,
         eps: float = 1e-12) -> float:
    """Velocity error of a dynamical system, the measure of SEDS (Khansari-Zadeh & Billard
    2011, the error used to compare the models in its experiments).

    With ``ẋ_t`` the demonstrated velocities and ``ẋ̂_t = f(x_t)`` the model's velocities
    at the demonstrated positions, ``T`` samples (of all demonstrations, concatenated)::

        e = 1/T Σ_t sqrt( r (1 − ẋ_tᵀ ẋ̂_t / (‖ẋ_t‖ ‖ẋ̂_t‖ + ε))²
                          + q (ẋ_t − ẋ̂_t)ᵀ (ẋ_t − ẋ̂_t) / (‖ẋ_t‖ ‖ẋ̂_t‖ + ε) )

    The first term penalises the direction (``1 − cos`` of the angle between both), the
    second the difference relative to the speeds; ``r`` and ``q`` weigh them (the paper
    uses r = 0.6, q = 0.4), ``ε`` avoids a division by zero. Unitless: invariant to a
    common scaling ``c > 0`` of both velocity sets and to a rotation of both. 0 when
    ``ẋ̂ = ẋ ≠ 0``; for equal speeds it is ``sqrt(4r + 4q)`` (= 2 for r + q = 1) when
    opposite and ``sqrt(r + 2q)`` when orthogonal. Note that a sample where both are exactly
    zero (a demonstration at rest) contributes ``sqrt(r)``, as in the formula; drop at-rest
    samples before calling when that matters.

    Khansari-Zadeh, S. M. and Billard, A. (2011), "Learning stable nonlinear dynamical
    systems with Gaussian mixture models", IEEE Transactions on Robotics 27(5), 943–957.

    Parameters
    ----------
    velocities : array_like, shape (T, D)
        Demonstrated velocities ẋ, units per s (1-D: one dimension).
    predicted : array_like, shape (T, D)
        The model's velocities ẋ̂ at the demonstrated positions, same units.
    r, q : float, default 0.6, 0.4
        Weights of the direction and magnitude terms, >= 0.
    eps : float, default 1e-12
        Regulariser of the denominators, >= 0 (units per s squared).

    Returns
    -------
    float
        Mean error, unitless.
    """
    for name, value in (("velocities", velocities), ("predicted", predicted)):
        if isinstance(value, Demonstration):  # its positions are not velocities
            raise ValueError(f"{name} must be a velocity array (T, D), got a Demonstration")
    observed, model = _as_path("velocities", velocities), _as_path("predicted", predicted)
    if observed.shape != model.shape:
        raise ValueError(
            f"velocities has shape {observed.shape} but predicted has {model.shape}: edot "
            "needs the model's velocity at each demonstrated sample"
        )
    weight_r, weight_q = _check_weight("r", r), _check_weight("q", q)
    regulariser = _check_weight("eps", eps)
    speeds = np.linalg.norm(observed, axis=1) * np.linalg.norm(model, axis=1) + regulariser
    with np.errstate(divide="ignore", invalid="ignore"):  # 0/0 only when eps = 0
        cosine = np.einsum("ij,ij->i", observed, model) / speeds
        difference = observed - model
        relative = np.einsum("ij,ij->i", difference, difference) / speeds
    return float(np.mean(np.sqrt(weight_r * (1.0 - cosine) ** 2 + weight_q * relative)))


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
    x_hat = _as_path("reproduction", reproduction)
    x = _as_path("demonstration", demonstration)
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


#: Short alias of :func:`dtw_distance`.
dtw = dtw_distance
