"""Symmetric matrices as vectors in the coordinates of a conic solver's PSD cone.

Clarabel's positive-semidefinite triangle cone of order d holds a symmetric matrix S
(d, d) as ``svec(S)`` (d(d+1)/2,): its upper triangle column by column, (0,0), (0,1),
(1,1), (0,2) …, the off-diagonal entries times √2, so that ⟨S, T⟩ = svec(S)·svec(T)
(the Frobenius inner product is kept). The convex programs of JT-DS
(:mod:`~lfd_ros.models.synergy_fit`) and LPV-DS (:mod:`~lfd_ros.models.lpv_fit`) state
their matrix inequalities in these coordinates.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["smat", "svec", "svec_identity", "triangle_basis", "triangle_size"]

FloatArray = NDArray[np.float64]


def triangle_size(d: int) -> int:
    """Length d(d+1)/2 of ``svec`` of a (d, d) matrix."""
    return d * (d + 1) // 2


def _pairs(d: int) -> list[tuple[int, int]]:
    return [(i, j) for j in range(d) for i in range(j + 1)]


def triangle_basis(d: int) -> FloatArray:
    """Q (d², d(d+1)/2) with vec(A) = Q svec(A) for a symmetric A (d, d), vec row-major
    (``A.reshape(-1)``; for a symmetric A row- and column-major agree)."""
    pairs = _pairs(d)
    basis = np.zeros((d * d, len(pairs)))
    for column, (i, j) in enumerate(pairs):
        if i == j:
            basis[i * d + i, column] = 1.0
        else:
            basis[i * d + j, column] = basis[j * d + i, column] = 1.0 / np.sqrt(2.0)
    return basis


def svec(matrices: FloatArray) -> FloatArray:
    """``svec`` of symmetric matrices (..., d, d) → (..., d(d+1)/2); the strictly lower
    triangle is not read (symmetrise first when it differs)."""
    d = matrices.shape[-1]
    rows, columns = np.array(_pairs(d)).T
    scale = np.where(rows == columns, 1.0, np.sqrt(2.0))
    return matrices[..., rows, columns] * scale


def smat(vector: FloatArray, d: int) -> FloatArray:
    """The symmetric matrix (d, d) whose ``svec`` is ``vector`` (d(d+1)/2,)."""
    return (triangle_basis(d) @ np.asarray(vector, dtype=np.float64)).reshape(d, d)


def svec_identity(d: int) -> FloatArray:
    """``svec(I)`` of order d: ones on the diagonal entries, zeros elsewhere."""
    return np.array([1.0 if i == j else 0.0 for i, j in _pairs(d)])
