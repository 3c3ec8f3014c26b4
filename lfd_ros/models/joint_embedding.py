"""A low-dimensional embedding φ(q) of joint positions, on which JT-DS's mixture lives
(Shavit et al., RA-L 2018): none (φ(q) = q), PCA, or kernel PCA with an RBF kernel (the
paper's choice: postures that differ by a null-space motion are far apart in it).

- ``pca``: :math:`\\varphi(q) = V^\\top (q - \\bar q)`, V the leading eigenvectors of the
  sample covariance that keep ``variance`` of it (at least one), or exactly ``dimension``
  of them when it is given.
- ``kpca``: with the kernel :math:`k(a, b) = \\exp(-\\|a - b\\|^2 / (2\\sigma^2))` on
  M basis postures :math:`b_j` (the samples, thinned evenly to at most ``max_basis``),
  the centred Gram matrix :math:`\\tilde K = C K C`, :math:`C = I - \\mathbf{1}/M`, its
  leading eigenpairs :math:`(\\lambda_l, \\alpha_l)` keeping ``variance`` of its trace (or
  exactly ``dimension`` of them), and
  :math:`\\varphi_l(q) = \\alpha_l^\\top \\tilde k(q) / \\sqrt{\\lambda_l}` with
  :math:`\\tilde k(q)` the kernel row of q centred as the Gram matrix was
  (Schölkopf, Smola and Müller 1998). σ defaults to the median distance between basis
  postures.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["EMBEDDINGS", "Embedding", "JointEmbedding"]

FloatArray = NDArray[np.float64]
Embedding = Literal["none", "pca", "kpca"]
EMBEDDINGS: tuple[str, ...] = ("none", "pca", "kpca")


class JointEmbedding:
    """φ: joint positions (..., n) → embedded coordinates (..., m); see the module docstring.

    Parameters
    ----------
    kind : {"none", "pca", "kpca"}
    variance : float
        Fraction of the variance kept, in (0, 1].
    width : float or None
        Kernel width σ, rad (kpca; None: the median distance between basis postures).
    max_basis : int
        Most basis postures of the kernel PCA (its cost per evaluation is M kernel values).
    dimension : int
        Coordinates kept (pca, kpca); 0: as many as ``variance`` needs. :meth:`fit` refuses
        more than the data have (pca: the joints; kpca: the non-zero eigenvalues).
    """

    def __init__(self, kind: Embedding = "kpca", variance: float = 0.95,
                 width: float | None = None, max_basis: int = 300,
                 dimension: int = 0) -> None:
        if kind not in EMBEDDINGS:
            raise ValueError(f"embedding {kind!r}: one of {', '.join(EMBEDDINGS)}")
        if not 0.0 < variance <= 1.0:
            raise ValueError(f"embedding variance must be in (0, 1], got {variance!r}")
        if width is not None and not (np.isfinite(width) and width > 0):
            raise ValueError(f"embedding width must be > 0 rad, got {width!r}")
        if isinstance(dimension, bool) or not isinstance(dimension, (int, np.integer)) \
                or dimension < 0:
            raise ValueError(f"embedding dimension must be an integer >= 0 (0: by the "
                             f"variance fraction), got {dimension!r}")
        if kind == "none" and dimension:
            raise ValueError(f"embedding dimension {dimension}: the 'none' embedding keeps "
                             "every joint (a fixed dimension needs pca or kpca)")
        self.kind, self.variance, self.width, self.max_basis = kind, variance, width, max_basis
        self.dimension = int(dimension)

    def _fixed(self, available: int, what: str) -> int:
        """``dimension`` when it is at most ``available``; ValueError otherwise."""
        if self.dimension > available:
            raise ValueError(f"embedding dimension {self.dimension}: the {self.kind} "
                             f"embedding has only {available} coordinates ({what})")
        return self.dimension

    @staticmethod
    def _kept(values: FloatArray, variance: float) -> int:
        positive = np.maximum(values, 0.0)
        total = positive.sum()
        if total <= 0:
            return 1
        return int(min(np.searchsorted(np.cumsum(positive) / total, variance - 1e-12) + 1,
                       len(values)))

    def fit(self, q: ArrayLike) -> JointEmbedding:
        """Fit on joint positions (N, n)."""
        q = np.asarray(q, dtype=float)
        self.n_joints_ = q.shape[1]
        if self.kind == "none":
            self.n_components_ = self.n_joints_
            return self
        if self.kind == "pca":
            self.mean_ = q.mean(axis=0)
            values, vectors = np.linalg.eigh(np.cov(q - self.mean_, rowvar=False))
            order = np.argsort(values)[::-1]
            kept = (self._fixed(len(values), "the joints") if self.dimension
                    else self._kept(values[order], self.variance))
            self.components_ = vectors[:, order[:kept]]
            self.n_components_ = kept
            return self
        index = np.linspace(0, len(q) - 1, min(len(q), self.max_basis)).round().astype(int)
        basis = q[np.unique(index)]
        squared = np.sum((basis[:, None, :] - basis[None, :, :]) ** 2, axis=-1)
        width = self.width
        if width is None:
            distances = np.sqrt(squared[np.triu_indices(len(basis), 1)])
            width = float(np.median(distances)) if distances.size else 1.0
            width = width if width > 0 else 1.0
        gram = np.exp(-squared / (2.0 * width**2))
        self.basis_, self.width_ = basis, float(width)
        self.gram_row_mean_ = gram.mean(axis=0)
        self.gram_mean_ = float(gram.mean())
        centred = gram - self.gram_row_mean_[None, :] - self.gram_row_mean_[:, None] \
            + self.gram_mean_
        values, vectors = np.linalg.eigh(centred)
        order = np.argsort(values)[::-1]
        values, vectors = values[order], vectors[:, order]
        nonzero = int(np.sum(values > 1e-10 * max(values[0], 1e-300)))
        if self.dimension:
            kept = self._fixed(nonzero, f"non-zero eigenvalues of the Gram matrix of "
                               f"{len(basis)} postures")
        else:
            kept = max(1, min(self._kept(values, self.variance), nonzero))
        self.coefficients_ = vectors[:, :kept] / np.sqrt(values[:kept])
        self.n_components_ = kept
        return self

    def transform(self, q: ArrayLike) -> FloatArray:
        """φ(q): (..., n) → (..., m)."""
        q = np.asarray(q, dtype=float)
        if self.kind == "none":
            return q.copy()
        if self.kind == "pca":
            return (q - self.mean_) @ self.components_
        if q.ndim == 1:  # one posture (a control tick): ‖q‖² − 2 b·q + ‖b‖², no (M, n) temporary
            squared = np.maximum(q @ q - 2.0 * (self.basis_ @ q) + self._basis_norms(), 0.0)
            return self._centred_product(np.exp(squared * (-0.5 / self.width_**2)))
        squared = np.sum((q[..., None, :] - self.basis_) ** 2, axis=-1)
        row = np.exp(-squared / (2.0 * self.width_**2))
        centred = row - row.mean(axis=-1, keepdims=True) - self.gram_row_mean_ + self.gram_mean_
        return centred @ self.coefficients_

    def _centred_product(self, row: FloatArray) -> FloatArray:
        """(k(q) centred as the Gram matrix) @ α for one kernel row (M,): the centring
        folded into two vectors computed once, α's column sums and
        (gram_mean − gram_row_mean) @ α."""
        folded = getattr(self, "_folded", None)
        if folded is None:
            sums = self.coefficients_.sum(axis=0)
            offset = (self.gram_mean_ - self.gram_row_mean_) @ self.coefficients_
            folded = self._folded = (sums, offset)
        sums, offset = folded
        return row @ self.coefficients_ - row.mean() * sums + offset

    def _basis_norms(self) -> FloatArray:
        """‖b_j‖² of the basis postures (M,), computed once."""
        norms = getattr(self, "_norms", None)
        if norms is None:
            norms = self._norms = np.einsum("ij,ij->i", self.basis_, self.basis_)
        return norms

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": self.kind, "variance": self.variance,
                               "width": self.width, "max_basis": self.max_basis,
                               "dimension": self.dimension, "n_joints": self.n_joints_}
        if self.kind == "pca":
            out |= {"mean": self.mean_.tolist(), "components": self.components_.tolist()}
        elif self.kind == "kpca":
            out |= {"basis": self.basis_.tolist(), "fitted_width": self.width_,
                    "gram_row_mean": self.gram_row_mean_.tolist(),
                    "gram_mean": self.gram_mean_,
                    "coefficients": self.coefficients_.tolist()}
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> JointEmbedding:
        out = cls(data["kind"], float(data["variance"]), data.get("width"),
                  int(data["max_basis"]), int(data.get("dimension", 0)))  # 0: older files
        out.n_joints_ = int(data["n_joints"])
        if out.kind == "none":
            out.n_components_ = out.n_joints_
        elif out.kind == "pca":
            out.mean_ = np.array(data["mean"], dtype=float)
            out.components_ = np.array(data["components"], dtype=float).reshape(
                out.n_joints_, -1)
            out.n_components_ = out.components_.shape[1]
        else:
            out.basis_ = np.array(data["basis"], dtype=float).reshape(-1, out.n_joints_)
            out.width_ = float(data["fitted_width"])
            out.gram_row_mean_ = np.array(data["gram_row_mean"], dtype=float)
            out.gram_mean_ = float(data["gram_mean"])
            out.coefficients_ = np.array(data["coefficients"], dtype=float).reshape(
                len(out.basis_), -1)
            out.n_components_ = out.coefficients_.shape[1]
        return out
