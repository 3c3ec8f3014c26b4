"""``lfd evaluate jtds``: the K × embedding-dimension grid with the 60/40 protocol, its
outputs, the split, bad flags; and the fixed embedding dimension it sweeps."""

from __future__ import annotations

import csv
import json
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lfd_ros.cli import main
from lfd_ros.data.demonstration import DemonstrationSet
from lfd_ros.data.example_bags import bundled_bags_dir
from lfd_ros.evaluation import sweep
from lfd_ros.models.joint_embedding import JointEmbedding
from lfd_ros.models.jtds import JTDS
from lfd_ros.pipeline import FitConfig, read

ARM = str(bundled_bags_dir() / "arm_7dof")
#: The small grid of the command test: K 1..2 × d 1, 2 and 0 (by the variance fraction).
GRID = ["--k", "1:2", "--embedding-dimension", "1:2"]


def read_outputs(folder: Path) -> tuple[list[str], list[dict[str, str]], dict[str, Any]]:
    with (folder / "sweep.csv").open() as stream:
        reader = csv.reader(stream)
        header = next(reader)
        rows = [dict(zip(header, row, strict=True)) for row in reader]
    return header, rows, json.loads((folder / "sweep.json").read_text())


@pytest.fixture(scope="module")
def jtds_sweep(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    output = tmp_path_factory.mktemp("evaluate_jtds")
    import contextlib
    import io

    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        code = main(["evaluate", "jtds", ARM, *GRID, "--jobs", "1", "-q", "-o", str(output)])
    assert code == 0
    return output, stdout.getvalue()


@pytest.fixture(scope="module")
def arm() -> DemonstrationSet:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read(FitConfig(bags=(ARM,), model="jtds"))


def test_the_grid_sweep_writes_csv_json_and_a_figure_with_finite_test_scores(
        jtds_sweep: tuple[Path, str]) -> None:
    output, _ = jtds_sweep
    header, rows, document = read_outputs(output)
    for name in ("sweep.csv", "sweep.json", "grid.png"):
        assert (output / name).stat().st_size > 0, name
    assert header == [
        "model", "bag", "topic", "demonstration [1]", "n_components [1]",
        "embedding_dimension [1]", "embedding_coordinates [1]", "fit_time_s [s]",
        "rollout_time_s [s]", "reached", "samples [1]", "dtw [rad]", "dtw_per_sample [rad]",
        "dtw_fast [rad]", "velocity_rmse [rad/s]", "target_error [m]",
        "certificate_min_eigenvalue [rad²/(m²·s)]", "certified", "converged", "error"]
    assert document["columns"] == [h.split(" [")[0] for h in header]
    assert document["grid"] == {"n_components": [1, 2], "embedding_dimension": [1, 2, 0],
                                "zero": "by the variance fraction"}
    # one row per setting × test demonstration, grid-major
    assert len(rows) == len(document["rows"]) == 3 * 2 * 2
    assert [(r["embedding_dimension"], r["n_components"], r["demonstration"])
            for r in document["rows"]] == [
        (d, k, n) for d in (1, 2, 0) for k in (1, 2) for n in (1, 3)]
    for row in document["rows"]:
        assert row["error"] == "" and row["model"] == "jtds"
        for column in ("fit_time_s", "rollout_time_s", "dtw", "dtw_fast", "velocity_rmse",
                       "target_error", "certificate_min_eigenvalue"):
            assert math.isfinite(row[column]) and row[column] > 0, column
        assert row["dtw_fast"] >= row["dtw"] - 1e-9
        assert row["certified"] is True and row["converged"] in (True, False)
        assert row["velocity_rmse"] < 5.0  # rad/s: a fit, not garbage
        assert row["target_error"] < 0.5  # m: every rollout heads for its target
        if row["embedding_dimension"]:
            assert row["embedding_coordinates"] == row["embedding_dimension"]
        else:
            assert row["embedding_coordinates"] >= 1
    assert all(r["dtw [rad]"] != "" for r in rows)


def test_the_best_setting_and_the_automatic_choice_are_recorded_and_printed(
        jtds_sweep: tuple[Path, str]) -> None:
    output, stdout = jtds_sweep
    _, _, document = read_outputs(output)
    means = {}
    for row in document["rows"]:
        means.setdefault((row["n_components"], row["embedding_dimension"]), []).append(
            row["velocity_rmse"])
    lowest = min(means, key=lambda key: np.mean(means[key]))
    best = document["best"]
    assert (best["n_components"], best["embedding_dimension"]) == lowest
    assert best["velocity_rmse"] == pytest.approx(np.mean(means[lowest]))
    automatic = document["automatic"]
    assert automatic["parameter"] == "n_components" and automatic["error"] == ""
    assert isinstance(automatic["value"], int) and 1 <= automatic["value"] <= 6
    assert automatic["embedding_dimension"] == 0 and automatic["embedding_coordinates"] >= 1
    assert "best on the test demonstrations (lowest velocity RMSE): n_components=" in stdout
    assert f"on the train demonstrations): {automatic['value']}" in stdout
    assert "fitted on demonstrations [0, 2, 4], scored on [1, 3] (60/40)" in stdout


def test_the_60_40_split_is_by_demonstration_disjoint_and_as_documented(
        jtds_sweep: tuple[Path, str]) -> None:
    assert sweep.split_demonstrations(5) == ((0, 2, 4), (1, 3))
    assert sweep.split_demonstrations(2) == ((0,), (1,))
    assert sweep.split_demonstrations(10) == ((0, 2, 4, 5, 7, 9), (1, 3, 6, 8))
    for count in range(2, 41):
        train, test = sweep.split_demonstrations(count)
        assert not set(train) & set(test)
        assert sorted(train + test) == list(range(count))
        assert len(test) == min(count - 1, max(1, math.floor(0.4 * count + 0.5)))
        assert train and test
    with pytest.raises(ValueError, match="at least 2 demonstrations"):
        sweep.split_demonstrations(1)
    _, _, document = read_outputs(jtds_sweep[0])
    assert document["split"]["train"] == [0, 2, 4] and document["split"]["test"] == [1, 3]
    assert document["demonstrations"] == 5
    assert {r["demonstration"] for r in document["rows"]} == {1, 3}


def test_each_setting_is_fitted_on_the_train_demonstrations_only(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real = sweep.fit_setting
    seen: list[list[float]] = []

    def recording(model: str, hyperparameters: Any, setting: sweep.Setting,
                  demos: DemonstrationSet, *args: Any) -> Any:
        seen.append([d.duration for d in demos])
        return real(model, hyperparameters, setting, demos, *args)

    monkeypatch.setattr(sweep, "fit_setting", recording)
    assert main(["evaluate", "jtds", ARM, "--k", "1", "--embedding-dimension", "2",
                 "--no-by-variance", "--no-automatic", "--jobs", "1", "-q",
                 "-o", str(tmp_path)]) == 0
    everything = read(FitConfig(bags=(ARM,), model="jtds"))
    assert seen == [[everything[i].duration for i in (0, 2, 4)]]
    _, _, document = read_outputs(tmp_path)
    assert document["grid"]["embedding_dimension"] == [2]
    assert [r["demonstration"] for r in document["rows"]] == [1, 3]


@pytest.mark.parametrize(("args", "flag", "says"), [
    (["jtds", "--k", "0:3"], "--k", "must be >= 1"),
    (["jtds", "--k", "4:2"], "--k", "reversed range"),
    (["jtds", "--k", "1:500"], "--k", "above the largest"),
    (["jtds", "--embedding-dimension", "0:4"], "--embedding-dimension", "--no-by-variance"),
    (["jtds", "--embedding-dimension", "3:1"], "--embedding-dimension", "reversed"),
    (["jtds", "--embedding-dimension", "2.5"], "--embedding-dimension", "not an integer"),
    (["jtds", "--embedding-dimension", "1:301"], "--embedding-dimension", "above"),
    (["jtds", "--embedding", "none", "--embedding-dimension", "1:2"],
     "--embedding-dimension", "embedding none keeps every joint"),
    (["jtds", "--n-weights", "1:10"], "--n-weights", "use --k"),
    (["jtds", "--init", "kmeans"], "--init", "no initialisation"),
    (["seds", "--embedding-dimension", "1:3"], "--embedding-dimension", "applies to jtds"),
    (["dmp", "--no-by-variance"], "--no-by-variance", "applies to jtds"),
])
def test_bad_flags_are_one_line_naming_the_flag_and_exit_2(
        args: list[str], flag: str, says: str, capsys: pytest.CaptureFixture[str]) -> None:
    model, *rest = args
    assert main(["evaluate", model, ARM, *rest]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"lfd: error: {flag}: ") and err.count("\n") == 1, err
    assert says in err and "Traceback" not in err


# --------------------------------------------------------------- the embedding dimension

@pytest.mark.parametrize("kind", ["pca", "kpca"])
def test_a_fixed_embedding_dimension_keeps_exactly_that_many_coordinates(
        kind: str, arm: DemonstrationSet) -> None:
    q = np.vstack([d.positions[::10, :7] for d in arm])
    by_variance = JointEmbedding(kind, 0.95).fit(q)
    for dimension in (1, 3):
        embedding = JointEmbedding(kind, 0.95, dimension=dimension).fit(q)
        assert embedding.n_components_ == dimension
        assert embedding.transform(q).shape == (len(q), dimension)
        again = JointEmbedding.from_dict(json.loads(json.dumps(embedding.to_dict())))
        np.testing.assert_allclose(again.transform(q[:20]), embedding.transform(q[:20]))
        assert again.dimension == dimension
    # leading coordinates agree with the by-variance embedding's
    two = JointEmbedding(kind, 0.95, dimension=1).fit(q)
    np.testing.assert_allclose(np.abs(two.transform(q[:20])[:, 0]),
                               np.abs(by_variance.transform(q[:20])[:, 0]), atol=1e-9)
    with pytest.raises(ValueError, match="embedding dimension 8: the pca embedding has only 7"
                       if kind == "pca" else "embedding dimension 5000: the kpca embedding"):
        JointEmbedding(kind, dimension=8 if kind == "pca" else 5000).fit(q)
    old = by_variance.to_dict()
    del old["dimension"]  # written before the dimension existed
    assert JointEmbedding.from_dict(old).dimension == 0


def test_jtds_takes_an_embedding_dimension_and_loads_files_without_one(
        arm: DemonstrationSet) -> None:
    model = JTDS(2, embedding="pca", embedding_dimension=2).fit(arm)
    assert model.embedding_.n_components_ == 2 and model.means_.shape == (2, 2)
    data = json.loads(json.dumps(model.to_dict()))
    assert data["embedding_dimension"] == 2
    loaded = JTDS.from_dict(data)
    assert loaded.embedding_dimension == 2
    q = arm[0].positions[::50, :7]
    np.testing.assert_allclose(loaded.velocity(q), model.velocity(q))
    for key in ("embedding_dimension",):  # a model file written before this change
        del data[key]
    del data["fitted_embedding"]["dimension"]
    old = JTDS.from_dict(data)
    assert old.embedding_dimension == 0
    np.testing.assert_allclose(old.velocity(q), model.velocity(q))
    with pytest.raises(ValueError, match="embedding_dimension 2: embedding 'none'"):
        JTDS(2, embedding="none", embedding_dimension=2).fit(arm)
    with pytest.raises(ValueError, match="embedding_dimension must be an integer >= 0"):
        JTDS(2, embedding_dimension=-1).fit(arm)


def test_lfd_fit_takes_the_embedding_dimension_flag(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "jtds.json"
    assert main(["fit", ARM, "--model", "jtds", "--n-components", "2",
                 "--embedding-dimension", "3", "-o", str(path)]) == 0
    data = json.loads(path.read_text())
    assert data["embedding_dimension"] == 3 and len(data["means"][0]) == 3
    capsys.readouterr()
    assert main(["fit", ARM, "--model", "jtds", "--embedding-dimension", "-1"]) == 2
    assert "embedding_dimension must be an integer in [0, 300]" in capsys.readouterr().err
