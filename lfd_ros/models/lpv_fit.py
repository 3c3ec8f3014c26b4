"""The two convex programs of LPV-DS (Figueroa & Billard, CoRL 2018), solved by an
interior-point conic solver (Clarabel, through its own API: no modelling layer).

**The linear systems.** With the mixture's posteriors :math:`\\gamma_k(x)` fixed, the
field :math:`f(x) = \\sum_k \\gamma_k(x) A_k x` (positions relative to the target) is
linear in the :math:`A_k`, so

.. math::

    \\min_{A_1..A_K}\\; \\frac1N \\sum_{n=1}^{N} \\Big\\|\\dot x_n - \\sum_{k=1}^{K}
    \\gamma_k(x_n) A_k x_n\\Big\\|^2 + \\rho \\sum_k \\|A_k\\|_F^2
    \\quad\\text{s.t.}\\quad A_k^\\top P + P A_k \\preceq -\\varepsilon I \\;\\;\\forall k

is a convex quadratic program over K PSD cones (:func:`fit_linear_systems`). With P = I
it is the QLF variant (:math:`A_k + A_k^\\top \\preceq -\\varepsilon I`, the Lyapunov
function :math:`\\|x\\|^2`), with a P learned first (below) the P-QLF variant. Either way
:math:`V(x) = x^\\top P x` certifies global asymptotic stability of the target:
:math:`\\dot V = x^\\top \\big(\\sum_k \\gamma_k (A_k^\\top P + P A_k)\\big) x \\le
-\\varepsilon \\|x\\|^2` because the :math:`\\gamma_k` are a convex combination. The data
are reduced once to sufficient statistics, so the program has K d² variables whatever N:
:math:`M_{kl} = \\frac1N \\sum_n \\gamma_{nk}\\gamma_{nl} x_n x_n^\\top` and
:math:`C_k = \\frac1N \\sum_n \\gamma_{nk} \\dot x_n x_n^\\top`, objective
:math:`\\text{const} - 2\\sum_k \\langle A_k, C_k\\rangle + \\sum_{kl}
\\operatorname{tr}(A_k M_{kl} A_l^\\top)`. The ridge ρ (``ridge`` times the Hessian's
mean diagonal) makes the minimiser unique when a component's posteriors excite only
some directions of its :math:`A_k`.

**The Lyapunov matrix (P-QLF).** P should make the demonstrations descend:
:math:`x_n^\\top P \\dot x_n < 0`. On unit vectors :math:`u_n = x_n / \\|x_n\\|`,
:math:`w_n = \\dot x_n / \\|\\dot x_n\\|` that is linear in P, so (:func:`fit_lyapunov_matrix`)

.. math::

    \\min_{P}\\; \\frac1N \\sum_n \\max\\big(0,\\; u_n^\\top P w_n + \\delta\\big)^2
    + \\rho_P \\|P - I\\|_F^2 \\quad\\text{s.t.}\\quad I \\preceq P \\preceq \\kappa I

is convex (a squared hinge on a margin δ, slack variables, two PSD cones): P is found
deterministically, not by a local search. ``I ≼ P`` fixes the scale (the constraint and
V are homogeneous in P), ``P ≼ κI`` bounds its condition number. This replaces the
non-convex Lyapunov-learning objective the LPV-DS paper borrows for its P step by a
convex program with the same aim (every demonstrated velocity descends V with a margin);
see docs/lpvds.md.

Units: x and ẋ in the caller's units (the model passes scaled ones), A in 1/s of them, P
dimensionless, ε in the units of A.
"""

from __future__ import annotations

from typing import NamedTuple

import clarabel
import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from lfd_ros.models.psd_triangle import smat, svec, svec_identity, triangle_size

__all__ = ["LinearSystems", "LinearSystemsProgram", "fit_linear_systems", "fit_lyapunov_matrix",
           "lyapunov_certificate", "refine_lyapunov_matrix"]

FloatArray = NDArray[np.float64]

#: Speeds and distances below this fraction of their largest are left out of the P step
#: (a direction is undefined at the target and at rest).
_NEGLIGIBLE = 1e-6


class LinearSystems(NamedTuple):
    """The solution of :func:`fit_linear_systems` and how it was reached."""

    matrices: FloatArray  # (K, d, d): the A_k, each with A_kᵀP + PA_k ≼ −εI
    objective: float  # mean squared velocity error at the solution, without the ridge
    n_iter: int
    converged: bool


def lyapunov_certificate(matrices: FloatArray, lyapunov: FloatArray) -> FloatArray:
    """``λ_max(A_kᵀP + PA_k)`` of each A_k, shape (K,): all < 0 certifies the field
    (module docstring)."""
    products = np.swapaxes(matrices, -1, -2) @ lyapunov + lyapunov @ matrices
    return np.linalg.eigvalsh(0.5 * (products + np.swapaxes(products, -1, -2)))[..., -1]


def _settings(tol: float, max_iter: int) -> clarabel.DefaultSettings:
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.max_iter = int(max_iter)
    settings.tol_gap_abs = settings.tol_gap_rel = float(tol)
    return settings


def _lyapunov_operator(lyapunov: FloatArray) -> FloatArray:
    """G (m, d²) with svec(AᵀP + PA) = G vec(A), vec row-major (``A.reshape(-1)``)."""
    d = lyapunov.shape[0]
    units = np.eye(d * d).reshape(d * d, d, d)  # E_ab for every (a, b)
    images = np.swapaxes(units, -1, -2) @ lyapunov + lyapunov @ units
    return svec(images).T


class LinearSystemsProgram:
    """The first program of the module docstring, its data reduced once (the sufficient
    statistics and the Hessian), so that :meth:`solve` for another P costs one conic solve.

    Parameters
    ----------
    posteriors : ndarray, shape (N, K)
        γ_k(x_n), rows summing to 1.
    positions, velocities : ndarray, shape (N, d)
        x_n relative to the target and ẋ_n.
    ridge : float
        ρ relative to the Hessian's mean diagonal (0: none).

    Raises
    ------
    ValueError
        Shapes that do not agree, or non-finite data.
    """

    def __init__(self, posteriors: FloatArray, positions: FloatArray, velocities: FloatArray,
                 *, ridge: float = 1e-6) -> None:
        gamma = np.asarray(posteriors, dtype=np.float64)
        x = np.asarray(positions, dtype=np.float64)
        v = np.asarray(velocities, dtype=np.float64)
        n, d = x.shape
        if v.shape != (n, d) or gamma.ndim != 2 or gamma.shape[0] != n:
            raise ValueError(f"posteriors (N, K), positions and velocities (N, d) must "
                             f"agree, got {gamma.shape}, {x.shape}, {v.shape}")
        if not (np.isfinite(gamma).all() and np.isfinite(x).all() and np.isfinite(v).all()):
            raise ValueError("posteriors, positions and velocities must be finite")
        k = gamma.shape[1]
        weighted = np.ascontiguousarray(
            (gamma[:, :, None] * x[:, None, :]).reshape(n, k * d))  # γ_nk x_n
        self._second = (weighted.T @ weighted / n).reshape(k, d, k, d)  # M_kl[b,c]
        self._first = (gamma.T @ (v[:, :, None] * x[:, None, :]).reshape(n, d * d)
                       ).reshape(k, d, d) / n  # C_k
        self._constant = float(np.sum(v * v)) / n
        # ½ θᵀHθ, θ = [vec A_1; …] row-major: H[(k,a,b),(l,a',c)] = 2 δ_aa' M_kl[b,c]
        hessian = 2.0 * np.einsum("ae,kblc->kablec", np.eye(d), self._second).reshape(
            k * d * d, -1)
        rho = float(ridge) * float(np.trace(hessian)) / len(hessian)
        hessian = hessian + 2.0 * rho * np.eye(len(hessian))
        self._hessian = sparse.csc_matrix(np.triu(hessian))
        self._linear = -2.0 * self._first.reshape(-1)
        self.shape = (k, d)

    def error(self, matrices: FloatArray) -> float:
        """Mean squared velocity error of ``matrices`` (K, d, d), without the ridge."""
        value = self._constant - 2.0 * float(np.sum(matrices * self._first)) + float(
            np.einsum("kab,kblc,lac->", matrices, self._second, matrices, optimize=True))
        return max(value, 0.0)

    def solve(self, lyapunov: FloatArray, epsilon: float, *, tol: float = 1e-9,
              max_iter: int = 200) -> LinearSystems:
        """The A_k under ``A_kᵀP + PA_k ≼ −εI`` for P = ``lyapunov`` (d, d), symmetric
        positive definite (the identity for the QLF variant), ε > 0.

        Returns
        -------
        LinearSystems
            ``converged``: the solver reported the program solved (to its tolerances, or
            almost). Where the solver's tolerance leaves a constraint a hair violated, the
            A_k are shifted by −(violation)/(2 λ_min(P)) I so that the certificate holds
            exactly.

        Raises
        ------
        ValueError
            A solver failure (degenerate data).
        """
        k, d = self.shape
        lyap = np.asarray(lyapunov, dtype=np.float64)
        operator = _lyapunov_operator(lyap)
        # svec(−εI) − svec(A_kᵀP + PA_k) ∈ PSD-triangle cone: Clarabel's b − Gθ ∈ cone.
        constraint = sparse.block_diag([operator] * k, format="csc")
        offset = np.tile(-float(epsilon) * svec_identity(d), k)
        solution = clarabel.DefaultSolver(
            self._hessian, self._linear, constraint, offset,
            [clarabel.PSDTriangleConeT(d)] * k, _settings(tol, max_iter)).solve()
        status = str(solution.status)
        matrices = np.asarray(solution.x, dtype=np.float64)
        if len(matrices) != k * d * d or not np.isfinite(matrices).all():
            raise ValueError(f"the LPV-DS fit failed ({status}): the data are degenerate")
        matrices = matrices.reshape(k, d, d)
        excess = lyapunov_certificate(matrices, lyap) + float(epsilon)
        if (excess > 0).any():
            shift = np.maximum(excess, 0.0) / (2.0 * float(np.linalg.eigvalsh(lyap)[0]))
            matrices = matrices - shift[:, None, None] * np.eye(d)
        converged = status in ("Solved", "AlmostSolved")
        return LinearSystems(matrices, self.error(matrices), int(solution.iterations),
                             converged)


def fit_linear_systems(
    posteriors: FloatArray,
    positions: FloatArray,
    velocities: FloatArray,
    lyapunov: FloatArray,
    epsilon: float,
    *,
    ridge: float = 1e-6,
    tol: float = 1e-9,
    max_iter: int = 200,
) -> LinearSystems:
    """Solve the first program of the module docstring once
    (:class:`LinearSystemsProgram` and its :meth:`~LinearSystemsProgram.solve`)."""
    program = LinearSystemsProgram(posteriors, positions, velocities, ridge=ridge)
    return program.solve(lyapunov, epsilon, tol=tol, max_iter=max_iter)


def refine_lyapunov_matrix(program: LinearSystemsProgram, start: FloatArray, epsilon: float,
                           *, max_evaluations: int = 60, max_condition: float = 100.0
                           ) -> FloatArray:
    """P that lowers the constrained fit's own error, from ``start`` (d, d).

    The error of the A_k that :meth:`LinearSystemsProgram.solve` returns for a P is not
    convex in P, but P has only d(d+1)/2 − 1 free coordinates (its scale does not matter):
    a derivative-free search (Nelder–Mead) over the log-Cholesky factor of P, its first
    diagonal entry fixed, each evaluation one conic solve, ``max_evaluations`` at most.
    Ps with a condition number above ``max_condition`` are not taken. Returns the best P
    seen (``start`` when nothing was better), scaled to smallest eigenvalue 1.
    """
    from scipy.optimize import minimize

    d = start.shape[0]
    lower = np.tril_indices(d)
    free = np.array([(i, j) != (0, 0) for i, j in zip(*lower)])
    diagonal = (lower[0] == lower[1])[free]
    factor = np.linalg.cholesky(start / start[0, 0])

    def unpack(z: FloatArray) -> FloatArray:
        values = np.zeros(len(free))
        values[free] = np.where(diagonal, np.exp(z), z)
        values[~free] = 1.0
        matrix = np.zeros((d, d))
        matrix[lower] = values
        lyap = matrix @ matrix.T
        return lyap / float(np.linalg.eigvalsh(lyap)[0])

    start_z = factor[lower][free]
    start_z = np.where(diagonal, np.log(np.abs(start_z) + 1e-300), start_z)
    best = {"error": program.solve(start, epsilon, tol=1e-7).objective, "lyap": start}

    def error(z: FloatArray) -> float:
        lyap = unpack(z)
        if not np.isfinite(lyap).all() or np.linalg.cond(lyap) > max_condition:
            return 2.0 * best["error"] + 1.0  # outside the allowed set
        value = program.solve(lyap, epsilon, tol=1e-7).objective
        if value < best["error"]:
            best.update(error=value, lyap=lyap)
        return value

    if len(start_z) and max_evaluations > 1:
        minimize(error, start_z, method="Nelder-Mead",
                 options={"maxfev": int(max_evaluations) - 1, "xatol": 1e-3,
                          "fatol": 1e-9 * max(best["error"], 1e-300)})
    lyap = np.asarray(best["lyap"], dtype=np.float64)
    return lyap / float(np.linalg.eigvalsh(lyap)[0])


def fit_lyapunov_matrix(
    positions: FloatArray,
    velocities: FloatArray,
    *,
    margin: float = 0.0,
    max_condition: float = 100.0,
    ridge: float = 1e-7,
    max_samples: int = 2000,
    tol: float = 1e-8,
    max_iter: int = 200,
) -> FloatArray:
    """Solve the second program of the module docstring: P (d, d), ``I ≼ P ≼ κI``.

    Parameters
    ----------
    positions, velocities : ndarray, shape (N, d)
        x_n relative to the target and ẋ_n; samples at the target or at rest are left
        out.
    margin : float
        δ: the hinge asks ``u_nᵀ P w_n ≤ −δ`` (units of P).
    max_condition : float
        κ ≥ 1: the largest eigenvalue of P (its smallest is ≥ 1).
    ridge : float
        ρ_P of the pull towards I (makes the solution unique).
    max_samples : int
        Every ``ceil(N / max_samples)``-th sample is used (slack variables are per sample).

    Returns
    -------
    ndarray, shape (d, d)
        P, symmetric, scaled so that its smallest eigenvalue is 1. With fewer than d
        usable samples: the identity.
    """
    x = np.asarray(positions, dtype=np.float64)
    v = np.asarray(velocities, dtype=np.float64)
    d = x.shape[1]
    distance = np.linalg.norm(x, axis=1)
    speed = np.linalg.norm(v, axis=1)
    usable = (distance > _NEGLIGIBLE * max(distance.max(initial=0.0), 1e-300)) & (
        speed > _NEGLIGIBLE * max(speed.max(initial=0.0), 1e-300))
    index = np.flatnonzero(usable)
    index = index[:: max(1, -(-len(index) // max(1, int(max_samples))))]
    if len(index) < d:
        return np.eye(d)
    u = x[index] / distance[index, None]
    w = v[index] / speed[index, None]
    outer = 0.5 * (u[:, :, None] * w[:, None, :] + w[:, :, None] * u[:, None, :])
    c = svec(outer)  # ⟨P, sym(u wᵀ)⟩ = c · svec(P)
    s = len(index)
    m = triangle_size(d)
    identity = svec_identity(d)
    # variables z = [svec(P) (m), t (s)]; objective (1/s) Σ t² + ρ‖svec(P) − svec(I)‖²
    quadratic = sparse.diags(np.concatenate([np.full(m, 2.0 * ridge), np.full(s, 2.0 / s)]),
                             format="csc")
    linear = np.concatenate([-2.0 * ridge * identity, np.zeros(s)])
    eye_s = sparse.identity(s, format="csc")
    eye_m = sparse.identity(m, format="csc")
    constraint = sparse.vstack([
        sparse.hstack([sparse.csc_matrix(c), -eye_s]),  # −δ − cᵀp + t ≥ 0
        sparse.hstack([sparse.csc_matrix((s, m)), -eye_s]),  # t ≥ 0
        sparse.hstack([-eye_m, sparse.csc_matrix((m, s))]),  # svec(P) − svec(I) ∈ PSD
        sparse.hstack([eye_m, sparse.csc_matrix((m, s))]),  # κ svec(I) − svec(P) ∈ PSD
    ], format="csc")
    offset = np.concatenate([np.full(s, -float(margin)), np.zeros(s), -identity,
                             float(max_condition) * identity])
    cones = [clarabel.NonnegativeConeT(2 * s), clarabel.PSDTriangleConeT(d),
             clarabel.PSDTriangleConeT(d)]
    solution = clarabel.DefaultSolver(quadratic, linear, constraint, offset, cones,
                                      _settings(tol, max_iter)).solve()
    p = np.asarray(solution.x[:m], dtype=np.float64)
    if not np.isfinite(p).all():
        return np.eye(d)
    matrix = smat(p, d)
    smallest = float(np.linalg.eigvalsh(matrix)[0])
    if not smallest > 0:
        return np.eye(d)
    return matrix / smallest
