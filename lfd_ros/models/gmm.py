"""Gaussian mixture model fitted by expectation–maximisation (EM).

The density of a sample ``x ∈ ℝ^D`` is ``p(x) = Σ_k π_k N(x; μ_k, Σ_k)`` with priors
``π_k ≥ 0``, ``Σ_k π_k = 1``, means ``μ_k`` and covariances ``Σ_k ≻ 0``.

EM (Dempster, Laird & Rubin 1977), with responsibilities in the log domain::

    E-step:  log r_nk = log π_k + log N(x_n; μ_k, Σ_k) − logsumexp_j(…)      (never 0/0)
    M-step:  N_k = Σ_n r_nk,   π_k = N_k / N,   μ_k = Σ_n r_nk x_n / N_k,
             Σ_k = (Σ_n r_nk (x_n − μ_k)(x_n − μ_k)ᵀ + λ I) / N_k

**Regularisation.** ``λ = ε N / K`` with ``ε = reg_covar · σ̄²`` (σ̄² the mean per-dimension
variance of x, so ``reg_covar`` is scale free): a component holding an average share
``N / K`` of the samples gets ``ε I`` added to its covariance, as usual, and a component
holding few samples gets more. This is exactly the M-step of the penalised (MAP) objective

    L(θ) = (1/N) Σ_n log p(x_n) − (ε / 2K) Σ_k tr(Σ_k⁻¹)

(an improper inverse-Wishart-type prior), so every EM iteration provably never decreases
``L`` (:attr:`GaussianMixture.objective_history_`), and every ``Σ_k ⪰ (λ / N_k) I ≻ 0``.
The plain mean log-likelihood is recorded as well (``log_likelihood_history_``).

**Initialisation** (``init``): ``"kmeans"`` — hard labels of k-means with k-means++ seeding
(:mod:`lfd_ros.models.clustering`); ``"dbscan"`` — DBSCAN clusters of the standardised
samples, as the reference paper tried. DBSCAN chooses its own number of clusters ``C``;
with ``n_components=None`` the mixture uses ``C`` components, otherwise the ``K`` largest
clusters are kept (the rest and the noise go to the nearest kept cluster) or, when
``C < K``, the largest clusters are split in two by 2-means until there are ``K``. Either
way the first M-step starts from those labels.
"""

from __future__ import annotations

import warnings
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import solve_triangular
from scipy.special import logsumexp

from lfd_ros.errors import ConvergenceWarning
from lfd_ros.models.clustering import dbscan, default_eps, kmeans, nearest

FloatArray = NDArray[np.float64]

__all__ = [
    "ConvergenceWarning",
    "GaussianMixture",
    "InitMethod",
    "PointResponsibilities",
    "gaussian_log_density",
    "n_gmm_parameters",
]

InitMethod = Literal["kmeans", "dbscan"]

_LOG_2PI = float(np.log(2.0 * np.pi))
_TINY = float(np.finfo(np.float64).tiny)


def gaussian_log_density(x: FloatArray, means: FloatArray, covariances: FloatArray) -> FloatArray:
    """``log N(x_n; μ_k, Σ_k)`` for every sample and component, shape (N, K).

    ``log N = −½ (D log 2π + log |Σ_k| + ‖L_k⁻¹ (x_n − μ_k)‖²)`` with the Cholesky factor
    ``Σ_k = L_k L_kᵀ``, all components at once: one batched Cholesky, the K small
    triangular inverses ``L_k⁻¹`` and one batched product with the (K, D, N) differences
    (the covariance itself is never inverted).

    Parameters
    ----------
    x : ndarray, shape (N, D)
    means : ndarray, shape (K, D)
    covariances : ndarray, shape (K, D, D), symmetric positive definite.
    """
    d = x.shape[1]
    chol = np.linalg.cholesky(covariances)
    z = np.linalg.inv(chol) @ (x.T[None, :, :] - means[:, :, None])  # (K, D, N)
    log_det = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
    maha = np.einsum("kdn,kdn->kn", z, z)
    return np.ascontiguousarray((-0.5 * (d * _LOG_2PI + log_det[:, None] + maha)).T)


def n_gmm_parameters(n_components: int, n_dims: int) -> int:
    """Free parameters of a full-covariance GMM: ``(K − 1) + K D + K D (D + 1) / 2``."""
    return (n_components - 1) + n_components * n_dims + n_components * n_dims * (n_dims + 1) // 2


class GaussianMixture:
    """Full-covariance Gaussian mixture fitted by regularised EM.

    Parameters
    ----------
    n_components : int or None
        K, >= 1. ``None`` only with ``init="dbscan"`` (K chosen by DBSCAN).
    init : {"kmeans", "dbscan"}
        Initial clustering (see the module docstring).
    reg_covar : float
        Scale-free covariance regularisation ε / σ̄², >= 0 (> 0 recommended).
    tol : float
        Stop when the penalised mean log-likelihood improves by less than ``tol``
        (nats per sample) in one iteration.
    max_iter : int
        Largest number of EM iterations, >= 0 (0: the initial clustering's M-step only).
    random_state : int, numpy.random.Generator or None
        Seed of the k-means++ seeding.
    dbscan_eps : float, optional
        DBSCAN radius in standardised units (default :func:`~clustering.default_eps`).
    dbscan_min_samples : int, optional
        DBSCAN core threshold (default ``2 D + 1``).

    Attributes
    ----------
    n_components_ : int
    priors_ : ndarray, shape (K,)
    means_ : ndarray, shape (K, D)
    covariances_ : ndarray, shape (K, D, D)
    log_likelihood_history_ : list of float
        Mean log-likelihood per sample before the first and after every EM iteration.
    objective_history_ : list of float
        Penalised objective L(θ) at the same points; never decreases.
    n_iter_ : int
    converged_ : bool
        Whether the objective's last improvement fell below ``tol`` within ``max_iter``
        iterations; when it did not (and ``max_iter > 0``), ``fit`` warns with a
        :class:`ConvergenceWarning`.
    reg_ : float
        λ actually added (units of x squared).
    """

    def __init__(
        self,
        n_components: int | None = 3,
        *,
        init: InitMethod = "kmeans",
        reg_covar: float = 1e-6,
        tol: float = 1e-6,
        max_iter: int = 200,
        random_state: int | np.random.Generator | None = None,
        dbscan_eps: float | None = None,
        dbscan_min_samples: int | None = None,
    ) -> None:
        self.n_components = n_components
        self.init = init
        self.reg_covar = reg_covar
        self.tol = tol
        self.max_iter = max_iter
        self.random_state = random_state
        self.dbscan_eps = dbscan_eps
        self.dbscan_min_samples = dbscan_min_samples

    # -- fitting -------------------------------------------------------------------------

    def _check(self, x: ArrayLike) -> FloatArray:
        data = np.asarray(x, dtype=np.float64)
        if data.ndim != 2 or data.shape[1] == 0:
            raise ValueError(f"x must have shape (N, D), got {data.shape}")
        if not np.isfinite(data).all():
            raise ValueError("x has NaN or inf values")
        if self.init not in ("kmeans", "dbscan"):
            raise ValueError(f"init must be 'kmeans' or 'dbscan', got {self.init!r}")
        k = self.n_components
        if k is None:
            if self.init != "dbscan":
                raise ValueError("n_components=None needs init='dbscan'")
        elif isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
            raise ValueError(f"n_components must be an integer >= 1, got {k!r}")
        elif k > data.shape[0]:
            raise ValueError(
                f"n_components={k} is larger than the {data.shape[0]} samples"
            )
        if not np.isfinite(self.reg_covar) or self.reg_covar < 0:
            raise ValueError(f"reg_covar must be a finite number >= 0, got {self.reg_covar!r}")
        if not np.isfinite(self.tol) or self.tol < 0:
            raise ValueError(f"tol must be a finite number >= 0, got {self.tol!r}")
        if int(self.max_iter) != self.max_iter or self.max_iter < 0:
            raise ValueError(f"max_iter must be an integer >= 0, got {self.max_iter!r}")
        return data

    def _initial_labels(self, x: FloatArray, rng: np.random.Generator) -> np.ndarray:
        if self.init == "kmeans":
            _, labels = kmeans(x, int(self.n_components), rng)  # type: ignore[arg-type]
            return labels
        scale = x.std(axis=0)
        z = (x - x.mean(axis=0)) / np.where(scale > 0, scale, 1.0)
        min_samples = self.dbscan_min_samples or 2 * x.shape[1] + 1
        eps = self.dbscan_eps or default_eps(z, min_samples)
        labels = dbscan(z, eps, min_samples)
        return _resolve_clusters(z, labels, self.n_components, rng)

    def fit(self, x: ArrayLike, labels: ArrayLike | None = None) -> GaussianMixture:
        """Fit to samples ``x`` of shape (N, D); returns ``self``.

        ``labels`` (N,), integers 0 … K − 1 each used at least once, replace the initial
        clustering (``init``) when given: EM starts from their M-step (LPV-DS starts EM on
        positions from a clustering of positions and velocity directions).

        Warns
        -----
        ConvergenceWarning
            EM used its ``max_iter`` (> 0) iterations without converging (``converged_``
            is False).

        Raises
        ------
        ValueError
            Bad shape, NaN/inf, ``n_components`` larger than N, or a bad hyperparameter.
        """
        data = self._check(x)
        rng = np.random.default_rng(self.random_state)
        n = data.shape[0]
        if labels is None:
            labels = self._initial_labels(data, rng)
        else:
            labels = _check_labels(labels, n)
        k = int(labels.max()) + 1
        variance = float(np.mean(np.var(data, axis=0)))
        epsilon = self.reg_covar * (variance if variance > 0 else 1.0)
        self.reg_ = epsilon * n / k
        resp = np.zeros((n, k))
        resp[np.arange(n), labels] = 1.0
        self.n_components_ = k
        self._m_step(data, resp)
        self.log_likelihood_history_: list[float] = []
        self.objective_history_: list[float] = []
        self.converged_ = False
        self.n_iter_ = 0
        for iteration in range(int(self.max_iter) + 1):
            log_prob = self._log_joint(data)
            norm = logsumexp(log_prob, axis=1)
            self._record(norm, epsilon)
            if iteration and self.objective_history_[-1] - self.objective_history_[-2] < self.tol:
                self.converged_ = True
                break
            if iteration == self.max_iter:
                break
            self._m_step(data, np.exp(log_prob - norm[:, None]))
            self.n_iter_ = iteration + 1
        if not self.converged_ and self.max_iter > 0:
            history = self.objective_history_
            warnings.warn(
                f"GaussianMixture: EM did not converge in max_iter={int(self.max_iter)} "
                f"iterations (last improvement {history[-1] - history[-2]:.3g} nats per sample, "
                f"tol={self.tol:g}); increase max_iter or tol",
                ConvergenceWarning,
                stacklevel=2,
            )
        return self

    def _record(self, norm: FloatArray, epsilon: float) -> None:
        ll = float(np.mean(norm))
        trace = float(np.trace(np.linalg.inv(self.covariances_), axis1=1, axis2=2).sum())
        self.log_likelihood_history_.append(ll)
        self.objective_history_.append(ll - epsilon / (2.0 * self.n_components_) * trace)

    def _m_step(self, x: FloatArray, resp: FloatArray) -> None:
        n, d = x.shape
        counts = resp.sum(axis=0)
        safe = np.maximum(counts, 10.0 * _TINY)
        self.priors_ = counts / n
        self.means_ = (resp.T @ x) / safe[:, None]
        diff = x.T[None, :, :] - self.means_[:, :, None]  # (K, D, N), all components at once
        scatter = (diff * resp.T[:, None, :]) @ np.ascontiguousarray(np.swapaxes(diff, 1, 2))
        covs = (scatter + self.reg_ * np.eye(d)) / safe[:, None, None]
        self.covariances_ = 0.5 * (covs + np.swapaxes(covs, 1, 2))

    @classmethod
    def from_parameters(cls, priors: ArrayLike, means: ArrayLike,
                        covariances: ArrayLike) -> GaussianMixture:
        """A fitted mixture with these parameters (a model file's): priors (K,), means
        (K, D), covariances (K, D, D), taken as they are (check them first, e.g. with
        :func:`lfd_ros.models.gmr.check_mixture`)."""
        mixture = cls(len(np.asarray(priors)))
        mixture.priors_ = np.asarray(priors, dtype=np.float64)
        mixture.means_ = np.asarray(means, dtype=np.float64)
        mixture.covariances_ = np.asarray(covariances, dtype=np.float64)
        mixture.n_components_ = len(mixture.priors_)
        return mixture

    # -- evaluation ----------------------------------------------------------------------

    def _log_joint(self, x: FloatArray) -> FloatArray:
        return np.log(np.maximum(self.priors_, _TINY)) + gaussian_log_density(
            x, self.means_, self.covariances_
        )

    def score_samples(self, x: ArrayLike) -> FloatArray:
        """``log p(x_n)`` of every sample, shape (N,)."""
        return logsumexp(self._log_joint(np.asarray(x, dtype=np.float64)), axis=1)

    def score(self, x: ArrayLike) -> float:
        """Mean log-likelihood per sample."""
        return float(np.mean(self.score_samples(x)))

    def predict_proba(self, x: ArrayLike) -> FloatArray:
        """Responsibilities ``r_nk = p(k | x_n)``, shape (N, K), rows summing to 1."""
        log_prob = self._log_joint(np.asarray(x, dtype=np.float64))
        return np.exp(log_prob - logsumexp(log_prob, axis=1, keepdims=True))

    def predict(self, x: ArrayLike) -> np.ndarray:
        """Most responsible component of every sample, shape (N,)."""
        return np.argmax(self._log_joint(np.asarray(x, dtype=np.float64)), axis=1)

    def bic(self, x: ArrayLike) -> float:
        """Bayesian information criterion ``−2 Σ_n log p(x_n) + p ln N`` (lower is better)."""
        data = np.asarray(x, dtype=np.float64)
        n, d = data.shape
        p = n_gmm_parameters(self.n_components_, d)
        return float(-2.0 * np.sum(self.score_samples(data)) + p * np.log(n))


def _check_labels(labels: ArrayLike, n: int) -> np.ndarray:
    given = np.asarray(labels)
    if given.shape != (n,) or not np.issubdtype(given.dtype, np.integer):
        raise ValueError(f"labels must be {n} integers, got shape {given.shape} of "
                         f"{given.dtype}")
    if given.min(initial=0) < 0 or np.unique(given).size != int(given.max(initial=-1)) + 1:
        raise ValueError("labels must use every integer 0 … K − 1")
    return given.astype(np.intp)


def _resolve_clusters(
    z: FloatArray, labels: np.ndarray, n_components: int | None, rng: np.random.Generator
) -> np.ndarray:
    """Turn DBSCAN labels (−1 = noise) into exactly K non-empty clusters 0 … K − 1."""
    labels = labels.copy()
    sizes = np.bincount(labels[labels >= 0]) if (labels >= 0).any() else np.zeros(0, int)
    wanted = max(1, sizes.size) if n_components is None else int(n_components)
    keep = np.argsort(-sizes, kind="stable")[:wanted]
    if keep.size == 0:  # all noise: one cluster to start from
        labels[:] = 0
    else:
        centers = np.stack([z[labels == c].mean(axis=0) for c in keep])
        in_kept = np.isin(labels, keep)
        relabel = np.full(max(int(labels.max()) + 1, 1), -1)
        relabel[keep] = np.arange(keep.size)
        new = np.empty_like(labels)
        new[in_kept] = relabel[labels[in_kept]]
        new[~in_kept] = nearest(z[~in_kept], centers) if (~in_kept).any() else new[~in_kept]
        labels = new
    while int(labels.max()) + 1 < wanted:
        counts = np.bincount(labels)
        largest = int(np.argmax(counts))
        members = np.flatnonzero(labels == largest)
        if members.size < 2:
            break
        _, halves = kmeans(z[members], 2, rng)
        if halves.min() == halves.max():  # identical samples: split by index
            halves = (np.arange(members.size) >= members.size // 2).astype(int)
        labels[members[halves == 1]] = int(labels.max()) + 1
    return labels


class PointResponsibilities:
    """``p(k | x)`` of one point (m,) at a time, shape (K,), for a control tick: the
    mixture's Cholesky factors are inverted once here, not per call (what
    :meth:`GaussianMixture.predict_proba` does for a batch).

    With :math:`\\Sigma_k = L_k L_k^\\top` and :math:`W_k = L_k^{-1}`,
    :math:`\\log \\pi_k \\mathcal N(x; \\mu_k, \\Sigma_k) = c_k - \\tfrac12
    \\|W_k (x - \\mu_k)\\|^2`, :math:`c_k = \\log \\pi_k - \\sum_i \\log (L_k)_{ii}
    - \\tfrac m2 \\log 2\\pi`.
    """

    def __init__(self, priors: ArrayLike, means: ArrayLike, covariances: ArrayLike) -> None:
        self._means = np.array(means, dtype=np.float64)
        factors = np.linalg.cholesky(np.asarray(covariances, dtype=np.float64))
        eye = np.eye(self._means.shape[1])
        self._whiten = np.array([solve_triangular(f, eye, lower=True) for f in factors])
        self._constants = (np.log(np.maximum(np.asarray(priors, dtype=np.float64), _TINY))
                           - np.log(np.diagonal(factors, axis1=1, axis2=2)).sum(axis=1)
                           - 0.5 * self._means.shape[1] * np.log(2.0 * np.pi))
        self._one = len(self._means) == 1
        # W_k (x − μ_k) for every k as one product: [W_1; …; W_K] x − [W_1 μ_1; …]
        k, m = self._means.shape
        self._stacked = np.ascontiguousarray(self._whiten.reshape(k * m, m))
        self._shifts = np.einsum("kij,kj->ki", self._whiten, self._means)
        self._shape = (k, m)

    def __call__(self, x: FloatArray) -> FloatArray:
        if self._one:
            return np.ones(1)
        whitened = (self._stacked @ x).reshape(self._shape) - self._shifts
        log_joint = self._constants - 0.5 * (whitened * whitened).sum(axis=1)
        weights = np.exp(log_joint - log_joint.max())
        return weights / weights.sum()

