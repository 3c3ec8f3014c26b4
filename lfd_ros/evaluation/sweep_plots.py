"""Figures of a hyperparameter sweep (:mod:`lfd_ros.evaluation.sweep`), after the
reference paper's Figs. 1–4 (matplotlib with the Agg backend, imported when drawn).

* DMPs (:func:`plot_dtw_and_time`, Fig. 1): mean DTW distance over the demonstrations
  (left axis, log) and rollout and fit time (right axis, log) against the number of RBFs
  (log), the automatic choice marked; :func:`plot_reproductions` (Fig. 2): demonstration 0
  with its reproductions at a few basis counts.
* DS models (:func:`plot_dtw_against_k`, Figs. 3–4): mean DTW distance (log) against K, one
  line per initialisation, the automatic K of each criterion marked (SEDS, GMR: held-out
  reproduction, dotted black; BIC of the EM mixture, dash-dotted red);
  :func:`plot_vector_fields`: the learned fields at the best and the worst K (2-D states
  only).
* Grid sweeps (JT-DS, :func:`plot_grid`): a heat map of the mean test joint-velocity RMSE
  over K × the embedding dimension, and the velocity RMSE, DTW and target error against K,
  one line per embedding dimension, the best setting and the automatic K marked.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from lfd_ros.evaluation.sweep import SettingResult, SweepResult


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(figure: Any, path: Path, bottom: float = 0.0) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.tight_layout(rect=(0.0, bottom, 1.0, 1.0))
    figure.savefig(path, dpi=110)
    _pyplot().close(figure)
    return path


def _bag_names(result: SweepResult) -> str:
    return ", ".join(sorted({Path(d.source.path).name for d in result.demos}))


def _series(result: SweepResult, init: str, column: str, grid: int | None = None
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """x, mean, min and max of ``column`` over the demonstrations, for settings of
    ``init`` (and of the grid value ``grid``) that succeeded."""
    xs, means, lows, highs = [], [], [], []
    for item in result.results:
        if item.setting.init != init or item.setting.grid != grid:
            continue
        values = [row[column] for row in item.rows
                  if not row["error"] and row.get(column) is not None]
        if not values:
            continue
        xs.append(item.setting.value)
        means.append(np.mean(values))
        lows.append(np.min(values))
        highs.append(np.max(values))
    return np.array(xs), np.array(means), np.array(lows), np.array(highs)


def _positive(values: np.ndarray) -> np.ndarray:
    """Values for a log axis: zeros raised to a tiny positive number."""
    return np.maximum(values, 1e-12)


def plot_dtw_and_time(result: SweepResult, path: Path) -> Path:
    """Fig. 1: DTW distance and time against the number of RBFs, all axes log."""
    plt = _pyplot()
    unit = result.state_unit
    x, dtw, low, high = _series(result, "", "dtw")
    figure, axes = plt.subplots(figsize=(8.0, 5.6))
    axes.fill_between(x, _positive(low), _positive(high), color="tab:blue", alpha=0.15,
                      label="DTW, min–max over demonstrations")
    axes.plot(x, _positive(dtw), "o-", color="tab:blue", label="DTW, mean")
    axes.set_xscale("log")
    axes.set_yscale("log")
    axes.set_xlabel("number of RBFs per dimension (n_weights)")
    axes.set_ylabel(f"DTW distance to the demonstration [{unit}]\n(sum over the alignment, "
                    f"paths ≤ {result.config.dtw_samples} samples)", color="tab:blue")
    timing = axes.twinx()
    xr, rollout, _, _ = _series(result, "", "rollout_time_s")
    xf, fit, _, _ = _series(result, "", "fit_time_s")
    timing.plot(xr, _positive(rollout), "s-", color="tab:red", label="rollout time, mean")
    timing.plot(xf, _positive(fit), "^--", color="tab:orange", label="fit time")
    timing.set_yscale("log")
    timing.set_ylabel("time [s]", color="tab:red")
    auto = result.automatic.get("value")
    if auto is not None:
        axes.axvline(auto, color="k", ls=":", lw=1.2,
                     label=f"automatic choice (n_weights=0): {auto}")
    failed = sorted({r.setting.value for r in result.results if r not in result.succeeded()})
    for value in failed:
        axes.axvline(value, color="tab:gray", ls="--", lw=0.8)
    handles = axes.get_legend_handles_labels()
    more = timing.get_legend_handles_labels()
    figure.legend(handles[0] + more[0], handles[1] + more[1], loc="lower center", ncol=3,
                  fontsize=8, frameon=False)
    axes.grid(True, which="major", alpha=0.3)
    axes.set_title(f"{result.spec.model}: DTW and time vs RBFs ({_bag_names(result)}, "
                   f"{len(result.demos)} demonstrations)", fontsize=10)
    return _save(figure, path, bottom=0.1)


def _picked(results: list[SettingResult], count: int) -> list[SettingResult]:
    """Up to ``count`` results spread evenly over the sweep (first and last included)."""
    if len(results) <= count:
        return results
    indices = sorted({round(float(i)) for i in np.linspace(0, len(results) - 1, count)})
    return [results[i] for i in indices]


def plot_reproductions(result: SweepResult, path: Path, count: int = 4) -> Path:
    """Fig. 2: demonstration 0 and its reproductions at ``count`` basis counts; an x–y
    path when the state starts with x, y, else the first dimension against time."""
    plt = _pyplot()
    demo = result.demos[0]
    names = result.demos.names
    planar = names[:2] == ("x", "y")
    unit = "m" if planar else result.state_unit.split(",")[0]
    shown = _picked([r for r in result.succeeded() if r.path is not None], count)
    figure, axes = plt.subplots(figsize=(6.5, 5.5) if planar else (7.5, 4.5))
    colours = plt.cm.viridis(np.linspace(0.0, 0.9, max(1, len(shown))))
    dt = demo.duration / (demo.n_samples - 1)
    if planar:
        axes.plot(demo.positions[:, 0], demo.positions[:, 1], "k-", lw=3, alpha=0.35,
                  label="demonstration 0")
    else:
        axes.plot(demo.times - demo.times[0], demo.positions[:, 0], "k-", lw=3, alpha=0.35,
                  label="demonstration 0")
    for colour, item in zip(colours, shown, strict=False):
        assert item.path is not None
        label = f"{item.setting.value} RBF" + ("s" if item.setting.value > 1 else "")
        if planar:
            axes.plot(item.path[:, 0], item.path[:, 1], "-", color=colour, lw=1.5,
                      label=label)
        else:
            samples = result.results[item.index].rows[0]["samples"] or len(item.path)
            times = np.linspace(0.0, (samples - 1) * dt, len(item.path))
            axes.plot(times, item.path[:, 0], "-", color=colour, lw=1.5, label=label)
    if planar:
        axes.set_xlabel(f"{names[0]} [{unit}]")
        axes.set_ylabel(f"{names[1]} [{unit}]")
        axes.set_aspect("equal", adjustable="datalim")
    else:
        axes.set_xlabel("time [s]")
        axes.set_ylabel(f"{names[0]} [{unit}]")
    axes.legend(loc="best", fontsize=8)
    axes.grid(True, alpha=0.3)
    axes.set_title(f"{result.spec.model}: reproductions of demonstration 0 by number of "
                   f"RBFs ({_bag_names(result)})", fontsize=10)
    return _save(figure, path)


def plot_dtw_against_k(result: SweepResult, path: Path) -> Path:
    """Figs. 3–4: mean DTW distance (log) against K, one line per initialisation."""
    plt = _pyplot()
    unit = result.state_unit
    figure, axes = plt.subplots(figsize=(8.0, 6.2))
    inits = sorted({r.setting.init for r in result.results})
    markers = {"kmeans": "o-", "dbscan": "s-"}
    for init in inits:
        x, dtw, low, high = _series(result, init, "dtw")
        line, = axes.plot(x, _positive(dtw), markers.get(init, "d-"),
                          label=f"init {init or 'default'}: mean DTW")
        axes.fill_between(x, _positive(low), _positive(high), color=line.get_color(),
                          alpha=0.12)
        failed = [r.setting.value for r in result.results
                  if r.setting.init == init and r not in result.succeeded()]
        if failed:
            axes.plot(failed, np.full(len(failed), np.nan), "x", color=line.get_color(),
                      label=f"init {init}: failed at K = {', '.join(map(str, failed))}")
    _mark_automatic_choices(axes, result)
    axes.set_yscale("log")
    values = sorted({r.setting.value for r in result.results})
    axes.set_xticks(values)
    axes.set_xlabel("number of Gaussians K (n_components)")
    axes.set_ylabel(f"DTW distance to the demonstration [{unit}]\n(sum over the alignment, "
                    f"paths ≤ {result.config.dtw_samples} samples)")
    axes.grid(True, which="both", alpha=0.3)
    handles, labels = axes.get_legend_handles_labels()
    figure.legend(handles, labels, loc="lower center", ncol=1, fontsize=8, frameon=False)
    axes.set_title(f"{result.spec.model}: DTW vs K ({_bag_names(result)}, "
                   f"{len(result.demos)} demonstrations; band: min–max)", fontsize=10)
    return _save(figure, path, bottom=min(0.35, 0.03 + 0.032 * len(labels)))


#: Line style of the automatic K of each criterion (``k_selection``) in the DS plots.
_CHOICE_STYLES: dict[str, dict[str, Any]] = {
    "reproduction": {"color": "k", "ls": ":", "lw": 1.4},
    "bic": {"color": "tab:red", "ls": "-.", "lw": 1.2},
}


#: How each criterion is named in the legends.
_CRITERION_NAMES: dict[str, str] = {
    "reproduction": "held-out reproduction (k_selection=reproduction)",
    "bic": "BIC of the EM mixture (k_selection=bic)",
}


def _mark_automatic_choices(axes: Any, result: SweepResult) -> None:
    """A vertical line at the automatic K of each criterion (SEDS, GMR: held-out
    reproduction and BIC; both at one K: one line naming both), or at the one automatic
    choice of a model without criteria."""
    choices = result.automatic_choices or (
        {"": result.automatic} if result.automatic.get("value") is not None else {})
    by_value: dict[int, list[str]] = {}
    for criterion, choice in choices.items():
        if choice.get("value") is not None:
            by_value.setdefault(int(choice["value"]), []).append(criterion)
    for value, criteria in sorted(by_value.items()):
        named = [_CRITERION_NAMES.get(c, c) for c in criteria if c]
        label = (f"automatic K by {' and by '.join(named)}: K = {value}" if named
                 else f"automatic choice (n_components=0): K = {value}")
        style = _CHOICE_STYLES.get(criteria[0], _CHOICE_STYLES["reproduction"])
        axes.axvline(value, label=label, **style)


def best_and_worst(result: SweepResult) -> tuple[SettingResult, SettingResult] | None:
    """The settings with the lowest and the highest mean DTW (None if none succeeded)."""
    scored = [(result.mean(r, "dtw"), r.index, r) for r in result.succeeded()]
    scored = [s for s in scored if math.isfinite(s[0])]
    if not scored:
        return None
    scored.sort(key=lambda s: (s[0], s[1]))
    return scored[0][2], scored[-1][2]


def plot_vector_fields(result: SweepResult, output: Path) -> list[Path]:
    """The learned vector fields at the best and the worst setting (refitted here), via
    :func:`~lfd_ros.evaluation.plotting.plot_planar`; ``[]`` unless the state is 2-D."""
    from lfd_ros.evaluation.plotting import plot_planar
    from lfd_ros.evaluation.rollout import reproduce
    from lfd_ros.evaluation.sweep import fit_setting

    if result.demos.n_dims != 2:
        return []
    pair = best_and_worst(result)
    if pair is None:
        return []
    paths = []
    for name, item in zip(("best", "worst"), pair, strict=True):
        model, _ = fit_setting(result.spec.model, result.config.hyperparameters,
                               item.setting, result.demos, result.config.random_state)
        demo = result.demos[0]
        _, reproduction, _ = reproduce(model, demo.start,
                                       demo.duration / (demo.n_samples - 1),
                                       max_duration=3.0 * demo.duration)
        title = (f"{name} {item.setting.label('K')}: mean DTW "
                 f"{result.mean(item, 'dtw'):.3g} {result.state_unit}")
        paths.append(plot_planar(output / f"vector_field_{name}.png", result.demos,
                                 reproduction, model, title=title))
    return paths


def _grid_label(result: SweepResult, grid: int) -> str:
    """``d = 2`` or ``by variance (m = 4)`` for a value of the grid's second parameter."""
    if grid:
        return f"d = {grid}"
    coordinates = sorted({row["embedding_coordinates"] for r in result.results
                          if r.setting.grid == 0 for row in r.rows
                          if row.get("embedding_coordinates") is not None})
    shown = ", ".join(map(str, coordinates)) if coordinates else "?"
    return f"d = 0: {result.spec.grid_zero} (m = {shown})"


def plot_grid(result: SweepResult, path: Path) -> Path:
    """A grid sweep (JT-DS): the mean test velocity RMSE over K × the embedding dimension
    as a heat map, and velocity RMSE, DTW and target error against K, one line per
    embedding dimension (band: min–max over the test demonstrations); the best setting
    (lowest mean velocity RMSE) starred, the automatic K dotted."""
    plt = _pyplot()
    spec, unit = result.spec, result.state_unit
    ks = sorted({r.setting.value for r in result.results})
    grids = list(dict.fromkeys(r.setting.grid for r in result.results))
    grids = sorted(g for g in grids if g) + [g for g in grids if g == 0]  # "by variance" last
    figure, axes = plt.subplots(2, 2, figsize=(11.0, 8.4))
    heat = np.full((len(grids), len(ks)), np.nan)
    for item in result.succeeded():
        heat[grids.index(item.setting.grid), ks.index(item.setting.value)] = result.mean(
            item, "velocity_rmse")
    ax = axes[0, 0]
    image = ax.imshow(heat, origin="lower", aspect="auto", cmap="viridis_r")
    figure.colorbar(image, ax=ax, label=f"mean test velocity RMSE [{unit}/s]")
    for (row, column), value in np.ndenumerate(heat):
        ax.text(column, row, "failed" if np.isnan(value) else f"{value:.3g}", ha="center",
                va="center", fontsize=7, color="w" if np.isnan(value) else "k",
                bbox={"facecolor": "white", "alpha": 0.6, "lw": 0, "pad": 1})
    ax.set_xticks(range(len(ks)), [str(k) for k in ks])
    ax.set_yticks(range(len(grids)), [str(g) if g else "var" for g in grids])
    ax.set_xlabel(f"number of Gaussians K ({spec.parameter})")
    ax.set_ylabel(f"embedding dimension d ({spec.grid_parameter})")
    best = result.best()
    if best is not None:
        ax.plot(ks.index(best[spec.parameter]), grids.index(best[spec.grid_parameter]),
                "*", color="tab:red", ms=16, mfc="none", mew=1.5)
    panels = ((axes[0, 1], "velocity_rmse", f"test joint-velocity RMSE [{unit}/s]", False),
              (axes[1, 0], "dtw", f"DTW of the rollout to the test demonstration [{unit}]",
               True),
              (axes[1, 1], "target_error", "task-space target error of the rollout [m]",
               True))
    colours = plt.cm.viridis(np.linspace(0.0, 0.85, max(1, len(grids))))
    auto = result.automatic.get("value")
    for ax, column, label, log in panels:
        for colour, grid in zip(colours, grids, strict=True):
            x, mean, low, high = _series(result, "", column, grid)
            ax.plot(x, _positive(mean) if log else mean, "o-" if grid else "s--",
                    color=colour, label=_grid_label(result, grid))
            ax.fill_between(x, _positive(low) if log else low,
                            _positive(high) if log else high, color=colour, alpha=0.1)
        if best is not None:
            ax.plot(best[spec.parameter], _positive(np.array(best[column])) if log
                    else best[column], "*", color="tab:red", ms=14,
                    label=f"best: K = {best[spec.parameter]}, d = "
                    f"{best[spec.grid_parameter]}")
        if auto is not None:
            ax.axvline(auto, color="k", ls=":", lw=1.2,
                       label=f"automatic K ({spec.parameter}=0): {auto}")
        if log:
            ax.set_yscale("log")
        ax.set_xticks(ks)
        ax.set_xlabel(f"number of Gaussians K ({spec.parameter})")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    figure.legend(*axes[0, 1].get_legend_handles_labels(), loc="lower center", ncol=4,
                  fontsize=8, frameon=False)
    train, test = _split(result)
    figure.suptitle(f"{spec.model}: K × embedding dimension ({_bag_names(result)}; fitted "
                    f"on demonstrations {train}, scored on {test})", fontsize=10)
    return _save(figure, path, bottom=0.07)


def _split(result: SweepResult) -> tuple[list[int], list[int]]:
    from lfd_ros.evaluation.sweep import split_demonstrations

    train, test = split_demonstrations(len(result.demos), result.spec.test_fraction)
    return list(train), list(test)


def plot_sweep(result: SweepResult, output: Path) -> list[Path]:
    """Every figure of the sweep's model type into ``output``; returns their paths."""
    if not result.succeeded():
        return []
    if result.spec.grid_parameter:
        return [plot_grid(result, output / "grid.png")]
    if result.spec.dynamical_system:
        return [plot_dtw_against_k(result, output / "dtw_vs_k.png"),
                *plot_vector_fields(result, output)]
    return [plot_dtw_and_time(result, output / "dtw_rollout_time.png"),
            plot_reproductions(result, output / "reproductions.png")]
