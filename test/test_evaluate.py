"""``lfd evaluate``: hyperparameter sweeps, their CSV/JSON/PNG outputs and bad ranges."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lfd_ros.cli import main
from lfd_ros.data import bags
from lfd_ros.data import conversions as conv
from lfd_ros.data.example_bags import bundled_bags_dir
from lfd_ros.evaluation import sweep

PLANAR = ["--topic", "/stylus/point", "--dims", "x", "y"]


def read_outputs(folder: Path) -> tuple[list[str], list[dict[str, str]], dict[str, Any]]:
    with (folder / "sweep.csv").open() as stream:
        reader = csv.reader(stream)
        header = next(reader)
        rows = [dict(zip(header, row, strict=True)) for row in reader]
    document = json.loads((folder / "sweep.json").read_text())
    return header, rows, document


def write_planar_bag(path: Path, n_demos: int = 2, samples: int = 60) -> Path:
    """A small user bag: ``n_demos`` planar arcs on /pen/point, 50 Hz, split by gaps."""
    start = 10.0
    with bags.BagWriter(path, overwrite=True) as bag:
        for number in range(n_demos):
            s = np.linspace(0.0, 1.0, samples)
            smooth = 3 * s**2 - 2 * s**3
            radius = 0.05 + 0.005 * number
            angle = np.pi * (1.0 - smooth)
            xyz = np.column_stack([radius * np.cos(angle) + radius, radius * np.sin(angle),
                                   np.zeros(samples)])
            for k, point in enumerate(xyz):
                t = start + k / 50.0
                bag.write("/pen/point", conv.POINT_STAMPED,
                          conv.make_point_stamped(bag.types, t, "table", point), t)
            start += samples / 50.0 + 2.0
    return path


@pytest.fixture(scope="module")
def dmp_sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    output = tmp_path_factory.mktemp("evaluate_dmp")
    code = main(["evaluate", "dmp", str(bundled_bags_dir() / "planar_c_shape"), *PLANAR,
                 "--n-weights", "1:50", "--points", "5", "--jobs", "1", "-o", str(output)])
    assert code == 0
    return output


def test_dmp_sweep_writes_csv_json_and_plots_with_units(dmp_sweep: Path) -> None:
    header, rows, document = read_outputs(dmp_sweep)
    for name in ("sweep.csv", "sweep.json", "dtw_rollout_time.png", "reproductions.png"):
        assert (dmp_sweep / name).stat().st_size > 0, name
    assert header == [
        "model", "bag", "topic", "demonstration [1]", "n_weights [1]", "fit_time_s [s]",
        "rollout_time_s [s]", "reached", "samples [1]", "dtw [m]", "dtw_per_sample [m]",
        "dtw_fast [m]", "error"]
    assert document["columns"] == [h.split(" [")[0] for h in header]
    assert document["units"]["dtw"] == "m" and document["units"]["fit_time_s"] == "s"
    values = document["values"]
    assert values == [1, 3, 7, 19, 50]  # round(geomspace(1, 50, 5))
    n_demos = document["demonstrations"]
    assert n_demos == 7  # planar_c_shape
    assert len(rows) == len(document["rows"]) == len(values) * n_demos  # setting × demo
    assert [(r["n_weights"], r["demonstration"]) for r in document["rows"]] == [
        (v, d) for v in values for d in range(n_demos)]
    assert all(r["error"] == "" for r in rows)
    mean = {v: np.mean([r["dtw"] for r in document["rows"] if r["n_weights"] == v])
            for v in values}
    assert mean[50] < 0.5 * mean[1]  # more RBFs reproduce the C better
    for row in document["rows"]:
        assert row["dtw"] > 0 and row["fit_time_s"] > 0 and row["rollout_time_s"] > 0
        assert row["dtw_fast"] >= row["dtw"] - 1e-9  # FastDTW bounds exact DTW from above
        assert row["dtw_per_sample"] == pytest.approx(row["dtw"] / 200, rel=0.3)


def test_dmp_sweep_records_the_automatic_choice(dmp_sweep: Path) -> None:
    _, _, document = read_outputs(dmp_sweep)
    automatic = document["automatic"]
    assert automatic["parameter"] == "n_weights" and automatic["rule"] == "DTW elbow"
    assert isinstance(automatic["value"], int) and automatic["value"] >= 1
    assert automatic["error"] == ""


def test_seds_sweep_over_k_and_both_initialisations(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["evaluate", "seds", str(bundled_bags_dir() / "planar_c_shape"), *PLANAR,
                 "--k", "1:3", "--init", "kmeans", "dbscan", "--jobs", "1", "--no-automatic",
                 "-o", str(tmp_path)])
    assert code == 0
    header, rows, document = read_outputs(tmp_path)
    for column in ("velocity_rmse [m/s]", "edot [1]", "swept_error_area [m²]", "bic [1]",
                   "certificate_max_eigenvalue [1/s]", "certified", "init", "error"):
        assert column in header
    assert {(r["init"], r["n_components"]) for r in document["rows"]} == {
        (init, k) for init in ("kmeans", "dbscan") for k in (1, 2, 3)}
    assert len(rows) == 2 * 3 * 7
    for row in document["rows"]:
        assert row["error"] == ""
        for column in ("dtw", "velocity_rmse", "edot", "swept_error_area", "bic",
                       "certificate_max_eigenvalue"):
            assert math.isfinite(row[column]), column
        assert row["certified"] is True and row["certificate_max_eigenvalue"] < 0
    assert (tmp_path / "dtw_vs_k.png").exists()
    assert (tmp_path / "vector_field_best.png").exists()
    assert (tmp_path / "vector_field_worst.png").exists()
    out = capsys.readouterr().out
    assert "n_components=3 init=dbscan" in out and "automatic choice: none" in out


def test_lpvds_sweep_fits_the_em_mixture_at_each_k_and_every_fit_is_certified(
        tmp_path: Path) -> None:
    code = main(["evaluate", "lpvds", str(bundled_bags_dir() / "planar_c_shape"), *PLANAR,
                 "--k", "2:4", "--jobs", "1", "-o", str(tmp_path)])
    assert code == 0
    _, rows, document = read_outputs(tmp_path)
    assert len(rows) == 3 * 7
    assert {r["n_components"] for r in document["rows"]} == {2, 3, 4}
    for row in document["rows"]:
        assert row["error"] == ""
        assert row["certified"] is True and row["certificate_max_eigenvalue"] < 0
        assert math.isfinite(row["velocity_rmse"]) and math.isfinite(row["edot"])
    automatic = document["automatic"]
    assert automatic["error"] == "" and automatic["value"] in range(2, 17)
    assert "held-out reproduction" in automatic["rule"]


@pytest.fixture(scope="module")
def seds_sweep(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """``lfd evaluate seds`` on the C shape over its default K = 1 … 12 (k-means), with the
    automatic choices: the output folder and what it printed."""
    output = tmp_path_factory.mktemp("evaluate_seds")
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(["evaluate", "seds", str(bundled_bags_dir() / "planar_c_shape"), *PLANAR,
                     "--k", "1:12", "--init", "kmeans", "--jobs", "2", "-q",
                     "-o", str(output)])
    assert code == 0
    return output, printed.getvalue()


def _mean_dtw_by_k(document: dict[str, Any]) -> dict[int, float]:
    return {k: float(np.mean([r["dtw"] for r in document["rows"]
                              if r["n_components"] == k and not r["error"]]))
            for k in document["values"]}


def test_seds_automatic_k_lands_near_the_sweeps_lowest_dtw(
        seds_sweep: tuple[Path, str]) -> None:
    _, _, document = read_outputs(seds_sweep[0])
    choices = document["automatic_choices"]
    # n_components = 0 of lfd fit (k_selection: reproduction, the default) is the choice
    assert document["automatic"] == choices["reproduction"]
    assert choices["reproduction"]["error"] == ""
    chosen = choices["reproduction"]["value"]
    dtw = _mean_dtw_by_k(document)
    assert dtw[chosen] <= 1.10 * min(dtw.values()), (chosen, dtw)


def test_seds_sweep_marks_the_k_of_both_criteria(seds_sweep: tuple[Path, str]) -> None:
    output, printed = seds_sweep
    _, _, document = read_outputs(output)
    choices = document["automatic_choices"]
    assert list(choices) == ["reproduction", "bic"]
    assert "held-out reproduction" in choices["reproduction"]["rule"]
    assert "BIC of the EM mixture" in choices["bic"]["rule"]
    by_bic = choices["bic"]["value"]
    assert isinstance(by_bic, int) and 3 <= by_bic <= 12 and choices["bic"]["error"] == ""
    dtw = _mean_dtw_by_k(document)
    lines = printed.splitlines()
    assert "K chosen by" in lines[1]
    for criterion, choice in choices.items():
        row = next(line for line in lines
                   if line.startswith(f"n_components={choice['value']} init=kmeans "))
        assert criterion in row, row  # the mark (no setting's label names a criterion)
        footer = next(line for line in lines if f"k_selection={criterion}:" in line)
        assert footer.startswith("automatic choice (n_components = 0, ")
        assert f"): {choice['value']}; its mean DTW here {dtw[choice['value']]:.4g} m" in footer
    unmarked = [line for line in lines if line.startswith("n_components=")
                and not any(f"n_components={c['value']} " in line for c in choices.values())]
    assert unmarked and not any("reproduction" in line or "bic" in line for line in unmarked)
    assert (output / "dtw_vs_k.png").stat().st_size > 0


def test_a_failing_setting_is_recorded_and_the_sweep_goes_on(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real = sweep.fit_setting

    def failing(model: str, hyperparameters: Any, setting: sweep.Setting, *args: Any,
                **kwargs: Any) -> Any:
        if setting.value == 3:
            raise MemoryError("cannot allocate the design matrix")
        return real(model, hyperparameters, setting, *args, **kwargs)

    monkeypatch.setattr(sweep, "fit_setting", failing)
    code = main(["evaluate", "dmp", str(bundled_bags_dir() / "planar_c_shape"), *PLANAR,
                 "--n-weights", "1:7", "--points", "3", "--jobs", "1", "--no-automatic",
                 "-o", str(tmp_path)])
    assert code == 0  # at least one setting worked
    _, rows, document = read_outputs(tmp_path)
    failed = [r for r in document["rows"] if r["n_weights"] == 3]
    assert failed and all(r["error"] == "fit failed: MemoryError: cannot allocate the "
                          "design matrix" for r in failed)
    assert all(r["dtw"] is None for r in failed)
    assert all(r["error"] == "" and r["dtw"] > 0 for r in document["rows"]
               if r["n_weights"] != 3)
    assert {r["n_weights"] for r in document["rows"]} == {1, 3, 7}
    assert all(r["dtw [m]"] == "" for r in rows if r["n_weights [1]"] == "3")


def test_too_many_components_for_a_tiny_user_bag_fails_only_that_setting(
        tmp_path: Path) -> None:
    bag = write_planar_bag(tmp_path / "tiny", n_demos=1, samples=8)
    output = tmp_path / "out"
    code = main(["evaluate", "gmr", str(bag), "--dims", "x", "y", "--resample-hz", "0",
                 "--smooth-window", "0", "--trim-threshold", "0", "--k", "1:12",
                 "--jobs", "2", "-o", str(output)])
    _, _, document = read_outputs(output)
    errors = {r["n_components"]: r["error"] for r in document["rows"]}
    assert errors[1] == "" and code == 0
    assert errors[12] == ("fit failed: ValueError: n_components=12 is larger than the 9 "
                          "samples available for fitting")


def test_every_setting_failing_exits_1(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    def failing(*args: Any, **kwargs: Any) -> Any:
        raise ValueError("no")

    monkeypatch.setattr(sweep, "fit_setting", failing)
    code = main(["evaluate", "dmp", str(bundled_bags_dir() / "planar_c_shape"), *PLANAR,
                 "--n-weights", "2:4", "--points", "2", "--jobs", "1", "--no-automatic",
                 "-o", str(tmp_path)])
    assert code == 1
    assert "every setting failed" in capsys.readouterr().err
    assert (tmp_path / "sweep.csv").exists()


def test_a_users_bag_given_by_path(tmp_path: Path) -> None:
    bag = write_planar_bag(tmp_path / "my_bag", n_demos=2)
    output = tmp_path / "evaluate"
    assert main(["evaluate", "dmp", str(bag), "--topic", "/pen/point", "--dims", "x", "y",
                 "--n-weights", "2:20", "--points", "3", "--jobs", "1",
                 "-o", str(output)]) == 0
    _, rows, document = read_outputs(output)
    assert len(rows) == 3 * 2 and document["names"] == ["x", "y"]
    assert {r["bag"] for r in rows} == {str(bag)} and {r["topic"] for r in rows} == {
        "/pen/point"}


@pytest.mark.parametrize(("args", "flag"), [
    (["dmp", "--n-weights", "0:10"], "--n-weights"),
    (["dmp", "--n-weights", "0"], "--n-weights"),
    (["dmp", "--n-weights", "-3"], "--n-weights"),
    (["dmp", "--n-weights", "5:2"], "--n-weights"),
    (["dmp", "--n-weights", "2.5"], "--n-weights"),
    (["dmp", "--n-weights", "1:2.5"], "--n-weights"),
    (["dmp", "--n-weights", "1:200000"], "--n-weights"),
    (["dmp", "--n-weights", "1:10", "--points", "0"], "--points"),
    (["dmp", "--n-weights", "1:10", "--points", "2.5"], "--points"),
    (["seds", "--k", "0:3"], "--k"),
    (["seds", "--k", "-3"], "--k"),
    (["seds", "--k", "5:2"], "--k"),
    (["seds", "--k", "2.5"], "--k"),
    (["seds", "--k", "1:200000"], "--k"),
    (["seds", "--n-weights", "1:10"], "--n-weights"),
    (["dmp", "--k", "1:3"], "--k"),
    (["dmp", "--init", "kmeans"], "--init"),
    (["dmp", "--jobs", "0"], "--jobs"),
])
def test_bad_ranges_are_one_line_and_exit_2(args: list[str], flag: str,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    model, *rest = args
    argv = ["evaluate", model, str(bundled_bags_dir() / "planar_c_shape"), *rest]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"lfd: error: {flag}: ") and err.count("\n") == 1, err


def test_sweep_values_are_log_spaced_unique_integers() -> None:
    dmp = sweep.spec("dmp")
    values = sweep.sweep_values(dmp, 1, 100_000, 25)
    assert values[0] == 1 and values[-1] == 100_000
    assert list(values) == sorted(set(values)) and len(values) <= 25
    assert sweep.sweep_values(sweep.spec("seds"), 2, 5, 25) == (2, 3, 4, 5)
    assert dmp.bounds() == (1, 100_000)
    assert sweep.spec("seds").bounds() == (1, 100)


def test_rows_do_not_depend_on_the_number_of_jobs(tmp_path: Path) -> None:
    results = []
    for jobs in ("1", "2"):
        output = tmp_path / jobs
        assert main(["evaluate", "dmp", str(bundled_bags_dir() / "planar_c_shape"), *PLANAR,
                     "--n-weights", "2:30", "--points", "4", "--jobs", jobs, "-q",
                     "-o", str(output)]) == 0
        _, _, document = read_outputs(output)
        results.append([(r["n_weights"], r["demonstration"], r["dtw"], r["samples"])
                        for r in document["rows"]])
        assert document["jobs"] == int(jobs)
    assert results[0] == results[1]
