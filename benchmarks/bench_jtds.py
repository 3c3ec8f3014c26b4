"""JT-DS beside joint-space SEDS and a joint-space DMP on the bundled ``reach_7dof`` bag
(benchmark, not a test), in one run.

    .venv/bin/python benchmarks/bench_jtds.py [--repeats 3] [--horizon 60] [--json out.json]

The bag (``lfd generate-bags``): 10 kinesthetic-like Panda reaches, 7 arm joints at 100 Hz,
every one ending with the flange at one point x* (``REACH_7DOF_TARGET``) in its own
null-space posture. Split by demonstration: the first 6 train, the last 4 test.

Fitting, per model type, as ``lfd fit`` does (:mod:`lfd_ros.pipeline`): the registry's
preprocessing for the type (``Preprocessing()`` — resample to 100 Hz, smooth, differentiate,
trim still ends — and, for SEDS, ``shift_to="mean"``: a joint-space DS needs one joint
target, so each training demonstration is translated onto the mean final posture), applied
to the training demonstrations only, then the registry's fitter. Rows: JT-DS with K by
held-out reproduction (``n_components`` 0, as docs/jtds.md fits it), and with a larger
certificate floor ``synergy_epsilon`` (``--epsilons``); SEDS with the registry's default
K = 5, with K by BIC (``n_components`` 0) and with K = 1; the DMP with the registry's default
50 basis functions and with the DTW-elbow choice (``n_weights`` 0). Fit time: the fitter's
call alone (what ``FitResult.fit_time_s`` reports), median of ``--repeats``.

Metrics:

* **velocity RMSE** (rad/s), ``sqrt(mean over samples and joints of (q̇_model − q̇_demo)²)``
  on the 4 test demonstrations, each preprocessed by ``Preprocessing()`` (no shift: a run
  does not know where a demonstration would have ended) and thinned to 25 Hz (the first
  sample of every 40 ms slot and the last, JT-DS's own fitting rate). State-feedback
  models (JT-DS, SEDS): the model's velocity at the test positions (JT-DS with x*, SEDS with
  its joint target; also, in parentheses, with each test demonstration translated to end at
  that target, the shift its training data had). DMP: its open-loop rollout from the test
  demonstration's first posture
  to that demonstration's own final posture (an oracle goal, in the DMP's favour) with
  τ = its duration, sampled at the test times (time-aligned);
* **closed-loop rollouts** from the 4 test starts and from 20 unseen random starts drawn
  uniformly inside the joint limits (seed 0): ``runner.step(q, dt)`` with dt = 10 ms and
  ``q ← result.position`` (a perfectly tracking robot), until ``--horizon`` s or until the
  commanded speed stays below 1e-6 rad/s after the first second. JT-DS is given x*;
  SEDS and the DMP the joint-space goal, the mean final posture of the training
  demonstrations (they cannot take a Cartesian one). **target error**: ‖H(q_final) − x*‖,
  m, at the end of the rollout; **within 1 mm**: the rollouts that end within 1 mm of x*,
  and the time from which they stay there; **left the limits**: rollouts that left the
  joint limits at some tick (the runners do not know them);
* **posture distance** (rad), rollouts from the test starts: the rollout's path resampled
  at 200 points equally spaced in joint-space arc length, each point's Euclidean distance
  to the nearest sample of that test demonstration, averaged (so time spent at rest does
  not count), then averaged over the 4;
* **step time**: median over ``--repeats`` of the median of 2000 ``runner.step`` calls on
  one 7-joint state (the first test start), µs.

BLAS is pinned to one thread.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from lfd_ros.data import example_bags  # noqa: E402
from lfd_ros.data.demonstration import DemonstrationSet  # noqa: E402
from lfd_ros.data.preprocessing import Preprocessing, preprocess  # noqa: E402
from lfd_ros.data.synthetic import REACH_7DOF_TARGET  # noqa: E402
from lfd_ros.kinematics import load_chain  # noqa: E402
from lfd_ros.models import registry  # noqa: E402
from lfd_ros.models.base import MotionModel  # noqa: E402

BAG = "reach_7dof"
N_TRAIN = 6
DT = 0.01
REACHED = 1e-3  # m
THIN_HZ = 25.0
N_RANDOM = 20
CHAIN = load_chain("panda")


def split() -> tuple[DemonstrationSet, DemonstrationSet]:
    """The bag's demonstrations (7 arm joints): the first ``N_TRAIN`` and the rest."""
    example = next(e for e in example_bags.EXAMPLES if e.name == BAG)
    demos = list(example.read())
    return DemonstrationSet(demos[:N_TRAIN]), DemonstrationSet(demos[N_TRAIN:])


def type_preprocessing(model_type: registry.ModelType) -> Preprocessing:
    """The preprocessing :func:`lfd_ros.pipeline.read` applies for ``model_type``."""
    preprocessing = Preprocessing()
    if model_type.common_target:
        preprocessing = dataclasses.replace(preprocessing, shift_to="mean")
    if model_type.preprocessing:
        preprocessing = dataclasses.replace(preprocessing, **dict(model_type.preprocessing))
    return preprocessing


def fit(name: str, given: dict[str, Any], train: DemonstrationSet
        ) -> tuple[MotionModel, dict[str, Any], float]:
    """The fitted model, the fitter's details and the fit time (the fitter alone), s."""
    model_type = registry.get(name)
    demos = preprocess(train, type_preprocessing(model_type))
    hyperparameters = registry.validate_hyperparameters(name, given)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        started = time.perf_counter()
        model, details = model_type.fitter(model_type, dict(hyperparameters), demos, 0)
        seconds = time.perf_counter() - started
    details = {**details, "warnings": sorted({str(w.message)[:90] for w in caught})}
    return model, details, seconds


def thinned(demo: Any) -> np.ndarray:
    """Indices of the first sample of every 1/THIN_HZ slot, and the last."""
    slot = np.floor((demo.times - demo.times[0]) * THIN_HZ)
    keep = np.flatnonzero(np.diff(slot, prepend=-1.0) > 0)
    return np.union1d(keep, [demo.n_samples - 1])


def velocity_rmse(name: str, model: Any, test: DemonstrationSet, shift: bool = False
                  ) -> float:
    """Joint-velocity RMSE on the test demonstrations (module docstring), rad/s; with
    ``shift`` (SEDS) each test demonstration is first translated to end at the model's
    joint target."""
    errors = []
    for demo in preprocess(test, Preprocessing()):
        keep = thinned(demo)
        q, recorded = demo.positions[keep], demo.velocities[keep]
        if shift:
            q = q + model.target_ - demo.goal
        if name == "jtds":
            predicted = model.velocity(q, np.asarray(REACH_7DOF_TARGET))
        elif name == "seds":
            predicted = model.velocity_field(q)
        else:
            rollout = model.rollout(demo.times - demo.times[0], start=demo.start,
                                    goal=demo.goal, tau=demo.duration)
            predicted = rollout.velocities[keep]
        errors.append(predicted - recorded)
    return float(np.sqrt(np.mean(np.concatenate(errors) ** 2)))


def rollout(name: str, model: Any, start: np.ndarray, horizon: float
            ) -> tuple[np.ndarray, float | None, bool]:
    """The closed-loop path (T, 7) from ``start``, the time from which it stays within
    1 mm of x* (None: not at the end) and whether it left the joint limits."""
    runner = model.runner()
    target = np.asarray(REACH_7DOF_TARGET)
    if name == "jtds":
        runner.set_goal(target)
    elif name == "dmp":
        runner.start(start)  # to the model's goal: the mean final posture
    q = np.asarray(start, dtype=float).copy()
    path, left = [q], False
    for tick in range(round(horizon / DT)):
        result = runner.step(q, DT)
        q = np.asarray(result.position, dtype=float)
        path.append(q)
        left = left or bool(np.any((q < CHAIN.lower) | (q > CHAIN.upper)))
        if tick * DT >= 1.0 and np.linalg.norm(result.velocity) < 1e-6:
            break
    positions = np.array(path)
    outside = np.flatnonzero(np.linalg.norm(CHAIN.position(positions) - target, axis=1)
                             > REACHED)
    if outside.size and outside[-1] == len(path) - 1:
        return positions, None, left
    return positions, (outside[-1] + 1 if outside.size else 0) * DT, left


def posture_distance(path: np.ndarray, demo: Any) -> float:
    """Mean distance of the path (resampled by arc length) to the demonstration, rad."""
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    if arc[-1] <= 0:
        points = path[:1]
    else:
        grid = np.linspace(0.0, arc[-1], 200)
        points = np.column_stack([np.interp(grid, arc, path[:, j])
                                  for j in range(path.shape[1])])
    distances = np.linalg.norm(points[:, None, :] - demo.positions[None, :, :], axis=2)
    return float(distances.min(axis=1).mean())


def step_time(name: str, model: Any, state: np.ndarray, repeats: int) -> float:
    """Median µs of one ``runner.step`` on one state."""
    medians = []
    for _ in range(repeats):
        runner = model.runner()
        if name == "dmp":
            runner.start(state)
        times = np.empty(2000)
        for k in range(times.size):
            started = time.perf_counter()
            runner.step(state, DT)
            times[k] = time.perf_counter() - started
        medians.append(np.median(times))
    return float(np.median(medians)) * 1e6


def median_fit_time(call: Callable[[], float], repeats: int) -> float:
    return float(np.median([call() for _ in range(repeats)]))


def evaluate(label: str, name: str, given: dict[str, Any], train: DemonstrationSet,
             test: DemonstrationSet, starts: np.ndarray, args: argparse.Namespace
             ) -> dict[str, Any]:
    model, details, first = fit(name, given, train)
    seconds = median_fit_time(lambda: fit(name, given, train)[2], args.repeats - 1) \
        if args.repeats > 1 else first
    row: dict[str, Any] = {"model": label, "type": name, "hyperparameters": given,
                           "details": details, "fit_s": seconds,
                           "velocity_rmse": velocity_rmse(name, model, test)}
    if name == "seds":
        row["velocity_rmse_shifted"] = velocity_rmse(name, model, test, shift=True)
    if name == "jtds":
        row["certified"] = bool(model.min_eigenvalue_ >= model.epsilon * (1 - 1e-9))
        row["K"] = int(model.n_components_)
    target = np.asarray(REACH_7DOF_TARGET)
    for group, group_starts in (("test", starts[: len(test)]), ("random", starts[len(test):])):
        errors, times, left, distances = [], [], 0, []
        for index, start in enumerate(group_starts):
            path, reached, out = rollout(name, model, start, args.horizon)
            errors.append(float(np.linalg.norm(CHAIN.position(path[-1]) - target)))
            times.append(reached)
            left += out
            if group == "test":
                distances.append(posture_distance(path, test[index]))
        row[group] = {"target_error": errors, "reach_time": times, "left_limits": left}
        if distances:
            row["posture_distance"] = float(np.mean(distances))
    row["step_us"] = step_time(name, model, starts[0], args.repeats)
    return row


def reach_text(times: list[float | None], horizon: float) -> str:
    done = [t for t in times if t is not None]
    if not done:
        return f"0/{len(times)} in {horizon:g} s"
    text = f"{len(done)}/{len(times)}, median {np.median(done):.1f} s, max {max(done):.1f} s"
    return text if len(done) == len(times) else text + f" (rest not in {horizon:g} s)"


def error_text(errors: list[float]) -> str:
    return f"{np.median(errors) * 1e3:.3g} / {max(errors) * 1e3:.3g}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--horizon", type=float, default=60.0, help="rollout length, s")
    parser.add_argument("--epsilons", default="3",
                        help="comma-separated synergy_epsilon values of extra JT-DS rows")
    parser.add_argument("--json", type=Path, help="also write the rows here")
    args = parser.parse_args()
    train, test = split()
    rng = np.random.default_rng(0)
    starts = np.vstack([np.array([d.start for d in test]),
                        rng.uniform(CHAIN.lower, CHAIN.upper, (N_RANDOM, CHAIN.n_joints))])
    runs = [("JT-DS, K auto", "jtds", {"n_components": 0})]
    runs += [(f"JT-DS, K auto, ε={float(e):g}", "jtds",
              {"n_components": 0, "synergy_epsilon": float(e)})
             for e in args.epsilons.split(",") if e.strip()]
    runs += [("SEDS, K=5 (default)", "seds", {}),
             ("SEDS, K auto (BIC)", "seds", {"n_components": 0, "k_selection": "bic"}),
             ("SEDS, K=1", "seds", {"n_components": 1}),
             ("DMP, 50 (default)", "dmp", {}),
             ("DMP, auto (DTW)", "dmp", {"n_weights": 0})]
    print(f"{BAG}: {len(train)} train / {len(test)} test demonstrations, "
          f"{N_RANDOM} random starts; {os.cpu_count()} cores; medians of {args.repeats}; "
          f"rollouts dt = {DT * 1e3:g} ms up to {args.horizon:g} s\n")
    rows = []
    for label, name, given in runs:
        row = evaluate(label, name, given, train, test, starts, args)
        rows.append(row)
        chosen_text = {k: v for k, v in row["details"].items()
                       if k.endswith("_selected")}
        print(f"{label}: fit {row['fit_s']:.2f} s {chosen_text or given} "
              f"{'; '.join(row['details']['warnings'])}", flush=True)
    print()
    print("| model | velocity RMSE, rad/s | target error, mm (test) | within 1 mm (test) | "
          "target error, mm (random) | within 1 mm (random) | left the limits (test, "
          "random) | posture distance, rad | fit, s | step, µs |")
    print("|" + " --- |" * 10)
    for row in rows:
        rmse = f"{row['velocity_rmse']:.3f}"
        if "velocity_rmse_shifted" in row:
            rmse += f" ({row['velocity_rmse_shifted']:.3f} shifted)"
        print(f"| {row['model']} | {rmse} | {error_text(row['test']['target_error'])} | "
              f"{reach_text(row['test']['reach_time'], args.horizon)} | "
              f"{error_text(row['random']['target_error'])} | "
              f"{reach_text(row['random']['reach_time'], args.horizon)} | "
              f"{row['test']['left_limits']}/{len(test)}, "
              f"{row['random']['left_limits']}/{N_RANDOM} | {row['posture_distance']:.3f} | "
              f"{row['fit_s']:.2f} | {row['step_us']:.1f} |")
    print("\ntarget error: median / max over the starts; within 1 mm: the rollouts that end "
          "within 1 mm of x*, and when they entered it for good")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1, default=str))


if __name__ == "__main__":
    main()
