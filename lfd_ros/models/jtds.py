"""Joint-space motions to a task-space target: JT-DS (Shavit, Figueroa, Mirrazavi Salehian
and Billard, "Learning Augmented Joint-Space Task-Oriented Dynamical Systems", RA-L 2018;
reference [2] of the reference paper). Written from the paper.

The system, for joint positions q (n,) and a task-space target x* (3,), m::

    q̇ = −𝒜(q) J(q)ᵀ (H(q) − x*),     𝒜(q) = Σ_k θ_k(φ(q)) A_k,

H the forward kinematics of the tool point (:class:`~lfd_ros.kinematics.SerialChain`),
J = ∂H/∂q its position Jacobian, φ a low-dimensional embedding of the joint space
(:class:`~lfd_ros.models.joint_embedding.JointEmbedding`), θ_k the posteriors of a
Gaussian mixture on φ(q) and A_k symmetric positive-definite "synergy" matrices (n × n).

**Stability.** With V(q) = ½‖H(q) − x*‖² and e = H − x*,
V̇ = eᵀ J q̇ = −eᵀ J 𝒜 Jᵀ e ≤ 0, and < 0 wherever Jᵀe ≠ 0, because 𝒜 is a convex
combination of matrices ⪰ εI: every motion approaches the target in task space whatever
the joint posture (it can stall only where Jᵀe = 0, a kinematic singularity aligned with
the error). The certificate is min_k λ_min(A_k) ≥ ε > 0; it is stored with the model and
checked when a model is loaded.

**Learning** (the paper's pipeline): samples thinned to ``rate_hz`` (25 Hz in the paper);
velocities by the package's velocity policy (:mod:`lfd_ros.data.model_inputs`);
x*_n = H(last sample of demonstration n); u_i = −J(q_i)ᵀ(H(q_i) − x*_n); the embedding
and the mixture fitted on the q_i; then the A_k by the convex least squares
min Σ_i ‖q̇_i − Σ_k θ_ki A_k u_i‖² s.t. A_k ⪰ εI (:mod:`lfd_ros.models.synergy_fit`).
The model's target is the mean of the x*_n; a run may be given another one.

**K** (``n_components = 0``): by the joint-velocity error on held-out demonstrations
(k-fold over demonstrations), the reproduction criterion of the paper's model selection,
not by a likelihood criterion of the mixture alone.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.data.model_inputs import model_inputs
from lfd_ros.errors import MissingNameError
from lfd_ros.kinematics.bundled import is_urdf_text, load_chain
from lfd_ros.kinematics.chain import FloatArray, SerialChain
from lfd_ros.models.base import MotionModel, MotionRunner, StepResult, TaskSpace
from lfd_ros.models.gmm import GaussianMixture, PointResponsibilities
from lfd_ros.models.gmr import check_mixture
from lfd_ros.models.inputs import as_demonstration_set, check_positive, model_array
from lfd_ros.models.joint_embedding import Embedding, JointEmbedding
from lfd_ros.models.reproduction_selection import demonstration_folds, smallest_near_best
from lfd_ros.models.synergy_fit import fit_synergies

if TYPE_CHECKING:
    from lfd_ros.data.demonstration import Demonstration, DemonstrationSet

__all__ = ["JTDS", "TASK_NAMES", "JTDSRunner"]

#: The names of a JT-DS target's coordinates (the base frame of the chain), m.
TASK_NAMES: tuple[str, str, str] = ("x", "y", "z")
VERSION = 1
#: Duality-gap tolerance of each held-out fit of the choice of K (its scores need not be
#: exact: the final fit is solved to the default tolerance).
CV_TOLERANCE = 1e-7
#: The choice of K is the smallest whose held-out error is within this fraction of the
#: lowest (:func:`~lfd_ros.models.reproduction_selection.smallest_near_best`).
CV_REL_TOL = 0.01


class JTDS(MotionModel):
    """JT-DS; see the module docstring.

    Parameters
    ----------
    n_components : int
        K, the mixture's components (0: by held-out reproduction over 1 …
        ``max_components``).
    robot : str
        A bundled robot (``panda``, ``iiwa14``) or the path of a URDF file; used by
        :meth:`fit` when it is given no chain.
    base_link, tip_link : str
        The links of the chain ("" = the bundled robot's base and flange).
    embedding : {"kpca", "pca", "none"}
        φ (kernel PCA with an RBF kernel is the paper's choice).
    variance : float
        Fraction of the variance the embedding keeps, in (0, 1].
    embedding_dimension : int
        Coordinates the embedding keeps (pca, kpca); 0: as many as ``variance`` needs.
    kernel_width : float
        RBF width σ of ``kpca``, rad (0: the median distance between postures).
    epsilon : float
        Smallest eigenvalue of every A_k (the certificate), (rad/s)/(m²/rad).
    rate_hz : float
        Samples are thinned to this rate before fitting, Hz.
    max_components : int
        Largest K of the automatic choice.
    tolerance : float
        A run is done within this distance of its target, m.
    random_state : int or None
        Seed of the mixture's initialisation.

    Attributes
    ----------
    names_ : tuple of str
        The chain's joints (the state's dimensions).
    chain_ : SerialChain
    embedding_ : JointEmbedding
    mixture_ : GaussianMixture
        The mixture on φ(q); ``priors_`` (K,), ``means_`` (K, m), ``covariances_``
        (K, m, m) are its parameters.
    synergies_ : ndarray, shape (K, n, n)
    target_ : ndarray, shape (3,)
        The fitted task-space target, m.
    min_eigenvalue_ : float
        min_k λ_min(A_k) (≥ ``epsilon``: the certificate).
    training_rmse_ : float
        Joint-velocity RMSE on the fitting samples, rad/s.
    cv_scores_ : dict of int to float
        Held-out joint-velocity mean squared error per candidate K, (rad/s)² (empty when
        K was given, or from one demonstration).
    """

    state_feedback = True

    def __init__(self, n_components: int = 5, *, robot: str = "panda", base_link: str = "",
                 tip_link: str = "", embedding: Embedding = "kpca", variance: float = 0.95,
                 kernel_width: float = 0.0, epsilon: float = 1e-3, rate_hz: float = 25.0,
                 max_components: int = 6, tolerance: float = 0.005,
                 random_state: int | None = 0, embedding_dimension: int = 0) -> None:
        self.n_components = n_components
        self.robot, self.base_link, self.tip_link = robot, base_link, tip_link
        self.embedding = embedding
        self.variance = variance
        self.embedding_dimension = embedding_dimension
        self.kernel_width = kernel_width
        self.epsilon = epsilon
        self.rate_hz = rate_hz
        self.max_components = max_components
        self.tolerance = tolerance
        self.random_state = random_state

    def _check_hyperparameters(self) -> None:
        if not (isinstance(self.n_components, int) and self.n_components >= 0):
            raise ValueError(f"n_components must be an integer >= 0 (0: automatic), got "
                             f"{self.n_components!r}")
        if not (isinstance(self.max_components, int) and self.max_components >= 1):
            raise ValueError(f"max_components must be an integer >= 1, got "
                             f"{self.max_components!r}")
        for name in ("epsilon", "rate_hz", "tolerance"):
            check_positive(name, getattr(self, name))
        if not (isinstance(self.kernel_width, (int, float)) and self.kernel_width >= 0):
            raise ValueError(f"kernel_width must be >= 0 rad (0: the median distance), got "
                             f"{self.kernel_width!r}")
        dimension = self.embedding_dimension
        if isinstance(dimension, bool) or not isinstance(dimension, int) or dimension < 0:
            raise ValueError(f"embedding_dimension must be an integer >= 0 (0: by the "
                             f"variance fraction), got {dimension!r}")
        if dimension and self.embedding == "none":
            raise ValueError(f"embedding_dimension {dimension}: embedding 'none' keeps every "
                             "joint; a fixed dimension needs embedding pca or kpca")
        self._joint_embedding()  # checks the rest

    def _joint_embedding(self) -> JointEmbedding:
        return JointEmbedding(self.embedding, self.variance, self._width(),
                              dimension=self.embedding_dimension)

    @property
    def robot_label(self) -> str:
        """``robot`` as a model file and a summary name it: a URDF document given as the
        robot (a robot stack's ``/robot_description``) is ``robot_description`` — the
        chain itself is in the file."""
        return "robot_description" if is_urdf_text(self.robot) else self.robot

    def _width(self) -> float | None:
        return float(self.kernel_width) or None

    # -- fitting ---------------------------------------------------------------------------

    def fit(self, demos: DemonstrationSet | Demonstration,
            chain: SerialChain | None = None) -> JTDS:
        """Fit on joint-space demonstrations of the chain's joints (others ignored); the
        chain defaults to ``robot`` between ``base_link`` and ``tip_link``
        (:func:`~lfd_ros.kinematics.load_chain`).

        Raises
        ------
        MissingNameError
            A joint of the chain is not in the demonstrations.
        RobotDescriptionError
            ``robot`` cannot give the chain.
        """
        self._check_hyperparameters()
        if chain is None:
            chain = load_chain(self.robot, self.base_link, self.tip_link)
        demos = as_demonstration_set(demos)
        missing = [n for n in chain.names if n not in demos.names]
        if missing:
            raise MissingNameError(f"the demonstrations lack the robot's joints {missing} "
                                   f"(they have {', '.join(demos.names)})")
        demos = demos.select(chain.names)
        positions, velocities, directions, targets = [], [], [], []
        for index, demo in enumerate(demos):
            inputs = model_inputs(demo, index=index, accelerations=False)
            keep = _thin(inputs.times, self.rate_hz)
            q = inputs.positions[keep]
            target = chain.position(inputs.positions[-1])
            position, jacobian = chain.position_and_jacobian(q)
            directions.append(-np.einsum("nij,ni->nj", jacobian, position - target))
            positions.append(q)
            velocities.append(inputs.velocities[keep])
            targets.append(target)
        q, qd, u = (np.concatenate(v) for v in (positions, velocities, directions))
        embedding = self._joint_embedding().fit(q)
        z = embedding.transform(q)
        owner = np.concatenate([np.full(len(p), i) for i, p in enumerate(positions)])
        self.cv_scores_ = {} if self.n_components else self._held_out_scores(z, u, qd, owner)
        k = self.n_components or (smallest_near_best(self.cv_scores_, CV_REL_TOL)
                                  if self.cv_scores_ else 1)
        self.mixture_ = self._mixture(z, k)
        fit = fit_synergies(self.mixture_.predict_proba(z), u, qd, self.epsilon)
        self.names_ = chain.names
        self.chain_, self.embedding_ = chain, embedding
        self.synergies_ = fit.matrices
        self.target_ = np.mean(targets, axis=0)
        self.start_ = np.mean([d.start for d in demos], axis=0)
        self.min_eigenvalue_ = float(np.linalg.eigvalsh(fit.matrices).min())
        self.training_rmse_ = float(np.sqrt(fit.objective / q.shape[1]))
        self.solver_converged_ = fit.converged
        return self

    def _mixture(self, z: FloatArray, k: int) -> GaussianMixture:
        return GaussianMixture(min(k, len(z)), random_state=self.random_state,
                               reg_covar=1e-4).fit(z)

    def _held_out_scores(self, z: FloatArray, u: FloatArray, qd: FloatArray,
                         owner: NDArray[np.int_]) -> dict[int, float]:
        """K → the joint-velocity mean squared error on held-out demonstrations, for K = 1 …
        ``max_components``: mixture and synergies fitted without one fold of the
        demonstrations (3 folds, or one per demonstration when fewer:
        :func:`~lfd_ros.models.reproduction_selection.demonstration_folds`), averaged over the
        folds. One demonstration: none (nothing to hold out; K = 1)."""
        folds = demonstration_folds(len(np.unique(owner)))
        if not folds:
            return {}
        scores: dict[int, float] = {}
        for k in range(1, self.max_components + 1):
            errors = []
            for fold in folds:
                test = np.isin(owner, fold)
                train = ~test
                if train.sum() < k:
                    continue
                gmm = self._mixture(z[train], k)
                fit = fit_synergies(gmm.predict_proba(z[train]), u[train], qd[train],
                                    self.epsilon, tol=CV_TOLERANCE)
                predicted = np.einsum("nk,kab,nb->na", gmm.predict_proba(z[test]),
                                      fit.matrices, u[test])
                errors.append(float(np.mean((predicted - qd[test]) ** 2)))
            if errors:
                scores[k] = float(np.mean(errors))
        return scores

    # -- the system ------------------------------------------------------------------------

    @property
    def goal(self) -> FloatArray:
        """The fitted task-space target x*, (3,), m (the run's goal space: ``TASK_NAMES``)."""
        return self.target_.copy()

    @property
    def task_space(self) -> TaskSpace:
        """The goal is the tool point (x, y, z) in the chain's base frame, m."""
        chain = self.chain_
        return TaskSpace(TASK_NAMES, chain.base_link, chain.position, chain.reach)

    @property
    def n_components_(self) -> int:
        return self.mixture_.n_components_

    @property
    def priors_(self) -> FloatArray:
        return self.mixture_.priors_

    @property
    def means_(self) -> FloatArray:
        return self.mixture_.means_

    @property
    def covariances_(self) -> FloatArray:
        return self.mixture_.covariances_

    def posteriors(self, q: ArrayLike) -> FloatArray:
        """θ(φ(q)), (..., K)."""
        z = np.atleast_2d(self.embedding_.transform(np.asarray(q, dtype=float)))
        out = self.mixture_.predict_proba(z)
        return out if np.ndim(q) > 1 else out[0]

    def velocity(self, q: ArrayLike, target: ArrayLike | None = None) -> FloatArray:
        """q̇ = −𝒜(q) J(q)ᵀ (H(q) − x*) for one or many q (..., n); rad/s."""
        q = np.asarray(q, dtype=float)
        target = self.target_ if target is None else np.asarray(target, dtype=float)
        position, jacobian = self.chain_.position_and_jacobian(q)
        u = -np.einsum("...ij,...i->...j", jacobian, position - target)
        blend = np.einsum("...k,kab->...ab", self.posteriors(q), self.synergies_)
        return np.einsum("...ab,...b->...a", blend, u)

    def runner(self) -> JTDSRunner:
        if not hasattr(self, "synergies_"):
            raise ValueError("JTDS is not fitted")
        return JTDSRunner(self)

    # -- serialization ---------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        return {"type": "jtds", "version": VERSION, "names": list(self.names_),
                "n_components": self.n_components, "robot": self.robot_label,
                "base_link": self.chain_.base_link, "tip_link": self.chain_.tip_link,
                "embedding": self.embedding,
                "variance": self.variance, "embedding_dimension": self.embedding_dimension,
                "kernel_width": self.kernel_width,
                "epsilon": self.epsilon, "rate_hz": self.rate_hz,
                "max_components": self.max_components, "tolerance": self.tolerance,
                "random_state": self.random_state, "chain": self.chain_.to_dict(),
                "fitted_embedding": self.embedding_.to_dict(),
                "priors": self.priors_.tolist(), "means": self.means_.tolist(),
                "covariances": self.covariances_.tolist(),
                "synergies": self.synergies_.tolist(), "target": self.target_.tolist(),
                "start": self.start_.tolist(),
                "certificate": {"min_eigenvalue": self.min_eigenvalue_},
                "training_rmse": self.training_rmse_}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> JTDS:
        """Inverse of :meth:`to_dict`; the certificate is recomputed from the synergies and
        a model whose A_k are not symmetric with eigenvalues ≥ ε is refused."""
        if data.get("version") != VERSION:
            raise ValueError(f"version: expected {VERSION}, got {data.get('version')!r}")
        model = cls(int(data["n_components"]), robot=str(data.get("robot", "")),
                    base_link=str(data.get("base_link", "")),
                    tip_link=str(data.get("tip_link", "")), embedding=str(data["embedding"]),
                    variance=float(data["variance"]),
                    embedding_dimension=int(data.get("embedding_dimension", 0)),  # 0: older
                    kernel_width=float(data["kernel_width"]),
                    epsilon=float(data["epsilon"]), rate_hz=float(data["rate_hz"]),
                    max_components=int(data["max_components"]),
                    tolerance=float(data["tolerance"]), random_state=data["random_state"])
        model._check_hyperparameters()
        model.chain_ = SerialChain.from_dict(data["chain"])
        model.names_ = model.chain_.names
        if tuple(data["names"]) != model.names_:
            raise ValueError(f"names: {data['names']} are not the chain's joints "
                             f"{list(model.names_)}")
        model.embedding_ = JointEmbedding.from_dict(data["fitted_embedding"])
        n, m = len(model.names_), model.embedding_.n_components_
        priors, means, covariances = check_mixture(
            *(model_array(data, key) for key in ("priors", "means", "covariances")))
        if means.shape[1] != m:
            raise ValueError(f"means: {means.shape[1]} coordinates, the embedding has {m}")
        model.mixture_ = GaussianMixture.from_parameters(priors, means, covariances)
        k = len(priors)
        model.synergies_ = model_array(data, "synergies", (k, n, n))
        model.target_ = model_array(data, "target", (3,))
        model.start_ = model_array(data, "start", (n,))
        model.training_rmse_ = float(data.get("training_rmse", float("nan")))
        model.solver_converged_ = True
        model.cv_scores_ = {}
        if not np.allclose(model.synergies_, model.synergies_.swapaxes(1, 2), atol=1e-12):
            raise ValueError("synergies: not symmetric (the certificate does not hold)")
        model.min_eigenvalue_ = float(np.linalg.eigvalsh(model.synergies_).min())
        if model.min_eigenvalue_ < model.epsilon * (1 - 1e-9):
            raise ValueError(f"certificate: a synergy matrix has the eigenvalue "
                             f"{model.min_eigenvalue_:.3g} < epsilon {model.epsilon:g} (the "
                             "model is not certified stable)")
        return model


def _thin(times: FloatArray, rate_hz: float) -> FloatArray:
    """Indices of the samples kept at about ``rate_hz`` (the first and last always)."""
    slot = np.floor((times - times[0]) * rate_hz)
    keep = np.flatnonzero(np.diff(slot, prepend=-1.0) > 0)
    return np.union1d(keep, [len(times) - 1])


class JTDSRunner(MotionRunner):
    """One run of a :class:`JTDS` model: its target (3,) in the chain's base frame, m.

    One state at a time (a control tick), without the batch machinery: the mixture's
    factors inverted once (:class:`~lfd_ros.models.gmm.PointResponsibilities`), H and J
    from the chain's one-configuration path, computed once per step (the velocity and the
    distance to the target share them)."""

    __slots__ = ("_chain", "_embed", "_responsibilities", "_shape", "_started", "_synergies",
                 "_target", "_tolerance", "model")

    def __init__(self, model: JTDS) -> None:
        self.model = model
        self._target = model.target_.copy()
        self._started = False
        self._chain, self._embed = model.chain_, model.embedding_.transform
        k, n = model.synergies_.shape[:2]
        self._synergies = np.ascontiguousarray(model.synergies_.reshape(k, n * n))
        self._shape = (n, n)
        self._tolerance = model.tolerance
        mixture = model.mixture_
        self._responsibilities = PointResponsibilities(
            mixture.priors_, mixture.means_, mixture.covariances_)

    @property
    def goal(self) -> FloatArray:
        """The run's task-space target x*, (3,), m."""
        return self._target.copy()

    def set_goal(self, goal: ArrayLike) -> None:
        """Reach another task-space point (3,), m."""
        goal = np.asarray(goal, dtype=float)
        if goal.shape != (3,) or not np.all(np.isfinite(goal)):
            raise ValueError(f"a JT-DS goal is a finite task-space point (x, y, z), got "
                             f"shape {goal.shape}")
        unreachable = self.model.task_space.beyond_reach(goal)
        if unreachable is not None:
            raise ValueError(f"goal {unreachable}")
        self._target = goal.copy()

    @property
    def started(self) -> bool:
        return self._started

    def start(self, state: ArrayLike, velocity: ArrayLike | None = None) -> None:
        self._started = True

    def _velocity_and_error(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """q̇ = −𝒜(q) Jᵀ e and e = H(q) − x*, for one q (n,)."""
        position, jacobian = self._chain.position_and_jacobian(q)
        error = position - self._target
        theta = self._responsibilities(self._embed(q))
        blend = (theta @ self._synergies).reshape(self._shape)
        return blend @ (error @ -jacobian), error

    def velocity_at(self, state: ArrayLike) -> FloatArray:
        return self._velocity_and_error(np.asarray(state, dtype=float))[0]

    def distance(self, state: ArrayLike) -> float:
        """‖H(q) − x*‖, m."""
        return float(np.linalg.norm(self._chain.position(state) - self._target))

    def step(self, state: FloatArray, dt: float) -> StepResult:
        self._started = True
        state = np.asarray(state, dtype=float)
        velocity, error = self._velocity_and_error(state)
        return StepResult(state + velocity * dt, velocity,
                          float(np.sqrt(error @ error)) <= self._tolerance)
