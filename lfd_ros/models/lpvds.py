"""LPV-DS: a globally stable linear-parameter-varying dynamical system (Figueroa & Billard,
CoRL 2018), clean-room from the paper.

.. math::

    \\dot x = f(x) = \\sum_{k=1}^{K} \\gamma_k(x)\\,(A_k x + b_k), \\qquad
    b_k = -A_k x^*, \\qquad
    \\gamma_k(x) = \\frac{\\pi_k\\,\\mathcal N(x;\\mu_k,\\Sigma_k)}
                      {\\sum_j \\pi_j\\,\\mathcal N(x;\\mu_j,\\Sigma_j)},

a mixture of linear systems around the target x*, blended by the posteriors of a Gaussian
mixture on **position** alone. Unlike SEDS, the mixture and the dynamics are learned
separately:

1. **the mixture** (``mixture``): ``"pc_gmm"`` — the physically-consistent GMM
   (:class:`~lfd_ros.models.pc_gmm.PhysicallyConsistentGMM`: a distance-dependent Chinese
   restaurant process whose similarity combines position and velocity direction, sampled
   by collapsed Gibbs sampling; K is what the sampler finds); or ``"em"`` — EM on
   positions started from a k-means clustering of positions *and* velocity directions
   (:func:`direction_aware_labels`), K = ``n_components``;
2. **the linear systems** by semidefinite programming
   (:func:`~lfd_ros.models.lpv_fit.fit_linear_systems`): the squared velocity error under
   ``A_kᵀP + PA_k ≼ −εI`` for every k, with ``lyapunov = "qlf"`` (P = I:
   ``A_k + A_kᵀ ≼ −εI``) or ``"p_qlf"`` (P ≻ 0 learned first from the demonstrations,
   :func:`~lfd_ros.models.lpv_fit.fit_lyapunov_matrix`).

The certificate — P and ``λ_max(A_kᵀP + PA_k) < 0`` for every k — is stored in the model
file and recomputed (not trusted) when a model is loaded; a model whose certificate fails
is refused. ``V(x) = (x − x*)ᵀP(x − x*)`` decreases along every solution, so every start
reaches the target; the runner's safe step (:func:`~lfd_ros.models.dynamical_system.
safe_step` with P as the metric) keeps V from increasing over any tick.

Preprocessing and units are those of every DS model here
(:func:`~lfd_ros.models.dynamical_system.prepare_ds_data`): positions relative to the
target, in the demonstrations' units; velocities in units/s. The fit runs in scaled units
(positions / their RMS, velocities / theirs), where ``stability_margin`` ε is given.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable
from typing import Any, ClassVar, Literal

import numpy as np
from numpy.typing import NDArray

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet
from lfd_ros.errors import ConvergenceWarning
from lfd_ros.models.clustering import kmeans
from lfd_ros.models.dynamical_system import DSData, DynamicalSystemModel
from lfd_ros.models.gmm import GaussianMixture, PointResponsibilities
from lfd_ros.models.gmr import _check_k, check_mixture, fit_stride
from lfd_ros.models.lpv_fit import (
    LinearSystemsProgram,
    fit_lyapunov_matrix,
    lyapunov_certificate,
    refine_lyapunov_matrix,
)

FloatArray = NDArray[np.float64]

__all__ = ["LPVDS", "direction_aware_labels"]

MixtureMethod = Literal["pc_gmm", "em"]
LyapunovKind = Literal["p_qlf", "qlf"]

#: Components of the physically-consistent GMM holding fewer of the sampler's points are
#: dropped (their weight goes to the others).
MIN_COMPONENT_SAMPLES = 3

#: Weight of the unit velocity direction against the scaled position in the k-means of
#: :func:`direction_aware_labels` (positions have unit RMS norm after scaling).
DIRECTION_WEIGHT = 1.0


def direction_aware_labels(positions: FloatArray, velocities: FloatArray, k: int,
                           rng: np.random.Generator,
                           weight: float = DIRECTION_WEIGHT) -> np.ndarray:
    """k-means labels (N,) of ``[x_n, weight · ẋ_n / ‖ẋ_n‖]``: samples close in position
    but moving in different directions fall in different clusters (a direction of a
    still sample is 0). Positions are expected in scaled units (unit RMS norm)."""
    speed = np.linalg.norm(velocities, axis=1, keepdims=True)
    directions = np.divide(velocities, speed, out=np.zeros_like(velocities),
                           where=speed > 1e-12)
    _, labels = kmeans(np.hstack([positions, weight * directions]), k, rng)
    used = np.unique(labels)
    return np.searchsorted(used, labels)  # empty clusters dropped: 0 … K' − 1


class LPVDS(DynamicalSystemModel):
    """Linear-parameter-varying DS with a Lyapunov certificate (module docstring).

    Parameters
    ----------
    n_components : int
        K of the ``"em"`` mixture, >= 1 (the ``"pc_gmm"`` sampler finds K itself and
        ignores it).
    mixture : {"pc_gmm", "em"}
        How the position mixture is found (module docstring).
    lyapunov : {"p_qlf", "qlf"}
        The Lyapunov function of the constraint: ``xᵀPx`` with P learned, or ``‖x‖²``.
    stability_margin : float
        ε > 0 in scaled units: ``A_kᵀP + PA_k ≼ −εI``.
    lyapunov_search : int
        P-QLF: conic solves the search for P may spend lowering the fit's own error
        (:func:`~lfd_ros.models.lpv_fit.refine_lyapunov_matrix`), from the P of the convex
        program on the demonstrations; 0 keeps that P.
    concentration : float
        α of the ``"pc_gmm"`` process (larger: more clusters).
    reg_covar : float
        Covariance regularisation of the mixture (scale-free, as
        :class:`~lfd_ros.models.gmm.GaussianMixture`'s).
    random_state : int, optional
        Seed of the clustering (k-means++ or the Gibbs sampler).
    em_max_iter : int
        EM iterations of the ``"em"`` mixture.
    shift_to_target, trim_speed, max_samples
        Preprocessing (:func:`~lfd_ros.models.dynamical_system.prepare_ds_data`) and
        subsampling (every ``ceil(N / max_samples)``-th sample is fitted).
    goal_tolerance, goal_time_constant
        See :class:`~lfd_ros.models.dynamical_system.DynamicalSystemModel`.

    Attributes
    ----------
    names_, target_ : the state names and the target x*, shape (D,)
    priors_ (K,), means_ (K, D), covariances_ (K, D, D)
        The position mixture, relative to the target.
    A_ : ndarray, shape (K, D, D)
        The linear systems, 1/s.
    lyapunov_matrix_ : ndarray, shape (D, D)
        P (the identity for ``"qlf"``), smallest eigenvalue 1.
    certificate_ : ndarray, shape (K,)
        ``λ_max(A_kᵀP + PA_k)``, 1/s; all < 0.
    objective_ : float
        Mean squared velocity error of the fit, in scaled units.
    converged_ : bool
        Whether the conic solver reported the program solved. Set by ``fit`` only.
    velocity_source_ : str
        Where the fitting velocities came from. Set by ``fit`` only.
    n_components_, goal_tolerance_, dt_, duration_ as every DS model.
    """

    TYPE: ClassVar[str] = "lpvds"
    VERSION: ClassVar[int] = 1

    def __init__(
        self,
        n_components: int = 5,
        *,
        mixture: MixtureMethod = "pc_gmm",
        lyapunov: LyapunovKind = "p_qlf",
        stability_margin: float = 0.01,
        lyapunov_search: int = 60,
        concentration: float = 1.0,
        reg_covar: float = 1e-6,
        random_state: int | None = 0,
        em_max_iter: int = 5,
        shift_to_target: bool = True,
        trim_speed: float | None = None,
        max_samples: int | None = 1000,
        goal_tolerance: float | None = None,
        goal_time_constant: float = 0.1,
    ) -> None:
        self.n_components = n_components
        self.mixture = mixture
        self.lyapunov = lyapunov
        self.stability_margin = stability_margin
        self.lyapunov_search = lyapunov_search
        self.concentration = concentration
        self.reg_covar = reg_covar
        self.random_state = random_state
        self.em_max_iter = em_max_iter
        self.shift_to_target = shift_to_target
        self.trim_speed = trim_speed
        self.max_samples = max_samples
        self.goal_tolerance = goal_tolerance
        self.goal_time_constant = goal_time_constant

    def _check_hyperparameters(self) -> None:
        if self.mixture not in ("pc_gmm", "em"):
            raise ValueError(f"mixture must be 'pc_gmm' or 'em', got {self.mixture!r}")
        if self.lyapunov not in ("p_qlf", "qlf"):
            raise ValueError(f"lyapunov must be 'p_qlf' or 'qlf', got {self.lyapunov!r}")
        for name in ("stability_margin", "concentration", "reg_covar"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value < 0 \
                    or (value == 0 and name != "reg_covar"):
                relation = ">= 0" if name == "reg_covar" else "> 0"
                raise ValueError(f"{name} must be a finite number {relation}, got {value!r}")
        for name in ("em_max_iter", "lyapunov_search"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
        self._check_time_constant()

    # -- fitting -------------------------------------------------------------------------

    def fit(self, demos: DemonstrationSet | Demonstration | Iterable[Demonstration]) -> LPVDS:
        """Fit to demonstrations; returns ``self`` with a verified certificate.

        Warns
        -----
        VelocityWarning
            Recorded velocities inconsistent with the positions (replaced by estimates).
        ConvergenceWarning
            The conic solver stopped before its tolerance (``converged_`` is False; the
            certificate holds regardless).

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
        sx = float(np.sqrt(np.mean(np.sum(x * x, axis=1)))) or 1.0
        sv = float(np.sqrt(np.mean(np.sum(v * v, axis=1)))) or 1.0
        xs, vs = x / sx, v / sv
        priors, means, covariances = self._position_mixture(xs, vs)
        posteriors = GaussianMixture.from_parameters(priors, means, covariances) \
            .predict_proba(xs)
        program = LinearSystemsProgram(posteriors, xs, vs)
        lyap = self._lyapunov_matrix(program, xs, vs)
        systems = program.solve(lyap, float(self.stability_margin))
        if not systems.converged:
            warnings.warn("LPV-DS: the conic solver stopped before its tolerance; the "
                          "model is certified but may fit less well than it could",
                          ConvergenceWarning, stacklevel=3)
        self.converged_ = systems.converged
        self.objective_ = systems.objective
        self.velocity_source_ = data.velocity_source
        self._set_ds_state(data)
        self._set_systems(priors, means * sx, covariances * sx * sx,
                          systems.matrices * (sv / sx), lyap)

    def _lyapunov_matrix(self, program: LinearSystemsProgram, xs: FloatArray,
                         vs: FloatArray) -> FloatArray:
        """P of the constraint, from scaled samples: the identity for QLF; for P-QLF the
        convex program's P on the demonstrations, refined by ``lyapunov_search``
        evaluations of the constrained fit's error."""
        if self.lyapunov == "qlf":
            return np.eye(xs.shape[1])
        start = fit_lyapunov_matrix(xs, vs)
        if not self.lyapunov_search:
            return start
        return refine_lyapunov_matrix(program, start, float(self.stability_margin),
                                      max_evaluations=int(self.lyapunov_search))

    def _position_mixture(self, xs: FloatArray, vs: FloatArray
                          ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(priors, means, covariances) of the mixture on scaled positions."""
        if self.mixture == "pc_gmm":
            from lfd_ros.models.pc_gmm import PhysicallyConsistentGMM

            sampler = PhysicallyConsistentGMM(
                concentration=float(self.concentration), reg_covar=float(self.reg_covar),
                random_state=self.random_state).fit(xs, vs)
            # A lone sample whose direction disagrees with its neighbours can become a
            # broad component of its own, which would then own the field far away.
            counts = np.bincount(sampler.labels_, minlength=sampler.n_components_)
            keep = counts >= MIN_COMPONENT_SAMPLES
            if not keep.any():
                keep = counts == counts.max()
            priors = sampler.priors_[keep]
            return priors / priors.sum(), sampler.means_[keep], sampler.covariances_[keep]
        k = _check_k(self.n_components, xs.shape[0])
        rng = np.random.default_rng(self.random_state)
        labels = direction_aware_labels(xs, vs, k, rng)
        gmm = GaussianMixture(int(labels.max()) + 1, reg_covar=max(float(self.reg_covar),
                                                                   1e-12),
                              max_iter=int(self.em_max_iter), tol=1e-6)
        with warnings.catch_warnings():  # EM is capped at em_max_iter on purpose
            warnings.simplefilter("ignore", ConvergenceWarning)
            gmm.fit(xs, labels=labels)
        return gmm.priors_, gmm.means_, gmm.covariances_

    def _set_systems(self, priors: FloatArray, means: FloatArray, covariances: FloatArray,
                     matrices: FloatArray, lyapunov: FloatArray) -> None:
        """Install the fitted (or loaded) field; ValueError naming the field when the
        arrays disagree or the certificate fails."""
        d = self.n_dims
        priors, means, covariances = check_mixture(priors, means, covariances)
        k = priors.shape[0]
        if means.shape[1] != d:
            raise ValueError(f"means: must have shape (K, {d}), got {means.shape}")
        if matrices.shape != (k, d, d) or not np.isfinite(matrices).all():
            raise ValueError(f"A: must be {k} finite ({d}, {d}) matrices, got shape "
                             f"{matrices.shape}")
        if lyapunov.shape != (d, d) or not np.isfinite(lyapunov).all() \
                or not np.allclose(lyapunov, lyapunov.T, rtol=0, atol=1e-12 * max(
                    1.0, float(np.abs(lyapunov).max()))):
            raise ValueError(f"lyapunov_matrix: must be a finite symmetric ({d}, {d}) "
                             "matrix")
        lyap = 0.5 * (lyapunov + lyapunov.T)
        if not float(np.linalg.eigvalsh(lyap)[0]) > 0:
            raise ValueError("lyapunov_matrix: not positive definite (no certificate)")
        certificate = lyapunov_certificate(matrices, lyap)
        if not (certificate < 0).all():
            worst = int(np.argmax(certificate))
            raise ValueError(f"certificate: λ_max(A_kᵀP + PA_k) = {certificate[worst]:.3g} "
                             f">= 0 for component {worst}: the field is not certified stable")
        self.priors_, self.means_, self.covariances_ = priors, means, covariances
        self.A_ = matrices
        self.lyapunov_matrix_ = lyap
        self.certificate_ = certificate
        self.n_components_ = int(k)
        self._responsibilities = PointResponsibilities(priors, means, covariances)
        self._stacked = np.ascontiguousarray(matrices.reshape(k * d, d))
        self._mixture = GaussianMixture.from_parameters(priors, means, covariances)

    @property
    def step_metric(self) -> FloatArray | None:
        """P for the P-QLF variant (the safe step keeps ``rᵀPr`` from increasing), None
        for QLF (P = I: the Euclidean step)."""
        return None if self.lyapunov == "qlf" else self.lyapunov_matrix_

    @property
    def certified(self) -> bool:
        """Whether every ``λ_max(A_kᵀP + PA_k) < 0`` (always, for a fitted or loaded model)."""
        return bool((self.certificate_ < 0).all())

    # -- the field -----------------------------------------------------------------------

    def _field(self, relative: FloatArray) -> FloatArray:
        gamma = self._responsibilities(relative)
        return gamma @ (self._stacked @ relative).reshape(len(gamma), -1)

    def _field_batch(self, relative: FloatArray) -> FloatArray:
        gamma = self._mixture.predict_proba(relative)
        return np.einsum("nk,kab,nb->na", gamma, self.A_, relative, optimize=True)

    # -- serialization -------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict: type "lpvds", version, hyperparameters, mixture, A, P and the
        certificate."""
        return self._model_dict(
            **self._mixture_lists(),
            A=self.A_.tolist(),
            lyapunov_matrix=self.lyapunov_matrix_.tolist(),
            certificate=self.certificate_.tolist(),
        )

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LPVDS:
        """Inverse of :meth:`to_dict`. The certificate is recomputed from A and P;
        ValueError (naming the field) when it fails or a field is malformed."""
        model: LPVDS = cls._loaded(data)
        arrays = {}
        for key in ("priors", "means", "covariances", "A", "lyapunov_matrix", "certificate"):
            if key not in data:
                raise ValueError(f"{key}: missing from the model dict")
            try:
                arrays[key] = np.asarray(data[key], dtype=np.float64)
            except (TypeError, ValueError, OverflowError) as error:
                raise ValueError(f"{key}: not a numeric array ({error})") from error
        model._set_systems(arrays["priors"], arrays["means"], arrays["covariances"],
                           arrays["A"], arrays["lyapunov_matrix"])
        return model
