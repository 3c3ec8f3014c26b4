"""The therapist's assistance learned from tele-cooperative demonstrations (ROS-free).

During a tele-cooperative demonstration the therapist, through the master/slave coupling,
pushes the slave (held by the child) toward the motion they mean. This model learns, as
functions of the **phase** of the task ``φ ∈ [0, 1]``, what the robot needs to give that
help alone with an impedance controller
``F = K(φ) (x_ref(φ) − x) + D(φ) (ẋ_ref(φ) − ẋ)``:

* the reference motion ``x_ref(φ)`` and its velocity ``ẋ_ref(φ)``, and
* the diagonal stiffness ``K(φ)`` and damping ``D(φ)`` the coupling applied.

**Phase.** Demonstration ``i`` with sample times ``t_0 < … < t_{T−1}`` has
``φ = (t − t_0) / (t_{T−1} − t_0)``. Velocities are finite differences of the positions
over the actual times (``numpy.gradient``), in units per second.

**Reference by GMR.** A Gaussian mixture (:class:`~lfd_ros.models.gmm.GaussianMixture`) is
fitted by EM to the stacked samples ``[φ, x_ref, ẋ_ref]`` (1 + 2D columns, each standardised
for EM and the mixture mapped back to the original units), and
``[x_ref; ẋ_ref](φ) = E[x_ref, ẋ_ref | φ]`` is its conditional mean
(:class:`~lfd_ros.models.gmr.GaussianMixtureRegression`).

**Impedance by locally weighted non-negative least squares.** With the tracking error of
the slave ``e = x_ref − x_s`` and ``ė = ẋ_ref − ẋ_s`` (each demonstration's own reference),
and the coupling force on the slave ``F``, per axis ``d`` and at each of ``M`` phase nodes
``φ_j`` (evenly spaced on [0, 1])::

    min over K, K', D, D' with K ≥ 0, D ≥ 0 of
        Σ_n w_nj (F_nd − (K + K' δ_nj) e_nd − (D + D' δ_nj) ė_nd)²,
    δ_nj = φ_n − φ_j,   w_nj = exp(−½ (δ_nj / h)²)

and ``(K_jd, D_jd) = (K, D)`` (``h`` = ``phase_bandwidth``; the sum runs over the samples of
every demonstration). The gains are locally *linear* in the phase (slopes ``K'``, ``D'``):
where the correction is larger on one side of a node (the slave's error grows as the
motion starts) a locally constant fit would be pulled toward that side's gain. The
constraints ``K ≥ 0``, ``D ≥ 0`` are enforced exactly by enumerating the active sets (an
active gain is held at 0, its slope stays free) and keeping the feasible least-squares solution
of smallest residual; where the unconstrained solution had a negative gain, that gain is 0
and ``stiffness_clipped_`` / ``damping_clipped_`` say so. Between the nodes ``K(φ)`` and
``D(φ)`` are interpolated linearly.

**Identifiability.** If ``e`` (or ``ė``) does not vary along an axis — its standard
deviation over all samples is at most ``error_tolerance`` — the therapist never corrected
along it and its stiffness (damping) cannot be identified: it is set to 0 with an
:class:`IdentifiabilityWarning` naming the axis (``unidentified_stiffness_``,
``unidentified_damping_``).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, ClassVar, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.errors import DemonstrationError
from lfd_ros.metrics import dtw_distance
from lfd_ros.models.base import MotionModel
from lfd_ros.models.gmm import GaussianMixture
from lfd_ros.models.gmr import GaussianMixtureRegression, check_mixture
from lfd_ros.models.inputs import model_array

if TYPE_CHECKING:
    from lfd_ros.models.assistance_runner import AssistanceRunner

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["Assistance", "AssistanceModel", "IdentifiabilityWarning"]

#: Fewest samples per demonstration (finite differences need neighbours on both sides).
MIN_SAMPLES = 3
#: Weights below this are dropped from a node's least squares (they change nothing).
_NEGLIGIBLE_WEIGHT = 1e-10


class IdentifiabilityWarning(UserWarning):
    """A gain could not be identified from the demonstrations (no correction along an
    axis) and was set to 0."""


class Assistance(NamedTuple):
    """The assistance at one phase (each (D,)) or at N phases (each (N, D)).

    Attributes
    ----------
    reference : ndarray
        ``x_ref(φ)``, units of the demonstrations (m or rad).
    reference_velocity : ndarray
        ``ẋ_ref(φ)``, units per second.
    stiffness : ndarray
        Diagonal ``K(φ) ≥ 0``, N per unit.
    damping : ndarray
        Diagonal ``D(φ) ≥ 0``, N s per unit.
    """

    reference: FloatArray
    reference_velocity: FloatArray
    stiffness: FloatArray
    damping: FloatArray


class _Demonstration(NamedTuple):
    phase: FloatArray  # (T,)
    reference: FloatArray  # (T, D)
    reference_velocity: FloatArray  # (T, D)
    error: FloatArray  # (T, D)
    error_velocity: FloatArray  # (T, D)
    force: FloatArray  # (T, D)


def _as_samples(index: int, field: str, value: ArrayLike, n_samples: int,
                n_dims: int | None) -> FloatArray:
    """Demonstration ``index``'s ``field`` as a finite (T, D) array, or DemonstrationError."""
    where = f"demonstration {index}: {field}"
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise DemonstrationError(f"{where}: not a numeric array ({error})") from error
    if array.ndim == 1:
        array = array[:, None]
    expected = f"({n_samples}, {'D' if n_dims is None else n_dims})"
    if array.ndim != 2 or array.shape[0] != n_samples or array.shape[1] == 0 \
            or (n_dims is not None and array.shape[1] != n_dims):
        raise DemonstrationError(f"{where}: must have shape {expected}, got {array.shape}")
    bad = ~np.isfinite(array)
    if bad.any():
        row, column = (int(k) for k in np.argwhere(bad)[0])
        raise DemonstrationError(f"{where}: NaN or inf at sample {row}, axis {column}")
    return array


def _as_times(index: int, value: ArrayLike) -> FloatArray:
    where = f"demonstration {index}: times"
    try:
        times = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise DemonstrationError(f"{where}: not a numeric array ({error})") from error
    if times.ndim != 1:
        raise DemonstrationError(f"{where}: must have shape (T,), got {times.shape}")
    if times.size < MIN_SAMPLES:
        raise DemonstrationError(
            f"{where}: too few samples ({times.size}; at least {MIN_SAMPLES} needed)")
    if not np.isfinite(times).all():
        raise DemonstrationError(
            f"{where}: NaN or inf at sample {int(np.flatnonzero(~np.isfinite(times))[0])}")
    steps = np.diff(times)
    if (steps <= 0).any():
        k = int(np.flatnonzero(steps <= 0)[0])
        raise DemonstrationError(f"{where}: must increase strictly, but times[{k + 1}] = "
                                 f"{times[k + 1]} after times[{k}] = {times[k]}")
    return times


def _check_lists(**fields: Sequence[ArrayLike]) -> int:
    counts = set()
    for name, value in fields.items():
        if isinstance(value, np.ndarray) or not isinstance(value, Sequence) or not value:
            raise DemonstrationError(
                f"{name}: must be a non-empty list with one array per demonstration")
        counts.add(len(value))
    if len(counts) != 1:
        sizes = ", ".join(f"{name}: {len(value)}" for name, value in fields.items())
        raise DemonstrationError(f"times, reference, slave and force must list the same "
                                 f"number of demonstrations ({sizes})")
    return counts.pop()


def _positive_int(name: str, value: object, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _positive_float(name: str, value: object, *, allow_zero: bool = False) -> float:
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be a finite number, got {value!r}") from error
    if not math.isfinite(number) or number < 0 or (number == 0 and not allow_zero):
        relation = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be a finite number {relation}, got {value!r}")
    return number


class AssistanceModel(MotionModel):
    """Reference, stiffness and damping of the therapist's assistance over the phase.

    See the module docstring for the estimator. As a
    :class:`~lfd_ros.models.base.MotionModel` its runner
    (:class:`~lfd_ros.models.assistance_runner.AssistanceRunner`) advances the phase at
    the demonstrated pace and gives the reference as a trajectory.

    Parameters
    ----------
    n_components : int
        K, Gaussians of the mixture on ``[φ, x_ref, ẋ_ref]``, >= 1.
    random_state : int or None
        Seed of the EM initialisation.
    reg_covar : float
        Scale-free covariance regularisation of the mixture, >= 0.
    tol, max_iter
        EM stopping rule (:class:`~lfd_ros.models.gmm.GaussianMixture`).
    n_phase_nodes : int
        M >= 2, phase nodes at which K and D are estimated (evenly spaced on [0, 1]).
    phase_bandwidth : float
        h > 0, width (in phase) of the Gaussian window of each node's least squares.
    error_tolerance : float
        >= 0, units of position (per second for ``ė``): an error whose standard deviation
        along an axis is at most this leaves that axis's gain unidentified (set to 0).

    Attributes
    ----------
    names_ : tuple of str
        The D axis names (the slave's joints), ``q0 …`` unless given to :meth:`fit`.
    n_dims_ : int
        D.
    n_demonstrations_ : int
    mean_duration_ : float
        Mean demonstration duration, s.
    priors_ : ndarray, shape (K,)
    means_ : ndarray, shape (K, 1 + 2D)
    covariances_ : ndarray, shape (K, 1 + 2D, 1 + 2D)
        The mixture on ``[φ, x_ref, ẋ_ref]``, in the demonstrations' units.
    regression_ : GaussianMixtureRegression
        Its conditioning on φ.
    converged_ : bool or None
        Whether EM converged (None after :meth:`from_dict`).
    phase_nodes_ : ndarray, shape (M,)
    stiffness_nodes_, damping_nodes_ : ndarray, shape (M, D)
        ``K_jd``, ``D_jd`` ≥ 0 at the nodes.
    stiffness_clipped_, damping_clipped_ : ndarray of bool, shape (M, D)
        Where the unconstrained least squares gave a negative gain, now 0.
    unidentified_stiffness_, unidentified_damping_ : ndarray of bool, shape (D,)
        Axes whose ``e`` (``ė``) did not vary: gain 0 everywhere, with a warning.
    """

    TYPE: ClassVar[str] = "assistance"
    VERSION: ClassVar[int] = 1

    def __init__(
        self,
        n_components: int = 5,
        random_state: int | None = 0,
        reg_covar: float = 1e-6,
        *,
        tol: float = 1e-6,
        max_iter: int = 1000,
        n_phase_nodes: int = 21,
        phase_bandwidth: float = 0.05,
        error_tolerance: float = 1e-9,
    ) -> None:
        self.n_components = n_components
        self.random_state = random_state
        self.reg_covar = reg_covar
        self.tol = tol
        self.max_iter = max_iter
        self.n_phase_nodes = n_phase_nodes
        self.phase_bandwidth = phase_bandwidth
        self.error_tolerance = error_tolerance

    def _hyperparameters(self) -> dict[str, Any]:
        return {name: getattr(self, name) for name in (
            "n_components", "random_state", "reg_covar", "tol", "max_iter", "n_phase_nodes",
            "phase_bandwidth", "error_tolerance")}

    def _check_hyperparameters(self) -> None:
        _positive_int("n_components", self.n_components, 1)
        _positive_int("n_phase_nodes", self.n_phase_nodes, 2)
        _positive_int("max_iter", self.max_iter, 0)
        _positive_float("phase_bandwidth", self.phase_bandwidth)
        _positive_float("error_tolerance", self.error_tolerance, allow_zero=True)
        _positive_float("reg_covar", self.reg_covar, allow_zero=True)
        _positive_float("tol", self.tol, allow_zero=True)
        seed = self.random_state
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))):
            raise ValueError(f"random_state must be an integer or None, got {seed!r}")

    # -- fitting -------------------------------------------------------------------------

    def fit(self, times: Sequence[ArrayLike], reference: Sequence[ArrayLike],
            slave: Sequence[ArrayLike], force: Sequence[ArrayLike],
            names: Sequence[str] | None = None) -> AssistanceModel:
        """Fit to demonstrations; returns ``self``.

        Parameters
        ----------
        times : list of array_like, each shape (T_i,)
            Strictly increasing sample times, s (T_i ≥ 3).
        reference : list of array_like, each shape (T_i, D)
            The reference positions (the therapist's / master's motion mapped to the slave).
        slave : list of array_like, each shape (T_i, D)
            The slave's positions.
        force : list of array_like, each shape (T_i, D)
            The coupling force on the slave, N.
        names : sequence of str, optional
            The D axis names (default ``q0 … q{D-1}``).

        Warns
        -----
        IdentifiabilityWarning
            An axis along which ``e`` or ``ė`` never varied (its gain is set to 0).
        ConvergenceWarning
            EM did not converge within ``max_iter``.

        Raises
        ------
        DemonstrationError
            A bad demonstration, naming its index and the field: shapes, NaN/inf, too few
            samples, times not increasing, or lists of different lengths.
        ValueError
            A bad hyperparameter, or more components than samples.
        """
        self._check_hyperparameters()
        demos = self._prepare(times, reference, slave, force)
        n_dims = demos[0].reference.shape[1]
        phase = np.concatenate([d.phase for d in demos])
        joint = np.column_stack([
            phase, np.vstack([d.reference for d in demos]),
            np.vstack([d.reference_velocity for d in demos])])
        if self.n_components > joint.shape[0]:
            raise ValueError(f"n_components={self.n_components} is larger than the "
                             f"{joint.shape[0]} samples of the demonstrations")
        centre = joint.mean(axis=0)
        scale = joint.std(axis=0)
        scale = np.where(scale > 0, scale, 1.0)
        gmm = GaussianMixture(int(self.n_components), reg_covar=self.reg_covar, tol=self.tol,
                              max_iter=int(self.max_iter), random_state=self.random_state)
        gmm.fit((joint - centre) / scale)
        means = centre + gmm.means_ * scale
        covariances = gmm.covariances_ * scale[None, :, None] * scale[None, None, :]
        self.converged_: bool | None = bool(gmm.converged_)
        self._set_mixture(gmm.priors_, means, 0.5 * (covariances + covariances.swapaxes(1, 2)))
        self.n_dims_ = int(n_dims)
        self.names_ = _axis_names(names, self.n_dims_)
        self.n_demonstrations_ = len(demos)
        self.mean_duration_ = float(np.mean([float(np.ptp(np.asarray(t, dtype=np.float64)))
                                             for t in times]))
        self._fit_impedance(demos, phase)
        return self

    @staticmethod
    def _prepare(times: Sequence[ArrayLike], reference: Sequence[ArrayLike],
                 slave: Sequence[ArrayLike], force: Sequence[ArrayLike]
                 ) -> list[_Demonstration]:
        n_demos = _check_lists(times=times, reference=reference, slave=slave, force=force)
        demos: list[_Demonstration] = []
        n_dims: int | None = None
        for i in range(n_demos):
            t = _as_times(i, times[i])
            x_ref = _as_samples(i, "reference", reference[i], t.size, n_dims)
            n_dims = x_ref.shape[1]
            x_s = _as_samples(i, "slave", slave[i], t.size, n_dims)
            f = _as_samples(i, "force", force[i], t.size, n_dims)
            v_ref = np.gradient(x_ref, t, axis=0)
            v_s = np.gradient(x_s, t, axis=0)
            phase = (t - t[0]) / (t[-1] - t[0])
            demos.append(_Demonstration(phase, x_ref, v_ref, x_ref - x_s, v_ref - v_s, f))
        return demos

    def _fit_impedance(self, demos: list[_Demonstration], phase: FloatArray) -> None:
        error = np.vstack([d.error for d in demos])
        error_velocity = np.vstack([d.error_velocity for d in demos])
        force = np.vstack([d.force for d in demos])
        n_dims = error.shape[1]
        tolerance = float(self.error_tolerance)
        no_stiffness = error.std(axis=0) <= tolerance
        no_damping = error_velocity.std(axis=0) <= tolerance
        for axis in range(n_dims):
            if no_stiffness[axis]:
                warnings.warn(
                    f"AssistanceModel: axis {axis}: the tracking error never varied (no "
                    f"correction along it); its stiffness is unidentifiable and set to 0",
                    IdentifiabilityWarning, stacklevel=3)
            if no_damping[axis]:
                warnings.warn(
                    f"AssistanceModel: axis {axis}: the tracking-error velocity never varied; "
                    f"its damping is unidentifiable and set to 0",
                    IdentifiabilityWarning, stacklevel=3)
        nodes = np.linspace(0.0, 1.0, int(self.n_phase_nodes))
        gains = np.zeros((nodes.size, n_dims, 2))
        clipped = np.zeros((nodes.size, n_dims, 2), dtype=bool)
        bandwidth = float(self.phase_bandwidth)
        for j, node in enumerate(nodes):
            weights = np.exp(-0.5 * ((phase - node) / bandwidth) ** 2)
            used = weights > _NEGLIGIBLE_WEIGHT
            root = np.sqrt(weights[used])
            for axis in range(n_dims):
                identifiable = [not no_stiffness[axis], not no_damping[axis]]
                if not any(identifiable):
                    continue
                offset = phase[used] - node
                signals = (error[used, axis], error_velocity[used, axis])
                design = np.column_stack([column for signal in signals
                                          for column in (signal, signal * offset)])
                gain, flags = _local_linear_gains(design * root[:, None],
                                                  force[used, axis] * root, identifiable)
                gains[j, axis] = gain
                clipped[j, axis] = flags
        self.phase_nodes_ = nodes
        self.stiffness_nodes_ = gains[:, :, 0]
        self.damping_nodes_ = gains[:, :, 1]
        self.stiffness_clipped_ = clipped[:, :, 0]
        self.damping_clipped_ = clipped[:, :, 1]
        self.unidentified_stiffness_ = no_stiffness
        self.unidentified_damping_ = no_damping

    def _set_mixture(self, priors: FloatArray, means: FloatArray,
                     covariances: FloatArray) -> None:
        n_out = means.shape[1] - 1
        self.regression_ = GaussianMixtureRegression(priors, means, covariances, [0],
                                                     range(1, 1 + n_out))
        self.priors_, self.means_, self.covariances_ = priors, means, covariances
        self._n_out = n_out

    # -- the motion-model interface -------------------------------------------------------

    @property
    def goal(self) -> FloatArray:
        """The end of the learned reference, ``x_ref(1)`` (D,)."""
        return self.assistance_at(1.0).reference

    def runner(self) -> AssistanceRunner:
        """A fresh run of the assistance (phase 0, not started)."""
        from lfd_ros.models.assistance_runner import AssistanceRunner

        self._check_fitted()
        return AssistanceRunner(self)

    def reference_error(self, times: Sequence[ArrayLike], reference: Sequence[ArrayLike],
                        *, most: int = 200) -> float:
        """Mean over demonstrations of the DTW distance between the learned reference at
        each sample's phase and the demonstrated reference, divided by the aligned length
        (both thinned to at most ``most`` samples): a mean distance, units of the state."""
        self._check_fitted()
        errors = []
        for t, x_ref in zip(times, reference):
            t = np.asarray(t, dtype=np.float64)
            x_ref = np.asarray(x_ref, dtype=np.float64).reshape(t.size, -1)
            keep = np.unique(np.linspace(0, t.size - 1, min(most, t.size)).round().astype(int))
            learned = self.assistance_batch((t[keep] - t[0]) / (t[-1] - t[0])).reference
            errors.append(dtw_distance(learned, x_ref[keep]) / keep.size)
        return float(np.mean(errors))

    # -- prediction ----------------------------------------------------------------------

    def _check_fitted(self) -> None:
        if not hasattr(self, "stiffness_nodes_"):
            raise ValueError("AssistanceModel is not fitted: call fit or from_dict first")

    def assistance_at(self, phase: float) -> Assistance:
        """The assistance at one phase: each field of shape (D,).

        Parameters
        ----------
        phase : float
            φ, clipped to [0, 1].

        Returns
        -------
        Assistance
            ``(reference, reference_velocity, stiffness, damping)``.
        """
        self._check_fitted()
        phi = float(phase)
        if not math.isfinite(phi):
            raise ValueError(f"phase must be a finite number, got {phase!r}")
        phi = min(max(phi, 0.0), 1.0)
        out = self.regression_.predict_one(np.array([phi]))
        d = self.n_dims_
        nodes = self.phase_nodes_
        stiffness = np.array([np.interp(phi, nodes, self.stiffness_nodes_[:, i])
                              for i in range(d)])
        damping = np.array([np.interp(phi, nodes, self.damping_nodes_[:, i]) for i in range(d)])
        return Assistance(out[:d], out[d:], stiffness, damping)

    def assistance_batch(self, phases: ArrayLike) -> Assistance:
        """The assistance at N phases (N,), each clipped to [0, 1]: fields of shape (N, D)."""
        self._check_fitted()
        phi = np.asarray(phases, dtype=np.float64)
        if phi.ndim != 1:
            raise ValueError(f"phases must have shape (N,), got {phi.shape}")
        if not np.isfinite(phi).all():
            raise ValueError("phases has NaN or inf values")
        phi = np.clip(phi, 0.0, 1.0)
        out = self.regression_.predict(phi[:, None])
        d = self.n_dims_
        nodes = self.phase_nodes_
        stiffness = np.column_stack([np.interp(phi, nodes, self.stiffness_nodes_[:, i])
                                     for i in range(d)])
        damping = np.column_stack([np.interp(phi, nodes, self.damping_nodes_[:, i])
                                   for i in range(d)])
        return Assistance(out[:, :d], out[:, d:], stiffness, damping)

    # -- serialisation -------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict: type "assistance", version, hyperparameters and fitted arrays."""
        self._check_fitted()
        return {
            "type": self.TYPE,
            "version": self.VERSION,
            "hyperparameters": self._hyperparameters(),
            "names": list(self.names_),
            "n_dims": self.n_dims_,
            "n_demonstrations": self.n_demonstrations_,
            "mean_duration": self.mean_duration_,
            "priors": self.priors_.tolist(),
            "means": self.means_.tolist(),
            "covariances": self.covariances_.tolist(),
            "phase_nodes": self.phase_nodes_.tolist(),
            "stiffness_nodes": self.stiffness_nodes_.tolist(),
            "damping_nodes": self.damping_nodes_.tolist(),
            "stiffness_clipped": self.stiffness_clipped_.tolist(),
            "damping_clipped": self.damping_clipped_.tolist(),
            "unidentified_stiffness": self.unidentified_stiffness_.tolist(),
            "unidentified_damping": self.unidentified_damping_.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> AssistanceModel:
        """Inverse of :meth:`to_dict`; ValueError naming the bad field."""
        if not isinstance(data, dict):
            raise ValueError(f"model dict: expected a dict, got {type(data).__name__}")
        if data.get("type") != cls.TYPE:
            raise ValueError(f"type: expected {cls.TYPE!r}, got {data.get('type')!r}")
        if data.get("version") != cls.VERSION:
            raise ValueError(f"version: expected {cls.VERSION}, got {data.get('version')!r}")
        hyper = data.get("hyperparameters")
        if not isinstance(hyper, dict):
            raise ValueError("hyperparameters: must be a dict")
        unknown = sorted(set(hyper) - set(cls()._hyperparameters()))
        if unknown:
            raise ValueError(f"hyperparameters: unknown {', '.join(unknown)}")
        model = cls(**hyper)
        model._check_hyperparameters()
        n_dims = _positive_int("n_dims", data.get("n_dims"), 1)
        n_nodes = int(model.n_phase_nodes)
        p, m, c = check_mixture(*(model_array(data, key) for key in ("priors", "means",
                                                                "covariances")))
        if m.shape[1] != 1 + 2 * n_dims:
            raise ValueError(f"means: must have shape (K, {1 + 2 * n_dims}), got {m.shape}")
        nodes = model_array(data, "phase_nodes", (n_nodes,))
        if (np.diff(nodes) <= 0).any() or nodes[0] != 0.0 or nodes[-1] != 1.0:
            raise ValueError("phase_nodes: must increase strictly from 0 to 1")
        gains = {}
        for key in ("stiffness_nodes", "damping_nodes"):
            gains[key] = model_array(data, key, (n_nodes, n_dims))
            if (gains[key] < 0).any():
                raise ValueError(f"{key}: must be >= 0")
        flags = {key: _flags(data, key, shape) for key, shape in (
            ("stiffness_clipped", (n_nodes, n_dims)), ("damping_clipped", (n_nodes, n_dims)),
            ("unidentified_stiffness", (n_dims,)), ("unidentified_damping", (n_dims,)))}
        model._set_mixture(p, m, c)
        model.converged_ = None
        model.n_dims_ = n_dims
        names = data.get("names")
        if names is not None and not (isinstance(names, list)
                                      and all(isinstance(n, str) for n in names)):
            raise ValueError("names: must be a list of strings")
        model.names_ = _axis_names(names, n_dims)
        model.n_demonstrations_ = _positive_int("n_demonstrations",
                                                data.get("n_demonstrations"), 1)
        model.mean_duration_ = _positive_float("mean_duration", data.get("mean_duration"))
        model.phase_nodes_ = nodes
        model.stiffness_nodes_ = gains["stiffness_nodes"]
        model.damping_nodes_ = gains["damping_nodes"]
        model.stiffness_clipped_ = flags["stiffness_clipped"]
        model.damping_clipped_ = flags["damping_clipped"]
        model.unidentified_stiffness_ = flags["unidentified_stiffness"]
        model.unidentified_damping_ = flags["unidentified_damping"]
        return model


def _local_linear_gains(design: FloatArray, target: FloatArray, identifiable: list[bool]
                        ) -> tuple[FloatArray, BoolArray]:
    """The node's ``(K, D) ≥ 0`` of the locally linear least squares, and which were clipped.

    Parameters
    ----------
    design : ndarray, shape (N, 4)
        Weighted columns ``[e, δ e, ė, δ ė]``: gain ``g`` owns columns ``2g`` and ``2g + 1``.
    target : ndarray, shape (N,)
        Weighted force.
    identifiable : list of bool, length 2
        Whether the stiffness and the damping may be non-zero.

    Returns
    -------
    gains : ndarray, shape (2,)
        ``(K, D)``, 0 where unidentifiable or clipped.
    clipped : ndarray of bool, shape (2,)
        Where the least squares with every identifiable gain free was negative.

    Every subset of the identifiable gains is tried free (the others fixed at 0, their
    slopes still free); the feasible solution (free gains ≥ 0) of smallest residual is the
    constrained optimum, the problem being a convex quadratic with these two bound
    constraints. Columns are scaled to unit norm first, so N/m and N s/m columns are
    equally conditioned.
    """
    norms = np.linalg.norm(design, axis=0)
    scaled = design / np.where(norms > 0, norms, 1.0)
    best: tuple[float, FloatArray] | None = None
    clipped = np.zeros(2, dtype=bool)
    candidates = [[g for g in (0, 1) if identifiable[g] and keep[g]]
                  for keep in ((True, True), (True, False), (False, True))]
    for k, free in enumerate(candidates):
        if not free:
            continue
        # The free gains' columns, then every identifiable gain's slope (a slope stays free
        # when its gain is held at 0).
        columns = [2 * g for g in free] + [2 * g + 1 for g in (0, 1) if identifiable[g]]
        solution = np.linalg.lstsq(scaled[:, columns], target, rcond=None)[0]
        solution = solution / np.where(norms[columns] > 0, norms[columns], 1.0)
        gains = np.zeros(2)
        gains[free] = solution[:len(free)]
        if k == 0:
            clipped = np.array(identifiable) & (gains < 0)
        if (gains < 0).any():
            continue
        residual = float(np.sum((target - design[:, columns] @ solution) ** 2))
        if best is None or residual < best[0]:
            best = (residual, gains)
    return (np.zeros(2) if best is None else best[1]), clipped


def _axis_names(names: Sequence[str] | None, n_dims: int) -> tuple[str, ...]:
    """``names`` as a tuple of D distinct strings, or ``q0 … q{D-1}``; ValueError."""
    if names is None:
        return tuple(f"q{i}" for i in range(n_dims))
    result = tuple(names)
    if len(result) != n_dims or len(set(result)) != n_dims:
        raise ValueError(f"names: must be {n_dims} distinct names, got {list(result)}")
    return result


def _flags(data: dict[str, Any], key: str, shape: tuple[int, ...]) -> BoolArray:
    if key not in data:
        raise ValueError(f"{key}: missing from the model dict")
    array = np.asarray(data[key])
    if array.shape != shape or array.dtype != np.bool_:
        raise ValueError(f"{key}: must be booleans of shape {shape}, got {array.shape} "
                         f"{array.dtype}")
    return array
