"""The fitting pipeline shared by `lfd fit` and the learner: validation, summaries, files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lfd_ros.data import synthetic
from lfd_ros.data.demonstration import DemonstrationSet
from lfd_ros.data.preprocessing import Preprocessing
from lfd_ros.models import registry
from lfd_ros.models.serialization import load_model
from lfd_ros.pipeline import FitConfig, FitResult, fit

PLANAR = {"bags": ("bags/planar_c_shape",), "topic": "/stylus/point", "dims": ("x", "y")}


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"bags": ()}, "bags: at least one bag path"),
        ({"model": "neural_net"}, "model must be one of"),
        ({"split": "marker"}, "marker_topic"),
        ({"max_gap": 0.0}, "max_gap must be > 0"),
        ({"n_weights": -1}, "n_weights must be an integer"),
        ({"n_components": 2.5}, "n_components must be an integer"),
        ({"phase_stop_gain": -1.0}, "phase_stop_gain must be a number in \\[0, "),
        ({"objective": "l1"}, "objective must be one of mse, likelihood"),
        ({"model": "cartesian_dmp", "n_weights": 0}, "automatic \\(0\\) is for model dmp"),
        ({"model": "assistance", "n_components": 0},
         "automatic \\(0\\) is for model seds, gmr, jtds, lpvds; give assistance a number"),
        ({"model": "seds", "k_selection": "aic"}, "k_selection must be one of reproduction, bic"),
        ({"n_weight": 10}, "no model type takes 'n_weight'"),
        ({"model": "seds", "n_weights": 0.5}, "n_weights must be an integer"),
    ],
)
def test_invalid_configurations_name_the_field(changes: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        fit(FitConfig(**{**PLANAR, **changes}))  # type: ignore[arg-type]


def test_seds_fit_reports_the_certificate_and_writes_the_model(tmp_path: Path) -> None:
    output = tmp_path / "models" / "c_shape.json"
    result = fit(FitConfig(**PLANAR, model="seds", n_components=3, output=str(output)))
    summary = result.summary()
    assert summary["model"] == "seds" and summary["demonstrations"] == 7
    assert summary["certified"] is True and summary["certificate_max_eigenvalue"] < 0
    assert summary["reproduction_error"] < 0.05  # m: the reproductions follow the C
    json.dumps(summary)  # JSON-safe, as ~/fit answers it
    loaded = load_model(output)
    assert loaded.names_ == ("x", "y")


def test_dmp_phase_stopping_and_automatic_number_of_bases() -> None:
    result = fit(FitConfig(**PLANAR, model="dmp", n_weights=0, phase_stop_gain=7.0))
    assert result.summary()["n_weights_selected"] >= 1
    assert result.model.to_dict()["hyperparameters"]["alpha_phase_stop"] == 7.0
    cartesian = fit(FitConfig(bags=("bags/reach_3d",), topic="/end_effector/pose",
                              model="cartesian_dmp", n_weights=20, phase_stop_gain=7.0))
    assert cartesian.model.to_dict()["hyperparameters"]["alpha_phase_stop"] == 7.0
    assert result.summary()["model"] == "dmp" and cartesian.summary()["model"] == "cartesian_dmp"


def test_hyperparameters_as_keywords_or_as_a_mapping_are_the_same_configuration() -> None:
    keywords = FitConfig(**PLANAR, model="seds", n_components=3)
    mapping = FitConfig(**PLANAR, model="seds", hyperparameters={"n_components": 3})
    assert keywords == mapping
    assert keywords.model_hyperparameters() == {**registry.get("seds").defaults(),
                                                "n_components": 3}
    changed = keywords.replace(objective="likelihood", topic="/other")
    assert changed.topic == "/other"
    assert changed.model_hyperparameters()["objective"] == "likelihood"
    assert changed.model_hyperparameters()["n_components"] == 3
    assert keywords.model_hyperparameters()["objective"] != "likelihood"  # a copy


def test_hyperparameters_of_other_model_types_are_checked_but_not_used() -> None:
    config = FitConfig(**PLANAR, model="gmr", n_components=4, n_weights=12)
    assert config.model_hyperparameters() == {"n_components": 4,
                                              "k_selection": "reproduction"}
    assert config.replace(model="dmp").model_hyperparameters()["n_weights"] == 12
    with pytest.raises(ValueError, match="n_weights must be an integer in \\[1, 100000\\], "
                       "or 0 for automatic, got -3"):
        config.replace(n_weights=-3).validate()


def test_missing_hyperparameters_take_the_registry_defaults() -> None:
    for model_type in registry.model_types():
        config = FitConfig(**PLANAR, model=model_type.name)
        assert config.model_hyperparameters() == model_type.defaults()


def test_summary_reports_velocity_source_and_convergence_when_the_model_has_them() -> None:
    demos = DemonstrationSet(synthetic.planar_shape("c_shape", n_demos=2, rng=0))
    model = registry.get("dmp").new_model({"n_weights": 10})
    model = model.fit(demos)  # type: ignore[attr-defined]
    model.velocity_source_ = "savitzky_golay"
    model.converged_ = np.False_  # numpy booleans are reported as JSON booleans
    summary = FitResult(model, demos, 0.25, 0.01, {"extra": 1}).summary()
    assert summary["velocity_source"] == "savitzky_golay"
    assert summary["converged"] is False
    assert summary["extra"] == 1 and summary["model"] == "dmp"
    json.dumps(summary)


@pytest.mark.parametrize("differentiate", [True, False])
def test_summary_says_which_velocities_the_fit_used(differentiate: bool) -> None:
    config = FitConfig(**PLANAR, model="dmp", n_weights=20,
                       preprocessing=Preprocessing(differentiate=differentiate))
    summary = fit(config).summary()
    if differentiate:  # preprocess() replaced whatever the bag had
        assert summary["velocity_source"] == "savitzky_golay (preprocessing, window 0.1 s)"
    else:  # PointStamped carries no velocities: the model's own policy estimated them
        assert summary["velocity_source"] in ("savitzky_golay", "gradient")
