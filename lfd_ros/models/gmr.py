"""Gaussian mixture regression (GMR) and the unconstrained GMR dynamical system.

**GMR** (Cohn et al. 1996; Calinon 2007). A joint mixture over ``z = [x; y]`` with
component ``k``: prior ``π_k``, mean ``[μ_x^k; μ_y^k]``, covariance
``[[Σ_xx^k, Σ_xy^k], [Σ_yx^k, Σ_yy^k]]``. Conditioning on ``x`` gives
``p(y | x) = Σ_k h_k(x) N(y; A_k x + b_k, Σ_{y|x}^k)`` with::

    A_k = Σ_yx^k (Σ_xx^k)⁻¹,   b_k = μ_y^k − A_k μ_x^k,   Σ_{y|x}^k = Σ_yy^k − A_k Σ_xy^k,
    h_k(x) = π_k N(x; μ_x^k, Σ_xx^k) / Σ_j π_j N(x; μ_x^j, Σ_xx^j)

and the regression (conditional mean) ``ŷ(x) = Σ_k h_k(x) (A_k x + b_k)`` — for a DS
``ẋ = Σ_k h_k(x) (μ_ẋ^k + Σ_ẋx^k (Σ_x^k)⁻¹ (x − μ_x^k))``. (The reference paper's eq. (6)
writes ``A^n = Σ_ẋx / Σ_ẋx``; it is ``Σ_ẋx^n (Σ_x^n)⁻¹``.) The weights are normalised in the
log domain (subtracting the largest log weight), so far from every component they stay
finite and sum to 1.

:class:`GaussianMixtureRegression` precomputes, per component, ``A_k``, ``b_k``, the
precision ``P_k = (Σ_xx^k)⁻¹`` and the log normaliser. The batch path
(:meth:`~GaussianMixtureRegression.predict`) evaluates N points at once; the single-point
path (:meth:`~GaussianMixtureRegression.predict_one`, for the control loop) writes the log
weights as a linear function of the features ``[x', vec(x' x'ᵀ)]`` (``x' = x − c`` with
``c`` the mean of the component means, which keeps the expansion well conditioned)::

    log π_k N(x; μ, Σ) = c_k + (P_k μ'_k)ᵀ x' − ½ vec(P_k)ᵀ vec(x' x'ᵀ)

so one point costs a dozen small numpy operations whatever K.

:class:`GMRDynamics` is the unconstrained GMM/GMR DS (EM on ``[x − x*; ẋ]``, then GMR), as
used by the soft-robot and cerebral-palsy works the reference paper reviews: no stability
guarantee — it may stall at spurious attractors or leave the demonstrated region.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet
from lfd_ros.models.dynamical_system import DSData, DynamicalSystemModel
from lfd_ros.models.gmm import GaussianMixture, InitMethod

FloatArray = NDArray[np.float64]

__all__ = ["GMRDynamics", "GaussianMixtureRegression", "check_mixture"]

_LOG_2PI = float(np.log(2.0 * np.pi))


def check_mixture(
    priors: ArrayLike, means: ArrayLike, covariances: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Validated mixture arrays: priors (K,) on the simplex, means (K, D), covariances
    (K, D, D) symmetric positive definite. Raises ValueError naming the bad field."""
    p = np.asarray(priors, dtype=np.float64)
    m = np.asarray(means, dtype=np.float64)
    c = np.asarray(covariances, dtype=np.float64)
    if m.ndim != 2 or m.shape[0] == 0:
        raise ValueError(f"means: must have shape (K, D), got {m.shape}")
    k, d = m.shape
    if p.shape != (k,):
        raise ValueError(f"priors: must have shape ({k},), got {p.shape}")
    if c.shape != (k, d, d):
        raise ValueError(f"covariances: must have shape ({k}, {d}, {d}), got {c.shape}")
    for name, array in (("priors", p), ("means", m), ("covariances", c)):
        if not np.isfinite(array).all():
            raise ValueError(f"{name}: NaN or inf values")
    if (p < 0).any() or abs(p.sum() - 1.0) > 1e-6:
        raise ValueError(f"priors: must be >= 0 and sum to 1, got {p.tolist()}")
    if not np.allclose(c, np.swapaxes(c, 1, 2), rtol=1e-9, atol=1e-12 * max(np.abs(c).max(), 1)):
        raise ValueError("covariances: not symmetric")
    if (np.linalg.eigvalsh(c).min(axis=1) <= 0).any():
        raise ValueError("covariances: not positive definite")
    return p, m, c


class GaussianMixtureRegression:
    """Conditional mean of a Gaussian mixture: ``y`` given ``x``.

    Parameters
    ----------
    priors : array_like, shape (K,)
    means : array_like, shape (K, D_in + D_out)
    covariances : array_like, shape (K, D_in + D_out, D_in + D_out)
    in_index : sequence of int
        Indices of the inputs ``x`` in the joint vector (default: the first half).
    out_index : sequence of int
        Indices of the outputs ``y`` (default: the others).
    offsets : bool
        Keep ``b_k``; ``False`` sets ``b_k = 0`` (SEDS, where ``b_k = −A_k x* = 0`` exactly).

    Attributes
    ----------
    A : ndarray, shape (K, D_out, D_in)
    b : ndarray, shape (K, D_out)
    conditional_covariances : ndarray, shape (K, D_out, D_out)
    """

    def __init__(
        self,
        priors: ArrayLike,
        means: ArrayLike,
        covariances: ArrayLike,
        in_index: Iterable[int] | None = None,
        out_index: Iterable[int] | None = None,
        *,
        offsets: bool = True,
    ) -> None:
        p, m, c = check_mixture(priors, means, covariances)
        d = m.shape[1]
        i = np.arange(d // 2) if in_index is None else np.asarray(list(in_index), dtype=int)
        o = (np.setdiff1d(np.arange(d), i) if out_index is None
             else np.asarray(list(out_index), dtype=int))
        if i.size == 0 or o.size == 0:
            raise ValueError("in_index and out_index must both be non-empty")
        self.in_index, self.out_index = i, o
        sxx = c[:, i[:, None], i[None, :]]
        syx = c[:, o[:, None], i[None, :]]
        syy = c[:, o[:, None], o[None, :]]
        mx, my = m[:, i], m[:, o]
        chol = np.linalg.cholesky(sxx)
        eye = np.eye(i.size)
        chol_inv = np.linalg.solve(chol, np.broadcast_to(eye, sxx.shape))
        precision = np.swapaxes(chol_inv, 1, 2) @ chol_inv
        self.A = syx @ precision
        self.b = my - np.einsum("koi,ki->ko", self.A, mx) if offsets else np.zeros_like(my)
        self.conditional_covariances = syy - self.A @ np.swapaxes(syx, 1, 2)
        log_det = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
        with np.errstate(divide="ignore"):
            log_prior = np.log(p)
        self._log_norm = log_prior - 0.5 * (i.size * _LOG_2PI + log_det)
        self._mx, self._chol_inv = mx, chol_inv
        # Single-point path: log weights linear in [x', vec(x' x'ᵀ)], x' = x − centre.
        centre = mx.mean(axis=0)
        mu = mx - centre
        pm = np.einsum("kij,kj->ki", precision, mu)
        self._centre = centre
        self._w_const = self._log_norm - 0.5 * np.einsum("ki,ki->k", mu, pm)
        self._w_matrix = np.hstack([pm, -0.5 * precision.reshape(p.size, -1)])
        self._a_flat = self.A.reshape(p.size, -1)
        self._b_centred = self.b + np.einsum("koi,i->ko", self.A, centre)
        # (K, O·I + O + 1): one matmul gives Σ w_k vec A_k, Σ w_k b_k and Σ w_k.
        self._mixed = np.hstack([self._a_flat, self._b_centred, np.ones((p.size, 1))])
        self._n_a = self._a_flat.shape[1]
        self._n_in, self._n_out = i.size, o.size

    @property
    def n_components(self) -> int:
        """K."""
        return int(self.A.shape[0])

    def log_weights(self, x: ArrayLike) -> FloatArray:
        """Normalised ``log h_k(x_n)``, shape (N, K)."""
        points = self._points(x)
        diff = points[:, None, :] - self._mx[None, :, :]
        z = np.einsum("kij,nkj->nki", self._chol_inv, diff)
        log_w = self._log_norm - 0.5 * np.einsum("nki,nki->nk", z, z)
        top = log_w.max(axis=1, keepdims=True)
        return log_w - top - np.log(np.exp(log_w - top).sum(axis=1, keepdims=True))

    def weights(self, x: ArrayLike) -> FloatArray:
        """``h_k(x_n)``, shape (N, K), rows summing to 1."""
        return np.exp(self.log_weights(x))

    def predict(self, x: ArrayLike, return_covariance: bool = False) -> Any:
        """``ŷ(x_n) = Σ_k h_k (A_k x_n + b_k)`` for many points.

        Parameters
        ----------
        x : array_like, shape (N, D_in)
        return_covariance : bool
            Also return ``Cov[y | x] = Σ_k h_k (Σ_{y|x}^k + y_k y_kᵀ) − ŷ ŷᵀ``, (N, D_out, D_out).

        Returns
        -------
        ndarray, shape (N, D_out) (and the covariances).
        """
        points = self._points(x)
        h = self.weights(points)
        y_k = np.einsum("koi,ni->nko", self.A, points) + self.b[None]
        mean = np.einsum("nk,nko->no", h, y_k)
        if not return_covariance:
            return mean
        second = np.einsum("nk,koq->noq", h, self.conditional_covariances) + np.einsum(
            "nk,nko,nkq->noq", h, y_k, y_k
        )
        return mean, second - mean[:, :, None] * mean[:, None, :]

    def predict_one(self, x: FloatArray) -> FloatArray:
        """``ŷ(x)`` for one point, shape (D_in,) → (D_out,): the fast control-loop path.

        ``x`` must be a float64 array of shape (D_in,) (not checked, for speed).
        """
        xc = x - self._centre
        features = np.concatenate((xc, np.multiply.outer(xc, xc).ravel()))
        log_w = self._w_const + self._w_matrix @ features
        weights = np.exp(log_w - _max(log_w))  # h_k up to their sum
        mixed = weights @ self._mixed  # Σ w_k [vec A_k, b_k, 1]
        n_a = self._n_a
        velocity = mixed[:n_a].reshape(self._n_out, self._n_in) @ xc + mixed[n_a:-1]
        return velocity / mixed[-1]

    def _points(self, x: ArrayLike) -> FloatArray:
        points = np.asarray(x, dtype=np.float64)
        if points.ndim == 1:
            points = points[None, :]
        if points.ndim != 2 or points.shape[1] != self._n_in:
            raise ValueError(f"x must have shape (N, {self._n_in}), got {np.shape(x)}")
        return points


_max = np.maximum.reduce  # ndarray.max without its Python-level wrapper


def _check_k(n_components: object, n_samples: int) -> int:
    if isinstance(n_components, bool) or not isinstance(n_components, (int, np.integer)) \
            or n_components < 1:
        raise ValueError(f"n_components must be an integer >= 1, got {n_components!r}")
    if n_components > n_samples:
        raise ValueError(
            f"n_components={n_components} is larger than the {n_samples} samples available "
            f"for fitting"
        )
    return int(n_components)


def fit_stride(n_samples: int, max_samples: int | None) -> int:
    """Subsampling stride ``ceil(n / max_samples)`` (1 when ``max_samples`` is None)."""
    if max_samples is None:
        return 1
    if isinstance(max_samples, bool) or not isinstance(max_samples, (int, np.integer)) \
            or max_samples < 1:
        raise ValueError(f"max_samples must be None or an integer >= 1, got {max_samples!r}")
    return max(1, math.ceil(n_samples / int(max_samples)))


class GMRDynamics(DynamicalSystemModel):
    """Unconstrained GMM/GMR dynamical system ``ẋ = ŷ(x − x*)`` (no stability guarantee).

    A Gaussian mixture is fitted by EM to ``[x − x*; ẋ]`` (after :func:`prepare_ds_data`)
    and the velocity is its GMR conditional mean. For comparison with :class:`SEDS`.

    Parameters
    ----------
    n_components : int
        K, >= 1.
    init : {"kmeans", "dbscan"}
        EM initialisation.
    reg_covar, tol, max_iter, random_state
        Of :class:`~lfd_ros.models.gmm.GaussianMixture`.
    shift_to_target : bool
        Translate the demonstrations onto their mean end point (else they must end together).
    trim_speed : float, optional
        Trimming threshold of :func:`prepare_ds_data`, units/s.
    max_samples : int, optional
        Subsample every ``ceil(N / max_samples)``-th sample for fitting (None: all).
    goal_tolerance, goal_time_constant
        See :class:`~lfd_ros.models.dynamical_system.DynamicalSystemModel`.

    Attributes
    ----------
    names_, target_, priors_ (K,), means_ (K, 2D), covariances_ (K, 2D, 2D), gmm_ (the
    fitted :class:`GaussianMixture`; None after :meth:`from_dict`), goal_tolerance_, dt_.
    converged_ : bool
        Whether EM converged (else ``fit`` warned with a
        :class:`~lfd_ros.models.gmm.ConvergenceWarning`). Set by ``fit`` only.
    velocity_source_ : str
        Where the fitting velocities came from
        (:func:`~lfd_ros.data.model_inputs.describe_sources`): ``"recorded"``,
        ``"savitzky_golay"``, ``"gradient"`` or a mix. Set by ``fit`` only.
    """

    TYPE: ClassVar[str] = "gmr"
    VERSION: ClassVar[int] = 1

    def __init__(
        self,
        n_components: int = 5,
        *,
        init: InitMethod = "kmeans",
        reg_covar: float = 1e-6,
        tol: float = 1e-6,
        max_iter: int = 200,
        random_state: int | None = None,
        shift_to_target: bool = True,
        trim_speed: float | None = None,
        max_samples: int | None = 2000,
        goal_tolerance: float | None = None,
        goal_time_constant: float = 0.1,
    ) -> None:
        self.n_components = n_components
        self.init = init
        self.reg_covar = reg_covar
        self.tol = tol
        self.max_iter = max_iter
        self.random_state = random_state
        self.shift_to_target = shift_to_target
        self.trim_speed = trim_speed
        self.max_samples = max_samples
        self.goal_tolerance = goal_tolerance
        self.goal_time_constant = goal_time_constant

    def fit(
        self, demos: DemonstrationSet | Demonstration | Iterable[Demonstration]
    ) -> GMRDynamics:
        """Fit to demonstrations; returns ``self``.

        Velocities follow the policy shared by every model
        (:func:`lfd_ros.data.model_inputs.model_inputs`): the recorded ones when consistent
        with the positions, else Savitzky–Golay (uniform sampling), else finite differences.

        Warns
        -----
        VelocityWarning
            Recorded velocities inconsistent with the positions (replaced by estimates).
        ConvergenceWarning
            EM did not converge within ``max_iter`` (``converged_`` is False).

        Raises
        ------
        ValueError
            Too few samples for K, demonstrations not ending together without
            ``shift_to_target``, a still demonstration, or a bad hyperparameter.
        """
        self._fit_data(self._prepared(demos))
        return self

    def _fit_data(self, data: DSData) -> None:
        x, v = data.stacked(fit_stride(data.n_samples, self.max_samples))
        k = _check_k(self.n_components, x.shape[0])
        gmm = GaussianMixture(k, init=self.init, reg_covar=self.reg_covar, tol=self.tol,
                              max_iter=self.max_iter, random_state=self.random_state)
        gmm.fit(np.hstack([x, v]))
        self.gmm_: GaussianMixture | None = gmm
        self.converged_ = bool(gmm.converged_)
        self.velocity_source_ = data.velocity_source
        self._set_ds_state(data)
        self._set_mixture(gmm.priors_, gmm.means_, gmm.covariances_)

    def _set_mixture(self, priors: FloatArray, means: FloatArray, covs: FloatArray) -> None:
        d = self.n_dims
        if means.shape[1:] != (2 * d,):
            raise ValueError(f"means: must have shape (K, {2 * d}), got {means.shape}")
        self.regression_ = GaussianMixtureRegression(priors, means, covs, range(d),
                                                     range(d, 2 * d))
        self.priors_, self.means_, self.covariances_ = priors, means, covs
        self.n_components_ = int(priors.shape[0])

    def _field(self, relative: FloatArray) -> FloatArray:
        return self.regression_.predict_one(relative)

    def _field_batch(self, relative: FloatArray) -> FloatArray:
        return self.regression_.predict(relative)

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict: type "gmr", version, hyperparameters, mixture, DS state."""
        return self._model_dict(**self._mixture_lists())

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> GMRDynamics:
        """Inverse of :meth:`to_dict`; ValueError naming the bad field."""
        model: GMRDynamics = cls._loaded(data)
        p, m, c = _mixture_fields(data)
        model.gmm_ = None
        model._set_mixture(p, m, c)
        return model


def _mixture_fields(data: dict[str, Any]) -> tuple[FloatArray, FloatArray, FloatArray]:
    for key in ("priors", "means", "covariances"):
        if key not in data:
            raise ValueError(f"{key}: missing from the model dict")
    try:
        arrays = [np.asarray(data[key], dtype=np.float64)
                  for key in ("priors", "means", "covariances")]
    except (TypeError, ValueError) as error:
        raise ValueError(f"priors/means/covariances: not numeric arrays ({error})") from error
    return check_mixture(*arrays)
