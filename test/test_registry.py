"""The model-type registry: every consumer (model files, pipeline, ``lfd fit``, the learner,
config/learner.yaml) lists the same types and hyperparameters, defaults come from the model
classes, old ``type`` spellings still load, and a new type needs only a registry entry."""

from __future__ import annotations

import argparse
import inspect
import json
import re
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pytest
import yaml
from numpy.typing import ArrayLike

from lfd_ros.cli import build_parser, main
from lfd_ros.data import synthetic
from lfd_ros.data.demonstration import DemonstrationSet
from lfd_ros.errors import ConvergenceWarning
from lfd_ros.models import base, registry
from lfd_ros.models.base import MotionModel, StepResult
from lfd_ros.models.serialization import (
    ModelFormatError,
    load_model,
    model_from_dict,
    model_from_json,
    model_to_dict,
    model_to_json,
)
from lfd_ros.pipeline import FitConfig, fit

ROOT = Path(__file__).resolve().parents[1]
PLANAR = {"bags": (str(ROOT / "bags/planar_c_shape"),), "topic": "/stylus/point",
          "dims": ("x", "y")}
DUMMY = "straight_line"


# --------------------------------------------------------------- a model only the test knows

class _StraightLineRunner(getattr(base, "MotionRunner", object)):  # type: ignore[misc]
    """One run of :class:`StraightLine`: constant speed towards the goal."""

    def __init__(self, model: StraightLine) -> None:
        self.model = model
        self._goal = model.goal.copy()
        self._started = False

    @property
    def goal(self) -> np.ndarray:
        return self._goal

    def set_goal(self, goal: ArrayLike) -> None:
        self._goal = np.asarray(goal, dtype=np.float64).copy()

    @property
    def started(self) -> bool:
        return self._started

    def start(self, state: ArrayLike, velocity: ArrayLike | None = None) -> None:
        self._started = True

    def velocity_at(self, state: ArrayLike) -> np.ndarray:
        offset = self._goal - np.asarray(state, dtype=np.float64)
        distance = float(np.linalg.norm(offset))
        return offset / distance * self.model.speed if distance > 0 else np.zeros_like(offset)

    def step(self, state: np.ndarray, dt: float) -> StepResult:
        offset = self._goal - state
        distance = float(np.linalg.norm(offset))
        if distance <= self.model.speed * dt:
            return StepResult(self._goal.copy(), offset / dt, True)
        velocity = self.velocity_at(state)
        return StepResult(state + velocity * dt, velocity, False)


class StraightLine(MotionModel):
    """Goes in a straight line, at ``speed`` units/s, to the demonstrations' mean goal;
    ``max_iter`` stands for an optimiser budget (below 5 the "fit" does not converge)."""

    TYPE = "StraightLine"  # what its own to_dict writes; files carry the registry name

    def __init__(self, speed: float = 0.4, *, max_iter: int = 10,
                 profile: Literal["constant", "ramp"] = "constant") -> None:
        self.speed = speed
        self.max_iter = max_iter
        self.profile = profile

    @property
    def goal(self) -> np.ndarray:
        return self.goal_

    def fit(self, demos: DemonstrationSet) -> StraightLine:
        self.names_ = tuple(demos.names)
        self.goal_ = np.mean([demo.goal for demo in demos], axis=0)
        self.velocity_source_ = "none (a straight line)"
        self.converged_ = self.max_iter >= 5
        return self

    def runner(self) -> _StraightLineRunner:
        return _StraightLineRunner(self)

    # The interface before MotionModel.runner: the model runs itself.
    def start(self, state: ArrayLike, velocity: ArrayLike | None = None) -> None:
        self._run = self.runner()
        self._run.start(state, velocity)

    def step(self, state: np.ndarray, dt: float) -> StepResult:
        return self._run.step(state, dt)

    def velocity_at(self, state: ArrayLike) -> np.ndarray:
        return self.runner().velocity_at(state)

    def set_goal(self, goal: ArrayLike) -> None:
        self.goal_ = np.asarray(goal, dtype=np.float64).copy()

    def to_dict(self) -> dict[str, Any]:
        return {"type": self.TYPE, "version": 1, "speed": self.speed,
                "max_iter": self.max_iter, "profile": self.profile,
                "names": list(self.names_), "goal": self.goal_.tolist()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> StraightLine:
        if data["type"] != cls.TYPE:
            raise ValueError(f"type: expected {cls.TYPE!r}, got {data['type']!r}")
        model = cls(data["speed"], max_iter=data["max_iter"], profile=data["profile"])
        model.names_ = tuple(data["names"])
        model.goal_ = np.asarray(data["goal"], dtype=np.float64)
        return model


@pytest.fixture
def straight_line() -> Iterator[registry.ModelType]:
    """:class:`StraightLine` registered as ``straight_line`` for one test, with nothing
    but a registry entry."""
    entry = registry.register(registry.ModelType(
        name=DUMMY,
        class_path=f"{__name__}:StraightLine",
        description="straight line to the goal (test)",
        hyperparameters=(
            registry.Hyperparameter("speed", "speed, units/s", minimum=1e-6, maximum=10.0),
            registry.Hyperparameter("max_iter", "optimiser budget", minimum=1, maximum=100),
            registry.Hyperparameter("profile", "speed profile"),
        ),
        aliases=("StraightLineV0",),
    ))
    yield entry
    registry.unregister(DUMMY)


# --------------------------------------------------------------------- what each consumer lists

def _fit_parser() -> argparse.ArgumentParser:
    commands = next(a for a in build_parser()._actions
                    if isinstance(a, argparse._SubParsersAction))
    return commands.choices["fit"]


def _option(parser: argparse.ArgumentParser, flag: str) -> argparse.Action:
    return next(a for a in parser._actions if flag in a.option_strings)


def _cli_model_choices() -> tuple[str, ...]:
    return tuple(_option(_fit_parser(), "--model").choices or ())


def _cli_hyperparameter_flags() -> dict[str, argparse.Action]:
    parser = _fit_parser()
    model = next(g for g in parser._action_groups if g.title == "model")
    return {a.dest: a for a in model._group_actions if a.dest != "model"}


def _learner_specs() -> dict[str, Any]:
    from lfd_ros.nodes.learner import SPECS

    return {spec.name: spec for spec in SPECS}


def _yaml_parameters() -> tuple[dict[str, Any], dict[str, str]]:
    """config/learner.yaml's learner parameters and the comment on each one's line."""
    text = (ROOT / "config" / "learner.yaml").read_text()
    values = yaml.safe_load(text)["learner"]["ros__parameters"]
    comments = {}
    for line in text.splitlines():
        match = re.match(r"^\s+(\w+):\s*[^#]*?\s*#\s*(.*)$", line)
        if match:
            comments[match.group(1)] = match.group(2).strip()
    return values, comments


def test_every_consumer_lists_the_same_model_types() -> None:
    names = registry.model_names()
    assert len(set(names)) == len(names) >= 4
    # Model files: every name is a known type and maps to a class that maps back.
    for name in names:
        cls = registry.get(name).model_class()
        assert issubclass(cls, MotionModel)
        assert registry.for_type_field(name) is registry.get(name)
        assert registry.for_class(cls) is registry.get(name)
    # Pipeline, CLI, learner, YAML.
    for name in names:
        FitConfig(model=name).validate(require_bags=False)
    with pytest.raises(ValueError, match="model must be one of " + ", ".join(names)):
        FitConfig(model="neural_net").validate(require_bags=False)
    assert _cli_model_choices() == names
    model_type = _learner_specs()["model_type"]
    assert model_type.default == registry.DEFAULT_MODEL
    assert all(model_type.check(name) is None for name in names)
    assert model_type.check("neural_net") is not None
    values, comments = _yaml_parameters()
    assert values["model_type"] == registry.DEFAULT_MODEL
    assert comments["model_type"] == " | ".join(names) == model_type.description


def test_every_consumer_exposes_the_same_hyperparameters_and_defaults() -> None:
    shared = {h.name: h for h in registry.shared_hyperparameters()}
    flags = _cli_hyperparameter_flags()
    specs = _learner_specs()
    values, comments = _yaml_parameters()
    assert set(flags) == set(shared)
    assert set(values) == set(specs)  # the YAML lists every learner parameter, no more
    for name, hyperparameter in shared.items():
        assert f"(default: {hyperparameter.default})" in flags[name].help
        assert flags[name].type is hyperparameter.kind
        assert specs[name].default == hyperparameter.default
        assert type(specs[name].default) is hyperparameter.kind
        assert specs[name].description == hyperparameter.help
        assert values[name] == hyperparameter.default, f"config/learner.yaml: {name}"
        assert comments.get(name) == hyperparameter.help, (
            f"config/learner.yaml: expected '{name}: {hyperparameter.default}  "
            f"# {hyperparameter.help}'")
    for model_type in registry.model_types():
        defaults = FitConfig(model=model_type.name).model_hyperparameters()
        assert defaults == {h.name: shared[h.name].default for h in model_type.hyperparameters}


def test_defaults_are_read_from_the_class_unless_the_registry_states_one() -> None:
    for model_type in registry.model_types():
        signature = inspect.signature(model_type.model_class()).parameters
        defaults = model_type.defaults()
        for declared in model_type.hyperparameters:
            if declared.fitter_only:  # no class argument: the registry states its default
                assert declared.class_argument not in signature
                assert declared.default is not registry.FROM_CLASS
                assert defaults[declared.name] == declared.default
                continue
            class_default = signature[declared.class_argument].default
            if declared.default is registry.FROM_CLASS:
                assert defaults[declared.name] == class_default
            else:
                assert defaults[declared.name] == declared.default
    # The one pipeline default that differs from its class: DMP phase stopping.
    dmp = registry.get("dmp")
    stated = dmp.hyperparameter("phase_stop_gain")
    assert stated.default is not registry.FROM_CLASS
    assert signature_default(dmp, "alpha_phase_stop") != stated.default
    model = dmp.new_model(dmp.defaults())
    assert model.alpha_phase_stop == stated.default  # type: ignore[attr-defined]


def signature_default(model_type: registry.ModelType, argument: str) -> Any:
    return inspect.signature(model_type.model_class()).parameters[argument].default


def test_choices_come_from_the_literal_annotation(straight_line: registry.ModelType) -> None:
    (profile,) = [h for h in straight_line.resolved() if h.name == "profile"]
    assert profile.choices == ("constant", "ramp")
    assert tuple(_option(_fit_parser(), "--profile").choices or ()) == profile.choices
    with pytest.raises(ValueError, match="profile must be one of constant, ramp, got 'jerky'"):
        FitConfig(model=DUMMY, profile="jerky").validate(require_bags=False)


# ------------------------------------------------------------------------------ model files

def _fitted(name: str) -> MotionModel:
    demos = (DemonstrationSet(synthetic.reach_3d(n_demos=2, rng=1)) if name == "cartesian_dmp"
             else DemonstrationSet(synthetic.planar_shape("c_shape", n_demos=2, rng=1)))
    model_type = registry.get(name)
    model = model_type.new_model({**model_type.defaults(), "n_weights": 10})
    return model.fit(demos)  # type: ignore[attr-defined,no-any-return]


@pytest.mark.parametrize("name", ["dmp", "cartesian_dmp"])
def test_new_files_write_the_registry_name_and_old_spellings_still_load(name: str) -> None:
    model = _fitted(name)
    data = model_to_dict(model)
    assert data["type"] == name
    (old_spelling,) = registry.get(name).aliases
    assert model.to_dict()["type"] == name  # one spelling, the class's own dict too
    new = model_from_dict(data)
    legacy = {**data, "type": old_spelling}
    if name == "cartesian_dmp":  # its nested DMP was tagged "DMP" before the registry
        legacy["dmp"] = {**data["dmp"], "type": "DMP"}
    old = model_from_dict(legacy)
    assert type(new) is type(old) is type(model)
    assert model_to_dict(old) == model_to_dict(new) == data
    assert json.loads(model_to_json(model_from_json(model_to_json(model)))) == data


def test_an_unknown_type_names_the_source_and_the_known_types() -> None:
    with pytest.raises(ModelFormatError, match="arm.json: unknown model type 'dmpx'; known "
                       "types: " + ", ".join(registry.model_names())):
        model_from_dict({"type": "dmpx"}, "arm.json")


def test_a_library_error_stays_chained_to_the_format_error() -> None:
    data = model_to_dict(_fitted("dmp"))
    del data["names"]
    with pytest.raises(ModelFormatError, match="names") as caught:
        model_from_dict(data)
    assert caught.value.__cause__ is not None
    with pytest.raises(ModelFormatError, match="not valid JSON") as caught:
        model_from_json("{")
    assert isinstance(caught.value.__cause__, json.JSONDecodeError)


# -------------------------------------------------------------- a new type: one registry entry

def test_a_new_model_type_fits_through_the_pipeline(
    straight_line: registry.ModelType, tmp_path: Path
) -> None:
    output = tmp_path / "line.json"
    with warnings.catch_warnings():
        warnings.simplefilter("error", ConvergenceWarning)  # it converges: no warning
        result = fit(FitConfig(**PLANAR, model=DUMMY, speed=0.8, output=str(output)))
    assert isinstance(result.model, StraightLine) and result.model.speed == 0.8
    assert result.model.max_iter == signature_default(straight_line, "max_iter")
    summary = result.summary()
    assert summary["model"] == DUMMY
    # the default preprocessing differentiates: the model only saw those estimates
    assert summary["velocity_source"] == "savitzky_golay (preprocessing, window 0.1 s)"
    assert summary["converged"] is True
    json.dumps(summary)
    assert json.loads(output.read_text())["type"] == DUMMY
    loaded = load_model(output)
    assert isinstance(loaded, StraightLine) and loaded.speed == 0.8
    assert np.allclose(loaded.goal, result.model.goal)
    legacy = {**json.loads(output.read_text()), "type": "StraightLineV0"}
    assert isinstance(model_from_dict(legacy), StraightLine)


def test_a_fit_that_does_not_converge_warns_and_says_so(
    straight_line: registry.ModelType
) -> None:
    with pytest.warns(ConvergenceWarning, match=f"model {DUMMY}: the fit did not converge"):
        result = fit(FitConfig(**PLANAR, model=DUMMY, max_iter=2))
    assert result.summary()["converged"] is False


def test_a_new_model_type_fits_through_the_cli(
    straight_line: registry.ModelType, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    output = tmp_path / "line.json"
    bag, topic = PLANAR["bags"][0], PLANAR["topic"]
    args = ["fit", bag, "--topic", topic, "--dims", "x", "y", "--model", DUMMY]
    assert main([*args, "--speed", "1.5", "--profile", "ramp", "-o", str(output)]) == 0
    assert f"model: {DUMMY}" in capsys.readouterr().out
    loaded = load_model(output)
    assert isinstance(loaded, StraightLine)
    assert (loaded.speed, loaded.profile) == (1.5, "ramp")
    assert main([*args, "--speed", "-1"]) == 2
    assert "speed must be a number in [1e-06, 10], got -1.0" in capsys.readouterr().err


def test_a_new_model_type_appears_in_the_learner_parameters(
    straight_line: registry.ModelType
) -> None:
    from lfd_ros.nodes.learner import config_from_parameters, model_specs

    specs = {spec.name: spec for spec in model_specs()}
    assert specs["model_type"].check(DUMMY) is None
    assert specs["speed"].default == signature_default(straight_line, "speed")
    assert specs["speed"].check(-1.0) is not None
    values = {**{spec.name: spec.default for spec in _learner_specs().values()},
              **{spec.name: spec.default for spec in specs.values()},
              "model_type": DUMMY, "speed": 2.0}
    config = config_from_parameters(values)
    assert config.model_hyperparameters() == {**straight_line.defaults(), "speed": 2.0}


# ------------------------------------------------------------------------ registry rules

def test_registering_a_taken_name_or_alias_is_refused(
    straight_line: registry.ModelType
) -> None:
    with pytest.raises(ValueError, match=f"model type '{DUMMY}' is already registered"):
        registry.register(straight_line)
    with pytest.raises(ValueError, match="model type 'DMP' is already registered"):
        registry.register(registry.ModelType("other", straight_line.class_path, "x",
                                             aliases=("DMP",)))
    assert registry.model_names().count(DUMMY) == 1


def test_a_shared_name_with_another_default_is_refused() -> None:
    registry.register(registry.ModelType(
        "slow_line", f"{__name__}:StraightLine", "test",
        hyperparameters=(registry.Hyperparameter("n_weights", "not bases", argument="max_iter"),),
    ))
    try:
        with pytest.raises(TypeError, match="hyperparameter n_weights: model slow_line has "
                           "default 10"):
            registry.shared_hyperparameters()
    finally:
        registry.unregister("slow_line")
    registry.shared_hyperparameters()  # consistent again


def test_a_hyperparameter_the_class_does_not_take_is_named() -> None:
    broken = registry.ModelType("broken", f"{__name__}:StraightLine", "test",
                                hyperparameters=(registry.Hyperparameter("gain", "gain"),))
    with pytest.raises(TypeError, match=re.escape("StraightLine.__init__ has no argument 'gain'")):
        broken.defaults()
