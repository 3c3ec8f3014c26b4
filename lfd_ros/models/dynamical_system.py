"""Shared logic of the first-order dynamical-system models (SEDS and unconstrained GMR).

A dynamical-system (DS) model is a time-invariant velocity field ``ẋ = f(x − x*)`` around a
target ``x*``; its state is the position alone (units of the demonstrations), and
``f(0) = 0``. This module gives them:

* **data preparation** (:func:`prepare_ds_data`), the SEDS preprocessing of Khansari-Zadeh
  & Billard (2011): velocities by the policy every model shares
  (:func:`lfd_ros.data.model_inputs.model_inputs`: recorded when consistent with the
  positions, else Savitzky–Golay, else finite differences),
  translation so that every demonstration ends at the target and the target sits at the
  origin, trimming of the near-still samples at the start and end, and one appended sample
  at the target with zero velocity;
* **the online interface** of :class:`~lfd_ros.models.base.MotionModel`
  (:meth:`DynamicalSystemModel.runner`: a
  :class:`~lfd_ros.models.dynamical_system_runner.DynamicalSystemRunner` per run);
* **a step that cannot overshoot** (:func:`safe_step`) and **reproduction** from any start
  (:meth:`DynamicalSystemModel.reproduce`), which stops within a tolerance of the target.

The safe step: with ``r = x − x*`` and ``v = f(r)``, an explicit Euler step ``r + s v``
has its smallest distance to the target at ``s* = −rᵀv / ‖v‖²`` (when ``rᵀv < 0``, i.e.
the field points towards the target, as SEDS guarantees everywhere). The step taken is
``s = min(dt, s*)``, so the position never passes the point of the line through ``x``
along ``v`` that is closest to the target: ``‖r + s v‖ ≤ ‖r‖`` whenever ``rᵀv < 0``, the
Lyapunov function ``‖x − x*‖²`` of SEDS keeps decreasing for any ``dt``, and a large tick
does not throw the robot past the target. When ``rᵀv ≥ 0`` (possible for the
unconstrained GMR field) the full step ``s = dt`` is taken. The commanded velocity is the
one actually applied over the tick, ``(s / dt) v``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet
from lfd_ros.data.model_inputs import model_inputs, model_inputs_set
from lfd_ros.data.preprocessing import DEFAULT_WINDOW_S, ends_together
from lfd_ros.models.base import MotionModel
from lfd_ros.models.inputs import as_demonstration_set, check_vector

if TYPE_CHECKING:
    from lfd_ros.models.dynamical_system_runner import DynamicalSystemRunner

FloatArray = NDArray[np.float64]

__all__ = [
    "DSData",
    "DynamicalSystemModel",
    "as_demonstration_set",
    "demo_velocities",
    "load_header",
    "prepare_ds_data",
    "safe_step",
]

#: Default trimming threshold, as a fraction of the median demonstrated speed.
TRIM_FRACTION = 0.01


def demo_velocities(demo: Demonstration, index: int | None = None) -> FloatArray:
    """Velocities of a demonstration for a DS model, shape (T, D), units/s.

    The velocity policy of :func:`lfd_ros.data.model_inputs.model_inputs` (window
    ``DEFAULT_WINDOW_S``, cubic): recorded velocities when consistent with the positions
    (else a :class:`~lfd_ros.errors.VelocityWarning` and estimates),
    Savitzky–Golay on uniform sampling, ``numpy.gradient`` over the times otherwise.
    """
    return model_inputs(demo, index=index, window_s=DEFAULT_WINDOW_S,
                        accelerations=False).velocities


@dataclass(frozen=True)
class DSData:
    """Demonstrations prepared for a DS learner.

    Attributes
    ----------
    positions : list of ndarray, shape (T_m, D)
        Positions relative to the target (the target is the origin).
    velocities : list of ndarray, shape (T_m, D)
        Velocities, units/s; the last row of each is zero (at the origin).
    target : ndarray, shape (D,)
        Target x* in the demonstrations' frame.
    names : tuple of str
    dt : float
        Median sample step of the demonstrations, s.
    duration : float
        Longest demonstration duration, s.
    velocity_source : str
        Where the velocities came from
        (:func:`~lfd_ros.data.model_inputs.describe_sources`), e.g. ``"recorded"``.
    """

    positions: list[FloatArray]
    velocities: list[FloatArray]
    target: FloatArray
    names: tuple[str, ...]
    dt: float
    duration: float
    velocity_source: str = ""

    def stacked(self, stride: int = 1) -> tuple[FloatArray, FloatArray]:
        """All samples, every ``stride``-th of each demonstration plus its last: (N, D) twice."""
        xs, vs = [], []
        for x, v in zip(self.positions, self.velocities):
            index = np.arange(0, x.shape[0], stride)
            if index[-1] != x.shape[0] - 1:
                index = np.append(index, x.shape[0] - 1)
            xs.append(x[index])
            vs.append(v[index])
        return np.concatenate(xs), np.concatenate(vs)

    @property
    def n_samples(self) -> int:
        """Total number of samples over the demonstrations."""
        return sum(x.shape[0] for x in self.positions)


def prepare_ds_data(
    demos: DemonstrationSet | Demonstration | Iterable[Demonstration],
    *,
    shift_to_target: bool = True,
    trim_speed: float | None = None,
) -> DSData:
    """SEDS preprocessing of demonstrations (no Python loop over samples).

    1. velocities ``v`` by the velocity policy of
       :func:`~lfd_ros.data.model_inputs.model_inputs` (before anything is cut): recorded
       ones when consistent with the positions, else Savitzky–Golay (uniform sampling,
       window ``DEFAULT_WINDOW_S``), else ``numpy.gradient`` over the times;
    2. target ``x* = (1/M) Σ_m x_end^(m)``; with ``shift_to_target`` every demonstration is
       translated by ``x* − x_end^(m)`` so that it ends at x* (otherwise they must already
       end together, within ``1e-6`` of their extent); positions become ``x − x*``;
    3. samples before the first and after the last with speed ``‖v‖ ≥ trim_speed`` are
       dropped, ``‖v‖ ≤ trim_speed`` counting as still (default: ``TRIM_FRACTION`` × the
       median speed);
    4. a final sample ``(x − x* = 0, v = 0)`` is appended (SEDS needs f(0) = 0).

    Warns
    -----
    VelocityWarning
        A demonstration's recorded velocities disagree with its positions (and are
        replaced by estimates).

    Raises
    ------
    ValueError
        Demonstrations not ending together without ``shift_to_target``; a demonstration
        that never moves; a bad ``trim_speed``. (NaN, and demonstrations of fewer than 2
        samples, are refused when the :class:`Demonstration` is built.)
    """
    demo_set = as_demonstration_set(demos)
    first = demo_set[0]
    inputs, source = model_inputs_set(demo_set, window_s=DEFAULT_WINDOW_S, accelerations=False)
    velocities = [item.velocities for item in inputs]
    ends = np.stack([demo.goal for demo in demo_set])
    target = ends.mean(axis=0)
    if not shift_to_target:
        extent = max(float(np.ptp(np.concatenate([d.positions for d in demo_set]), axis=0).max()),
                     1.0)
        if not ends_together(demo_set, atol=1e-6 * extent):
            spread = float(np.ptp(ends, axis=0).max())
            raise ValueError(
                f"{first.label} and the rest of its set do not end at the same point "
                f"(end points spread over {spread:.6g} units); pass shift_to_target=True "
                f"to translate them onto their mean end point"
            )
    speeds_all = np.concatenate([np.linalg.norm(v, axis=1) for v in velocities])
    if trim_speed is None:
        threshold = TRIM_FRACTION * float(np.median(speeds_all))
    else:
        if not isinstance(trim_speed, (int, float)) or not math.isfinite(trim_speed) \
                or trim_speed < 0:
            raise ValueError(f"trim_speed must be a finite number >= 0, got {trim_speed!r}")
        threshold = float(trim_speed)
    positions_out, velocities_out = [], []
    for demo, v in zip(demo_set, velocities):
        relative = demo.positions - demo.goal if shift_to_target else demo.positions - target
        moving = np.flatnonzero(np.linalg.norm(v, axis=1) > threshold)
        if moving.size == 0:
            raise ValueError(
                f"{demo.label}: never moves (peak speed "
                f"{float(np.linalg.norm(v, axis=1).max()):.6g} units/s is below the "
                f"trimming threshold {threshold:.6g} units/s)"
            )
        kept = slice(int(moving[0]), int(moving[-1]) + 1)
        d = demo.n_dims
        positions_out.append(np.vstack([relative[kept], np.zeros((1, d))]))
        velocities_out.append(np.vstack([v[kept], np.zeros((1, d))]))
    steps = np.concatenate([np.diff(demo.times) for demo in demo_set])
    return DSData(
        positions=positions_out,
        velocities=velocities_out,
        target=target,
        names=demo_set.names,
        dt=float(np.median(steps)),
        duration=max(demo.duration for demo in demo_set),
        velocity_source=source,
    )


def safe_step(relative: FloatArray, velocity: FloatArray, dt: float,
              metric: FloatArray | None = None) -> float:
    """Step length ``s = min(dt, −rᵀv / ‖v‖²)`` when ``rᵀv < 0``, else ``dt`` (seconds).

    See the module docstring: ``r + s v`` never passes the point closest to the target.
    With ``metric`` P (D, D), symmetric positive definite, the distance is the Lyapunov
    function ``rᵀPr`` of the model (LPV-DS's P-QLF): ``s = min(dt, −rᵀPv / vᵀPv)``
    when ``rᵀPv < 0``, the step that minimises ``V(r + s v)``.
    """
    weighted = velocity if metric is None else metric @ velocity  # P v
    vv = float(velocity.dot(weighted))
    if vv <= 0.0:
        return dt
    toward = -float(relative.dot(weighted))
    if toward <= 0.0:
        return dt
    return min(dt, toward / vv)


def _vector(name: str, value: ArrayLike, n_dims: int) -> FloatArray:
    """:func:`~lfd_ros.models.inputs.check_vector` without a copy (the control loop's path)."""
    return check_vector(name, value, n_dims, copy=False)


class DynamicalSystemModel(MotionModel):
    """Base of DS models ``ẋ = f(x − x*)``: runners, the field, reproduction.

    Subclasses fit ``f`` and implement :meth:`_field` (one point) and
    :meth:`_field_batch` (many points), both on positions relative to the target.

    Hyperparameters shared by subclasses (set in their ``__init__``):
    ``goal_tolerance`` (units; default 1 % of the median start-to-target distance of the
    demonstrations) and ``goal_time_constant`` (s, >= 0: after a runner's ``set_goal``
    during a motion, the attractor moves to the new goal as ``a ← g + (a − g) e^{−dt/τ}``, so the
    commanded velocity changes continuously instead of jumping; 0 moves it at once).

    Fitted attributes: ``names_``, ``target_`` (x*, shape (D,)), ``goal_tolerance_``,
    ``dt_`` (median demonstration sample step, s), ``duration_`` (longest demonstration, s).
    """

    #: ẋ = f(x − x*) is evaluated at the measured state: no extra tracking loop needed.
    state_feedback = True

    goal_tolerance: float | None
    goal_time_constant: float
    target_: FloatArray
    goal_tolerance_: float
    dt_: float
    duration_: float

    # -- to implement --------------------------------------------------------------------

    def _field(self, relative: FloatArray) -> FloatArray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _field_batch(self, relative: FloatArray) -> FloatArray:  # pragma: no cover
        raise NotImplementedError

    def _hyperparameters(self) -> dict[str, Any]:
        """Every constructor argument (the attributes a default instance has) by name, for
        the model file."""
        return {name: getattr(self, name) for name in type(self)().__dict__}

    # -- fitted state shared by subclasses -----------------------------------------------

    def _set_ds_state(self, data: DSData) -> None:
        self.names_ = data.names
        self.target_ = data.target.copy()
        starts = np.array([np.linalg.norm(x[0]) for x in data.positions])
        if self.goal_tolerance is None:
            scale = float(np.median(starts))
            self.goal_tolerance_ = 0.01 * scale if scale > 0 else 1e-6
        else:
            tolerance = float(self.goal_tolerance)
            if not math.isfinite(tolerance) or tolerance <= 0:
                raise ValueError(
                    f"goal_tolerance must be a finite number > 0, got {self.goal_tolerance!r}"
                )
            self.goal_tolerance_ = tolerance
        self.dt_ = data.dt
        self.duration_ = data.duration

    def _check_hyperparameters(self) -> None:
        """Raise ValueError naming a bad hyperparameter (subclasses check theirs too)."""
        self._check_time_constant()

    def _prepared(self, demos: DemonstrationSet | Demonstration | Iterable[Demonstration]
                  ) -> DSData:
        """The hyperparameters checked, then ``demos`` prepared for the fit
        (:func:`prepare_ds_data` with the model's ``shift_to_target`` and ``trim_speed``)."""
        self._check_hyperparameters()
        return prepare_ds_data(demos, shift_to_target=self.shift_to_target,  # type: ignore[attr-defined]
                               trim_speed=self.trim_speed)  # type: ignore[attr-defined]

    def _model_dict(self, **fields: Any) -> dict[str, Any]:
        """The model file's dict: ``type``, ``version``, hyperparameters, the DS state and
        ``fields`` (the subclass's fitted arrays, as lists)."""
        return {"type": self.TYPE, "version": self.VERSION,  # type: ignore[attr-defined]
                "hyperparameters": self._hyperparameters(), **self._ds_dict(), **fields}

    def _mixture_lists(self) -> dict[str, Any]:
        """``priors``, ``means`` and ``covariances`` of a mixture model, as lists."""
        return {"priors": self.priors_.tolist(), "means": self.means_.tolist(),  # type: ignore[attr-defined]
                "covariances": self.covariances_.tolist()}  # type: ignore[attr-defined]

    @classmethod
    def _loaded(cls, data: Any) -> Any:
        """A model of this class from a model file's header and DS state (its
        hyperparameters checked); the subclass loads its arrays."""
        model = cls(**load_header(data, cls.TYPE, cls.VERSION, cls().__dict__))  # type: ignore[attr-defined]
        model._check_hyperparameters()
        model._load_ds_dict(data)
        return model

    def _check_time_constant(self) -> None:
        tau = self.goal_time_constant
        if not isinstance(tau, (int, float)) or not math.isfinite(tau) or tau < 0:
            raise ValueError(f"goal_time_constant must be a finite number >= 0, got {tau!r}")

    def _ds_dict(self) -> dict[str, Any]:
        return {
            "names": list(self.names_),
            "target": self.target_.tolist(),
            "goal_tolerance": self.goal_tolerance_,
            "dt": self.dt_,
            "duration": self.duration_,
        }

    def _load_ds_dict(self, data: dict[str, Any]) -> None:
        names = data.get("names")
        if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
            raise ValueError("names: must be a non-empty list of strings")
        self.names_ = tuple(names)
        self.target_ = _vector("target", _field_of(data, "target"), len(names))
        for key in ("goal_tolerance", "dt", "duration"):
            value = _field_of(data, key)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ValueError(f"{key}: must be a finite number > 0, got {value!r}")
            setattr(self, f"{key}_", float(value))

    # -- MotionModel ---------------------------------------------------------------------

    @property
    def goal(self) -> FloatArray:
        """The fitted target x* (``target_``), shape (D,) (a copy; a run's goal is its
        runner's)."""
        return self.target_.copy()

    @property
    def step_metric(self) -> FloatArray | None:
        """The metric P of the safe step's distance ``rᵀPr`` (:func:`safe_step`), or None
        for the Euclidean ``‖r‖²``; LPV-DS's P-QLF variant gives its Lyapunov matrix."""
        return None

    def runner(self) -> DynamicalSystemRunner:
        """A fresh online run of this model
        (:class:`~lfd_ros.models.dynamical_system_runner.DynamicalSystemRunner`); running
        it leaves the model unchanged."""
        from lfd_ros.models.dynamical_system_runner import DynamicalSystemRunner  # imports this

        return DynamicalSystemRunner(self)

    def velocity_field(self, positions: ArrayLike) -> FloatArray:
        """``f(x − x*)`` at many positions (N, D) → (N, D), for the goal ``x*``."""
        points = np.asarray(positions, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != self.n_dims:
            raise ValueError(f"positions must have shape (N, {self.n_dims}), got {points.shape}")
        return self._field_batch(points - self.target_)

    # -- offline -------------------------------------------------------------------------

    def reproduce(
        self,
        start: ArrayLike,
        dt: float | None = None,
        *,
        max_duration: float | None = None,
        tolerance: float | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Integrate the field from ``start`` with safe steps until within ``tolerance``.

        Parameters
        ----------
        start : array_like, shape (D,)
            Initial position, in the demonstrations' frame.
        dt : float, optional
            Step, s (default ``dt_``).
        max_duration : float, optional
            Give up after this many seconds (default ``50 · duration_``: the SEDS guarantee
            is asymptotic, and a component at the stability margin converges slowly).
        tolerance : float, optional
            Stop once ``‖x − x*‖ ≤ tolerance`` (default ``goal_tolerance_``).

        Returns
        -------
        times : ndarray, shape (T,)
        positions : ndarray, shape (T, D)
            ``positions[0] = start``; the last is within ``tolerance`` of the goal unless
            ``max_duration`` ran out.
        velocities : ndarray, shape (T, D)
            Velocity applied from each position (the last is the field there).
        """
        x = _vector("start", start, self.n_dims)
        step = self.dt_ if dt is None else float(dt)
        if not math.isfinite(step) or step <= 0:
            raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
        limit = 50.0 * self.duration_ if max_duration is None else float(max_duration)
        radius = self.goal_tolerance_ if tolerance is None else float(tolerance)
        n_max = max(1, math.ceil(limit / step))
        goal = self.target_
        metric = self.step_metric
        positions = [x]
        velocities = []
        times = [0.0]
        for i in range(n_max):
            relative = x - goal
            v = self._field(relative)
            if float(np.linalg.norm(relative)) <= radius:
                velocities.append(v)
                break
            s = safe_step(relative, v, step, metric)
            velocities.append(v * (s / step))
            x = x + s * v
            positions.append(x)
            times.append((i + 1) * step)
        else:
            velocities.append(self._field(x - goal))
        return np.array(times), np.array(positions), np.array(velocities)


def _field_of(data: dict[str, Any], key: str) -> Any:
    if key not in data:
        raise ValueError(f"{key}: missing from the model dict")
    return data[key]


def load_header(data: Any, kind: str, version: int, defaults: dict[str, Any]) -> dict[str, Any]:
    """Checked ``type``/``version``; the hyperparameters as keyword arguments."""
    if not isinstance(data, dict):
        raise ValueError(f"model dict: expected a dict, got {type(data).__name__}")
    if data.get("type") != kind:
        raise ValueError(f"type: expected {kind!r}, got {data.get('type')!r}")
    if data.get("version") != version:
        raise ValueError(f"version: expected {version}, got {data.get('version')!r}")
    hyper = data.get("hyperparameters")
    if not isinstance(hyper, dict):
        raise ValueError("hyperparameters: must be a dict")
    unknown = sorted(set(hyper) - set(defaults))
    if unknown:
        raise ValueError(f"hyperparameters: unknown {', '.join(unknown)}")
    return hyper
