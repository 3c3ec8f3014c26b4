"""JT-DS's synergy least squares: lfd_ros' solver (Clarabel's interior-point method on the
program of sufficient statistics, no modelling layer) beside cvxpy + Clarabel on the
textbook formulation and beside a first-order method of our own (FISTA with adaptive
restart, 5000 iterations: the solver lfd_ros shipped first, kept here as the measured
alternative), on the same problems in one run.

    python benchmarks/bench_synergy_fit.py [--repeats 5]

cvxpy (``pip install -r benchmarks/requirements-jtds.txt``) is optional: without it the
cvxpy rows are left out. Problems: "feasible" and "on the cone": N = 2000 samples, d = 7
joints, K = 3, random posteriors (Dirichlet 0.3) and directions u, velocities made by known
synergies plus 0.01 rad/s noise, positive-definite truths (the cone constraint inactive at
the optimum) or indefinite ones (active); "arm bag": the program ``lfd fit bags/arm_7dof
--model jtds --n-components 3`` solves (u = −Jᵀ(H − x*) shrinks to zero at the target:
badly conditioned). Reported: the objective each reaches, the largest difference of the
matrices from lfd_ros', the smallest eigenvalue (ε = 1e-3), the KKT residual (the most
negative eigenvalue of the gradient, relative: 0 at the optimum) and the median solve time
over ``--repeats``. lfd_ros runs twice: without its ridge (the same program as the
peers) and with its default ridge (a slightly different, well-posed program: its
objective is a little higher and its largest eigenvalue bounded; no KKT residual, which
would be of the other program).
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

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from lfd_ros.models.synergy_fit import _Quadratic, fit_synergies, project_psd  # noqa: E402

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


def arm_bag_problem() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The final synergy program of ``lfd fit bags/arm_7dof --model jtds -n 3``."""
    import lfd_ros.models.jtds as jtds_module
    from lfd_ros.pipeline import FitConfig, fit

    problems = []
    solve = jtds_module.fit_synergies

    def recorded(*args: object, **kwargs: object) -> object:
        problems.append(args[:3])
        return solve(*args, **kwargs)  # type: ignore[arg-type]

    jtds_module.fit_synergies = recorded  # type: ignore[assignment]
    try:
        joints = tuple(f"panda_joint{i}" for i in range(1, 8))
        fit(FitConfig(bags=(str(ROOT / "bags" / "arm_7dof"),), joints=joints, model="jtds",
                      n_components=3))
    finally:
        jtds_module.fit_synergies = solve
    return problems[-1]  # type: ignore[return-value]


def fista(theta: np.ndarray, u: np.ndarray, velocity: np.ndarray,
          max_iter: int = 5000) -> np.ndarray:
    """Accelerated projected gradient with adaptive restart (Beck and Teboulle 2009,
    O'Donoghue and Candès 2015) on the same sufficient statistics, from the projected
    minimum-norm unconstrained solution, step 1/L (L by power iteration)."""
    problem = _Quadratic(theta, u, velocity)
    k, d = problem.first.shape[:2]
    hessian, linear, basis = problem.program()
    stacked = np.kron(np.eye(k), basis)
    unconstrained, *_ = np.linalg.lstsq(hessian, -linear, rcond=1e-12)
    lipschitz = float(np.linalg.eigvalsh(hessian)[-1]) * 1.05
    step = 1.0 / lipschitz
    current = project_psd((stacked @ unconstrained).reshape(k, d, d), EPSILON)
    momentum, t = current.copy(), 1.0
    for _ in range(max_iter):
        following = project_psd(momentum - step * problem.gradient(momentum), EPSILON)
        if np.sum((momentum - following) * (following - current)) > 0.0:
            t = 1.0
        t_next = 0.5 * (1.0 + np.sqrt(1.0 + 4.0 * t * t))
        momentum = following + ((t - 1.0) / t_next) * (following - current)
        current, t = following, t_next
    return current


def kkt_residual(theta: np.ndarray, u: np.ndarray, velocity: np.ndarray,
                 matrices: np.ndarray) -> float:
    """−min eig of the gradient at ``matrices`` over the size of the gradient at 0 (the
    multiplier of A_k ⪰ εI must be PSD: 0 at the optimum)."""
    problem = _Quadratic(theta, u, velocity)
    gradient = problem.gradient(matrices)
    scale = float(np.linalg.norm(problem.gradient(np.zeros_like(matrices))))
    return max(0.0, -float(np.linalg.eigvalsh(gradient).min()) / scale)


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
    print(f"{'problem':<12} {'solver':<30} {'objective':>14} {'max |ΔA|':>10} "
          f"{'min eig':>9} {'max eig':>9} {'KKT':>8} {'time s':>8}")
    problems = [("feasible", problem(0.2)), ("on the cone", problem(-0.6)),
                ("arm bag", arm_bag_problem())]
    for name, data in problems:
        ours = fit_synergies(*data, EPSILON, ridge=0.0)
        rows = [("lfd_ros (Clarabel), ridge 0", ours.matrices,
                 median_time(lambda data=data: fit_synergies(*data, EPSILON, ridge=0.0),
                             args.repeats))]
        first_order = fista(*data)
        rows.append(("FISTA, 5000 iter.", first_order,
                     median_time(lambda data=data: fista(*data), max(1, args.repeats // 2))))
        if cvxpy is not None:
            matrices, _ = conic(*data)
            rows.append(("cvxpy + Clarabel", matrices,
                         median_time(lambda data=data: conic(*data), args.repeats)))
        shipped = fit_synergies(*data, EPSILON)  # the default ridge: not the same program
        rows.append(("lfd_ros, ridge 1e-6 (default)", shipped.matrices,
                     median_time(lambda data=data: fit_synergies(*data, EPSILON),
                                 args.repeats)))
        quadratic = _Quadratic(*data)
        for index, (solver, matrices, seconds) in enumerate(rows):
            difference = "" if index == 0 else f"{np.abs(matrices - ours.matrices).max():.1e}"
            kkt = "-" if "default" in solver else f"{kkt_residual(*data, matrices):.1e}"
            values = np.linalg.eigvalsh(matrices)
            print(f"{name if index == 0 else '':<12} {solver:<30} "
                  f"{quadratic.value(matrices):>14.10f} {difference:>10} "
                  f"{values.min():>9.2e} {values.max():>9.3g} {kkt:>8} {seconds:>8.3f}")


if __name__ == "__main__":
    main()
