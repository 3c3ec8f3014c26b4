"""The fitting pipeline shared by `lfd fit` and the learner: validation, summaries, files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lfd_ros.models.serialization import load_model
from lfd_ros.pipeline import FitConfig, fit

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
        ({"phase_stop_gain": -1.0}, "phase_stop_gain must be >= 0"),
        ({"objective": "l1"}, "objective must be mse or likelihood"),
        ({"model": "cartesian_dmp", "n_weights": 0}, "automatic \\(0\\) is for model dmp"),
        ({"model": "gmr", "n_components": 0}, "automatic \\(0\\) is for model seds"),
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
