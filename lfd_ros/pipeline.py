"""The one fitting pipeline shared by ``lfd fit`` and the learner node:
bags → demonstrations → preprocessing → model → JSON model file.

>>> config = FitConfig(bags=("bags/planar_c_shape",), topic="/stylus/point",
...                    dims=("x", "y"), model="seds")                   # doctest: +SKIP
>>> result = fit(config)                                                 # doctest: +SKIP
>>> print(result.summary_text())                                         # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from lfd_ros.data.bags import DEFAULT_MAX_GAP, read_demonstrations
from lfd_ros.data.demonstration import DemonstrationSet
from lfd_ros.data.preprocessing import Preprocessing, preprocess
from lfd_ros.evaluation.rollout import reproduction_error
from lfd_ros.models.base import MotionModel
from lfd_ros.models.serialization import save_model

ModelName = Literal["dmp", "cartesian_dmp", "seds", "gmr"]
MODEL_NAMES: tuple[str, ...] = ("dmp", "cartesian_dmp", "seds", "gmr")
OBJECTIVES: tuple[str, ...] = ("mse", "likelihood")
#: ``n_weights`` / ``n_components`` value meaning "choose automatically".
AUTO = 0


@dataclass(frozen=True)
class FitConfig:
    """Everything one fit needs; :meth:`validate` names the first bad field.

    Attributes
    ----------
    bags : tuple of str
        Bag paths (rosbag2 folders, .mcap, .db3, .bag) or folders of bags.
    topic, joints, dims, parent_frame, child_frame, split, max_gap, marker_topic
        How demonstrations are read (:func:`lfd_ros.data.bags.read_demonstrations`).
    model : {"dmp", "cartesian_dmp", "seds", "gmr"}
        Model type.
    n_weights : int
        DMP basis functions per dimension; 0 = automatic (DTW elbow).
    n_components : int
        SEDS / GMR Gaussians K; 0 = automatic (BIC).
    objective : {"mse", "likelihood"}
        SEDS objective.
    phase_stop_gain : float
        DMP phase stopping α_e ≥ 0 (1/unit²): ``τ ẋ = −α_x x / (1 + α_e ‖ỹ − y‖²)`` slows the
        phase while the robot lags (0 disables it).
    preprocessing : Preprocessing
        Cleaning applied before fitting (SEDS and GMR also shift to a common target).
    output : str
        Model JSON path ("" = do not write).
    """

    bags: tuple[str, ...] = ()
    topic: str | None = None
    joints: tuple[str, ...] | None = None
    dims: tuple[str, ...] | None = None
    parent_frame: str | None = None
    child_frame: str | None = None
    split: str = "gap"
    max_gap: float = DEFAULT_MAX_GAP
    marker_topic: str | None = None
    model: str = "dmp"
    n_weights: int = 50
    n_components: int = 5
    objective: str = "mse"
    phase_stop_gain: float = 100.0
    preprocessing: Preprocessing = field(default_factory=Preprocessing)
    output: str = ""
    random_state: int = 0

    def validate(self, *, require_bags: bool = True) -> FitConfig:
        """Raise ValueError naming the first invalid field; return self."""
        if require_bags and not self.bags:
            raise ValueError("bags: at least one bag path is needed")
        if self.model not in MODEL_NAMES:
            raise ValueError(f"model must be one of {', '.join(MODEL_NAMES)}, got {self.model!r}")
        if self.split not in ("gap", "marker", "none"):
            raise ValueError(f"split must be gap, marker or none, got {self.split!r}")
        if self.split == "marker" and not self.marker_topic:
            raise ValueError("marker_topic: split 'marker' needs a std_msgs/Bool topic")
        if not self.max_gap > 0:
            raise ValueError(f"max_gap must be > 0 s, got {self.max_gap}")
        for name in ("n_weights", "n_components"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"{name} must be an integer >= 1, or 0 for auto, got {value!r}")
        if self.model == "cartesian_dmp" and self.n_weights == AUTO:
            raise ValueError(
                "n_weights: automatic (0) is for model dmp; give cartesian_dmp a number"
            )
        if self.model == "gmr" and self.n_components == AUTO:
            raise ValueError("n_components: automatic (0) is for model seds; give gmr a number")
        if not self.phase_stop_gain >= 0:
            raise ValueError(f"phase_stop_gain must be >= 0, got {self.phase_stop_gain}")
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be mse or likelihood, got {self.objective!r}")
        return self

    def replace(self, **changes: Any) -> FitConfig:
        """A copy with fields changed."""
        return dataclasses.replace(self, **changes)


@dataclass
class FitResult:
    """A fitted model and what the fit did.

    ``reproduction_error`` is :func:`lfd_ros.evaluation.rollout.reproduction_error`: the mean
    DTW-aligned distance between reproductions and demonstrations, units of the state.
    """

    model: MotionModel
    demonstrations: DemonstrationSet
    fit_time_s: float
    reproduction_error: float
    details: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """JSON-safe summary (what ``lfd fit`` prints and ``~/fit`` answers)."""
        return {
            "model": self.model.to_dict()["type"],
            "names": list(self.model.names_),
            "demonstrations": len(self.demonstrations),
            "samples": int(sum(d.n_samples for d in self.demonstrations)),
            "fit_time_s": round(self.fit_time_s, 4),
            "reproduction_error": self.reproduction_error,
            **self.details,
        }

    def summary_text(self) -> str:
        """One line per item of :meth:`summary`."""
        return "\n".join(f"{key}: {value}" for key, value in self.summary().items())


def read(config: FitConfig) -> DemonstrationSet:
    """Read and preprocess the demonstrations of ``config``."""
    demos = read_demonstrations(
        list(config.bags),
        config.topic,
        joints=config.joints,
        dims=config.dims,
        parent_frame=config.parent_frame,
        child_frame=config.child_frame,
        split=config.split,  # type: ignore[arg-type]
        max_gap=config.max_gap,
        marker_topic=config.marker_topic,
    )
    preprocessing = config.preprocessing
    if config.model in ("seds", "gmr") and preprocessing.shift_to == "none":
        preprocessing = dataclasses.replace(preprocessing, shift_to="mean")
    return preprocess(demos, preprocessing)


def _fit_dmp(config: FitConfig, demos: DemonstrationSet) -> tuple[MotionModel, dict[str, Any]]:
    from lfd_ros.models.dmp import DMP

    details: dict[str, Any] = {}
    n_weights = config.n_weights
    if n_weights == AUTO:
        from lfd_ros.models.selection import select_n_weights

        selection = select_n_weights(demos)
        n_weights = selection.n_weights
        details["n_weights_selected"] = n_weights
    model = DMP(n_weights=n_weights, alpha_phase_stop=config.phase_stop_gain)
    return model.fit(demos), details


def _fit_cartesian_dmp(
    config: FitConfig, demos: DemonstrationSet
) -> tuple[MotionModel, dict[str, Any]]:
    from lfd_ros.models.cartesian_dmp import CartesianDMP

    model = CartesianDMP(n_weights=config.n_weights, alpha_phase_stop=config.phase_stop_gain)
    return model.fit(demos), {}


def _fit_seds(config: FitConfig, demos: DemonstrationSet) -> tuple[MotionModel, dict[str, Any]]:
    from lfd_ros.models.seds import AUTO_CANDIDATES, SEDS, select_n_components

    details: dict[str, Any] = {}
    if config.n_components == AUTO:  # K by the BIC of the EM mixture of [x; ẋ]
        model, _ = select_n_components(demos, candidates=AUTO_CANDIDATES, criterion="gmm_bic",
                                       objective=config.objective,
                                       random_state=config.random_state)
        details["n_components_selected"] = model.n_components_
    else:
        model = SEDS(n_components=config.n_components, objective=config.objective,
                     random_state=config.random_state)
        model.fit(demos)
    certificate = getattr(model, "certificate_", None)
    if certificate is not None:
        details["certificate_max_eigenvalue"] = float(np.max(certificate))
        details["certified"] = bool(np.max(certificate) < 0)
    return model, details


def _fit_gmr(config: FitConfig, demos: DemonstrationSet) -> tuple[MotionModel, dict[str, Any]]:
    from lfd_ros.models.gmr import GMRDynamics

    model = GMRDynamics(n_components=config.n_components, random_state=config.random_state)
    return model.fit(demos), {}


FITTERS: dict[str, Callable[[FitConfig, DemonstrationSet], tuple[MotionModel, dict[str, Any]]]] = {
    "dmp": _fit_dmp,
    "cartesian_dmp": _fit_cartesian_dmp,
    "seds": _fit_seds,
    "gmr": _fit_gmr,
}


def fit(config: FitConfig) -> FitResult:
    """Run the pipeline: read, preprocess, fit, and write ``config.output`` if set."""
    config.validate()
    demos = read(config)
    started = time.perf_counter()
    model, details = FITTERS[config.model](config, demos)
    fit_time = time.perf_counter() - started
    result = FitResult(model, demos, fit_time, reproduction_error(model, demos), details)
    if config.output:
        save_model(model, Path(config.output))
    return result
