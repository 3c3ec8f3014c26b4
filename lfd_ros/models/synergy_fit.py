"""The synergy matrices of JT-DS by least squares over the cone of positive-definite
matrices (Shavit et al., RA-L 2018, the convex problem of its learning step):

.. math::

    \\min_{A_1..A_K}\\; \\frac{1}{N}\\sum_{i=1}^{N} \\Big\\|\\dot q_i - \\sum_{k=1}^{K}
    \\theta_{k,i}\\,A_k\\,u_i\\Big\\|^2 \\quad \\text{s.t.}\\quad A_k = A_k^\\top
    \\succeq \\varepsilon I,

with :math:`\\theta_{k,i}` the mixture's posteriors and :math:`u_i = -J(q_i)^\\top
(H(q_i) - x^*)` the transposed-Jacobian direction. The objective is a convex quadratic of
the :math:`A_k` and the constraint set is convex, so accelerated projected gradient
(FISTA, Beck and Teboulle 2009, with the adaptive restart of O'Donoghue and Candès 2015)
converges to the global minimum: a gradient step on all
:math:`A_k` at once, then the projection onto :math:`\\{A \\succeq \\varepsilon I\\}`
(eigenvalues clipped at ε, symmetric part kept), with the step 1/L from the objective's
Lipschitz constant L (its largest curvature, by power iteration). Stops when the gradient
mapping has fallen to ``tol`` of the gradient at zero. Units: :math:`\\dot q` rad/s, ``u`` of
whatever the Jacobian and the error make (m²/rad for a position Jacobian in m/rad), A in
(rad/s)/u.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

__all__ = ["SynergyFit", "fit_synergies", "project_psd"]

FloatArray = NDArray[np.float64]


class SynergyFit(NamedTuple):
    """The solution and how it was reached."""

    matrices: FloatArray  # (K, d, d), each symmetric with eigenvalues >= epsilon
    objective: float  # the mean squared residual at the solution, (rad/s)²
    n_iter: int
    converged: bool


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

    def unconstrained(self) -> FloatArray:
        """The minimum-norm minimiser without the cone constraint (the normal equations
        Σ_l A_l M_lk = C_k by least squares; the A_k symmetrised): (K, d, d)."""
        k, d = self.first.shape[:2]
        blocks = self._columns.reshape(k, k, d, d)  # [k, l, e, b] = M_lk[e, b]
        # L[(k, a, b), (l, c, e)] = δ_ac M_lk[e, b]
        operator = np.einsum("ac,kleb->kablce", np.eye(d), blocks).reshape(k * d * d, -1)
        solution, *_ = np.linalg.lstsq(operator, self.first.reshape(-1), rcond=1e-12)
        matrices = solution.reshape(k, d, d)
        return 0.5 * (matrices + matrices.swapaxes(-1, -2))

    def lipschitz(self, iterations: int = 100) -> float:
        """Largest eigenvalue of the Hessian A ↦ 2 sym(Σ_l A_l M_lk), by power iteration."""
        k, d = self.first.shape[:2]
        direction = np.broadcast_to(np.eye(d), (k, d, d)).copy()
        value = 0.0
        for _ in range(iterations):
            image = self.curvature(direction)
            image = image + image.swapaxes(-1, -2)
            norm = float(np.linalg.norm(image))
            if norm == 0.0:
                return 1.0
            value, direction = norm / float(np.linalg.norm(direction)), image / norm
        return value * 1.05  # a margin for the power iteration's under-estimate


def fit_synergies(theta: FloatArray, u: FloatArray, velocity: FloatArray, epsilon: float,
                  tol: float = 1e-6, max_iter: int = 5000,
                  start: FloatArray | None = None) -> SynergyFit:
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
        Stop when the gradient mapping ``(Y − P(Y − ∇f(Y)/L)) L`` has fallen to ``tol``
        times the size of the gradient at A = 0, or after ``max_iter`` iterations.
    start : ndarray, shape (K, d, d), optional
        Initial matrices (default: the minimum-norm unconstrained least squares, projected
        onto the cone).

    Returns
    -------
    SynergyFit
    """
    problem = _Quadratic(theta, u, velocity)
    if start is None:  # the unconstrained optimum, projected: often all but the answer
        start = problem.unconstrained()
    step = 1.0 / problem.lipschitz()
    scale = max(step * float(np.linalg.norm(problem.gradient(np.zeros_like(start)))), 1e-300)
    current = project_psd(start, epsilon)
    momentum, t = current.copy(), 1.0
    converged = False
    n_iter = 0
    while n_iter < max_iter:
        n_iter += 1
        following = project_psd(momentum - step * problem.gradient(momentum), epsilon)
        # The gradient mapping's size, relative to the gradient's at A = 0: zero exactly
        # at the optimum, and small along directions the data leave undetermined (where
        # the iterates would otherwise creep on long after the fit has settled).
        mapping = float(np.linalg.norm(momentum - following))
        if np.sum((momentum - following) * (following - current)) > 0.0:
            t = 1.0  # the momentum points uphill: restart it (O'Donoghue and Candès 2015)
        t_next = 0.5 * (1.0 + np.sqrt(1.0 + 4.0 * t * t))
        momentum = following + ((t - 1.0) / t_next) * (following - current)
        current, t = following, t_next
        if mapping <= tol * scale:
            converged = True
            break
    return SynergyFit(current, max(problem.value(current), 0.0), n_iter, converged)
