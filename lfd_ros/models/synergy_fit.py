"""The synergy matrices of JT-DS by least squares over the cone of positive-definite
matrices (Shavit et al., RA-L 2018, the convex problem of its learning step):

.. math::

    \\min_{A_1..A_K}\\; \\frac{1}{N}\\sum_{i=1}^{N} \\Big\\|\\dot q_i - \\sum_{k=1}^{K}
    \\theta_{k,i}\\,A_k\\,u_i\\Big\\|^2 \\quad \\text{s.t.}\\quad A_k = A_k^\\top
    \\succeq \\varepsilon I,

with :math:`\\theta_{k,i}` the mixture's posteriors and :math:`u_i = -J(q_i)^\\top
(H(q_i) - x^*)` the transposed-Jacobian direction. The objective is a convex quadratic of
the :math:`A_k` and the constraint set a product of PSD cones: a conic quadratic program,
solved by an interior-point method (Clarabel, through its own API: no modelling layer).
The data are reduced once to sufficient statistics (:class:`_Quadratic`), so the program
has K d(d+1)/2 variables whatever N: each A_k by its upper triangle, column by column,
the off-diagonal entries scaled by √2 (the PSD-triangle cone's convention, which keeps
inner products), and the constraint ``svec(A_k) − ε svec(I)`` in that cone.

**Ridge.** The program alone is ill-posed: directions of the A_k that no u_i excites (the
Hessian on the bundled arm bag has 3 zero eigenvalues and others down to 2e-11) leave the
objective flat, and its exact minimiser there has synergy eigenvalues of 26 000 — a
controller that answers a small error in an unexcited direction with a huge velocity. A
Tikhonov term :math:`\\rho \\sum_k \\|A_k\\|_F^2`, with ρ = ``ridge`` times the Hessian's
mean eigenvalue, makes the minimiser unique and its condition bounded: ``ridge = 1e-6``
(the default) costs 0.6 % of training objective there and brings the largest eigenvalue
to 270. The reported objective is the least-squares one, without the ridge.

Why not a first-order method of our own: the problem is badly conditioned — near the
target u shrinks with the task error, and the Hessian's eigenvalues on the bundled arm bag
span 2e-11 … 3e-2 —, so accelerated projected gradient (FISTA with restarts) was 1.3 %
above the optimum after 5000 iterations and still 0.1 % after 56 000 (4.6 s), and ADMM
with an exact Hessian solve 0.08 % after 5000; Clarabel reaches a lower objective than
either in 20–50 ms (docs/jtds.md). Units: :math:`\\dot q` rad/s, ``u`` of whatever the
Jacobian and the error make (m²/rad for a position Jacobian in m/rad), A in (rad/s)/u.
"""

from __future__ import annotations

from typing import NamedTuple

import clarabel
import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from lfd_ros.models.psd_triangle import svec_identity, triangle_basis

__all__ = ["SynergyFit", "fit_synergies", "project_psd"]

FloatArray = NDArray[np.float64]


class SynergyFit(NamedTuple):
    """The solution and how it was reached."""

    matrices: FloatArray  # (K, d, d), each symmetric with eigenvalues >= epsilon
    objective: float  # the mean squared residual at the solution, (rad/s)²
    n_iter: int
    converged: bool
    ridge: float  # ρ of the Tikhonov term the solution minimised with, absolute


def project_psd(matrices: FloatArray, epsilon: float) -> FloatArray:
    """The nearest (Frobenius) symmetric matrices with eigenvalues >= ``epsilon``, (..., d, d)."""
    symmetric = 0.5 * (matrices + matrices.swapaxes(-1, -2))
    values, vectors = np.linalg.eigh(symmetric)
    return (vectors * np.maximum(values, epsilon)[..., None, :]) @ vectors.swapaxes(-1, -2)


class _Quadratic:
    r"""The objective as a quadratic in the A_k, its data reduced once to sufficient
    statistics: :math:`M_{kl} = \frac1N\sum_i \theta_{ki}\theta_{li} u_i u_i^\top`
    (K, K, d, d) and :math:`C_k = \frac1N\sum_i \theta_{ki} \dot q_i u_i^\top` (K, d, d),
    so that an iteration costs O(K² d³), not O(N K d²):
    :math:`f(A) = \frac1N\sum_i\|\dot q_i\|^2 - 2\sum_k\langle A_k, C_k\rangle
    + \sum_{k,l}\langle A_k, A_l M_{lk}\rangle`."""

    def __init__(self, theta: FloatArray, u: FloatArray, velocity: FloatArray) -> None:
        n = len(u)
        k, d = theta.shape[1], u.shape[1]
        weighted = (theta[:, :, None] * u[:, None, :]).reshape(n, k * d)  # θ_ki u_i
        second = (weighted.T @ weighted / n).reshape(k, d, k, d)  # [l, e, k, b]
        # Stacked for one batched product: column block k is [M_1k; …; M_Kk] (K d × d).
        self._columns = second.transpose(2, 0, 1, 3).reshape(k, k * d, d)
        self.first = np.einsum("nk,na,nb->kab", theta, velocity, u, optimize=True) / n
        self.constant = float(np.sum(velocity**2)) / n

    def curvature(self, matrices: FloatArray) -> FloatArray:
        """Σ_l A_l M_lk for each k: (K, d, d), as [A_1 … A_K] (d × K d) times column
        block k."""
        k, d = matrices.shape[:2]
        row = matrices.transpose(1, 0, 2).reshape(d, k * d)
        return row @ self._columns

    def value(self, matrices: FloatArray) -> float:
        return float(self.constant - 2.0 * np.sum(matrices * self.first)
                     + np.sum(matrices * self.curvature(matrices)))

    def gradient(self, matrices: FloatArray) -> FloatArray:
        """∂f/∂A_k, symmetrised (the A_k are symmetric): (K, d, d)."""
        outer = 2.0 * (self.curvature(matrices) - self.first)
        return 0.5 * (outer + outer.swapaxes(-1, -2))

    def program(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The objective in the stacked triangle coordinates x (K m,), m = d(d+1)/2:
        ``f = constant + ½ xᵀ P x + qᵀ x``; returns P (K m, K m), q (K m,) and the basis
        Q (d², m) with vec(A) = Q svec(A) (:func:`triangle_basis`)."""
        k, d = self.first.shape[:2]
        blocks = self._columns.reshape(k, k, d, d)  # [k, l, e, b] = M_lk[e, b]
        # vec(Σ_l A_l M_lk) = operator vec(A): operator[(k, a, b), (l, c, e)] = δ_ac M_lk[e, b]
        operator = np.einsum("ac,kleb->kablce", np.eye(d), blocks).reshape(k * d * d, -1)
        basis = triangle_basis(d)
        stacked = np.kron(np.eye(k), basis)
        hessian = stacked.T @ (operator + operator.T) @ stacked
        linear = -2.0 * stacked.T @ self.first.reshape(-1)
        return 0.5 * (hessian + hessian.T), linear, basis


def fit_synergies(theta: FloatArray, u: FloatArray, velocity: FloatArray, epsilon: float,
                  tol: float = 1e-10, max_iter: int = 200, ridge: float = 1e-6
                  ) -> SynergyFit:
    """Solve the problem of the module docstring.

    Parameters
    ----------
    theta : ndarray, shape (N, K)
        Posteriors (each row sums to 1).
    u : ndarray, shape (N, d)
        Transposed-Jacobian directions.
    velocity : ndarray, shape (N, d)
        Demonstrated joint velocities q̇.
    epsilon : float
        Smallest eigenvalue allowed (> 0: every A_k positive definite).
    tol, max_iter : float, int
        The interior-point method's duality-gap tolerance (absolute and relative) and
        its iteration limit.
    ridge : float
        The Tikhonov weight relative to the Hessian's mean eigenvalue (module docstring;
        0: none).

    Returns
    -------
    SynergyFit
        ``converged``: the solver reported the program solved (to its tolerances, or
        almost). The matrices are the solver's, symmetric, their eigenvalues lifted to
        ``epsilon`` where the solver's tolerance left one a hair below it (the
        certificate holds exactly).
    """
    problem = _Quadratic(theta, u, velocity)
    k, d = problem.first.shape[:2]
    hessian, linear, basis = problem.program()
    m = basis.shape[1]
    rho = float(ridge) * float(np.trace(hessian)) / len(hessian)
    hessian = hessian + 2.0 * rho * np.eye(len(hessian))
    identity = svec_identity(d)
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.max_iter = int(max_iter)
    settings.tol_gap_abs = settings.tol_gap_rel = float(tol)
    # svec(A_k) − ε svec(I) ∈ PSD-triangle cone: in Clarabel's form b − G x ∈ cone.
    solver = clarabel.DefaultSolver(
        sparse.csc_matrix(np.triu(hessian)), linear, sparse.csc_matrix(-np.eye(k * m)),
        np.tile(-epsilon * identity, k), [clarabel.PSDTriangleConeT(d)] * k, settings)
    solution = solver.solve()
    status = str(solution.status)
    matrices = (np.kron(np.eye(k), basis) @ np.asarray(solution.x)).reshape(k, d, d)
    if not np.isfinite(matrices).all():
        raise ValueError(f"the synergy fit failed ({status}): the data are degenerate")
    if np.linalg.eigvalsh(matrices).min() < epsilon:
        matrices = project_psd(matrices, epsilon)
    converged = status in ("Solved", "AlmostSolved")
    return SynergyFit(matrices, max(problem.value(matrices), 0.0), int(solution.iterations),
                      converged, rho)
