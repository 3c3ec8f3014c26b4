"""Canonical system and normalised Gaussian basis functions of discrete DMPs.

Canonical system (Ijspeert et al. 2013, eq. 2), with optional phase stopping (eq. 18 there)::

    τ ẋ = −α_x x / (1 + α_e ‖ỹ − y‖²),   x(0) = 1

Without phase stopping ``x(t) = exp(−α_x t / τ)``; the *log-phase* ``ℓ = ln x = −α_x t / τ``
is what the code tracks (it is linear in time, so it stays exact when τ changes mid-motion,
and it never underflows). The motion ends at ``x_end = exp(−α_x)``, i.e. ``t = τ``.

Basis functions: ``ψ_i(x) = exp(−h_i (x − c_i)²)``, ``i = 0 … N−1``, with centres evenly
spaced in *time* over ``[0, τ]``: ``c_i = exp(−β i)``, ``β = α_x / (N − 1)``. The width comes
from the overlap of neighbours, but never from a spacing finer than the data resolve: with
the *width spacing* ``β_h = max(β, α_x Δt / τ)`` (``Δt / τ`` = ``min_step``, the
demonstrations' sample step as a fraction of their duration) and
``Δ_i = c_i (1 − e^{−β_h})``,

    h_i = 4 ln(1/overlap) / Δ_i² = 4 ln(1/overlap) / (c_i² (1 − e^{−β_h})²),

so ``ψ_i`` has fallen to ``overlap`` halfway to its next neighbour while ``N − 1 ≤ τ / Δt``
(``β_h = β``: the classical rule, unchanged), and no basis is narrower in time than the
sample step otherwise (``β_h = α_x Δt / τ``: neighbouring bases overlap more, and the forcing
term is interpolated smoothly between the sample phases instead of collapsing to ~0 there;
without the bound, N ≫ samples gives bases far narrower than the sample spacing and an
open-loop rollout whose phases miss the sample phases sees almost no forcing). Then
``h_i (x − c_i)² = κ' (x / c_i − 1)²`` with one constant ``κ' = 4 ln(1/overlap) /
(1 − e^{−β_h})²``, which is the form evaluated here. (The reference paper writes the width
as ``2μ²``; it is ``2σ² = 1 / h_i``.)

Normalised activations ``ψ̄_i = ψ_i / Σ_j ψ_j`` are evaluated exactly (to double precision)
and without 0/0: the bases are local, so only a window of ``n_window`` bases around the
nearest centre carries weight above ``exp(−LOG_CUTOFF)`` relative to the largest one, and
the sum is formed after subtracting the largest log-activation, so it is ≥ 1. The cost of
one phase is independent of N while the widths follow the centre spacing; once they are
bounded by ``min_step`` the window grows like ``N Δt / τ`` (≈ ``10 N Δt / τ`` bases with the
default overlap 0.7).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: Default canonical-system gain: ``x(τ) = exp(−α_x) = 0.01``.
ALPHA_X = math.log(100.0)

#: A basis whose log-activation is this far below the largest one weighs < 2.3e-16.
LOG_CUTOFF = 36.0


def log_phase(times: ArrayLike, tau: float, alpha_x: float = ALPHA_X) -> FloatArray:
    """Log-phase ``ℓ(t) = ln x(t) = −α_x t / τ`` of the undisturbed canonical system.

    Parameters
    ----------
    times : array_like, shape (T,)
        Time since the start of the motion, s.
    tau : float
        Duration τ, s.
    alpha_x : float
        Canonical-system gain.

    Returns
    -------
    ndarray, shape (T,)
    """
    return -alpha_x * np.asarray(times, dtype=np.float64) / tau


class PhaseBasis:
    """N normalised Gaussian bases over the phase of a canonical system.

    Parameters
    ----------
    n_bases : int
        N ≥ 1. With N = 1 the normalised basis is the constant 1.
    alpha_x : float
        Canonical-system gain α_x > 0; the phase ends at ``exp(−α_x)``.
    overlap : float
        Value in (0, 1) that a basis has fallen to halfway to its neighbour (for the width
        spacing ``β_h``, see the module docstring).
    min_step : float
        Shortest time between centres, as a fraction of τ, that sets the widths: the
        demonstrations' sample step ``Δt / τ`` (0, the default, bounds nothing). Widths are
        those of centres ``max(1 / (N − 1), min_step) τ`` apart.

    Attributes
    ----------
    centres : ndarray, shape (N,)
        ``c_i`` (phase units, in ``[exp(−α_x), 1]``).
    widths : ndarray, shape (N,)
        ``h_i``.
    kappa : float
        ``κ' = 4 ln(1/overlap) / (1 − e^{−β_h})²``, so ``h_i = κ' / c_i²``.
    width_spacing : float
        ``β_h = max(β, α_x min_step)``, log-phase.
    n_window : int
        Number of bases evaluated per phase (≤ N).
    log_end : float
        ``−α_x``: log-phase at which the motion ends.
    """

    def __init__(
        self,
        n_bases: int,
        alpha_x: float = ALPHA_X,
        overlap: float = 0.5,
        min_step: float = 0.0,
    ) -> None:
        if not isinstance(n_bases, (int, np.integer)) or isinstance(n_bases, bool):
            raise ValueError(f"n_weights must be an integer, got {n_bases!r}")
        if n_bases < 1:
            raise ValueError(f"n_weights must be at least 1, got {n_bases}")
        if not (math.isfinite(alpha_x) and alpha_x > 0.0):
            raise ValueError(f"alpha_x must be a positive finite number, got {alpha_x!r}")
        if not (1e-12 <= overlap < 1.0):
            raise ValueError(f"overlap must be in [1e-12, 1), got {overlap!r}")
        if not (math.isfinite(min_step) and 0.0 <= min_step <= 1.0):
            raise ValueError(f"min_step must be in [0, 1], got {min_step!r}")
        self.n_bases = int(n_bases)
        self.alpha_x = float(alpha_x)
        self.overlap = float(overlap)
        self.log_end = -self.alpha_x
        self.min_step = float(min_step)
        n = self.n_bases
        index = np.arange(n, dtype=np.float64)
        if n == 1:
            self.spacing = self.alpha_x  # log-phase between centres (unused with N = 1)
            self.centres = np.ones(1)
            self.width_spacing = self.spacing
            self.kappa = 1.0
            self.half_window = 0
        else:
            self.spacing = self.alpha_x / (n - 1)
            self.centres = np.exp(-self.spacing * index)
            # Widths from the centre spacing, but never narrower than the sample step.
            self.width_spacing = max(self.spacing, self.alpha_x * self.min_step)
            ratio = -math.expm1(-self.width_spacing)  # 1 − e^{−β_h}
            self.kappa = 4.0 * math.log(1.0 / self.overlap) / ratio**2
            self.half_window = self._half_window()
        #: ``1 / c_i``, shape (N,).
        self.inverse_centres = np.exp(self.spacing * index) if n > 1 else np.ones(1)
        self.widths = self.kappa * self.inverse_centres**2
        self.n_window = min(n, 2 * self.half_window + 1)
        self._offsets = np.arange(self.n_window)
        #: Row ``s`` holds ``1 / c_{s … s+n_window−1}`` (a strided view, no copy).
        stride = self.inverse_centres.strides[0]
        self._windows = np.lib.stride_tricks.as_strided(
            self.inverse_centres,
            shape=(n - self.n_window + 1, self.n_window),
            strides=(stride, stride),
            writeable=False,
        )

    def _half_window(self) -> int:
        """Smallest W such that bases more than W away from the nearest centre weigh less
        than exp(−LOG_CUTOFF) relative to the largest; N when no such W exists."""
        # Between two centres the largest log-activation is ≥ ln(overlap) (β ≤ β_h), hence
        # the margin.
        root = math.sqrt((LOG_CUTOFF + math.log(1.0 / self.overlap)) / self.kappa)
        if root >= 1.0:  # wide bases: the earliest ones never become negligible
            return self.n_bases
        # The binding side is the earlier centres: κ'(1 − e^{−(W+½)β})² ≥ LOG_CUTOFF.
        half = math.ceil(-math.log1p(-root) / self.spacing - 0.5)
        return max(0, min(half, self.n_bases))

    def nearest(self, log_phase: FloatArray) -> IntArray:
        """Index of the centre nearest in time to each log-phase, shape (T,)."""
        if self.n_bases == 1:
            return np.zeros(np.shape(log_phase), dtype=np.intp)
        index = np.rint(-np.asarray(log_phase) / self.spacing)
        return np.clip(index, 0, self.n_bases - 1).astype(np.intp)

    def window_start(self, log_phase: FloatArray) -> IntArray:
        """First basis index of each phase's evaluation window, shape (T,)."""
        start = self.nearest(log_phase) - self.half_window
        return np.clip(start, 0, self.n_bases - self.n_window)

    def activations(self, log_phase: ArrayLike) -> tuple[IntArray, FloatArray]:
        """Normalised activations ``ψ̄_i(x)`` in windows.

        Parameters
        ----------
        log_phase : array_like, shape (T,)
            ``ln x``; values above 0 are treated as 0, values below the end (``−α_x``)
            as the end.

        Returns
        -------
        start : ndarray of int, shape (T,)
            First basis of each window.
        values : ndarray, shape (T, n_window)
            ``ψ̄_{start+k}(x)``; every row sums to 1. Bases outside the window have
            ψ̄ < 2.3e-16.
        """
        _, start, values = self._unnormalised(log_phase)
        values /= (values @ np.ones(values.shape[1]))[:, None]
        return start, values

    def features(self, log_phase: ArrayLike) -> tuple[IntArray, FloatArray]:
        """Regression features ``x ψ̄_i(x)`` in windows, as :meth:`activations`."""
        lx, start, values = self._unnormalised(log_phase)
        values *= (np.exp(lx) / (values @ np.ones(values.shape[1])))[:, None]
        return start, values

    def _unnormalised(self, log_phase: ArrayLike) -> tuple[FloatArray, IntArray, FloatArray]:
        # Past the end the forcing term is zero anyway: clip there, so the largest
        # activation of every row stays ≥ overlap⁴ and the normalisation needs no shift.
        lx = np.clip(np.asarray(log_phase, dtype=np.float64), self.log_end, 0.0)
        start = self.window_start(lx)
        if self.n_bases == 1:
            return lx, start, np.ones((lx.shape[0], 1))
        values = self._windows[start] * np.exp(lx)[:, None]  # x / c_i
        values -= 1.0
        values *= values
        values *= -self.kappa
        np.exp(values, out=values)
        return lx, start, values

    def dense(self, log_phase: ArrayLike) -> FloatArray:
        """Normalised activations as a dense matrix, shape (T, N) (for small N / plots)."""
        start, values = self.activations(log_phase)
        out = np.zeros((values.shape[0], self.n_bases))
        rows = np.arange(values.shape[0])[:, None]
        out[rows, start[:, None] + self._offsets] = values
        return out

    def shape_function(self, log_phase: ArrayLike, weights: FloatArray) -> FloatArray:
        """``x Σ_i ψ̄_i(x) w_i``, exactly zero once the phase has ended (``ℓ ≤ −α_x``).

        Parameters
        ----------
        log_phase : array_like, shape (T,)
        weights : ndarray, shape (N, D)

        Returns
        -------
        ndarray, shape (T, D)
        """
        lx = np.asarray(log_phase, dtype=np.float64)
        start, values = self.activations(lx)
        gathered = weights[start[:, None] + self._offsets]  # (T, n_window, D)
        out = np.einsum("tk,tkd->td", values, gathered)
        out *= np.exp(np.minimum(lx, 0.0))[:, None]
        out[~self.is_active(lx)] = 0.0
        return out

    def is_active(self, log_phase: ArrayLike) -> NDArray[np.bool_]:
        """True while the phase has not ended, shape (T,).

        The end test has a relative tolerance of 1e-9 on the phase time, so the last sample
        of a demonstration (``t = τ`` up to rounding) counts as ended."""
        return np.asarray(log_phase) > self.log_end * (1.0 - 1e-9)
