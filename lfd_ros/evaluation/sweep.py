"""Hyperparameter sweeps (ROS-free core of ``lfd evaluate``): the reference paper's
experiments (lfd-assessment, Sec. IV, Figs. 1–4) for any registered model type.

One table, :data:`SWEEPS`, says what is swept per model type:

* ``dmp``, ``cartesian_dmp``: ``n_weights`` (the number of RBFs), log-spaced integers
  ``round(geomspace(low, high, points))``, de-duplicated (Fig. 1–2 of the paper);
* ``seds``: ``n_components`` K, every integer of ``low:high``, for each EM initialisation
  ``init`` ("kmeans", "dbscan") (Figs. 3–4);
* ``gmr``: ``n_components`` K, every integer, ``init`` as for SEDS (default k-means only);
* ``jtds``: a grid, ``n_components`` K × ``embedding_dimension`` (every integer of each
  range, plus 0: as many coordinates as the variance fraction needs), with the 60/40
  protocol (:func:`split_demonstrations`): fitted on 60 % of the demonstrations, scored on
  the other 40 % (JT-DS paper's model selection, Shavit et al. RA-L 2018).

A *setting* is one value (and initialisation). For each setting the model is fitted once on
all demonstrations (as ``lfd fit`` does), then reproduced open loop from each
demonstration's start (:func:`lfd_ros.evaluation.rollout.reproduce`, tick
``dt = duration / (T − 1)``, at most 3 × the demonstration's duration, exactly as
:func:`~lfd_ros.evaluation.rollout.reproduction_error`), giving one *row* per
setting × demonstration:

========================== ==================================================================
column                     meaning (unit)
========================== ==================================================================
model, bag, topic          model type, the demonstration's bag and topic
demonstration              index of the demonstration (0-based)
n_weights / n_components   the swept value (1)
embedding_dimension        JT-DS: the grid's second value, coordinates the embedding keeps
                           (0: as many as the variance fraction needs) (1)
embedding_coordinates      JT-DS: the coordinates it kept (1)
init                       EM initialisation (DS models; "" for DMPs)
fit_time_s                 wall time of the fit on all demonstrations (s)
rollout_time_s             wall time of this demonstration's reproduction (s)
reached                    the model reported reaching its goal within 3 × the duration
samples                    samples of the reproduction (1)
dtw                        exact DTW distance (Euclidean local cost, sum along the
                           alignment), reproduction and demonstration each thinned to at
                           most ``dtw_samples`` samples (state units)
dtw_per_sample             ``dtw / max(n_a, n_b)``, the mean aligned distance, what
                           ``lfd fit`` reports as ``reproduction_error`` (state units)
dtw_fast                   FastDTW (Salvador & Chan 2007) of the same thinned paths,
                           radius ``fast_dtw_radius``: an upper bound of ``dtw`` (state
                           units)
velocity_rmse              DS only: RMS of ``‖f(x_t) − ẋ_t‖`` at the demonstrated positions
                           (state units/s)
edot                       DS only: the SEDS paper's e-dot of the same velocities (1)
swept_error_area           DS only: area between reproduction and demonstration (full
                           resolution, paired by index; state units²)
bic                        DS only: ``−2 log L + p ln N`` of the model's joint mixture of
                           ``[x − x*; ẋ]`` on all preprocessed samples (1)
certificate_max_eigenvalue SEDS: ``max_k λ_max(A_k + A_kᵀ)``; LPV-DS:
                           ``max_k λ_max(A_kᵀP + PA_k)`` (1/s); ``certified`` < 0
velocity_rmse (JT-DS)      held-out demonstration: RMS of ‖q̇_model(q_t; x*) − q̇_t‖ (rad/s)
target_error               JT-DS: ‖H(q_end) − x*‖ of the rollout, x* the test
                           demonstration's end point (m)
certificate_min_eigenvalue JT-DS: ``min_k λ_min(A_k)``; ``certified`` ≥ ε
converged                  the fit's optimiser converged (DS models, JT-DS)
error                      "" or why the setting (or this reproduction) failed
========================== ==================================================================

JT-DS rows are the test demonstrations of :func:`split_demonstrations` only (the fit saw
the train ones), with ``fit_time_s`` the fit on the train demonstrations.

Thinning: every ``ceil(T / most)``-th sample and the last (as ``reproduction_error`` does),
so the exact O(n m) DTW stays affordable for any rollout length. A setting whose fit raises
(too many components for the samples, out of memory, ...) gives one row per demonstration
with ``error`` set and empty metrics; the sweep goes on.

The automatic choice (``parameter = 0``, :func:`automatic_choice`) is found with the
pipeline's own fitter; for SEDS and GMR once per :data:`CRITERION` (held-out reproduction
and the BIC of the EM mixture), and the table, the plot and ``sweep.json``
(``automatic_choices``) mark both.

Settings are spread over a :class:`~concurrent.futures.ProcessPoolExecutor` (``jobs``
workers, forked on POSIX so nothing is imported again; the demonstrations are sent once per
worker), the automatic choices as tasks beside them; ``jobs = 1`` runs in this process.
Rows are sorted by setting and demonstration, so the result does not depend on ``jobs``.
"""

from __future__ import annotations

import concurrent.futures
import csv
import inspect
import json
import math
import multiprocessing
import os
import resource
import sys
import time
import warnings
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from lfd_ros import metrics
from lfd_ros.data.demonstration import DemonstrationSet
from lfd_ros.evaluation.rollout import reproduce
from lfd_ros.metrics.paths import thin
from lfd_ros.models import registry
from lfd_ros.models.base import MotionModel

FloatArray = NDArray[np.float64]

#: Default largest number of samples of each path in the exact DTW (see the thinning note).
DTW_SAMPLES = 200
#: Samples kept of each setting's reproduction of demonstration 0, for the plots.
PLOT_SAMPLES = 500
#: The hyperparameter that says how ``n_components = 0`` chooses K (SEDS, GMR): the sweep
#: finds what each of its choices picks.
CRITERION = "k_selection"


# --------------------------------------------------------------------------- what is swept

@dataclass(frozen=True)
class SweepSpec:
    """What ``lfd evaluate <model>`` sweeps.

    Attributes
    ----------
    model : str
        Registered model type.
    parameter : str
        Registry name of the swept hyperparameter.
    flag : str
        Command-line flag of its range.
    spacing : {"log", "linear"}
        ``"log"``: ``points`` log-spaced integers (de-duplicated); ``"linear"``: every
        integer of the range.
    default_range : (int, int)
        Range when the flag is not given.
    inits : tuple of str
        EM initialisations swept by default (``()``: the model has none to sweep).
    init_choices : tuple of str
        Initialisations the model accepts.
    dynamical_system : bool
        A velocity field ``ẋ = f(x)``: velocity RMSE, e-dot, swept area and BIC apply.
    grid_parameter : str
        Registry name of a second hyperparameter swept with :attr:`parameter` (every
        combination; "" = none), every integer of its range.
    grid_flag : str
        Command-line flag of its range.
    grid_default_range : (int, int)
        Its range when the flag is not given.
    grid_zero : str
        What its value 0 means, swept besides the range ("" = 0 is not swept).
    test_fraction : float
        Fraction of the demonstrations held out for scoring (:func:`split_demonstrations`;
        0: fit on all, score on all).
    task_space : bool
        The goal is a task-space point of a joint-space state (JT-DS): each rollout goes to
        its test demonstration's end point; joint-velocity RMSE and target error apply.
    fixed : tuple of (str, object)
        Hyperparameters every fit of the sweep takes (LPV-DS: ``mixture = "em"``, whose K
        is what the sweep varies; the physically-consistent GMM finds its own).
    """

    model: str
    parameter: str
    flag: str
    spacing: Literal["log", "linear"]
    default_range: tuple[int, int]
    inits: tuple[str, ...] = ()
    init_choices: tuple[str, ...] = ()
    dynamical_system: bool = False
    grid_parameter: str = ""
    grid_flag: str = ""
    grid_default_range: tuple[int, int] = (1, 1)
    grid_zero: str = ""
    test_fraction: float = 0.0
    task_space: bool = False
    fixed: tuple[tuple[str, Any], ...] = ()

    def with_fixed(self, hyperparameters: Mapping[str, Any]) -> dict[str, Any]:
        """``hyperparameters`` with :attr:`fixed` over them."""
        return {**hyperparameters, **dict(self.fixed)}

    def bounds(self, parameter: str = "") -> tuple[int, int]:
        """Smallest and largest value the registry allows for ``parameter`` (default
        :attr:`parameter`; 0 is never in a range)."""
        declared = registry.get(self.model).hyperparameter(parameter or self.parameter)
        low = 1 if declared.minimum is None else max(1, math.ceil(declared.minimum))
        high = sys.maxsize if declared.maximum is None else math.floor(declared.maximum)
        return low, high

    def automatic(self) -> str:
        """How ``parameter = 0`` chooses automatically for this model ("" = it does not)."""
        return registry.get(self.model).hyperparameter(self.parameter).automatic

    def criteria(self) -> tuple[str, ...]:
        """The model type's choices of :data:`CRITERION` (how ``parameter = 0`` chooses,
        e.g. ``("reproduction", "bic")`` for SEDS and GMR); ``()`` when it has one way."""
        for declared in registry.get(self.model).hyperparameters:
            if declared.name == CRITERION:
                return declared.choices
        return ()

    def columns(self) -> tuple[str, ...]:
        """Columns of this model's rows, in order."""
        columns = ["model", "bag", "topic", "demonstration", self.parameter]
        if self.grid_parameter:
            columns.append(self.grid_parameter)
        if self.model == "jtds":
            columns.append("embedding_coordinates")
        if self.init_choices:
            columns.append("init")
        columns += ["fit_time_s", "rollout_time_s", "reached", "samples", "dtw",
                    "dtw_per_sample", "dtw_fast"]
        if self.task_space:
            columns += ["velocity_rmse", "target_error"]
        if self.model == "jtds":
            columns += ["certificate_min_eigenvalue", "certified", "converged"]
        if self.dynamical_system:
            columns += ["velocity_rmse", "edot", "swept_error_area", "bic"]
        if self.model in ("seds", "lpvds"):
            columns += ["certificate_max_eigenvalue", "certified"]
        if self.dynamical_system:
            columns.append("converged")
        return (*columns, "error")


_INITS = ("kmeans", "dbscan")

#: The swept hyperparameter of each model type that has one.
SWEEPS: dict[str, SweepSpec] = {
    "dmp": SweepSpec("dmp", "n_weights", "--n-weights", "log", (1, 100_000)),
    "cartesian_dmp": SweepSpec("cartesian_dmp", "n_weights", "--n-weights", "log",
                               (1, 100_000)),
    "seds": SweepSpec("seds", "n_components", "--k", "linear", (1, 12), inits=_INITS,
                      init_choices=_INITS, dynamical_system=True),
    "gmr": SweepSpec("gmr", "n_components", "--k", "linear", (1, 12), inits=("kmeans",),
                     init_choices=_INITS, dynamical_system=True),
    "lpvds": SweepSpec("lpvds", "n_components", "--k", "linear", (1, 12),
                       dynamical_system=True, fixed=(("mixture", "em"),)),
    "jtds": SweepSpec("jtds", "n_components", "--k", "linear", (1, 6),
                      grid_parameter="embedding_dimension", grid_flag="--embedding-dimension",
                      grid_default_range=(1, 4), grid_zero="by the variance fraction",
                      test_fraction=0.4, task_space=True),
}


def spec(model: str) -> SweepSpec:
    """The :class:`SweepSpec` of ``model``; ValueError naming the models that have one."""
    if model not in SWEEPS:
        raise ValueError(f"model: no sweep for {model!r} (sweeps: {', '.join(SWEEPS)})")
    return SWEEPS[model]


def units(spec_: SweepSpec, state_unit: str) -> dict[str, str]:
    """Unit of every column that has one (``"1"``: dimensionless, ``""``: text/bool)."""
    table = {
        spec_.parameter: "1", "demonstration": "1", "fit_time_s": "s", "rollout_time_s": "s",
        "samples": "1", "dtw": state_unit, "dtw_per_sample": state_unit,
        "dtw_fast": state_unit, "velocity_rmse": f"{state_unit}/s", "edot": "1",
        "swept_error_area": f"{state_unit}²" if state_unit.isalpha() else f"({state_unit})²",
        "bic": "1",
        "certificate_max_eigenvalue": "1/s",
        "embedding_dimension": "1", "embedding_coordinates": "1", "target_error": "m",
        "certificate_min_eigenvalue": "rad²/(m²·s)",
    }
    return {c: table.get(c, "") for c in spec_.columns()}


def state_unit(demos: DemonstrationSet) -> str:
    """Unit of the state, from its names: ``m`` for x/y/z, ``m, 1`` for a pose (position
    and unit quaternion), ``rad`` otherwise (joint states; a prismatic joint is in m)."""
    names = set(demos.names)
    if names <= {"x", "y", "z"}:
        return "m"
    if names <= {"x", "y", "z", "qx", "qy", "qz", "qw"}:
        return "m, 1"
    return "rad"


# ------------------------------------------------------------------------ the 60/40 split

def split_demonstrations(count: int, test_fraction: float = 0.4
                         ) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Train and test demonstrations (0-based indices) of the held-out protocol.

    ``n_test = round(test_fraction × count)`` (half up, at least 1, at most count − 1),
    spread evenly over the recording order: test demonstration i (0 … n_test − 1) is
    ``floor((i + ½) · count / n_test)``; the others train. Deterministic (no seed):
    5 demonstrations give train (0, 2, 4), test (1, 3).

    >>> split_demonstrations(5)
    ((0, 2, 4), (1, 3))
    """
    if count < 2:
        raise ValueError(f"the {round(100 * (1 - test_fraction))}/"
                         f"{round(100 * test_fraction)} protocol needs at least 2 "
                         f"demonstrations (one to train, one to test), got {count}")
    n_test = min(count - 1, max(1, math.floor(test_fraction * count + 0.5)))
    test = tuple(sorted({(2 * i + 1) * count // (2 * n_test) for i in range(n_test)}))
    train = tuple(i for i in range(count) if i not in test)
    return train, test


def _subset(demos: DemonstrationSet, indices: Sequence[int]) -> DemonstrationSet:
    return DemonstrationSet([demos[i] for i in indices])


# ----------------------------------------------------------------------------- ranges

def parse_int(flag: str, text: str, *, minimum: int = 1) -> int:
    """``text`` as an integer >= ``minimum``; ValueError naming ``flag``."""
    try:
        value = int(text.strip())
    except ValueError:
        raise ValueError(f"{flag}: {text!r} is not an integer") from None
    if value < minimum:
        raise ValueError(f"{flag}: must be >= {minimum}, got {value}")
    return value


def parse_range(flag: str, text: str, bounds: tuple[int, int]) -> tuple[int, int]:
    """``LOW:HIGH`` (or one ``N``) as integers within ``bounds``; ValueError naming ``flag``
    for 0, a negative, a reversed range, a non-integer or a value beyond the bounds.

    >>> parse_range("--k", "2:5", (1, 100))
    (2, 5)
    """
    parts = text.split(":")
    if len(parts) > 2 or not all(p.strip() for p in parts):
        raise ValueError(f"{flag}: expected LOW:HIGH (integers), got {text!r}")
    values = []
    for part in parts:
        try:
            values.append(int(part.strip()))
        except ValueError:
            raise ValueError(f"{flag}: {part.strip()!r} is not an integer (expected "
                             "LOW:HIGH)") from None
    low, high = values[0], values[-1]
    if low < bounds[0] or high < bounds[0]:
        raise ValueError(f"{flag}: values must be >= {bounds[0]}, got {text!r}")
    if low > high:
        raise ValueError(f"{flag}: reversed range {text!r} (LOW must be <= HIGH)")
    if high > bounds[1]:
        raise ValueError(f"{flag}: {high} is above the largest allowed value {bounds[1]}")
    return low, high


def sweep_values(spec_: SweepSpec, low: int, high: int, points: int) -> tuple[int, ...]:
    """The swept values: log-spaced integers (``round(geomspace)``, unique, so possibly
    fewer than ``points``) or every integer of ``low:high``."""
    if spec_.spacing == "linear":
        return tuple(range(low, high + 1))
    if points < 1:
        raise ValueError(f"--points: must be >= 1, got {points}")
    if points == 1 or low == high:
        return (low,) if points == 1 else tuple(sorted({low, high}))
    grid = np.unique(np.round(np.geomspace(low, high, points)).astype(np.int64))
    return tuple(int(v) for v in grid)


@dataclass(frozen=True)
class Setting:
    """One point of a sweep: the swept value, the initialisation ("" = none) and the
    value of the second swept hyperparameter of a grid (None = no grid)."""

    value: int
    init: str = ""
    grid: int | None = None

    def label(self, parameter: str, grid_parameter: str = "") -> str:
        """E.g. ``n_components=3 init=kmeans`` or ``n_components=3 embedding_dimension=2``."""
        grid = f" {grid_parameter}={self.grid}" if self.grid is not None else ""
        return f"{parameter}={self.value}{grid}" + (f" init={self.init}" if self.init else "")


def settings(values: Sequence[int], inits: Sequence[str] = (),
             grid: Sequence[int] = ()) -> tuple[Setting, ...]:
    """Every value for every initialisation (initialisation-major), or for every value of
    the grid's second hyperparameter (grid-major)."""
    if grid:
        return tuple(Setting(int(v), "", int(g)) for g in grid for v in values)
    if not inits:
        return tuple(Setting(int(v)) for v in values)
    return tuple(Setting(int(v), init) for init in inits for v in values)


# ------------------------------------------------------------------------------ the work

@dataclass(frozen=True)
class SweepConfig:
    """A sweep: model, the fixed hyperparameters, the settings and the scoring.

    ``hyperparameters`` are registry names (the swept one is overridden per setting);
    ``random_state`` seeds the models that take one; ``dtw_samples`` is the thinning of the
    exact DTW; ``fast_dtw_radius`` the FastDTW radius; ``automatic``: also find what the
    automatic choice (``parameter = 0``) picks.
    """

    model: str
    settings: tuple[Setting, ...]
    hyperparameters: Mapping[str, Any] = field(default_factory=dict)
    random_state: int | None = 0
    dtw_samples: int = DTW_SAMPLES
    fast_dtw_radius: int = 1
    automatic: bool = True


@dataclass
class SettingResult:
    """Rows of one setting (one per demonstration) and its reproduction of demonstration 0
    (thinned to :data:`PLOT_SAMPLES`, None when it failed)."""

    index: int
    setting: Setting
    rows: list[dict[str, Any]]
    path: FloatArray | None = None


def fit_setting(
    model: str,
    hyperparameters: Mapping[str, Any],
    setting: Setting,
    demos: DemonstrationSet,
    random_state: int | None,
) -> tuple[MotionModel, dict[str, Any]]:
    """Fit ``model`` at ``setting`` on all ``demos`` as the pipeline's fitter does
    (``Class(**hyperparameters).fit(demos)``, with the EM ``init`` set when given).

    Returns the model and its details: ``converged`` and, for SEDS, the certificate."""
    spec_ = spec(model)
    model_type = registry.get(model)
    swept = {spec_.parameter: setting.value}
    if setting.grid is not None:
        swept[spec_.grid_parameter] = setting.grid
    resolved = model_type.resolve({**spec_.with_fixed(hyperparameters), **swept})
    fitted = model_type.new_model(resolved, random_state)
    if setting.init:
        fitted.init = setting.init  # type: ignore[attr-defined]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the row says what went wrong; no log spam
        fitted.fit(demos)  # type: ignore[attr-defined]
    details: dict[str, Any] = {}
    converged = getattr(fitted, "converged_", None)
    if converged is not None:
        details["converged"] = bool(converged)
    certificate = getattr(fitted, "certificate_", None)
    if certificate is not None:
        details["certificate_max_eigenvalue"] = float(np.max(certificate))
        details["certified"] = bool(np.max(certificate) < 0)
    min_eigenvalue = getattr(fitted, "min_eigenvalue_", None)  # JT-DS: A_k ⪰ εI
    if min_eigenvalue is not None:
        details["certificate_min_eigenvalue"] = float(min_eigenvalue)
        details["certified"] = bool(min_eigenvalue >= fitted.epsilon * (1 - 1e-9))  # type: ignore[attr-defined]
        details["converged"] = bool(getattr(fitted, "solver_converged_", True))
    embedding = getattr(fitted, "embedding_", None)
    if embedding is not None:
        details["embedding_coordinates"] = int(embedding.n_components_)
    return fitted, details


def _error_text(err: BaseException) -> str:
    text = str(err).splitlines()[0] if str(err) else ""
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


def _bic(model: MotionModel, demos: DemonstrationSet) -> float:
    """BIC of a DS model's joint mixture of ``[x − x*; ẋ]`` over all preprocessed samples:
    SEDS's own :meth:`~lfd_ros.models.seds.SEDS.bic`, the EM mixture's for GMR."""
    bic = getattr(model, "bic", None)
    if callable(bic):
        return float(bic(demos))
    gmm = getattr(model, "gmm_", None)
    if gmm is None:
        return math.nan
    from lfd_ros.models.dynamical_system import demo_velocities

    target = model.goal
    joint = np.vstack([np.hstack([d.positions - target, demo_velocities(d, i)])
                       for i, d in enumerate(demos)])
    return float(gmm.bic(joint))


def score_demonstration(
    model: MotionModel, demos: DemonstrationSet, index: int, config: SweepConfig,
    dynamical_system: bool,
) -> tuple[dict[str, Any], FloatArray]:
    """Reproduce demonstration ``index`` from its start and score it (the metric columns
    of the module docstring); returns them and the reproduction, shape (T_r, D)."""
    demo = demos[index]
    if spec(config.model).task_space:
        return score_task_space(model, demo, index, config)
    started = time.perf_counter()
    _, path, done = reproduce(model, demo.start, demo.duration / (demo.n_samples - 1),
                              max_duration=3.0 * demo.duration)
    values: dict[str, Any] = {"rollout_time_s": time.perf_counter() - started,
                              "reached": bool(done), "samples": len(path)}
    values.update(_path_scores(path, demo.positions, config))
    if dynamical_system:
        from lfd_ros.models.dynamical_system import DynamicalSystemModel, demo_velocities

        assert isinstance(model, DynamicalSystemModel)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            velocities = demo_velocities(demo, index)
        predicted = model.velocity_field(demo.positions)
        values["velocity_rmse"] = metrics.rmse(predicted, velocities)
        values["edot"] = metrics.edot(velocities, predicted)
        # the swept area needs a plane: none for one-dimensional states
        values["swept_error_area"] = (metrics.swept_error_area(path, demo.positions)
                                      if demo.n_dims >= 2 else None)
    return values, path


def _path_scores(path: FloatArray, demonstrated: FloatArray, config: SweepConfig
                 ) -> dict[str, float]:
    """``dtw``, ``dtw_per_sample`` and ``dtw_fast`` of a reproduction, both thinned."""
    a, b = thin(path, config.dtw_samples), thin(demonstrated, config.dtw_samples)
    dtw = metrics.dtw_distance(a, b)
    return {"dtw": dtw, "dtw_per_sample": dtw / max(len(a), len(b)),
            "dtw_fast": metrics.fastdtw_distance(a, b, radius=config.fast_dtw_radius)}


def score_task_space(model: MotionModel, demo: Any, index: int, config: SweepConfig
                     ) -> tuple[dict[str, Any], FloatArray]:
    """Score a model whose goal is a task-space point (JT-DS) on a held-out
    demonstration, in the model's joints: its target x* is the tool point at the
    demonstration's last sample; the rollout from its start goes to x* (tick and length as
    :func:`score_demonstration`) and is scored by DTW and by ``target_error``
    ‖H(q_end) − x*‖ (m); ``velocity_rmse`` is the RMS of ‖q̇_model(q_t; x*) − q̇_t‖ over
    its preprocessed samples, velocities by the package's velocity policy (rad/s)."""
    from lfd_ros.data.model_inputs import model_inputs

    task = model.task_space
    assert task is not None
    demo = demo.select(model.names_)
    target = np.asarray(task.position(demo.positions[-1]), dtype=float)
    started = time.perf_counter()
    _, path, done = reproduce(model, demo.start, demo.duration / (demo.n_samples - 1),
                              max_duration=3.0 * demo.duration, goal=target)
    values: dict[str, Any] = {"rollout_time_s": time.perf_counter() - started,
                              "reached": bool(done), "samples": len(path)}
    values.update(_path_scores(path, demo.positions, config))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        inputs = model_inputs(demo, index=index, accelerations=False)
    predicted = model.velocity(inputs.positions, target)  # type: ignore[attr-defined]
    values["velocity_rmse"] = metrics.rmse(predicted, inputs.velocities)
    values["target_error"] = float(np.linalg.norm(task.position(path[-1]) - target))
    return values, path


def _rows(config: SweepConfig, setting: Setting, demos: DemonstrationSet,
          error: str = "") -> list[dict[str, Any]]:
    """The empty rows of ``setting``: one per scored demonstration (all, or the test
    ones of the held-out protocol), ``error`` set."""
    spec_ = spec(config.model)
    base: dict[str, Any] = dict.fromkeys(spec_.columns())
    base.update(model=config.model, error=error)
    base[spec_.parameter] = setting.value
    if spec_.grid_parameter:
        base[spec_.grid_parameter] = setting.grid
    if "init" in base:
        base["init"] = setting.init
    scored = (split_demonstrations(len(demos), spec_.test_fraction)[1]
              if spec_.test_fraction else range(len(demos)))
    rows = []
    for number in scored:
        demo = demos[number]
        row = dict(base)
        row.update(bag=demo.source.path, topic=demo.source.topic, demonstration=number)
        rows.append(row)
    return rows


def run_setting(index: int, config: SweepConfig, demos: DemonstrationSet) -> SettingResult:
    """Fit one setting and score every demonstration; never raises for a failing fit or
    reproduction (its rows carry the error)."""
    spec_ = spec(config.model)
    setting = config.settings[index]
    rows = _rows(config, setting, demos)
    fitted_on = demos
    if spec_.test_fraction:  # the held-out protocol: fit on the train demonstrations
        fitted_on = _subset(demos, split_demonstrations(len(demos), spec_.test_fraction)[0])
    started = time.perf_counter()
    try:
        model, details = fit_setting(config.model, config.hyperparameters, setting,
                                     fitted_on, config.random_state)
        fit_time = time.perf_counter() - started
        bic = _bic(model, demos) if spec_.dynamical_system else None
    except Exception as err:
        for row in rows:
            row["error"] = f"fit failed: {_error_text(err)}"
        return SettingResult(index, setting, rows)
    path0 = None
    for position, row in enumerate(rows):
        number = row["demonstration"]
        row.update(fit_time_s=fit_time, **{k: v for k, v in details.items() if k in row})
        if "bic" in row:
            row["bic"] = bic
        try:
            values, path = score_demonstration(model, demos, number, config,
                                               spec_.dynamical_system)
        except Exception as err:
            row["error"] = f"reproduction failed: {_error_text(err)}"
            continue
        row.update(values)
        if position == 0:
            path0 = thin(path, PLOT_SAMPLES)
    return SettingResult(index, setting, rows, path0)


def automatic_choice(config: SweepConfig, demos: DemonstrationSet, criterion: str = ""
                     ) -> dict[str, Any]:
    """What ``parameter = 0`` picks with the pipeline's own fitter (``n_weights = 0``:
    :func:`~lfd_ros.models.selection.select_n_weights`, the DTW elbow; ``n_components = 0``
    of SEDS and GMR: by :data:`CRITERION` = ``criterion`` — held-out reproduction or the
    BIC of the EM mixture —, ``rule`` then the fitter's own description); ``value`` None
    when the model has no automatic choice or it failed (``error`` says why)."""
    spec_ = spec(config.model)
    how = spec_.automatic()
    choice: dict[str, Any] = {"parameter": spec_.parameter, "value": None, "rule": how,
                              "error": ""}
    if criterion:
        choice["criterion"] = criterion
    if not how:
        choice["error"] = f"{config.model} has no automatic {spec_.parameter}"
        return choice
    if not config.automatic:
        choice["error"] = "not computed (--no-automatic)"
        return choice
    model_type = registry.get(config.model)
    try:
        given = {**spec_.with_fixed(config.hyperparameters), spec_.parameter: registry.AUTO}
        if criterion:
            given[CRITERION] = criterion
        hyperparameters = model_type.resolve(given)
        if spec_.test_fraction:  # chosen from the train demonstrations only
            demos = _subset(demos, split_demonstrations(len(demos), spec_.test_fraction)[0])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model, details = model_type.fitter(model_type, hyperparameters, demos,
                                               config.random_state)
        choice["value"] = int(details[f"{spec_.parameter}_selected"])
        choice["rule"] = details.get(f"{spec_.parameter}_selected_by", how)
        if spec_.grid_parameter:  # the grid's other hyperparameter stays at its default
            choice[spec_.grid_parameter] = hyperparameters[spec_.grid_parameter]
            embedding = getattr(model, "embedding_", None)
            if embedding is not None:
                choice["embedding_coordinates"] = int(embedding.n_components_)
    except Exception as err:
        choice["error"] = _error_text(err)
    return choice


# ------------------------------------------------------------------------ process pool

_WORKER_DEMOS: DemonstrationSet | None = None
_AUTO = -1  # task index of the automatic choice; of criterion i: _AUTO − i


def _init_worker(demos: DemonstrationSet) -> None:
    global _WORKER_DEMOS
    _WORKER_DEMOS = demos


def _criterion(index: int, config: SweepConfig) -> str:
    """The criterion of automatic task ``index`` (<= :data:`_AUTO`; "" when the model has
    one way to choose)."""
    criteria = spec(config.model).criteria()
    return criteria[_AUTO - index] if criteria else ""


def _automatic_tasks(config: SweepConfig) -> list[int]:
    """Task indices of the automatic choices: one per criterion (one when there is none)."""
    return [_AUTO - i for i in range(max(1, len(spec(config.model).criteria())))]


def _task(index: int, config: SweepConfig) -> SettingResult | dict[str, Any]:
    assert _WORKER_DEMOS is not None
    if index <= _AUTO:
        return automatic_choice(config, _WORKER_DEMOS, _criterion(index, config))
    return run_setting(index, config, _WORKER_DEMOS)


class _Progress:
    """A one-line progress bar on stderr (settings done, percent, elapsed time and an
    estimate of the time left), redrawn in place; silent unless stderr is a terminal.
    (tqdm's equivalent without the dependency.)"""

    def __init__(self, total: int, description: str, enabled: bool) -> None:
        self.total, self.done, self.description = total, 0, description
        self.enabled = enabled and sys.stderr.isatty()
        self.started = time.perf_counter()
        if self.enabled:
            self._draw()

    def _draw(self) -> None:
        elapsed = time.perf_counter() - self.started
        fraction = self.done / self.total if self.total else 1.0
        width = 24
        bar = "#" * round(width * fraction) + "." * (width - round(width * fraction))
        left = f", ~{elapsed / fraction - elapsed:.0f} s left" if 0 < fraction < 1 else ""
        sys.stderr.write(f"\r{self.description} [{bar}] {self.done}/{self.total} fits "
                         f"({100 * fraction:.0f} %, {elapsed:.0f} s{left})   ")
        sys.stderr.flush()

    def update(self) -> None:
        self.done += 1
        if self.enabled:
            self._draw()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()


@contextmanager
def _progress(total: int, description: str, enabled: bool) -> Iterator[_Progress]:
    bar = _Progress(total, description, enabled)
    try:
        yield bar
    finally:
        bar.close()


def _pool_context() -> Any:
    """Fork where available: workers inherit the imported modules and the data."""
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else None)


@dataclass
class SweepResult:
    """Everything a sweep produced (see :meth:`write` for the files).

    ``automatic`` is what ``parameter = 0`` picks as configured (for SEDS and GMR: with
    the given or default :data:`CRITERION`); ``automatic_choices`` what it picks by each
    criterion (SEDS, GMR: ``reproduction`` and ``bic``; empty for the other models).
    """

    spec: SweepSpec
    config: SweepConfig
    demos: DemonstrationSet
    results: list[SettingResult]
    automatic: dict[str, Any]
    state_unit: str
    wall_time_s: float
    max_rss_mb: dict[str, float]
    jobs: int
    automatic_choices: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def rows(self) -> list[dict[str, Any]]:
        """One row per setting × demonstration, by setting then demonstration."""
        return [row for result in self.results for row in result.rows]

    @property
    def units(self) -> dict[str, str]:
        return units(self.spec, self.state_unit)

    def succeeded(self) -> list[SettingResult]:
        """Settings whose fit and at least one reproduction worked."""
        return [r for r in self.results if any(not row["error"] for row in r.rows)]

    def mean(self, result: SettingResult, column: str) -> float:
        """Mean of ``column`` over the rows of ``result`` without error (NaN if none)."""
        values = [row[column] for row in result.rows
                  if not row["error"] and row.get(column) is not None]
        return float(np.mean(values)) if values else math.nan

    def best(self) -> dict[str, Any] | None:
        """The setting of the lowest mean test joint-velocity RMSE (a held-out sweep's
        choice; ties: the first), with its means; None for other sweeps or when none
        succeeded."""
        if not self.spec.test_fraction:
            return None
        scored = [(self.mean(r, "velocity_rmse"), r.index, r) for r in self.succeeded()]
        scored = [s for s in scored if math.isfinite(s[0])]
        if not scored:
            return None
        result = min(scored, key=lambda s: (s[0], s[1]))[2]
        best: dict[str, Any] = {"criterion": "lowest mean velocity_rmse on the test "
                                "demonstrations", self.spec.parameter: result.setting.value}
        if self.spec.grid_parameter:
            best[self.spec.grid_parameter] = result.setting.grid
        for column in ("embedding_coordinates", "velocity_rmse", "dtw", "target_error"):
            if column in self.spec.columns():
                best[column] = self.mean(result, column)
        return best

    def header(self) -> list[str]:
        """CSV header: column names with their unit in brackets, e.g. ``dtw [m]``."""
        unit_of = self.units
        return [f"{c} [{unit_of[c]}]" if unit_of[c] else c for c in self.spec.columns()]

    def metadata(self) -> dict[str, Any]:
        """The JSON document without the rows."""
        return {
            "model": self.spec.model,
            "parameter": self.spec.parameter,
            "values": sorted({s.value for s in self.config.settings}),
            "inits": sorted({s.init for s in self.config.settings if s.init}),
            "hyperparameters": dict(self.config.hyperparameters),
            "random_state": self.config.random_state,
            "dtw_samples": self.config.dtw_samples,
            "fast_dtw_radius": self.config.fast_dtw_radius,
            "demonstrations": len(self.demos),
            "names": list(self.demos.names),
            "state_unit": self.state_unit,
            "automatic": self.automatic,
            **({"automatic_choices": self.automatic_choices} if self.automatic_choices
               else {}),
            "jobs": self.jobs,
            "wall_time_s": round(self.wall_time_s, 3),
            "max_rss_mb": self.max_rss_mb,
            "columns": list(self.spec.columns()),
            "units": self.units,
            **self._held_out_metadata(),
        }

    def _held_out_metadata(self) -> dict[str, Any]:
        """``grid`` (the values of the grid's second hyperparameter), ``split`` and
        ``best`` of a grid or held-out sweep; nothing for the others."""
        out: dict[str, Any] = {}
        if self.spec.grid_parameter:
            out["grid"] = {
                self.spec.parameter: sorted({s.value for s in self.config.settings}),
                self.spec.grid_parameter: list(dict.fromkeys(
                    s.grid for s in self.config.settings)),
                "zero": self.spec.grid_zero}
        if self.spec.test_fraction:
            train, test = split_demonstrations(len(self.demos), self.spec.test_fraction)
            out["split"] = {
                "rule": f"n_test = round({self.spec.test_fraction:g} × N), test i = "
                        "floor((i + 1/2) N / n_test); the others train",
                "train": list(train), "test": list(test)}
            best = self.best()
            out["best"] = None if best is None else {k: _json_value(v)
                                                     for k, v in best.items()}
        return out

    def write(self, output: Path) -> tuple[Path, Path]:
        """Write ``sweep.csv`` (a header with units, empty cells for missing values) and
        ``sweep.json`` (:meth:`metadata` and ``rows``, null for missing values)."""
        output.mkdir(parents=True, exist_ok=True)
        csv_path, json_path = output / "sweep.csv", output / "sweep.json"
        columns = self.spec.columns()
        with csv_path.open("w", newline="") as stream:
            writer = csv.writer(stream)
            writer.writerow(self.header())
            for row in self.rows:
                writer.writerow([_csv_cell(row[c]) for c in columns])
        document = {**self.metadata(), "rows": [
            {c: _json_value(row[c]) for c in columns} for row in self.rows]}
        json_path.write_text(json.dumps(document, indent=1) + "\n")
        return csv_path, json_path

    def automatic_init(self) -> str:
        """The EM initialisation the automatic choice fits with (the model class's default
        ``init``; "" for models without one)."""
        if not self.spec.init_choices:
            return ""
        init = inspect.signature(registry.get(self.spec.model).model_class()).parameters.get(
            "init")
        return str(init.default) if init is not None else ""

    def chosen_by(self, result: SettingResult) -> tuple[str, ...]:
        """The criteria of :attr:`automatic_choices` whose K is this setting's value (for
        the initialisation the automatic choice fits with)."""
        if result.setting.init not in ("", self.automatic_init()):
            return ()
        return tuple(criterion for criterion, choice in self.automatic_choices.items()
                     if choice.get("value") == result.setting.value)

    def choice_dtw(self, value: int) -> float:
        """Mean DTW of the swept setting at ``value`` with the automatic choice's
        initialisation (NaN when it was not swept or failed)."""
        for result in self.results:
            if result.setting.value == value and result.setting.init in (
                    "", self.automatic_init()):
                return self.mean(result, "dtw")
        return math.nan

    def summary_text(self) -> str:
        """One line per setting: mean DTW, mean per-sample DTW, fit and rollout time,
        reproductions that reached the goal, (SEDS, GMR) the criteria whose automatic K it
        is, failures; then the automatic choice, by each criterion."""
        if self.spec.task_space:
            return self._task_space_summary()
        unit = self.state_unit
        marks = bool(self.automatic_choices)
        chosen = f"{'K chosen by':<18}" if marks else ""
        lines = [f"{'setting':<28} {'DTW [' + unit + ']':>12} {'DTW/sample':>11} "
                 f"{'fit [s]':>9} {'rollout [s]':>11} {'reached':>7}  {chosen}error"]
        for result in self.results:
            errors = [row["error"] for row in result.rows if row["error"]]
            ok = [row for row in result.rows if not row["error"]]
            reached = f"{sum(bool(r['reached']) for r in ok)}/{len(result.rows)}"
            mark = f"{', '.join(self.chosen_by(result)):<18}" if marks else ""
            lines.append(
                f"{result.setting.label(self.spec.parameter):<28} "
                f"{self.mean(result, 'dtw'):>12.4g} {self.mean(result, 'dtw_per_sample'):>11.4g} "
                f"{self.mean(result, 'fit_time_s'):>9.3g} "
                f"{self.mean(result, 'rollout_time_s'):>11.3g} {reached:>7}  {mark}"
                f"{errors[0] if errors else ''}")
        if not marks:
            auto = self.automatic
            if auto["value"] is not None:
                lines.append(f"automatic choice ({self.spec.parameter} = 0, {auto['rule']}): "
                             f"{auto['value']}")
            else:
                lines.append(f"automatic choice: none ({auto['error']})")
            return "\n".join(lines)
        for criterion, auto in self.automatic_choices.items():
            if auto["value"] is None:
                lines.append(f"automatic choice: none ({CRITERION}={criterion}: "
                             f"{auto['error']})")
                continue
            dtw = self.choice_dtw(auto["value"])
            swept = (f"; its mean DTW here {dtw:.4g} {unit}" if math.isfinite(dtw) else
                     "; not swept here")
            lines.append(f"automatic choice ({self.spec.parameter} = 0, {CRITERION}="
                         f"{criterion}: {auto['rule']}): {auto['value']}{swept}")
        return "\n".join(lines)


    def _task_space_summary(self) -> str:
        """:meth:`summary_text` of a held-out JT-DS sweep: the means over the test
        demonstrations, the best setting and the automatic choice."""
        spec_, unit = self.spec, self.state_unit
        train, test = split_demonstrations(len(self.demos), spec_.test_fraction)
        width = max(len(r.setting.label(spec_.parameter, spec_.grid_parameter))
                    for r in self.results) + 2
        lines = [f"train demonstrations {list(train)}, test {list(test)} (scores: means over "
                 "the test demonstrations)",
                 f"{'setting':<{width}} {'coords':>6} {'vel RMSE [' + unit + '/s]':>16} "
                 f"{'DTW [' + unit + ']':>10} {'target [m]':>10} {'fit [s]':>8} "
                 f"{'reached':>7}  error"]
        for result in self.results:
            errors = [row["error"] for row in result.rows if row["error"]]
            ok = [row for row in result.rows if not row["error"]]
            reached = f"{sum(bool(r['reached']) for r in ok)}/{len(result.rows)}"
            label = result.setting.label(spec_.parameter, spec_.grid_parameter)
            if result.setting.grid == 0:
                label += "*"
            lines.append(
                f"{label:<{width}} {self.mean(result, 'embedding_coordinates'):>6.3g} "
                f"{self.mean(result, 'velocity_rmse'):>16.4g} "
                f"{self.mean(result, 'dtw'):>10.4g} {self.mean(result, 'target_error'):>10.3g} "
                f"{self.mean(result, 'fit_time_s'):>8.3g} {reached:>7}  "
                f"{errors[0] if errors else ''}")
        if any(r.setting.grid == 0 for r in self.results):
            lines.append(f"* {spec_.grid_parameter}=0: {spec_.grid_zero}")
        best = self.best()
        if best is not None:
            lines.append(
                f"best on the test demonstrations (lowest velocity RMSE): "
                f"{spec_.parameter}={best[spec_.parameter]} {spec_.grid_parameter}="
                f"{best[spec_.grid_parameter]} ({_coordinates(best['embedding_coordinates'])}"
                f"): {best['velocity_rmse']:.4g} {unit}/s, DTW "
                f"{best['dtw']:.4g} {unit}, target error {best['target_error']:.3g} m")
        auto = self.automatic
        if auto["value"] is not None:
            coordinates = auto.get("embedding_coordinates")
            grid = (f", {spec_.grid_parameter}={auto[spec_.grid_parameter]}"
                    f"{f' ({_coordinates(coordinates)})' if coordinates else ''}"
                    if spec_.grid_parameter in auto else "")
            lines.append(f"automatic choice ({spec_.parameter} = 0, {auto['rule']}, on the "
                         f"train demonstrations): {auto['value']}{grid}")
        else:
            lines.append(f"automatic choice: none ({auto['error']})")
        return "\n".join(lines)


def _coordinates(count: float) -> str:
    return f"{count:.3g} coordinate" + ("" if count == 1 else "s")


def _csv_cell(value: Any) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, float):
        return f"{value:.9g}"
    return str(value)


def _json_value(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, np.generic):
        return value.item()
    return value


def _max_rss_mb() -> dict[str, float]:
    """Peak resident memory of this process and of its largest finished worker, MB
    (``getrusage`` reports KiB on Linux)."""
    scale = 1 / 1024 if sys.platform != "darwin" else 1 / 2**20
    return {
        "main": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * scale, 1),
        "workers": round(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * scale, 1),
    }


def run_sweep(
    config: SweepConfig,
    demos: DemonstrationSet,
    *,
    jobs: int | None = None,
    progress: bool = True,
) -> SweepResult:
    """Run every setting of ``config`` (and the automatic choice) on ``demos``.

    Parameters
    ----------
    config : SweepConfig
    demos : DemonstrationSet
        Preprocessed demonstrations (:func:`lfd_ros.pipeline.read`).
    jobs : int, optional
        Worker processes (default ``os.cpu_count()``); 1 runs in this process.
    progress : bool
        Show a progress bar (only when stderr is a terminal).
    """
    spec_ = spec(config.model)
    if not config.settings:
        raise ValueError("settings: nothing to sweep")
    tasks = [*_automatic_tasks(config), *range(len(config.settings))]
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(tasks)))
    started = time.perf_counter()
    results: list[SettingResult] = []
    choices: dict[str, dict[str, Any]] = {}
    description = f"lfd evaluate {config.model}"

    def collect(index: int, outcome: SettingResult | dict[str, Any]) -> None:
        if isinstance(outcome, SettingResult):
            results.append(outcome)
        else:
            choices[_criterion(index, config)] = outcome

    with _progress(len(tasks), description, progress) as bar:
        if jobs == 1:
            _init_worker(demos)
            try:
                for index in tasks:
                    collect(index, _task(index, config))
                    bar.update()
            finally:
                _init_worker(None)  # type: ignore[arg-type]
        else:
            with concurrent.futures.ProcessPoolExecutor(
                    jobs, mp_context=_pool_context(), initializer=_init_worker,
                    initargs=(demos,)) as pool:
                futures = {pool.submit(_task, index, config): index for index in tasks}
                for future in concurrent.futures.as_completed(futures):
                    index = futures[future]
                    try:
                        collect(index, future.result())
                    except Exception as err:
                        collect(index, _lost(index, config, demos, err))
                    bar.update()
    results.sort(key=lambda r: r.index)
    criteria = spec_.criteria()
    primary = ""
    if criteria:  # the choice of the given (or default) criterion is "the" automatic one
        primary = config.hyperparameters.get(
            CRITERION, registry.get(config.model).defaults()[CRITERION])
    by_criterion = {c: choices[c] for c in criteria if c in choices}
    return SweepResult(spec_, config, demos, results, choices.get(primary, {}),
                       state_unit(demos), time.perf_counter() - started, _max_rss_mb(), jobs,
                       by_criterion)


def _lost(index: int, config: SweepConfig, demos: DemonstrationSet, err: BaseException
          ) -> SettingResult | dict[str, Any]:
    """The outcome of a task whose worker died: rows (or the choice) with the error."""
    reason = f"worker failed: {_error_text(err)} (out of memory?)"
    if index <= _AUTO:
        choice = {"parameter": spec(config.model).parameter, "value": None,
                  "rule": spec(config.model).automatic(), "error": reason}
        criterion = _criterion(index, config)
        return {**choice, "criterion": criterion} if criterion else choice
    setting = config.settings[index]
    return SettingResult(index, setting, _rows(config, setting, demos, reason))
