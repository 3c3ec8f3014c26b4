"""Stable Estimator of Dynamical Systems (SEDS), Khansari-Zadeh & Billard, IEEE T-RO 2011.

A time-invariant DS ``ẋ = f(x)`` is learned as the GMR of a joint Gaussian mixture over
``[x; ẋ]``, with the target ``x*`` at the origin (positions are taken relative to it)::

    f(x) = Σ_k h_k(x) (A_k x + b_k),   A_k = Σ_ẋx^k (Σ_x^k)⁻¹,   b_k = μ_ẋ^k − A_k μ_x^k,
    h_k(x) = π_k N(x; μ_x^k, Σ_x^k) / Σ_j π_j N(x; μ_x^j, Σ_x^j)

subject to the SEDS constraints (paper eq. 10; reference paper Sec. III.B)::

    b_k = −A_k x* = 0,    A_k + A_kᵀ ≺ 0,    Σ_k ≻ 0,    0 ≤ π_k ≤ 1,  Σ_k π_k = 1.

They make ``V(x) = ‖x‖²`` a Lyapunov function: ``V̇ = Σ_k h_k xᵀ (A_k + A_kᵀ) x < 0`` for
every ``x ≠ 0``, so the origin is globally asymptotically stable. (The reference paper writes
``A^n = Σ_ẋξ / Σ_ẋξ`` and ``Σ A^n ξ + b^n`` without the parentheses: the matrix is
``Σ_ẋξ^n (Σ_ξ^n)⁻¹`` and ``h_n`` multiplies ``A^n ξ + b^n``; its eq. (7) sums over
demonstrations and samples with ``1/τ`` the total number of samples ``N``.)

**Parametrisation** — the constraints hold by construction, so the problem is
unconstrained apart from simple bounds, solved by L-BFGS-B with analytic gradients:

* priors ``π = softmax(α)``;
* ``Σ_x^k = L_k L_kᵀ + δ I`` with ``L_k`` lower triangular, its diagonal ``exp`` of a
  bounded parameter (so ``Σ_x^k ⪰ δ I``);
* ``A_k = −(B_k B_kᵀ + ε I) + (S_k − S_kᵀ)`` with ``B_k`` any ``D × D`` matrix and ``S_k``
  strictly upper triangular: ``A_k + A_kᵀ = −2 (B_k B_kᵀ + ε I) ⪯ −2ε I``, and every matrix
  whose symmetric part is ``⪯ −ε I`` has this form (``ε = stability_margin``);
* ``μ_ẋ^k = A_k μ_x^k`` (so ``b_k = 0``) and ``Σ_ẋx^k = A_k Σ_x^k``;
* for the likelihood objective also ``Σ_ẋẋ^k = A_k Σ_x^k A_kᵀ + C_k`` with
  ``C_k = M_k M_kᵀ + δ I`` (the conditional covariance ``Σ_{ẋ|x}^k``, Cholesky factor as for
  ``Σ_x``). Any joint covariance with ``Σ_k ≻ 0`` is ``(Σ_x, A, C)`` for exactly one triple,
  so this is a reparametrisation of the whole constrained set, not an approximation: the
  constraint ``A_k + A_kᵀ ≺ 0`` on ``A_k = Σ_ẋx^k (Σ_x^k)⁻¹`` — which the original paper
  imposes with a constrained (SQP) solver — holds for every iterate.

**Objectives** (``objective``), over the N fitting samples ``(x_n, ẋ_n)``:

* ``"mse"`` (paper eq. 7): ``J = (1/N) Σ_n ‖f(x_n) − ẋ_n‖²``; parameters α, μ_x, L, B, S.
  With ``direction_weight`` λ > 0 (the default is 1) a direction term is added,
  ``J + λ (1/N) Σ_n (1 − cos∠(f(x_n), ẋ_n))`` over the samples with ``ẋ_n ≠ 0``: the
  squared error is dominated by the fast samples, while the slow ones near the start and
  the target set the direction of the field there (and the e-dot metric of the LASA
  literature weighs every sample equally). This is an addition to the paper's objective;
  λ = 0 is eq. (7) exactly;
* ``"likelihood"``: ``J = −(1/N) Σ_n log Σ_k π_k N(x_n; μ_x^k, Σ_x^k) N(ẋ_n; A_k x_n, C_k)``,
  i.e. the joint GMM's negative log-likelihood (the joint density factorises into the
  marginal of x and the conditional of ẋ); parameters α, μ_x, L, B, S, M.

Both are computed in scaled units ``x / s_x``, ``ẋ / s_ẋ`` (scalars: the RMS per dimension
of positions and velocities), which leaves the constraint set unchanged because a scalar
scaling preserves ``A + Aᵀ ≺ 0``; ε and δ are in those units.

**Initial guess**: EM on the scaled joint data (k-means++ or DBSCAN initialisation, see
:mod:`lfd_ros.models.gmm`) gives π, μ_x, Σ_x. For ``"mse"`` the ``A_k`` are the joint
least-squares fit of ``ẋ_n ≈ Σ_k h_k(x_n) A_k x_n`` for those gates *under the
constraint* ``½ (A_k + A_kᵀ) ⪯ −4ε I`` — a convex problem, solved by accelerated projected
gradient (:func:`_stable_least_squares`) from the unconstrained solution projected onto
that set (the eigenvalues of the symmetric part clipped, the skew part kept). For
``"likelihood"`` they are that projection alone, onto ``½ (A_k + A_kᵀ) ⪯ −2ε I``, which
was the initial guess of both objectives until the constrained solve replaced it for mse.
The projection can be far from the constrained optimum: on 3-D reaches
(``lfd_ros.data.synthetic.reach_3d``, the reach_3d bag) at K = 12 it started L-BFGS-B at
objectives of 28–311 (scaled units; the zero field scores D + λ = 4), and 1000 iterations
ended at 0.40–11.9; from the constrained solution they start below 1 and end at
0.41–0.60. On LASA (K = 5, ``benchmarks/bench_seds.py``, ``docs/seds.md``) the training
RMSE went from 3.98 to 3.90 mm/s, e-dot 0.068 and reaching 100 % unchanged, and the test
protocol (3 splits × 3 seeds) gives RMSE 5.92 mm/s and e-dot 0.105 from either initial
guess, every test start reaching the target. The bound 4ε rather than 2ε was measured:
with 2ε the test protocol's RMSE was a little lower (5.69), but the field of one Leaf_1
split contracted so slowly that its reproductions did not reach the target in time; with
4ε every reproduction did, in both protocols. For the likelihood objective the constrained
solution was measured as well: its fits end in the same optimum as from the projection on
18 of the 26 LASA shapes, and in a worse one on Khamesh. ``C_k`` is the
responsibility-weighted covariance of the residuals ``ẋ − A_k x``. For ``"mse"``, the
stored ``C_k`` (which the objective does not see) is that of the final residuals weighted
by ``h_k``.

**Certificate**: after every fit (and on loading), ``A_k = Σ_ẋx^k (Σ_x^k)⁻¹`` is recomputed
from the stored covariances — the matrices the velocity field then uses — and
``certificate_[k] = λ_max(A_k + A_kᵀ)`` is stored; every entry must be ``< 0``.

**Conditioning.** The stored joint covariance ``M = [[Σ_x, Σ_x Aᵀ], [A Σ_x, A Σ_x Aᵀ + C]]``
is positive definite whenever ``Σ_x ≻ 0`` and ``C ≻ 0``, but its inverse is
``[[Σ_x⁻¹ + Aᵀ C⁻¹ A, −Aᵀ C⁻¹], [−C⁻¹ A, C⁻¹]]``: with a fast component (large ‖A_k‖, as
500 Hz data with still ends give) and ``C`` at the floor δ I, its smallest eigenvalue is
about ``δ / (1 + ‖A‖²)`` while its largest is about ``‖A‖² ‖Σ_x‖``, and the condition
number passes ``1/ε_machine``: the covariance is no longer numerically positive definite,
and building the GMR fails. For ``"mse"`` the ``C_k`` are not part of the objective (nor of
the field), so they are floored at ``δ (1 + ‖A_k‖²) I`` (scaled units); then
``‖M⁻¹‖ ≤ 4/δ``, the same bound as for ``Σ_x`` alone. For ``"likelihood"`` the fitted
``C_k`` are kept, and a fit that still ends numerically singular raises a ValueError saying
so and what to change.

**Dimensions that do not move** (e.g. a joint held still in every demonstration, whose
encoder is quantised but whose recorded velocity carries noise): their positions carry no
information, their velocities only noise. Regressing that noise on positions that vary
below the covariance floor gives huge gains ``A_k`` along the dimension, and the joint
covariance ``[[Σ_x, Σ_x Aᵀ], [A Σ_x, A Σ_x Aᵀ + C]]`` — positive definite in exact
arithmetic, smallest eigenvalue ``≈ δ / (1 + ‖A‖²)``, largest ``≈ ‖A‖² ‖Σ_x‖`` — then has a
condition number beyond ``1/ε_machine``: it is no longer numerically positive definite.
So a dimension whose RMS distance to the target is at most :data:`STILL_FRACTION` · s_x
is left out of the optimisation (with a warning naming it) and added back afterwards as
``ẋ_j = a (x_j − x*_j)``, the same in every component, with ``a`` the prior-weighted mean
of ``tr(A_k) / D'`` of the learned dimensions (a first-order decay to the target at the
demonstrations' own rate; ``a < 0`` keeps the certificate). Its gate factor is the same
in every component, so the gates are those of the learned dimensions.

**Subsampling**: fitting uses every ``ceil(N / max_samples)``-th sample of each
demonstration (and its last), as the SEDS literature does; metrics may use all samples.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable, Sequence
from typing import Any, ClassVar, Literal

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize
from scipy.special import logsumexp

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet
from lfd_ros.metrics import dtw_distance
from lfd_ros.models.dynamical_system import DSData, DynamicalSystemModel, prepare_ds_data
from lfd_ros.models.gmm import (
    ConvergenceWarning,
    GaussianMixture,
    InitMethod,
    gaussian_log_density,
)
from lfd_ros.models.gmr import (
    GaussianMixtureRegression,
    _check_k,
    _mixture_fields,
    fit_stride,
)
from lfd_ros.models.reproduction_selection import select_by_reproduction

FloatArray = NDArray[np.float64]
Objective = Literal["mse", "likelihood"]

__all__ = [
    "AUTO_CANDIDATES",
    "DEFAULT_DIRECTION_WEIGHT",
    "DEFAULT_MARGIN",
    "SEDS",
    "STILL_FRACTION",
    "Criterion",
    "Objective",
    "gmm_bic_scores",
    "init_seeds",
    "select_n_components",
    "stability_certificate",
]

#: Default ``stability_margin`` ε per objective (scaled units), measured on LASA: see
#: ``docs/seds.md``.
DEFAULT_MARGIN: dict[str, float] = {"mse": 0.005, "likelihood": 0.01}

#: Default ``direction_weight`` λ per objective: the weight of the direction term added to
#: the mse objective, measured on LASA (``docs/seds.md``); the likelihood objective has none.
DEFAULT_DIRECTION_WEIGHT: dict[str, float] = {"mse": 1.0, "likelihood": 0.0}

#: A dimension whose RMS distance to the target, over the fitting samples, is at most this
#: fraction of the RMS over all dimensions (s_x) does not move: it is not learned (see
#: "Dimensions that do not move" in the module docstring). 1e-3 is the covariance floor
#: √δ at the default δ = 1e-6.
STILL_FRACTION = 1e-3

#: Candidate K of the BIC choice (``select_n_components(criterion="gmm_bic")``, the
#: pipeline's ``n_components = 0`` with ``k_selection: bic``).
AUTO_CANDIDATES: tuple[int, ...] = tuple(range(3, 13))

_LOG_DIAG_BOUNDS = (math.log(1e-4), math.log(1e3))
_LOGIT_BOUNDS = (-30.0, 30.0)
_LOG_2PI = float(np.log(2.0 * np.pi))
_DIRECTION_ETA = 1e-3
#: log of the smallest weight computed by :func:`_exp_weights` (e^−40 ≈ 4e-18).
_LOG_WEIGHT_FLOOR = -40.0
#: Largest number of FISTA steps of the initial guess (:func:`_stable_least_squares`).
_INIT_MAX_ITER = 300
#: The mse initial guess constrains every ``½ (A_k + A_kᵀ) ⪯ −_INIT_MARGIN ε I`` (measured:
#: module docstring, "Initial guess").
_INIT_MARGIN = 4.0


def stability_certificate(a: FloatArray) -> FloatArray:
    """``λ_max(A_k + A_kᵀ)`` for each ``A_k`` of shape (K, D, D) → (K,); all < 0 ⇒ stable."""
    return np.linalg.eigvalsh(a + np.swapaxes(a, 1, 2)).max(axis=1)


# ---------------------------------------------------------------------------------------
# Parametrisation
# ---------------------------------------------------------------------------------------


class _Layout:
    """Packing of the SEDS parameters into one vector (all components at once).

    The maps between the vector and the (K, D, D) matrices use flat indices computed once,
    so that each is a single gather or scatter (the objective calls them every
    evaluation)."""

    def __init__(self, k: int, d: int, likelihood: bool) -> None:
        self.k, self.d, self.likelihood = k, d, likelihood
        self.tri = np.tril_indices(d)
        self.diag = self.tri[0] == self.tri[1]
        self.skew = np.triu_indices(d, 1)
        nt, ns = len(self.tri[0]), len(self.skew[0])
        sizes = [("alpha", k), ("mu", k * d), ("lx", k * nt), ("b", k * d * d), ("s", k * ns)]
        if likelihood:
            sizes.append(("lc", k * nt))
        self.slices: dict[str, slice] = {}
        start = 0
        for name, size in sizes:
            self.slices[name] = slice(start, start + size)
            start += size
        self.size = start
        self.nt, self.ns = nt, ns
        # Flat indices into a (K, D, D) array, component-major like the parameters.
        base = (np.arange(k) * d * d)[:, None]
        self._tri_flat = (base + self.tri[0] * d + self.tri[1]).ravel()  # (K·nt,)
        self._tri_diag = np.flatnonzero(np.tile(self.diag, k))  # diagonal entries of those
        self._tri_diag_flat = self._tri_flat[self._tri_diag]
        self._upper_flat = (base + self.skew[0] * d + self.skew[1]).ravel()  # (K·ns,)
        self._lower_flat = (base + self.skew[1] * d + self.skew[0]).ravel()
        self._eye_flat = (base + np.arange(d) * (d + 1)).ravel()  # (K·D,)

    def bounds(self) -> list[tuple[float | None, float | None]]:
        lower = np.full(self.size, -np.inf)
        upper = np.full(self.size, np.inf)
        lower[self.slices["alpha"]], upper[self.slices["alpha"]] = _LOGIT_BOUNDS
        for name in ("lx", "lc") if self.likelihood else ("lx",):
            block = np.zeros((self.k, self.nt), dtype=bool)
            block[:, self.diag] = True
            index = np.arange(self.size)[self.slices[name]].reshape(self.k, self.nt)[block]
            lower[index], upper[index] = _LOG_DIAG_BOUNDS
        return [(None if not np.isfinite(lo) else float(lo),
                 None if not np.isfinite(hi) else float(hi)) for lo, hi in zip(lower, upper)]

    def part(self, theta: FloatArray, name: str) -> FloatArray:
        return theta[self.slices[name]]

    def triangular(self, values: FloatArray) -> FloatArray:
        """(K, nt) parameters → lower-triangular (K, D, D) with ``exp`` diagonal."""
        vals = np.array(values, dtype=float).ravel()
        vals[self._tri_diag] = np.exp(vals[self._tri_diag])
        out = np.zeros(self.k * self.d * self.d)
        out[self._tri_flat] = vals
        return out.reshape(self.k, self.d, self.d)

    def triangular_grad(self, grad_l: FloatArray, lower: FloatArray) -> FloatArray:
        """Chain rule of :meth:`triangular`: dJ/dL (K, D, D) → dJ/dvalues (K·nt,)."""
        g = grad_l.reshape(-1)[self._tri_flat]
        g[self._tri_diag] *= lower.reshape(-1)[self._tri_diag_flat]
        return g

    def triangular_inverse(self, lower: FloatArray) -> FloatArray:
        """Lower-triangular (K, D, D) with positive diagonal → parameters (K·nt,)."""
        vals = lower[:, self.tri[0], self.tri[1]].copy()
        vals[:, self.diag] = np.log(vals[:, self.diag])
        return vals.ravel()

    def a_matrices(self, theta: FloatArray, eps: float) -> tuple[FloatArray, FloatArray]:
        """``A_k = −(B Bᵀ + ε I) + (S − Sᵀ)``; returns (A, B), both (K, D, D)."""
        b = self.part(theta, "b").reshape(self.k, self.d, self.d)
        s = self.part(theta, "s")
        a = np.negative(b @ np.swapaxes(b, 1, 2)).reshape(-1)
        a[self._eye_flat] -= eps
        a[self._upper_flat] += s
        a[self._lower_flat] -= s
        return a.reshape(self.k, self.d, self.d), b

    def a_grad(self, grad_a: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray]:
        """dJ/dA (K, D, D) → (dJ/dB flattened, dJ/dS entries flattened)."""
        g_b = -(grad_a + np.swapaxes(grad_a, 1, 2)) @ b
        flat = grad_a.reshape(-1)
        g_s = flat[self._upper_flat] - flat[self._lower_flat]
        return g_b.ravel(), g_s


def _spd_inverse(cov: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Batched inverse and log-determinant of SPD matrices (K, D, D) via Cholesky."""
    chol = np.linalg.cholesky(cov)
    chol_inv = np.linalg.inv(chol)
    inverse = np.swapaxes(chol_inv, 1, 2) @ chol_inv
    log_det = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
    return inverse, log_det


class _Problem:
    """SEDS objective and analytic gradient on scaled samples X, V of shape (N, D).

    Vectorised over samples and components at once, with no Python loop over either. The
    per-sample arrays are laid out sample-last — (D, N), (K, N), (K, D, N) — so that every
    elementwise operation runs along N contiguous samples (not along D = 2 or 3), and the
    sums over samples are matrix products:

    * the log gates are linear in the sample features ``φ_n = [1, x_n, vec(x_n x_nᵀ)]``
      (F = 1 + D + D², computed once): ``log_gate_kn = w_k · φ_n`` with
      ``w_k = [α_k − ½ log|Σ_k| − ½ μ_kᵀ P_k μ_k, P_k μ_k, −½ vec(P_k)]``, ``P_k = Σ_k⁻¹``,
      so all K × N of them are one (K, F) × (F, N) product; their gradient needs only the
      moments ``Σ_n g_kn φ_n`` of ``g = dJ/dlog_gate``, one (K, N) × (N, F) product;
    * for "mse", ``f_n = Σ_k h_kn A_k x_n`` is one (D, KD) × (KD, N) product with the
      stacked ``h_kn x_n``; with ``o_n = vec(dJ/df_n x_nᵀ)``, both ``dJ/df_n · A_k x_n``
      and ``dJ/dA_k = Σ_n h_kn dJ/df_n x_nᵀ`` are products with the (D², N) matrix of
      the ``o_n``.

    Expanding ``(x − μ)ᵀ P (x − μ)`` costs an absolute rounding error of about
    ``ε_machine ‖x‖² ‖P‖`` ≤ 1e-16 · 10 · 1/δ ≈ 1e-9 in a log gate (scaled units,
    ``Σ_k ⪰ δ I``), far below what the optimisation resolves.
    """

    def __init__(self, x: FloatArray, v: FloatArray, k: int, objective: str,
                 eps: float, delta: float, direction_weight: float = 0.0) -> None:
        self.X, self.V = np.asarray(x, float), np.asarray(v, float)
        self.n, self.d = self.X.shape
        self.layout = _Layout(k, self.d, objective == "likelihood")
        self.objective, self.eps, self.delta = objective, eps, delta
        self.eye = np.eye(self.d)
        self.direction_weight = float(direction_weight)
        n, d = self.n, self.d
        self.Xt, self.Vt = np.ascontiguousarray(self.X.T), np.ascontiguousarray(self.V.T)
        speed = np.sqrt(np.sum(self.Vt * self.Vt, axis=0))
        moving = speed > 0.0
        # ẋ_n / ‖ẋ_n‖, (D, N) (zero for the appended zero-velocity sample: no direction)
        self.Vt_unit = np.where(moving, self.Vt / np.where(moving, speed, 1.0), 0.0)
        self.moving = moving
        # φ_n = [1, x_n, vec(x_n x_nᵀ)] as the rows of (N, F) and the columns of (F, N)
        xt = self.Xt
        self.phi_t = np.vstack([np.ones((1, n)), xt,
                                (xt[:, None, :] * xt[None, :, :]).reshape(d * d, n)])
        self.phi = np.ascontiguousarray(self.phi_t.T)

    def gate_weights(self, theta: FloatArray) -> tuple[FloatArray, ...]:
        """Weights ``W`` (K, F) of the log gates ``W φ`` (class docstring), and the
        intermediates ``(μ, L, P, P μ)``, (K, D), (K, D, D), (K, D, D), (K, D)."""
        lay, d = self.layout, self.d
        mu = lay.part(theta, "mu").reshape(lay.k, d)
        lx = lay.triangular(lay.part(theta, "lx"))
        sigma = lx @ np.swapaxes(lx, 1, 2) + self.delta * self.eye
        precision, log_det = _spd_inverse(sigma)
        p_mu = (precision @ mu[:, :, None])[:, :, 0]
        w = np.empty((lay.k, 1 + d + d * d))
        w[:, 0] = lay.part(theta, "alpha") - 0.5 * log_det - 0.5 * np.sum(mu * p_mu, axis=1)
        w[:, 1:1 + d] = p_mu
        w[:, 1 + d:] = -0.5 * precision.reshape(lay.k, d * d)
        return w, mu, lx, precision, p_mu

    def gates(self, theta: FloatArray) -> tuple[Any, ...]:
        """Log gate terms ``α_k − ½ log|Σ_k| − ½ maha_kn``, shape (K, N), and the
        intermediates ``(μ, L, P, P μ)`` of :meth:`gate_weights`."""
        w, *rest = self.gate_weights(theta)
        return (w @ self.phi_t, *rest)

    def _gate_grad(self, g: FloatArray, mu: FloatArray, lx: FloatArray, precision: FloatArray,
                   p_mu: FloatArray, grad: FloatArray) -> FloatArray:
        """``g = dJ/dlog_gate`` (K, N) → dJ/dμ, dJ/dL into ``grad``; returns ``Σ_n g_kn``.

        With the moments ``m0 = Σ_n g_kn``, ``m1 = Σ_n g_kn x_n``, ``m2 = Σ_n g_kn x_n x_nᵀ``
        and ``S_k = Σ_n g_kn (x_n − μ_k)(x_n − μ_k)ᵀ = m2 − m1 μᵀ − μ m1ᵀ + m0 μ μᵀ``:
        ``dJ/dμ_k = P (m1 − m0 μ)``, ``dJ/dΣ_k = ½ (P S P − m0 P)``.
        """
        lay, d, k = self.layout, self.d, self.layout.k
        moments = g @ self.phi  # (K, F)
        m0 = moments[:, 0]
        m1 = moments[:, 1:1 + d]
        cross = m1[:, :, None] * mu[:, None, :]
        scatter = (moments[:, 1 + d:].reshape(k, d, d) - cross - np.swapaxes(cross, 1, 2)
                   + m0[:, None, None] * (mu[:, :, None] * mu[:, None, :]))
        grad[lay.slices["mu"]] = ((precision @ m1[:, :, None])[:, :, 0]
                                  - m0[:, None] * p_mu).ravel()
        grad_sigma = 0.5 * (precision @ scatter @ precision - m0[:, None, None] * precision)
        grad[lay.slices["lx"]] = lay.triangular_grad(2.0 * grad_sigma @ lx, lx)
        return m0

    def value_and_grad(self, theta: FloatArray) -> tuple[float, FloatArray]:
        """J(θ) and dJ/dθ (see the module docstring for J)."""
        lay, n, d, k = self.layout, self.n, self.d, self.layout.k
        w, mu, lx, precision, p_mu = self.gate_weights(theta)
        a, b = lay.a_matrices(theta, self.eps)
        grad = np.empty(lay.size)
        xt = self.Xt
        log_gate = w @ self.phi_t  # (K, N)
        if self.objective == "mse":
            h = _exp_weights(log_gate - log_gate.max(axis=0))
            h /= h.sum(axis=0)
            hx = (h[:, None, :] * xt[None, :, :]).reshape(k * d, n)  # h_kn x_n
            f = a.transpose(1, 0, 2).reshape(d, k * d) @ hx  # Σ_k h_kn A_k x_n, (D, N)
            e = f - self.Vt
            value = float(np.vdot(e, e)) / n
            df = (2.0 / n) * e  # dJ/df_n
            if self.direction_weight > 0.0:
                term, d_term = _direction_term(f, self.Vt_unit, self.moving)
                value += self.direction_weight * term
                df += self.direction_weight * d_term
            outer = (df[:, None, :] * xt[None, :, :]).reshape(d * d, n)  # vec(dJ/df_n x_nᵀ)
            # dJ/dlog_gate_kn = h_kn dJ/df_n·(A_k x_n − f_n); dJ/dA_k = Σ_n h_kn dJ/df_n x_nᵀ
            g = h * (a.reshape(k, d * d) @ outer - np.sum(f * df, axis=0))
            grad_a = (h @ outer.T).reshape(k, d, d)
            grad[lay.slices["alpha"]] = self._gate_grad(g, mu, lx, precision, p_mu, grad)
        else:
            mc = lay.triangular(lay.part(theta, "lc"))
            cond = mc @ np.swapaxes(mc, 1, 2) + self.delta * self.eye
            c_inv, c_log_det = _spd_inverse(cond)
            resid = self.Vt[None, :, :] - a @ xt  # ẋ_n − A_k x_n, (K, D, N)
            c_resid = c_inv @ resid
            alpha = lay.part(theta, "alpha")
            top = float(alpha.max())
            log_norm_alpha = top + math.log(float(np.exp(alpha - top).sum()))
            # log π_k N(x; μ, Σ) N(v; A x, C), with log_gate = α_k − ½ log|Σ| − ½ maha
            log_joint = (log_gate - (log_norm_alpha + 0.5 * c_log_det + self.d * _LOG_2PI)[
                :, None] - 0.5 * np.sum(resid * c_resid, axis=1))
            peak = log_joint.max(axis=0)
            weights = _exp_weights(log_joint - peak)
            total = weights.sum(axis=0)
            value = -float(np.mean(peak + np.log(total)))
            g = -(weights / total) / n  # −r_kn / N
            priors = np.exp(alpha - log_norm_alpha)
            m0 = self._gate_grad(g, mu, lx, precision, p_mu, grad)
            grad[lay.slices["alpha"]] = m0 - priors * m0.sum()
            # d log N(v; A x, C) / dA = C⁻¹ e xᵀ ; / dC = ½ (C⁻¹ e eᵀ C⁻¹ − C⁻¹)
            gw = g[:, None, :] * c_resid
            grad_a = gw @ self.X
            grad_c = 0.5 * (gw @ np.swapaxes(c_resid, 1, 2) - m0[:, None, None] * c_inv)
            grad[lay.slices["lc"]] = lay.triangular_grad(2.0 * grad_c @ mc, mc)
        g_b, g_s = lay.a_grad(grad_a, b)
        grad[lay.slices["b"]] = g_b
        grad[lay.slices["s"]] = g_s
        return value, grad

    # -- initial guess -------------------------------------------------------------------

    def initial(self, gmm: GaussianMixture) -> FloatArray:
        """θ₀ from a GMM fitted to the scaled joint samples (see the module docstring)."""
        lay, d = self.layout, self.d
        theta = np.zeros(lay.size)
        theta[lay.slices["alpha"]] = np.clip(np.log(np.maximum(gmm.priors_, 1e-12)),
                                             *_LOGIT_BOUNDS)
        theta[lay.slices["mu"]] = gmm.means_[:, :d].ravel()
        sigma_x = gmm.covariances_[:, :d, :d] - self.delta * self.eye
        sigma_x = _nearest_spd(sigma_x, 1e-3 * self.delta + 1e-12)
        theta[lay.slices["lx"]] = _bounded_log_diag(lay, np.linalg.cholesky(sigma_x))
        log_gate, *_ = self.gates(theta)
        h = _softmax_rows(log_gate).T
        # "mse": the constrained least-squares solution (symmetric parts ⪯ −4ε I);
        # "likelihood": the projected unconstrained one, ⪯ −2ε I (module docstring,
        # "Initial guess")
        if lay.likelihood:
            a = _stable_least_squares(self.X, self.V, h, 2.0 * self.eps, 0)
        else:
            a = _stable_least_squares(self.X, self.V, h, _INIT_MARGIN * self.eps)
        sym = -0.5 * (a + np.swapaxes(a, 1, 2)) - self.eps * self.eye
        w, q = np.linalg.eigh(sym)
        b = q * np.sqrt(np.maximum(w, 0.0))[:, None, :]
        theta[lay.slices["b"]] = b.ravel()
        theta[lay.slices["s"]] = (0.5 * (a - np.swapaxes(a, 1, 2)))[
            :, lay.skew[0], lay.skew[1]].ravel()
        if lay.likelihood:
            resp = gmm.predict_proba(np.hstack([self.X, self.V]))
            cond = _residual_covariances(self.X, self.V, a, resp, self.delta)
            theta[lay.slices["lc"]] = _bounded_log_diag(lay, np.linalg.cholesky(cond))
        return theta


def _direction_term(f: FloatArray, v_unit: FloatArray,
                    moving: NDArray[np.bool_]) -> tuple[float, FloatArray]:
    """``(1/N) Σ_n (1 − cos∠(f_n, ẋ_n))`` over the samples with ``ẋ_n ≠ 0`` (``moving``,
    shape (N,)), and its gradient with respect to ``f``; ``f`` and ``v_unit`` (the unit
    ``ẋ_n``, zero where ``ẋ_n = 0``) and the gradient are laid out (D, N).

    ``cos = f·u / ‖f‖_η`` with ``u = ẋ/‖ẋ‖`` and the smoothed norm
    ``‖f‖_η = sqrt(‖f‖² + η²)``, η = 1e-3 (scaled units), so the term stays differentiable
    where ``f = 0``; ``d cos/d f = (u − cos f/‖f‖_η) / ‖f‖_η``. Samples with ``u = 0``
    have ``cos = 0`` and a zero gradient, so they drop out of both.
    """
    n = f.shape[1]
    norm = np.sqrt(np.sum(f * f, axis=0) + _DIRECTION_ETA**2)
    cosine = np.sum(f * v_unit, axis=0) / norm
    value = float(np.count_nonzero(moving) - np.sum(cosine)) / n
    grad = ((cosine / norm) * f - v_unit) / (n * norm)
    return value, grad


def _exp_weights(log_w: FloatArray) -> FloatArray:
    """``exp(log_w)`` for ``log_w ≤ 0`` (log weights relative to their largest), with the
    ones below :data:`_LOG_WEIGHT_FLOOR` set to 0 rather than computed.

    Such a weight is below 4e-18 of the largest one, under the rounding of the sums it
    enters (and of the gradients they give), so it changes nothing but the time: ``exp``
    of far-away components (log weights down to −1e6 on thin components) takes libm's slow
    underflow path, several times the cost of the others.
    """
    out = np.zeros_like(log_w)
    np.exp(log_w, out=out, where=log_w > _LOG_WEIGHT_FLOOR)
    return out


def _softmax_rows(log_w: FloatArray) -> FloatArray:
    """``exp(log_w) / Σ_k exp(log_w)`` over axis 0 (components), shape (K, N), no overflow."""
    w = np.exp(log_w - log_w.max(axis=0))
    return w / w.sum(axis=0)


def _nearest_spd(cov: FloatArray, floor: float) -> FloatArray:
    w, q = np.linalg.eigh(0.5 * (cov + np.swapaxes(cov, 1, 2)))
    return (q * np.maximum(w, floor)[:, None, :]) @ np.swapaxes(q, 1, 2)


def _bounded_log_diag(layout: _Layout, lower: FloatArray) -> FloatArray:
    values = layout.triangular_inverse(lower).reshape(layout.k, layout.nt)
    values[:, layout.diag] = np.clip(values[:, layout.diag], *_LOG_DIAG_BOUNDS)
    return values.ravel()


def _stable_least_squares(x: FloatArray, v: FloatArray, h: FloatArray, margin: float,
                          max_iter: int = _INIT_MAX_ITER) -> FloatArray:
    """``argmin Σ_n ‖Σ_k h_nk A_k x_n − v_n‖²`` (ridge 1e-8) subject to
    ``A_k + A_kᵀ ⪯ −2 margin I`` for every k, shape (K, D, D).

    A convex least-squares problem on a convex set, solved by FISTA (accelerated projected
    gradient, with the gradient restart of O'Donoghue & Candès 2015): the step is
    ``1/λ_max`` of the (KD × KD) Gram matrix, and :func:`_project_stable` is the exact
    Frobenius projection onto the set (the symmetric and skew parts are orthogonal, and
    clipping the eigenvalues projects the symmetric part). It starts from the projected
    unconstrained solution — the initial guess of earlier versions (and still of the
    likelihood objective), which on 3-D reaches left initial objectives of 28–311 (scaled
    units) where this gives below 1 — and
    stops after ``max_iter`` steps or when a step moves A by less than 1e-9 of its norm
    (30–100 steps on LASA, a few ms). ``max_iter = 0`` returns that starting point.
    """
    n, d = x.shape
    k = h.shape[1]
    phi = (h[:, :, None] * x[:, None, :]).reshape(n, k * d)
    gram = phi.T @ phi
    gram.flat[:: k * d + 1] += 1e-8 * (np.trace(gram) / (k * d) + 1.0)
    rhs = phi.T @ v  # (K·D, D): v_n ≈ wᵀ φ_n with w = [A_1ᵀ; …; A_Kᵀ]
    w = np.linalg.solve(gram, rhs)
    current = _project_stable(w.reshape(k, d, d).transpose(0, 2, 1), margin)
    step = 1.0 / float(np.linalg.eigvalsh(gram)[-1])
    ahead, t = current, 1.0
    for _ in range(max_iter):
        w = ahead.transpose(0, 2, 1).reshape(k * d, d)
        moved = w - step * (gram @ w - rhs)
        new = _project_stable(moved.reshape(k, d, d).transpose(0, 2, 1), margin)
        change = new - current
        if np.sum((ahead - new) * change) > 0.0:  # momentum against the descent: restart
            t = 1.0
        t_next = 0.5 * (1.0 + math.sqrt(1.0 + 4.0 * t * t))
        ahead = new + ((t - 1.0) / t_next) * change
        current, t = new, t_next
        if np.sqrt(np.sum(change * change)) <= 1e-9 * (np.sqrt(np.sum(new * new)) + 1e-300):
            break
    return current


def _project_stable(a: FloatArray, margin: float) -> FloatArray:
    """Clip the eigenvalues of the symmetric part of each ``A_k`` to ``≤ −margin``."""
    sym = 0.5 * (a + np.swapaxes(a, 1, 2))
    skew = 0.5 * (a - np.swapaxes(a, 1, 2))
    w, q = np.linalg.eigh(sym)
    return (q * np.minimum(w, -margin)[:, None, :]) @ np.swapaxes(q, 1, 2) + skew


def _residual_covariances(x: FloatArray, v: FloatArray, a: FloatArray, weights: FloatArray,
                          delta: float) -> FloatArray:
    """``C_k = Σ_n w_nk e_nk e_nkᵀ / Σ_n w_nk + δ I`` with ``e_nk = v_n − A_k x_n``."""
    resid = v[:, None, :] - np.einsum("kij,nj->nki", a, x)
    total = np.maximum(weights.sum(axis=0), 1e-12)
    scatter = (weights[:, :, None] * resid).transpose(1, 2, 0) @ resid.transpose(1, 0, 2)
    cov = scatter / total[:, None, None] + delta * np.eye(x.shape[1])
    return 0.5 * (cov + np.swapaxes(cov, 1, 2))


def _add_still_dimensions(
    priors: FloatArray, means: FloatArray, covs: FloatArray, moving: NDArray[np.bool_],
    x: FloatArray, sx: float, sv: float, delta: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The joint mixture of the moving dimensions (K, 2D') extended to all D dimensions.

    Each still dimension j gets, in every component, ``μ_x = mean(x_j)``,
    ``Σ_x = var(x_j) + δ s_x²``, ``A_jj = a`` (no coupling), ``μ_ẋ = a μ_x`` and
    ``Σ_ẋẋ = a² Σ_x + C`` with ``C = δ s_ẋ² (1 + (a s_x / s_ẋ)²)`` (the floor of
    "Conditioning"), ``a`` the prior-weighted mean of ``tr(A_k) / D'``
    (1/s, < 0). ``x`` (N, D) are the unscaled fitting positions (relative to the target).
    """
    k = priors.shape[0]
    d_in = int(moving.sum())
    d = moving.size
    sub_a = covs[:, d_in:, :d_in] @ np.linalg.inv(covs[:, :d_in, :d_in])  # A_k, (K, D', D')
    rate = float(np.sum(priors * np.trace(sub_a, axis1=1, axis2=2)) / d_in)
    index = np.concatenate([np.flatnonzero(moving), d + np.flatnonzero(moving)])
    still = np.flatnonzero(~moving)
    mean_x = x[:, still].mean(axis=0)
    var_x = x[:, still].var(axis=0) + delta * sx * sx
    full_means = np.zeros((k, 2 * d))
    full_means[:, index] = means
    full_means[:, still] = mean_x
    full_means[:, d + still] = rate * mean_x
    full_covs = np.zeros((k, 2 * d, 2 * d))
    full_covs[:, index[:, None], index[None, :]] = covs
    full_covs[:, still, still] = var_x
    full_covs[:, d + still, still] = full_covs[:, still, d + still] = rate * var_x
    gain = (rate * sx / sv) ** 2  # ‖A‖² in scaled units: C floored as for "mse"
    full_covs[:, d + still, d + still] = rate * rate * var_x + delta * sv * sv * (1.0 + gain)
    return priors, full_means, full_covs


# ---------------------------------------------------------------------------------------
# Model
# ---------------------------------------------------------------------------------------


class SEDS(DynamicalSystemModel):
    """Stable Estimator of Dynamical Systems: a GMR velocity field, GAS at the target.

    Parameters
    ----------
    n_components : int
        K, >= 1.
    objective : {"mse", "likelihood"}
        Mean squared velocity error (eq. 7) or negative log-likelihood.
    init : {"kmeans", "dbscan"}
        EM initialisation of the initial guess.
    random_state : int, optional
        Seed of the k-means++ seeding.
    n_init : int
        Number of EM initialisations, >= 1 (as in scikit-learn's ``GaussianMixture``). The
        SEDS optimisation is run from each and the fit with the lowest final objective
        (``objective_``, the fit's own) is kept. The first uses ``random_state`` itself (so
        ``n_init = 1`` is the single fit, and more initialisations never end higher); the
        others use seeds derived from it (:func:`init_seeds`).
    tol : float
        L-BFGS-B stops when the relative objective decrease falls below ``tol``.
    max_iter : int
        Largest number of L-BFGS-B iterations.
    reg_covar : float
        δ: covariance floor in scaled units (``Σ_x ⪰ δ I``, ``C ⪰ δ I``), also EM's.
    stability_margin : float or None
        ε > 0 in scaled units: ``A_k + A_kᵀ ⪯ −2ε I``. ``None`` (default): the measured
        per-objective default :data:`DEFAULT_MARGIN`, 0.005 for ``"mse"`` and 0.01 for
        ``"likelihood"`` (smaller margins made likelihood reproductions on LASA BendedLine
        too slow to reach the target). The value used is ``stability_margin_``.
    direction_weight : float or None
        λ >= 0, the weight of the direction term ``(1/N) Σ_n (1 − cos∠(f(x_n), ẋ_n))``
        added to the ``"mse"`` objective (module docstring). ``0`` is the paper's eq. (7)
        exactly; ``None`` (default): :data:`DEFAULT_DIRECTION_WEIGHT`, 1.0 for ``"mse"``
        (on LASA it lowers e-dot by 6–9 %, RMSE within 0.3 %, ``docs/seds.md``) and 0 for
        ``"likelihood"``, which takes no other value. The value used is
        ``direction_weight_``.
    em_max_iter : int
        EM iterations of the initial guess.
    shift_to_target, trim_speed, max_samples
        Preprocessing (:func:`~lfd_ros.models.dynamical_system.prepare_ds_data`) and
        subsampling (module docstring).
    goal_tolerance, goal_time_constant
        See :class:`~lfd_ros.models.dynamical_system.DynamicalSystemModel`.

    Attributes
    ----------
    names_, target_ : the state names and the target x*, shape (D,)
    priors_ : ndarray, shape (K,)
    means_ : ndarray, shape (K, 2D)
        ``[μ_x^k; μ_ẋ^k]``, relative to the target, ``μ_ẋ^k = A_k μ_x^k``.
    covariances_ : ndarray, shape (K, 2D, 2D)
    A_ : ndarray, shape (K, D, D)
        ``Σ_ẋx^k (Σ_x^k)⁻¹`` from the stored covariances (units 1/s).
    certificate_ : ndarray, shape (K,)
        ``λ_max(A_k + A_kᵀ)``, 1/s; all < 0.
    initial_objective_, objective_ : float
        Objective (scaled units) at the initial guess and after optimisation (of the
        initialisation kept when ``n_init > 1``).
    init_objectives_ : ndarray, shape (n_init,)
        Final objective from every initialisation (the first is ``random_state``'s).
    stability_margin_ : float
        ε used (``stability_margin`` or the objective's default).
    direction_weight_ : float
        λ used (``direction_weight`` or the objective's default).
    n_iter_ : int
        L-BFGS-B iterations. ``n_components_``, ``goal_tolerance_``, ``dt_`` as well.
    converged_ : bool
        Whether L-BFGS-B reported convergence for the fit kept (else ``fit`` warned with a
        :class:`~lfd_ros.models.gmm.ConvergenceWarning`; ``optimizer_message_`` says why).
        Set by ``fit`` only.
    velocity_source_ : str
        Where the fitting velocities came from
        (:func:`~lfd_ros.data.model_inputs.describe_sources`). Set by ``fit`` only.
    still_dimensions_ : tuple of str
        Dimensions that do not move and were not learned (module docstring). Set by
        ``fit`` only.
    """

    TYPE: ClassVar[str] = "seds"
    VERSION: ClassVar[int] = 1

    def __init__(
        self,
        n_components: int = 5,
        *,
        objective: Objective = "mse",
        init: InitMethod = "kmeans",
        random_state: int | None = 0,
        n_init: int = 1,
        tol: float = 1e-8,
        max_iter: int = 1000,
        reg_covar: float = 1e-6,
        stability_margin: float | None = None,
        direction_weight: float | None = None,
        em_max_iter: int = 100,
        shift_to_target: bool = True,
        trim_speed: float | None = None,
        max_samples: int | None = 1000,
        goal_tolerance: float | None = None,
        goal_time_constant: float = 0.1,
    ) -> None:
        self.n_components = n_components
        self.objective = objective
        self.init = init
        self.random_state = random_state
        self.n_init = n_init
        self.tol = tol
        self.max_iter = max_iter
        self.reg_covar = reg_covar
        self.stability_margin = stability_margin
        self.direction_weight = direction_weight
        self.em_max_iter = em_max_iter
        self.shift_to_target = shift_to_target
        self.trim_speed = trim_speed
        self.max_samples = max_samples
        self.goal_tolerance = goal_tolerance
        self.goal_time_constant = goal_time_constant

    def _check_hyperparameters(self) -> None:
        if self.objective not in ("mse", "likelihood"):
            raise ValueError(f"objective must be 'mse' or 'likelihood', got {self.objective!r}")
        for name in ("tol", "reg_covar", "stability_margin", "direction_weight"):
            value = getattr(self, name)
            if name in ("stability_margin", "direction_weight") and value is None:
                continue
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if self.stability_margin is not None and self.stability_margin <= 0:
            raise ValueError("stability_margin must be > 0 (A_k + A_kᵀ ≺ 0 strictly)")
        if self.objective == "likelihood" and self.direction_weight:
            raise ValueError("direction_weight applies to the 'mse' objective only (the "
                             "likelihood objective is a density fit); use None or 0")
        for name in ("max_iter", "em_max_iter"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
        n_init = self.n_init
        if isinstance(n_init, bool) or not isinstance(n_init, (int, np.integer)) or n_init < 1:
            raise ValueError(f"n_init must be an integer >= 1, got {n_init!r}")
        self._check_time_constant()

    def fit(self, demos: DemonstrationSet | Demonstration | Iterable[Demonstration]) -> SEDS:
        """Fit to demonstrations; returns ``self`` with a verified certificate.

        Velocities follow the policy shared by every model
        (:func:`lfd_ros.data.model_inputs.model_inputs`): the demonstrations' own when
        present and consistent with the positions, else Savitzky–Golay (uniform sampling),
        else finite differences.

        Warns
        -----
        VelocityWarning
            Recorded velocities inconsistent with the positions (replaced by estimates).
        UserWarning
            A dimension does not move and is not learned (``still_dimensions_``).
        ConvergenceWarning
            L-BFGS-B stopped without converging (``converged_`` is False).

        Raises
        ------
        ValueError
            K larger than the fitting samples, demonstrations not ending together without
            ``shift_to_target``, a still demonstration, a fitted mixture that is
            numerically singular (the message says what to change), or a bad
            hyperparameter.
        """
        self._fit_data(self._prepared(demos))
        return self

    def _all_scaled_samples(
        self, data: DSData
    ) -> tuple[FloatArray, FloatArray, float, float, NDArray[np.bool_]]:
        """All fitting samples in scaled units, ``(x / s_x, ẋ / s_ẋ, s_x, s_ẋ, moving)``,
        ``moving`` (D,) marking the dimensions that move (RMS > ``STILL_FRACTION``)."""
        x, v = data.stacked(fit_stride(data.n_samples, self.max_samples))
        sx = float(np.sqrt(np.mean(x * x))) or 1.0
        sv = float(np.sqrt(np.mean(v * v))) or 1.0
        xs = x / sx
        moving = np.sqrt(np.mean(xs * xs, axis=0)) > STILL_FRACTION
        return xs, v / sv, sx, sv, moving

    def _scaled_samples(self, data: DSData) -> tuple[FloatArray, FloatArray, float, float]:
        """Fitting samples of the moving dimensions in scaled units:
        ``(x / s_x, ẋ / s_ẋ, s_x, s_ẋ)``."""
        xs, vs, sx, sv, moving = self._all_scaled_samples(data)
        if moving.all():
            return xs, vs, sx, sv
        return xs[:, moving], vs[:, moving], sx, sv

    def _initial_mixture(self, joint: FloatArray, k: int, seed: int | None) -> GaussianMixture:
        """The EM mixture of the scaled joint samples that an initial guess starts from
        (``seed``: ``random_state`` for the first initialisation, see :func:`init_seeds`).
        EM is capped at ``em_max_iter`` on purpose: its non-convergence is not warned."""
        delta = max(float(self.reg_covar), 1e-12)
        gmm = GaussianMixture(k, init=self.init, reg_covar=delta, max_iter=self.em_max_iter,
                              tol=1e-6, random_state=seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            return gmm.fit(joint)

    def _margin(self) -> float:
        """ε actually used: ``stability_margin``, or the objective's default."""
        if self.stability_margin is None:
            return DEFAULT_MARGIN[self.objective]
        return float(self.stability_margin)

    def _direction_weight(self) -> float:
        """λ actually used: ``direction_weight``, or the objective's default."""
        if self.direction_weight is None:
            return DEFAULT_DIRECTION_WEIGHT[self.objective]
        return float(self.direction_weight)

    def _fit_data(self, data: DSData, gmm: GaussianMixture | None = None) -> None:
        """Fit from ``n_init`` EM initialisations and keep the lowest final objective.

        ``gmm``, if given with the right K, is the first initialisation's mixture (the one
        ``random_state`` gives, as :func:`gmm_bic_scores` computes it); the others are
        fitted with the seeds of :func:`init_seeds`.
        """
        xs_all, vs_all, sx, sv, moving = self._all_scaled_samples(data)
        self.still_dimensions_ = tuple(n for n, m in zip(data.names, moving) if not m)
        if self.still_dimensions_:
            rms = np.sqrt(np.mean(xs_all * xs_all, axis=0)) * sx
            one = len(self.still_dimensions_) == 1
            warnings.warn(
                "SEDS: " + ", ".join(f"{name} (RMS distance to the target {rms[j]:.3g})"
                                     for j, name in enumerate(data.names) if not moving[j])
                + f" {'does' if one else 'do'} not move in any demonstration (at most "
                f"{STILL_FRACTION:g} of the motion's RMS scale {sx:.3g}): "
                f"{'its' if one else 'their'} covariance would be singular, so "
                f"{'it is' if one else 'they are'} not learned; the velocity there is a "
                "first-order decay to the target",
                UserWarning,
                stacklevel=3,
            )
        xs, vs = (xs_all, vs_all) if moving.all() else (xs_all[:, moving], vs_all[:, moving])
        k = _check_k(self.n_components, xs.shape[0])
        delta = max(float(self.reg_covar), 1e-12)
        joint = np.hstack([xs, vs])
        self.stability_margin_ = self._margin()
        self.direction_weight_ = self._direction_weight()
        best: tuple[float, float, FloatArray, Any, _Problem] | None = None
        objectives = []
        for i, seed in enumerate(init_seeds(self.random_state, int(self.n_init))):
            mixture = gmm if i == 0 and gmm is not None and gmm.n_components == k else None
            if mixture is None:
                mixture = self._initial_mixture(joint, k, seed)
            problem = _Problem(xs, vs, mixture.n_components_, self.objective,
                               self.stability_margin_, delta, self.direction_weight_)
            theta0 = problem.initial(mixture)
            initial = problem.value_and_grad(theta0)[0]
            result = minimize(
                problem.value_and_grad, theta0, jac=True, method="L-BFGS-B",
                bounds=problem.layout.bounds(),
                options={"maxiter": int(self.max_iter), "ftol": float(self.tol),
                         "gtol": 1e-10, "maxcor": 30},
            )
            theta = result.x if result.fun <= initial else theta0
            objective = float(min(result.fun, initial))
            objectives.append(objective)
            if best is None or objective < best[1]:
                best = (initial, objective, theta, result, problem)
        assert best is not None  # n_init >= 1
        self.initial_objective_, self.objective_, theta, result, problem = best
        self.init_objectives_ = np.asarray(objectives)
        self.n_iter_ = int(result.nit)
        self.optimizer_message_ = str(result.message)
        self.converged_ = bool(result.success)
        self.velocity_source_ = data.velocity_source
        if not self.converged_:
            warnings.warn(
                f"SEDS: L-BFGS-B stopped without converging after {self.n_iter_} iterations "
                f"({self.optimizer_message_}; max_iter={int(self.max_iter)}, "
                f"tol={float(self.tol):g}); the model is usable (its stability certificate "
                "holds) but may fit the demonstrations less well than it could",
                ConvergenceWarning,
                stacklevel=3,
            )
        priors, means, covs = self._joint_mixture(problem, theta, sx, sv)
        if not moving.all():
            priors, means, covs = _add_still_dimensions(
                priors, means, covs, moving, xs_all * sx, sx, sv, delta)
        self._set_ds_state(data)
        try:
            self._set_mixture(priors, means, covs)
        except ValueError as err:
            if "positive definite" not in str(err):
                raise
            cond = np.linalg.cond(covs).max()
            raise ValueError(
                f"SEDS: the fitted mixture is numerically singular (joint covariance "
                f"condition number {cond:.3g}; position scale {sx:.3g}, velocity scale "
                f"{sv:.3g}): some dimension's velocities vary where its positions barely "
                f"do; increase reg_covar (now {float(self.reg_covar):g}), use fewer "
                f"components (now {k}) or smooth the velocities (Preprocessing)"
            ) from err

    def _joint_mixture(self, problem: _Problem, theta: FloatArray, sx: float,
                       sv: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Unscaled joint mixture ``(π, [μ_x; A μ_x], [[Σ_x, Σ_x Aᵀ], [A Σ_x, A Σ_x Aᵀ + C]])``."""
        lay, d = problem.layout, problem.d
        alpha = lay.part(theta, "alpha")
        priors = np.exp(alpha - logsumexp(alpha))
        log_gate, mu, lx, _, _ = problem.gates(theta)
        sigma_x = lx @ np.swapaxes(lx, 1, 2) + problem.delta * problem.eye
        a, _ = lay.a_matrices(theta, problem.eps)
        if lay.likelihood:
            mc = lay.triangular(lay.part(theta, "lc"))
            cond = mc @ np.swapaxes(mc, 1, 2) + problem.delta * problem.eye
        else:
            h = _softmax_rows(log_gate).T
            cond = _residual_covariances(problem.X, problem.V, a, h, problem.delta)
            # C does not enter the mse objective (nor the field): floor it at
            # δ (1 + ‖A_k‖²) I so that the joint covariance stays as well conditioned as Σ_x
            # (module docstring, "Conditioning").
            gain = np.linalg.norm(a, ord=2, axis=(1, 2)) ** 2
            cond = cond + (problem.delta * gain)[:, None, None] * problem.eye
        a_u = a * (sv / sx)
        sigma_u = sigma_x * sx**2
        cross = a_u @ sigma_u  # Σ_ẋx
        covs = np.empty((lay.k, 2 * d, 2 * d))
        covs[:, :d, :d] = sigma_u
        covs[:, d:, :d] = cross
        covs[:, :d, d:] = np.swapaxes(cross, 1, 2)
        vv = cross @ np.swapaxes(a_u, 1, 2) + cond * sv**2
        covs[:, d:, d:] = 0.5 * (vv + np.swapaxes(vv, 1, 2))
        mu_u = mu * sx
        means = np.hstack([mu_u, np.einsum("kij,kj->ki", a_u, mu_u)])
        return priors, means, covs

    def _set_mixture(self, priors: FloatArray, means: FloatArray, covs: FloatArray) -> None:
        d = self.n_dims
        if means.shape[1:] != (2 * d,):
            raise ValueError(f"means: must have shape (K, {2 * d}), got {means.shape}")
        regression = GaussianMixtureRegression(priors, means, covs, range(d), range(d, 2 * d),
                                               offsets=False)
        certificate = stability_certificate(regression.A)
        if not (certificate < 0).all():
            worst = int(np.argmax(certificate))
            raise ValueError(
                f"covariances: stability certificate fails for component {worst}: "
                f"λ_max(A_k + A_kᵀ) = {certificate[worst]:.6g} >= 0"
            )
        self.regression_ = regression
        self.priors_, self.means_, self.covariances_ = priors, means, covs
        self.A_ = regression.A
        self.certificate_ = certificate
        self.n_components_ = int(priors.shape[0])

    @property
    def certified(self) -> bool:
        """Whether every ``λ_max(A_k + A_kᵀ) < 0`` (always True for a fitted model)."""
        return bool((self.certificate_ < 0).all())

    def _field(self, relative: FloatArray) -> FloatArray:
        return self.regression_.predict_one(relative)

    def _field_batch(self, relative: FloatArray) -> FloatArray:
        return self.regression_.predict(relative)

    # -- scores --------------------------------------------------------------------------

    def log_likelihood(self, positions: FloatArray, velocities: FloatArray) -> float:
        """Total ``Σ_n log p(x_n − x*, ẋ_n)`` under the joint mixture (units of the data)."""
        z = np.hstack([np.asarray(positions, float) - self.target_, np.asarray(velocities)])
        log_p = np.log(np.maximum(self.priors_, 1e-300)) + gaussian_log_density(
            z, self.means_, self.covariances_)
        return float(np.sum(logsumexp(log_p, axis=1)))

    def n_parameters(self) -> int:
        """Free parameters: ``(K−1) + K D + K D(D+1)/2 + K D² + K D(D+1)/2``."""
        k, d = self.n_components_, self.n_dims
        return (k - 1) + k * d + k * d * (d + 1) + k * d * d

    def bic(self, demos: DemonstrationSet | Demonstration | Iterable[Demonstration]) -> float:
        """``−2 log L + p ln N`` on the preprocessed (unsubsampled) demonstrations."""
        data = prepare_ds_data(demos, shift_to_target=self.shift_to_target,
                               trim_speed=self.trim_speed)
        return _bic(self, data)

    # -- serialization -------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict: type "seds", version, hyperparameters, mixture, certificate."""
        return self._model_dict(**self._mixture_lists(),
                                certificate=self.certificate_.tolist())

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SEDS:
        """Inverse of :meth:`to_dict`. The certificate is recomputed from the covariances;
        ValueError (naming the field) when it fails or a field is malformed."""
        model: SEDS = cls._loaded(data)
        if "certificate" not in data:
            raise ValueError("certificate: missing from the model dict")
        p, m, c = _mixture_fields(data)
        model._set_mixture(p, m, c)
        model.stability_margin_ = model._margin()
        model.direction_weight_ = model._direction_weight()
        return model


def init_seeds(random_state: int | None, n_init: int) -> list[int | None]:
    """EM seeds of the ``n_init`` initialisations: ``random_state`` itself first, then
    seeds derived from it by :class:`numpy.random.SeedSequence` (``[random_state, i]``);
    all ``None`` (fresh entropy) when ``random_state`` is None."""
    if random_state is None:
        return [None] * n_init
    return [int(random_state)] + [
        int(np.random.SeedSequence([int(random_state), i]).generate_state(1)[0])
        for i in range(1, n_init)]


def _bic(model: SEDS, data: DSData) -> float:
    x, v = data.stacked()
    log_l = model.log_likelihood(x + model.target_, v)
    return float(-2.0 * log_l + model.n_parameters() * math.log(x.shape[0]))


def _mean_dtw(model: SEDS, data: DSData, max_points: int = 200) -> float:
    """Mean exact DTW distance (:func:`lfd_ros.metrics.dtw_distance`) between each
    demonstration the model was fitted on and its reproduction from the same start, each
    subsampled to at most ``max_points`` points (the in-sample ``"dtw"`` criterion)."""
    distances = []
    for x in data.positions:
        _, path, _ = model.reproduce(x[0] + model.target_)
        stride_d = max(1, math.ceil(x.shape[0] / max_points))
        stride_r = max(1, math.ceil(path.shape[0] / max_points))
        distances.append(dtw_distance(path[::stride_r] - model.target_, x[::stride_d]))
    return float(np.mean(distances))


def gmm_bic_scores(data: DSData, candidates: Iterable[int], template: SEDS
                   ) -> tuple[dict[int, float], dict[int, GaussianMixture]]:
    """BIC of the EM mixture of the scaled joint fitting samples ``[x; ẋ]`` for each K.

    The mixtures are exactly the ones SEDS starts its initial guess from (same samples,
    scaling, initialisation and seed), so the chosen one is reused by the final fit. A
    common scaling of the samples shifts every BIC by the same constant, so the choice of K
    is that of the unscaled data.
    """
    xs, vs, _, _ = template._scaled_samples(data)
    joint = np.hstack([xs, vs])
    scores: dict[int, float] = {}
    mixtures: dict[int, GaussianMixture] = {}
    for k in candidates:
        if k > joint.shape[0]:
            continue
        gmm = template._initial_mixture(joint, int(k), template.random_state)
        if gmm.n_components_ != k:  # pragma: no cover - k-means always gives K clusters
            continue
        scores[int(k)] = gmm.bic(joint)
        mixtures[int(k)] = gmm
    return scores, mixtures


#: The optimiser of the held-out fits of the ``"reproduction"`` criterion
#: (:func:`screening_model`): L-BFGS-B to this ``tol`` at least and at most this many
#: iterations (their scores need not be exact; the final fit keeps its own settings).
SCREENING_TOL = 1e-6
SCREENING_MAX_ITER = 300


def screening_model(model: SEDS) -> SEDS:
    """``model`` for a held-out fit of the ``"reproduction"`` criterion: ``tol`` raised to
    :data:`SCREENING_TOL` and ``max_iter`` capped at :data:`SCREENING_MAX_ITER` (a looser
    setting of the model's own is kept). Measured on the bundled bags it halves the time
    of the choice and leaves the chosen K within the noise of the scores."""
    model.tol = max(float(model.tol), SCREENING_TOL)
    model.max_iter = min(int(model.max_iter), SCREENING_MAX_ITER)
    return model


Criterion = Literal["reproduction", "gmm_bic", "bic", "dtw"]
#: The criteria of :func:`select_n_components`.
CRITERIA: tuple[str, ...] = ("reproduction", "gmm_bic", "bic", "dtw")


def select_n_components(
    demos: DemonstrationSet | Demonstration | Iterable[Demonstration],
    candidates: Sequence[int] = (1, 2, 3, 4, 5, 6, 7),
    criterion: Criterion = "bic",
    **params: Any,
) -> tuple[SEDS, dict[int, float]]:
    """Choose K for SEDS from ``candidates`` and return the model fitted at that K.

    The reference paper found no monotonic relation between K and the DTW distance of
    reproductions to demonstrations, so K is chosen by a sweep:

    * ``"reproduction"`` (recommended, used for ``n_components = 0`` by the pipeline with
      :data:`lfd_ros.models.reproduction_selection.DEFAULT_CANDIDATES` = 1 … 8): the reference
      paper's criterion, held out —
      :func:`~lfd_ros.models.reproduction_selection.select_by_reproduction`: per K, SEDS fitted
      without each of 3 folds of the demonstrations (one per demonstration for 2 or 3),
      every held-out demonstration, translated to end at the target, reproduced from its
      start and scored by the exact DTW distance; the smallest K whose mean distance is
      within 5 % of the lowest; then one fit on all demonstrations at that K. The held-out
      fits are :func:`screening_model` s. ``candidates`` must be increasing; those that
      fail to fit are skipped;
    * ``"gmm_bic"`` (``k_selection: bic`` of the pipeline, with :data:`AUTO_CANDIDATES`):
      the BIC ``−2 log L + p ln N`` of the plain EM Gaussian mixture of the joint fitting
      samples ``[x; ẋ]`` (:func:`gmm_bic_scores`). Only EM is run per candidate; SEDS is
      fitted once, at the chosen K, from that very mixture. It scores the density of
      ``[x; ẋ]``, not the reproduction, and picks large K on smooth demonstrations;
    * ``"bic"``: the BIC of each fitted SEDS model's own joint mixture (one SEDS fit per
      candidate). For the ``"mse"`` objective this is noisy: that fit is not a density fit;
    * ``"dtw"``: one SEDS fit per candidate, every demonstration reproduced from its start
      and the DTW distances averaged (each trajectory subsampled to at most 200 points;
      position units): in sample, the fit saw the demonstrations it is scored on.

    Parameters
    ----------
    demos : DemonstrationSet, Demonstration or iterable of them
    candidates : sequence of int
        K values to try (those larger than the samples are skipped).
    criterion : {"reproduction", "gmm_bic", "bic", "dtw"}
    **params
        Other :class:`SEDS` hyperparameters. ``n_init`` applies to the SEDS fits only:
        with ``"gmm_bic"`` the selection (one EM mixture per candidate, seeded with
        ``random_state``) is unchanged, and the final fit at the chosen K starts from that
        mixture and ``n_init − 1`` further ones.

    Returns
    -------
    model : SEDS
        The model fitted at the chosen K.
    scores : dict of int to float
        Score of every K tried (lower is better).
    """
    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {', '.join(map(repr, CRITERIA))}, got "
                         f"{criterion!r}")
    template = SEDS(**params)
    template._check_hyperparameters()
    if criterion == "reproduction":
        model, selection = select_by_reproduction(
            demos, candidates, lambda k: SEDS(**{**params, "n_components": k}),
            screening_factory=lambda k: screening_model(SEDS(**{**params, "n_components": k})))
        assert isinstance(model, SEDS)
        return model, dict(selection.scores)
    data = prepare_ds_data(demos, shift_to_target=template.shift_to_target,
                           trim_speed=template.trim_speed)
    limit = data.stacked(fit_stride(data.n_samples, template.max_samples))[0].shape[0]
    scores: dict[int, float] = {}
    best: SEDS | None = None
    if criterion == "gmm_bic":
        scores, mixtures = gmm_bic_scores(data, candidates, template)
        if scores:
            k_best = min(scores, key=scores.__getitem__)
            best = SEDS(**{**params, "n_components": k_best})
            best._fit_data(data, mixtures[k_best])
    else:
        for k in candidates:
            if k > limit:
                continue
            model = SEDS(**{**params, "n_components": int(k)})
            model._fit_data(data)
            score = _bic(model, data) if criterion == "bic" else _mean_dtw(model, data)
            scores[int(k)] = score
            if best is None or score < scores[best.n_components_]:
                best = model
    if best is None:
        raise ValueError(f"no candidate K in {list(candidates)} fits the {limit} samples")
    return best, scores
