"""The one fitting pipeline shared by ``lfd fit`` and the learner node:
bags → demonstrations → preprocessing → model → JSON model file.

>>> config = FitConfig(bags=("bags/planar_c_shape",), topic="/stylus/point",
...                    dims=("x", "y"), model="seds")                   # doctest: +SKIP
>>> result = fit(config)                                                 # doctest: +SKIP
>>> print(result.summary_text())                                         # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import functools
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from lfd_ros.data import conversions as conv
from lfd_ros.data.bags import DEFAULT_MAX_GAP, bag_info, find_bags, read_demonstrations
from lfd_ros.data.channels import attach_channels
from lfd_ros.data.demonstration import DemonstrationSet
from lfd_ros.data.preprocessing import DEFAULT_WINDOW_S, Preprocessing, preprocess
from lfd_ros.errors import ConvergenceWarning
from lfd_ros.evaluation.rollout import reproduction_error
from lfd_ros.models import registry
from lfd_ros.models.base import MotionModel
from lfd_ros.models.serialization import save_model

#: ``n_weights`` / ``n_components`` value meaning "choose automatically".
AUTO = registry.AUTO

_Config = TypeVar("_Config")


def _hyperparameters_as_keywords(cls: type[_Config]) -> type[_Config]:
    """Let the dataclass ``__init__`` take hyperparameters as keywords too:
    ``FitConfig(model="seds", n_components=3)`` is
    ``FitConfig(model="seds", hyperparameters={"n_components": 3})``."""
    generated = cls.__init__
    field_names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]

    @functools.wraps(generated)
    def init_taking_hyperparameter_keywords(
        self: _Config, *args: Any, hyperparameters: Mapping[str, Any] | None = None,
        **keywords: Any,
    ) -> None:
        named = {k: keywords.pop(k) for k in [k for k in keywords if k not in field_names]}
        generated(self, *args, hyperparameters={**(hyperparameters or {}), **named},
                  **keywords)

    cls.__init__ = init_taking_hyperparameter_keywords  # type: ignore[method-assign]
    return cls


@_hyperparameters_as_keywords
@dataclass(frozen=True)
class FitConfig:
    """Everything one fit needs; :meth:`validate` names the first bad field.

    Attributes
    ----------
    bags : tuple of str
        Bag paths (rosbag2 folders, .mcap, .db3, .bag) or folders of bags.
    topic, joints, dims, parent_frame, child_frame, split, max_gap, marker_topic
        How demonstrations are read (:func:`lfd_ros.data.bags.read_demonstrations`).
    channel_topics : mapping of str to str
        For model types fitted from more than the state (:attr:`ModelType.channels
        <lfd_ros.models.registry.ModelType.channels>`, e.g. the assistance's
        ``reference`` and ``force``): channel name → topic; a channel not given is read
        from its registered default topic.
    model : str
        Model type, a name of :mod:`lfd_ros.models.registry`: "dmp", "cartesian_dmp",
        "seds", "gmr".
    hyperparameters : mapping of str to object
        Hyperparameters by registry name (``n_weights``, ``phase_stop_gain``,
        ``n_components``, ``objective`` …); those not given take the registry's defaults
        (:meth:`model_hyperparameters`). Values for other model types are checked and
        ignored, so one configuration can carry several types' settings. They can also be
        given as keywords: ``FitConfig(model="seds", n_components=3)``.
    preprocessing : Preprocessing
        Cleaning applied before fitting (dynamical systems such as SEDS and GMR also shift
        to a common target).
    output : str
        Model JSON path ("" = do not write).
    random_state : int or None
        Seed of the models that take one (SEDS, GMR).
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
    channel_topics: Mapping[str, str] = field(default_factory=dict)
    model: str = registry.DEFAULT_MODEL
    hyperparameters: Mapping[str, Any] = field(default_factory=dict)
    preprocessing: Preprocessing = field(default_factory=Preprocessing)
    output: str = ""
    random_state: int | None = 0

    def validate(self, *, require_bags: bool = True) -> FitConfig:
        """Raise ValueError naming the first invalid field or hyperparameter; return self."""
        if require_bags and not self.bags:
            raise ValueError("bags: at least one bag path is needed")
        registry.get(self.model)
        if self.split not in ("gap", "marker", "none"):
            raise ValueError(f"split must be gap, marker or none, got {self.split!r}")
        if self.split == "marker" and not self.marker_topic:
            raise ValueError("marker_topic: split 'marker' needs a std_msgs/Bool topic")
        if not self.max_gap > 0:
            raise ValueError(f"max_gap must be > 0 s, got {self.max_gap}")
        known = {channel.name for channel in registry.shared_channels()}
        for name, topic in self.channel_topics.items():
            if name not in known:
                raise ValueError(f"channel_topics: no model type reads a channel {name!r} "
                                 f"(known: {', '.join(sorted(known)) or 'none'})")
            if not isinstance(topic, str):
                raise ValueError(f"channel_topics: {name}: a topic name is needed, got "
                                 f"{topic!r}")
        self.model_hyperparameters()
        return self

    def model_hyperparameters(self) -> dict[str, Any]:
        """Every hyperparameter of :attr:`model`: the given ones over the registry defaults,
        validated (ValueError naming the hyperparameter)."""
        return registry.validate_hyperparameters(self.model, self.hyperparameters)

    def replace(self, **changes: Any) -> FitConfig:
        """A copy with fields (or hyperparameters, by name) changed."""
        field_names = {f.name for f in dataclasses.fields(self)}
        named = {k: changes.pop(k) for k in [k for k in changes if k not in field_names]}
        hyperparameters = {**changes.pop("hyperparameters", self.hyperparameters), **named}
        return dataclasses.replace(self, hyperparameters=hyperparameters, **changes)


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
        """JSON-safe summary (what ``lfd fit`` prints and ``~/fit`` answers): the model's
        registered type, the data, fit time, reproduction error, the fitter's details, and,
        when the model reports them, ``velocity_source`` (which velocities the fit used)
        and ``converged`` (whether its optimiser converged)."""
        model_type = registry.for_class(type(self.model))
        summary: dict[str, Any] = {
            "model": model_type.name if model_type else type(self.model).__name__,
            "names": list(self.model.names_),
            "demonstrations": len(self.demonstrations),
            "samples": int(sum(d.n_samples for d in self.demonstrations)),
            "fit_time_s": round(self.fit_time_s, 4),
            "reproduction_error": self.reproduction_error,
        }
        velocity_source = getattr(self.model, "velocity_source_", None)
        if velocity_source is not None:
            summary["velocity_source"] = str(velocity_source)
        converged = getattr(self.model, "converged_", None)
        if converged is not None:
            summary["converged"] = bool(converged)
        return {**summary, **self.details}

    def summary_text(self) -> str:
        """One line per item of :meth:`summary`."""
        return "\n".join(f"{key}: {value}" for key, value in self.summary().items())


def _read_topic(config: FitConfig, topic: str | None, *, channel: bool = False
                ) -> DemonstrationSet:
    """The demonstrations on ``topic`` cut as ``config`` says. A channel topic keeps
    ``config.joints`` only when it is a JointState (a Float64MultiArray has no names) and
    all its dimensions (they are matched to the state's by
    :func:`~lfd_ros.data.channels.attach_channels`)."""
    joints, dims = config.joints, config.dims
    if channel:
        dims = None
        bags = [bag for path in config.bags for bag in find_bags(path)]
        if bags and topic and bag_info(bags[0]).topic(topic).msgtype != conv.JOINT_STATE:
            joints = None
    return read_demonstrations(
        list(config.bags),
        topic,
        joints=joints,
        dims=dims,
        parent_frame=config.parent_frame,
        child_frame=config.child_frame,
        split=config.split,  # type: ignore[arg-type]
        max_gap=config.max_gap,
        marker_topic=config.marker_topic,
    )


def read(config: FitConfig) -> DemonstrationSet:
    """Read and preprocess the demonstrations of ``config`` (with the model type's
    channels attached as extra columns, if it has any)."""
    model_type = registry.get(config.model)
    demos = _read_topic(config, config.topic)
    if model_type.channels:
        demos = attach_channels(demos, {
            channel.name: _read_topic(config, config.channel_topics.get(
                channel.name, channel.default_topic), channel=True)
            for channel in model_type.channels})
    preprocessing = config.preprocessing
    if model_type.common_target and preprocessing.shift_to == "none":
        preprocessing = dataclasses.replace(preprocessing, shift_to="mean")
    if model_type.preprocessing:
        preprocessing = dataclasses.replace(preprocessing, **dict(model_type.preprocessing))
    return preprocess(demos, preprocessing)


def _preprocessing_velocity_source(preprocessing: Preprocessing) -> str:
    """What the fit's velocities were when :func:`preprocess` differentiated."""
    window = (DEFAULT_WINDOW_S if preprocessing.smooth_window_s is None
              else preprocessing.smooth_window_s)
    return f"savitzky_golay (preprocessing, window {window:g} s)"


def fit(config: FitConfig) -> FitResult:
    """Run the pipeline: read, preprocess, fit with the model type's registered fitter, and
    write ``config.output`` if set. Warns (:class:`ConvergenceWarning`) when the model
    reports that its fit did not converge."""
    config.validate()
    model_type = registry.get(config.model)
    hyperparameters = config.model_hyperparameters()
    demos = read(config)
    started = time.perf_counter()
    model, details = model_type.fitter(model_type, hyperparameters, demos, config.random_state)
    fit_time = time.perf_counter() - started
    if getattr(model, "converged_", None) is False:
        warnings.warn(f"model {config.model}: the fit did not converge (see its converged_ "
                      "and the fit summary)", ConvergenceWarning, stacklevel=2)
    if config.preprocessing.differentiate and hasattr(model, "velocity_source_"):
        # preprocess() replaced the recorded velocities: the model saw only estimates
        details = {"velocity_source": _preprocessing_velocity_source(config.preprocessing),
                   **details}
    evaluated = demos
    if model_type.evaluate is None and set(model.names_) < set(demos.names):
        evaluated = demos.select(model.names_)  # a model of some of them (a robot's joints)
    evaluate = model_type.evaluate or reproduction_error
    result = FitResult(model, demos, fit_time, evaluate(model, evaluated), details)
    if config.output:
        save_model(model, Path(config.output))
    return result
