"""JT-DS's synergy least squares: lfd_ros' accelerated projected gradient beside a conic
solver (cvxpy with Clarabel) on the same problems, in one run.

    python benchmarks/bench_synergy_fit.py [--repeats 5]

cvxpy and Clarabel (``pip install -r benchmarks/requirements-jtds.txt``) are optional:
without them only lfd_ros is timed. Problems: N = 2000 samples, d = 7 joints, K = 3
components, random posteriors (Dirichlet 0.3) and directions u, velocities made by known
synergies plus 0.01 rad/s noise; "feasible" has positive-definite truths (the cone
constraint inactive at the optimum), "on the cone" indefinite ones (active). Reported:
the objective each reaches, the largest difference of the matrices, the smallest
eigenvalue (ε = 1e-3), and the median solve time over ``--repeats``.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from lfd_ros.models.synergy_fit import fit_synergies  # noqa: E402

try:
    import cvxpy
except ImportError:
    cvxpy = None

EPSILON = 1e-3


def problem(shift: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    n, k, d = 2000, 3, 7
    theta = rng.dirichlet(np.full(k, 0.3), n)
    u = rng.normal(size=(n, d))
    truth = np.array([b @ b.T / d for b in rng.normal(size=(k, d, d))]) + shift * np.eye(d)
    velocity = np.einsum("nk,kab,nb->na", theta, truth, u) + 0.01 * rng.normal(size=(n, d))
    return theta, u, velocity


def conic(theta: np.ndarray, u: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, float]:
    d = u.shape[1]
    matrices = [cvxpy.Variable((d, d), symmetric=True) for _ in range(theta.shape[1])]
    predicted = sum(cvxpy.multiply(theta[:, [k]], u @ a) for k, a in enumerate(matrices))
    objective = cvxpy.sum_squares(velocity - predicted) / len(u)
    constraints = [a >> EPSILON * np.eye(d) for a in matrices]
    solved = cvxpy.Problem(cvxpy.Minimize(objective), constraints)
    solved.solve(solver="CLARABEL")
    return np.array([a.value for a in matrices]), float(solved.value)


def median_time(call: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"cvxpy: {cvxpy.__version__ if cvxpy else 'not installed'}; medians of "
          f"{args.repeats}\n")
    print(f"{'problem':<12} {'solver':<18} {'objective':>14} {'max |ΔA|':>10} "
          f"{'min eig':>9} {'time s':>8}")
    for name, shift in (("feasible", 0.2), ("on the cone", -0.6)):
        theta, u, velocity = problem(shift)
        ours = fit_synergies(theta, u, velocity, EPSILON)
        data = (theta, u, velocity)
        seconds = median_time(lambda data=data: fit_synergies(*data, EPSILON), args.repeats)
        print(f"{name:<12} {'lfd_ros (FISTA)':<18} {ours.objective:>14.10f} {'':>10} "
              f"{np.linalg.eigvalsh(ours.matrices).min():>9.2e} {seconds:>8.3f}")
        if cvxpy is None:
            continue
        matrices, value = conic(theta, u, velocity)
        seconds = median_time(lambda data=data: conic(*data), args.repeats)
        print(f"{'':<12} {'cvxpy + Clarabel':<18} {value:>14.10f} "
              f"{np.abs(matrices - ours.matrices).max():>10.1e} "
              f"{np.linalg.eigvalsh(matrices).min():>9.2e} {seconds:>8.3f}")


if __name__ == "__main__":
    main()
