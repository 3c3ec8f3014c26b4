"""Side-by-side benchmark of lfd_ros.models.dmp.DMP against movement_primitives and pydmps.

Run (benchmark-only dependencies in benchmarks/requirements.txt)::

    pip install -r benchmarks/requirements.txt
    python benchmarks/bench_dmp.py            # full run (≈ 2 min on 2 cores)
    python benchmarks/bench_dmp.py --quick    # fewer repeats

Workload: a 2-D curve, 1001 samples at dt = 1 ms (τ = 1 s), starting and ending at rest.
For n_weights ∈ {10, 50, 100, 500}, medians over repeats of: fit time, 1000-step rollout
time, per-step time of the online step (each library's own step call), RMSE on the
demonstration's own time grid (sample k at t = k·dt), and the largest acceleration before
and after a goal change at t = 0.5 s. Then NaN/inf checks over the number of weights, the
drift after τ and a dimension whose goal equals its start. BLAS is pinned to one thread
for all libraries (environment variables before numpy is imported, and threadpoolctl).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
             "BLIS_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import gc  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from lfd_ros.models.dmp import DMP  # noqa: E402

try:
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover - optional
    threadpool_limits = None

try:
    from movement_primitives.dmp import DMP as MPDMP
except ImportError:  # pragma: no cover - optional
    MPDMP = None

try:
    from pydmps.dmp_discrete import DMPs_discrete
except ImportError:  # pragma: no cover - optional
    DMPs_discrete = None

DT = 1e-3
N_SAMPLES = 1001
GOAL_CHANGE_T = 0.5
GOAL_SHIFT = np.array([0.2, -0.2])


def curve(n: int = N_SAMPLES, dt: float = DT, flat_goal: bool = False) -> tuple[
    np.ndarray, np.ndarray
]:
    """Times (n,) and positions (n, 2): minimum-jerk timing, at rest at both ends."""
    t = np.arange(n) * dt
    s = t / t[-1]
    m = 10 * s**3 - 15 * s**4 + 6 * s**5
    y1 = m + 0.25 * np.sin(2 * np.pi * m)
    y2 = 0.3 * np.sin(np.pi * m) ** 2 if flat_goal else 0.6 * m - 0.3 * np.sin(3 * np.pi * m)
    return t, np.column_stack([y1, y2])


def median_time(function: Callable[[], object], repeats: int) -> float:
    gc.collect()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


# ---------------------------------------------------------------------- adapters


class Ours:
    name = "lfd_ros"

    def __init__(self, n_weights: int) -> None:
        self.n = n_weights

    def fit(self, t: np.ndarray, y: np.ndarray) -> None:
        self.model = DMP(self.n).fit(t, y)

    def rollout(self, t: np.ndarray) -> np.ndarray:
        """Positions at the demonstration's times (1001 samples, 1000 steps)."""
        return self.model.rollout(times=t).positions

    def rollout_until(self, duration: float) -> np.ndarray:
        return self.model.rollout(dt=DT, duration=duration).positions

    def start(self, y0: np.ndarray) -> None:
        self.runner = self.model.runner()  # a fresh run; the fitted model is not changed
        self.runner.start(y0)
        self.state = y0.copy()

    def step(self) -> tuple[np.ndarray, np.ndarray]:
        result = self.runner.step(self.state, DT)
        self.state = result.position
        return result.position, result.velocity

    def set_goal(self, goal: np.ndarray) -> None:
        self.runner.set_goal(goal)


class OursPhaseStop(Ours):
    name = "lfd_ros (phase stop on)"

    def fit(self, t: np.ndarray, y: np.ndarray) -> None:
        self.model = DMP(self.n, alpha_phase_stop=100.0).fit(t, y)


class MovementPrimitives:
    name = "movement_primitives"

    def __init__(self, n_weights: int) -> None:
        self.n = n_weights

    def fit(self, t: np.ndarray, y: np.ndarray) -> None:
        self.model = MPDMP(n_dims=y.shape[1], execution_time=t[-1], dt=DT,
                           n_weights_per_dim=self.n)
        self.model.imitate(t, y)

    def rollout(self, t: np.ndarray) -> np.ndarray:
        _, y = self.model.open_loop()
        return y[: len(t)]

    def rollout_until(self, duration: float) -> np.ndarray:
        _, y = self.model.open_loop(run_t=duration)
        return y

    def start(self, y0: np.ndarray) -> None:
        self.model.configure(start_y=y0)
        self.model.reset()
        self.y, self.yd = y0.copy(), np.zeros_like(y0)

    def step(self) -> tuple[np.ndarray, np.ndarray]:
        self.y, self.yd = self.model.step(self.y, self.yd)
        return self.y, self.yd

    def set_goal(self, goal: np.ndarray) -> None:
        self.model.configure(goal_y=goal)


class Pydmps:
    name = "pydmps"

    def __init__(self, n_weights: int) -> None:
        self.n = n_weights

    def fit(self, t: np.ndarray, y: np.ndarray) -> None:
        self.model = DMPs_discrete(n_dmps=y.shape[1], n_bfs=self.n, dt=DT)
        self.model.imitate_path(y_des=y.T.copy())

    def rollout(self, t: np.ndarray) -> np.ndarray:
        y, _, _ = self.model.rollout()  # states after steps 1 … 1000
        return np.vstack([self.model.y0, y])[: len(t)]

    def rollout_until(self, duration: float) -> np.ndarray:
        y, _, _ = self.model.rollout(timesteps=round(duration / DT))
        return np.vstack([self.model.y0, y])

    def start(self, y0: np.ndarray) -> None:
        self.model.y0 = y0.copy()
        self.model.reset_state()

    def step(self) -> tuple[np.ndarray, np.ndarray]:
        y, dy, _ = self.model.step()
        return y.copy(), dy.copy()

    def set_goal(self, goal: np.ndarray) -> None:
        self.model.goal = goal.copy()


def libraries() -> list[type]:
    found: list[type] = [Ours, OursPhaseStop]
    if MPDMP is not None:
        found.append(MovementPrimitives)
    if DMPs_discrete is not None:
        found.append(Pydmps)
    return found


# ---------------------------------------------------------------------- measurements


def per_step_time(adapter: Ours, y0: np.ndarray, steps: int = 1000, runs: int = 5) -> float:
    samples = []
    clock = time.perf_counter_ns
    for _ in range(runs):
        adapter.start(y0)
        step = adapter.step
        gc.collect()
        gc.disable()
        for _ in range(steps):
            begin = clock()
            step()
            samples.append(clock() - begin)
        gc.enable()
    return float(np.median(samples)) * 1e-9


def goal_change_accelerations(adapter: Ours, y0: np.ndarray, goal: np.ndarray) -> tuple[
    float, float, float
]:
    """Largest ‖ÿ‖∞ (from velocity differences) before and after the change, and the
    jump ‖ÿ(t_c) − ÿ(t_c − dt)‖∞ across it."""
    adapter.start(y0)
    velocities = [np.zeros_like(y0)]
    n_change = round(GOAL_CHANGE_T / DT)
    for k in range(1, 1501):
        if k == n_change:
            adapter.set_goal(goal + GOAL_SHIFT)
        _, v = adapter.step()
        velocities.append(np.array(v, dtype=float))
    acc = np.diff(np.array(velocities), axis=0) / DT  # acc[k]: over tick k → k+1
    size = np.abs(acc).max(axis=1)
    jump = np.abs(acc[n_change - 1] - acc[n_change - 2]).max()
    return float(size[: n_change - 1].max()), float(size[n_change - 1 :].max()), float(jump)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    args = parser.parse_args()
    repeats = 5 if args.quick else 21
    limits = threadpool_limits(limits=1) if threadpool_limits is not None else None
    warnings.simplefilter("ignore")

    t, y = curve()
    print(f"# DMP benchmark — Python {platform.python_version()}, numpy {np.__version__}, "
          f"{os.cpu_count()} CPUs, BLAS threads pinned to 1"
          + (" (threadpoolctl)" if limits is not None else ""))
    print(f"# curve: 2-D, {N_SAMPLES} samples, dt = {DT * 1e3:g} ms, at rest at both ends; "
          f"medians over {repeats} repeats; goal change at t = {GOAL_CHANGE_T} s by "
          f"{GOAL_SHIFT.tolist()}")
    print()
    print("| library | n_weights | fit [ms] | rollout 1000 steps [ms] | step [µs] | RMSE | "
          "max ‖ÿ‖∞ before / after goal change | ‖Δÿ‖∞ at the change |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for n_weights in (10, 50, 100, 500):
        for library in libraries():
            adapter = library(n_weights)
            fit = median_time(lambda adapter=adapter: adapter.fit(t, y), repeats)
            adapter.fit(t, y)
            rollout = median_time(lambda adapter=adapter: adapter.rollout(t), repeats)
            positions = adapter.rollout(t)
            rmse = float(np.sqrt(np.mean(np.sum((positions - y) ** 2, axis=1))))
            step = per_step_time(adapter, y[0], runs=3 if args.quick else 5)
            before, after, jump = goal_change_accelerations(adapter, y[0], y[-1])
            print(f"| {library.name} | {n_weights} | {fit * 1e3:.3f} | {rollout * 1e3:.3f} | "
                  f"{step * 1e6:.2f} | {rmse:.2e} | {before:.1f} / {after:.1f} | {jump:.2f} |")
    print()

    # One step ahead: movement_primitives' RMSE once its output is shifted by one sample.
    if MPDMP is not None:
        adapter = MovementPrimitives(50)
        adapter.fit(t, y)
        positions = adapter.rollout(t)
        plain = np.sqrt(np.mean(np.sum((positions - y) ** 2, axis=1)))
        shifted = np.sqrt(np.mean(np.sum((positions[:-1] - y[1:]) ** 2, axis=1)))
        print(f"# movement_primitives, 50 weights: RMSE {plain:.2e} as is, {shifted:.2e} "
              "compared one sample later (its phase runs one step ahead)")
        ours = Ours(50)
        ours.fit(t, y)
        positions = ours.rollout(t)
        plain = np.sqrt(np.mean(np.sum((positions - y) ** 2, axis=1)))
        shifted = np.sqrt(np.mean(np.sum((positions[:-1] - y[1:]) ** 2, axis=1)))
        print(f"# lfd_ros, 50 weights: RMSE {plain:.2e} as is, {shifted:.2e} compared one "
              "sample later")
        print()

    print("| library | n_weights | finite up to 2τ | ‖y(τ) − g‖∞ | ‖y(2τ) − g‖∞ | "
          "RMSE (2τ run, first τ) |")
    print("|---|---:|---|---:|---:|---:|")
    sweep = (1, 10, 100, 300, 1000, 10_000, 100_000)
    limit = {"movement_primitives": 1000}  # its fit forms and pinv's an N×N matrix
    for library in libraries()[:1] + libraries()[2:]:
        for n_weights in sweep:
            if n_weights > limit.get(library.name, sweep[-1]):
                continue
            adapter = library(n_weights)
            with np.errstate(all="ignore"):
                try:
                    adapter.fit(t, y)
                    positions = adapter.rollout_until(2.0)
                except (ValueError, np.linalg.LinAlgError, FloatingPointError) as error:
                    print(f"| {library.name} | {n_weights} | error: {error} | | | |")
                    continue
            finite = bool(np.isfinite(positions).all())
            at_tau = float(np.abs(positions[N_SAMPLES - 1] - y[-1]).max())
            at_end = float(np.abs(positions[-1] - y[-1]).max())
            head = positions[:N_SAMPLES]
            rmse = float(np.sqrt(np.mean(np.sum((head - y) ** 2, axis=1))))
            print(f"| {library.name} | {n_weights} | {'yes' if finite else 'NO'} | "
                  f"{at_tau:.2e} | {at_end:.2e} | {rmse:.2e} |")
    print()

    # A dimension whose goal equals its start (it leaves and comes back).
    t, y = curve(flat_goal=True)
    print("| library | RMSE of the goal == start dimension (peak 0.3) |")
    print("|---|---:|")
    for library in libraries()[:1] + libraries()[2:]:
        adapter = library(50)
        with np.errstate(all="ignore"):
            adapter.fit(t, y)
            positions = adapter.rollout(t)
        rmse = float(np.sqrt(np.mean((positions[:, 1] - y[:, 1]) ** 2)))
        print(f"| {library.name} | {rmse:.2e} |")
    for formulation in ("pastor2009",):
        model = DMP(50, formulation=formulation).fit(t, y)
        positions = model.rollout(times=t).positions
        rmse = float(np.sqrt(np.mean((positions[:, 1] - y[:, 1]) ** 2)))
        print(f"| lfd_ros ({formulation}) | {rmse:.2e} |")


if __name__ == "__main__":
    main()
