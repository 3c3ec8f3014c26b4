"""Regression of DMP weights on forcing-term targets.

The forcing term is linear in the weights: ``f_t = φ_t · w`` with features
``φ_{t,i} = x_t ψ̄_i(x_t)`` (normalised activations times the phase). Given targets
``F`` (T, D) — the demonstrated forcing divided by the amplitude factor, see
:mod:`lfd_ros.models.dmp` — two estimators are offered:

* **ridge** (default): ``(Φᵀ Φ / T + λ I) w = Φᵀ F / T``, solved by Cholesky (never an
  inverse); dense for N ≤ 256, banded otherwise (the bases are local, so ``Φᵀ Φ`` is banded
  with bandwidth ``n_window − 1``): O(T n² + N n²), finite for any N thanks to λ > 0. With
  more bases than samples (N > T, all demonstrations together) the same solution is
  computed in its dual form ``w = Φᵀ (Φ Φᵀ + λ T I)⁻¹ F``: once the widths are bounded by
  the sample step the window n grows like N / T, and the band of ``Φᵀ Φ`` (n × N values,
  2.8 GB for N = 100 000 and 300-sample demonstrations) would not fit, while ``Φ Φᵀ``
  (samples sorted by phase) is banded with about ``2 n T / N`` (≈ 20 × the number of
  demonstrations) diagonals whatever N: O(T n² · T / N) time, O(T n) memory.
* **lwr**: locally weighted regression, one independent weighted least-squares problem per
  basis, the reference paper's eq. (5) written as in Ijspeert et al. 2013 (the paper's
  ``q_t`` is the phase term ``s_t = x_t (g − y0)``)::

      J_i = Σ_t ψ_i(x_t) (f_t − w_i s_t)²   ⇒   w_i = sᵀ Γ_i f / sᵀ Γ_i s,  Γ_i = diag ψ_i(x_t)

  evaluated in the log domain per basis (each ψ_i is divided by its largest value over the
  samples), so a basis far from every sample — e.g. 100 000 bases for 1001 samples — gets
  the value of its nearest samples instead of 0/0.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import solveh_banded
from scipy.linalg.lapack import dposv

from lfd_ros.models.bases import LOG_CUTOFF, PhaseBasis

FloatArray = NDArray[np.float64]

#: Largest number of weights solved with a dense Cholesky factorisation.
DENSE_MAX = 256
#: Values gathered at once by :func:`lwr_weights` (bases × samples in reach × D).
LWR_CHUNK = 1 << 21


def ridge_weights(
    basis: PhaseBasis, log_phase: FloatArray, targets: FloatArray, regularization: float
) -> FloatArray:
    """Ridge-regression weights, shape (N, D).

    Parameters
    ----------
    basis : PhaseBasis
    log_phase : ndarray, shape (T,)
        ``ln x_t`` of the samples.
    targets : ndarray, shape (T, D)
        ``F_t`` to fit with ``x_t Σ_i ψ̄_i(x_t) w_i``.
    regularization : float
        λ > 0 of the per-sample-averaged objective ``‖F − Φ w‖² / T + λ ‖w‖²``.
    """
    n_samples = log_phase.shape[0]
    start, values = basis.features(log_phase)
    n, width = basis.n_bases, basis.n_window
    if n > max(n_samples, DENSE_MAX):
        return _dual_ridge(n, start, values, targets, regularization * n_samples)
    if n <= DENSE_MAX:
        flat = np.zeros(n_samples * n)
        index = (start + np.arange(0, n_samples * n, n))[:, None] + np.arange(width)
        flat[index.ravel()] = values.ravel()
        design = flat.reshape(n_samples, n)
        gram = _gram(design, start, width)
        rhs = design.T @ targets
        gram.flat[:: n + 1] += regularization * n_samples
        _, solution, info = dposv(gram, rhs, lower=0, overwrite_a=1, overwrite_b=1)
        if info != 0:  # cannot happen with λ > 0 unless the data overflow
            raise ValueError(f"ridge regression failed (LAPACK dposv info={info})")
        return solution
    columns = start[:, None] + np.arange(width)
    # Banded normal equations, upper form: band[width − 1 + i − j, j] = G[i, j], i ≤ j.
    band = np.zeros((width, n))
    for offset in range(width):
        products = values[:, : width - offset] * values[:, offset:]
        cols = columns[:, offset:]
        band[width - 1 - offset] += np.bincount(
            cols.ravel(), weights=products.ravel(), minlength=n
        )
    band[width - 1] += regularization * n_samples
    flat = columns.ravel()
    rhs = np.column_stack([
        np.bincount(flat, weights=(values * target[:, None]).ravel(), minlength=n)
        for target in targets.T
    ])
    return solveh_banded(band, rhs, lower=False, check_finite=False)


def _dual_ridge(
    n: int, start: NDArray[np.intp], values: FloatArray, targets: FloatArray, ridge: float
) -> FloatArray:
    """``Φᵀ (Φ Φᵀ + ridge I)⁻¹ F`` for a design whose row t is ``values[t]`` in columns
    ``[start_t, start_t + width)``, shape (N, D).

    With the rows sorted by their window, ``Φ Φᵀ`` is banded (two rows interact only when
    their windows overlap). It is accumulated over blocks of ``width`` columns: the rows
    touching block b are contiguous and contribute ``M_b M_bᵀ`` (dense BLAS), and the
    banded system is solved by Cholesky: O(T m²) for m rows per block (m ≈ 2 n T / N),
    independent of N."""
    n_samples, width = values.shape
    order = np.argsort(start, kind="stable")
    start, values = start[order], values[order]
    first_block = start // width
    last_block = (start + width - 1) // width
    n_blocks = int(last_block[-1]) + 1
    blocks = np.arange(n_blocks)
    # Rows touching block b: first_block ≤ b ≤ last_block, a contiguous range (both sorted).
    lows = np.searchsorted(last_block, blocks, side="left")
    highs = np.searchsorted(first_block, blocks, side="right")
    upper = int((highs - lows).max()) - 1  # superdiagonals of the band
    offsets = np.arange(width)

    def block_design(block: int, low: int, high: int) -> FloatArray:
        """Rows ``low:high`` of Φ restricted to the columns of ``block``, dense."""
        column = start[low:high, None] + offsets - block * width
        column[(column < 0) | (column >= width)] = width  # the other block: dropped
        dense = np.zeros((high - low, width + 1))
        dense[np.arange(high - low)[:, None], column] = values[low:high]
        return dense[:, :width]

    band = np.zeros((upper + 1, n_samples))  # band[upper + i − j, j] = K[i, j], i ≤ j
    for block, low, high in zip(blocks, lows, highs):
        if high > low:
            part = block_design(block, low, high)
            square = part @ part.T
            for offset in range(high - low):
                band[upper - offset, low + offset : high] += np.diagonal(square, offset)
    band[upper] += ridge
    dual = solveh_banded(
        band, np.asarray(targets, dtype=np.float64)[order], lower=False, check_finite=False
    )
    # w = Φᵀ α, block by block (every column belongs to exactly one block).
    weights = np.zeros((n, dual.shape[1]))
    for block, low, high in zip(blocks, lows, highs):
        if high > low:
            part = block_design(block, low, high)
            columns = slice(block * width, min(n, (block + 1) * width))
            weights[columns] = (part.T @ dual[low:high])[: columns.stop - columns.start]
    return weights


def _gram(design: FloatArray, start: NDArray[np.intp], width: int) -> FloatArray:
    """``design.T @ design`` exploiting that row t is zero outside columns
    ``[start_t, start_t + width)``: rows are grouped by ``start // width`` and each group
    only touches a ``2 width`` square (O(T width²) instead of O(T N²))."""
    n = design.shape[1]
    if n <= 3 * width:
        return design.T @ design
    group = start // width
    if (np.diff(group) < 0).any():  # several demonstrations: sort the rows by group
        order = np.argsort(group, kind="stable")
        design, group = design[order], group[order]
    bounds = np.searchsorted(group, np.arange(group[-1] + 2))
    gram = np.zeros((n, n))
    for block in range(bounds.size - 1):
        first, last = bounds[block], bounds[block + 1]
        if first == last:
            continue
        low = block * width
        high = min(n, low + 2 * width)
        rows = design[first:last, low:high]
        gram[low:high, low:high] += rows.T @ rows
    return gram


def lwr_weights(basis: PhaseBasis, log_phase: FloatArray, targets: FloatArray) -> FloatArray:
    """Locally weighted regression weights, shape (N, D).

    ``w_i = Σ_t ψ_i(x_t) x_t F_t / Σ_t ψ_i(x_t) x_t²`` with un-normalised ``ψ_i`` as in
    Ijspeert et al. 2013, evaluated per basis over the samples whose activation is within
    ``exp(−LOG_CUTOFF)`` of the basis' largest one.
    """
    order = np.argsort(-log_phase, kind="stable")  # increasing time ⇒ decreasing phase
    phase = np.exp(log_phase[order])[::-1]  # increasing phase
    values = targets[order][::-1]
    centres, widths = basis.centres, basis.widths
    n_samples = phase.shape[0]
    # Nearest sample of each centre, then the samples whose activation is not negligible.
    if n_samples == 1:
        nearest_distance = np.abs(phase[0] - centres)
    else:
        right = np.clip(np.searchsorted(phase, centres), 1, n_samples - 1)
        nearest_distance = np.minimum(
            np.abs(phase[right] - centres), np.abs(phase[right - 1] - centres)
        )
    reach = np.sqrt(nearest_distance**2 + LOG_CUTOFF / widths)
    low = np.searchsorted(phase, centres - reach, side="left")
    high = np.searchsorted(phase, centres + reach, side="right")
    high = np.maximum(high, low + 1)
    low = np.minimum(low, n_samples - 1)
    length = int((high - low).max())
    # Bases in chunks, so the (bases, L, D) gather stays bounded (~LWR_CHUNK values) when
    # wide bases reach many samples (N ≫ T); each basis' sums are formed as in one piece.
    chunk = max(1, LWR_CHUNK // (length * values.shape[1]))
    weights = np.empty((centres.size, values.shape[1]))
    for first in range(0, centres.size, chunk):
        rows = slice(first, first + chunk)
        index = low[rows, None] + np.arange(length)
        valid = index < high[rows, None]
        index = np.minimum(index, n_samples - 1)
        distance = phase[index] - centres[rows, None]
        log_psi = -widths[rows, None] * distance * distance
        log_psi = np.where(valid, log_psi, -np.inf)
        log_psi -= log_psi.max(axis=1, keepdims=True)
        psi = np.exp(log_psi)  # (chunk, L), largest entry of each row is 1
        x = phase[index]
        numerator = np.einsum("nl,nld->nd", psi * x, values[index])
        denominator = np.einsum("nl,nl->n", psi, x * x)
        weights[rows] = numerator / denominator[:, None]
    return weights
