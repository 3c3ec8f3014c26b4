"""Clustering used to initialise Gaussian mixtures: k-means (k-means++ seeding) and DBSCAN.

Both are written here from their papers on top of numpy and scipy (no scikit-learn in
the core):

* :func:`kmeans_plusplus` — seeding of Arthur & Vassilvitskii (2007): the first centre is a
  uniformly drawn sample, every further one a sample drawn with probability proportional
  to ``D(x)²``, its squared distance to the nearest centre chosen so far.
* :func:`kmeans` — Lloyd's iterations from that seeding: assign every sample to its nearest
  centre, move each centre to the mean of its samples, until no centre moves by more than
  ``tol`` (relative to the data's spread) or ``max_iter``. A centre that loses all its
  samples is re-seeded at the sample farthest from its centre. Distances are computed for
  all samples and centres at once (``‖x‖² − 2 x·c + ‖c‖²``), O(N K D) per iteration.
* :func:`dbscan` — Ester et al. (1996): a sample with at least ``min_samples`` samples
  (itself included) within ``eps`` is a *core* sample; clusters are the connected
  components of the graph joining core samples closer than ``eps``, plus every non-core
  sample within ``eps`` of a core sample of the cluster (border samples, attached to
  their nearest core sample); the rest is noise (label −1). Neighbourhoods come from
  ``scipy.spatial.cKDTree.query_pairs`` and the components from
  ``scipy.sparse.csgraph.connected_components``, so nothing loops over samples in Python.

Shapes: samples ``x`` are ``(N, D)``; labels ``(N,)`` integers; centres ``(K, D)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = ["dbscan", "default_eps", "kmeans", "kmeans_plusplus", "nearest"]


def _as_samples(x: ArrayLike) -> FloatArray:
    array = np.asarray(x, dtype=np.float64)
    if array.ndim != 2 or array.shape[0] == 0 or array.shape[1] == 0:
        raise ValueError(f"x must have shape (N, D) with N, D >= 1, got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError("x has NaN or inf values")
    return array


def _squared_distances(x: FloatArray, centers: FloatArray) -> FloatArray:
    """``‖x_n − c_k‖²`` for all pairs, shape (N, K), clipped at 0 against round-off."""
    d2 = (
        np.einsum("nd,nd->n", x, x)[:, None]
        - 2.0 * x @ centers.T
        + np.einsum("kd,kd->k", centers, centers)[None, :]
    )
    return np.maximum(d2, 0.0)


def nearest(x: ArrayLike, centers: ArrayLike) -> IntArray:
    """Index of the nearest centre (Euclidean) of every sample, shape (N,)."""
    return np.argmin(_squared_distances(_as_samples(x), _as_samples(centers)), axis=1)


def kmeans_plusplus(x: ArrayLike, n_clusters: int, rng: np.random.Generator) -> FloatArray:
    """k-means++ seeding: ``n_clusters`` samples of ``x`` drawn with ``D(x)²`` weighting.

    Parameters
    ----------
    x : array_like, shape (N, D)
    n_clusters : int
        K, 1 <= K <= N.
    rng : numpy.random.Generator

    Returns
    -------
    ndarray, shape (K, D)
        Centres (copies of samples). If fewer than K distinct samples exist, some repeat.
    """
    data = _as_samples(x)
    n = data.shape[0]
    if not 1 <= n_clusters <= n:
        raise ValueError(f"n_clusters must be between 1 and the {n} samples, got {n_clusters}")
    index = np.empty(n_clusters, dtype=np.int64)
    index[0] = rng.integers(n)
    closest = _squared_distances(data, data[index[:1]])[:, 0]
    for k in range(1, n_clusters):
        total = closest.sum()
        if total <= 0.0:  # every sample coincides with a centre
            index[k] = rng.integers(n)
        else:
            index[k] = min(int(np.searchsorted(np.cumsum(closest), rng.random() * total)), n - 1)
        closest = np.minimum(closest, _squared_distances(data, data[index[k : k + 1]])[:, 0])
    return data[index].copy()


def kmeans(
    x: ArrayLike,
    n_clusters: int,
    rng: np.random.Generator,
    *,
    max_iter: int = 100,
    tol: float = 1e-6,
) -> tuple[FloatArray, IntArray]:
    """Lloyd's k-means from a k-means++ seeding.

    Minimises ``Σ_n ‖x_n − c_{l(n)}‖²`` over centres ``c`` and labels ``l``.

    Parameters
    ----------
    x : array_like, shape (N, D)
    n_clusters : int
        K, 1 <= K <= N.
    rng : numpy.random.Generator
    max_iter : int
        Largest number of Lloyd iterations.
    tol : float
        Stop when no centre moved by more than ``tol · σ`` (σ² = mean variance of x).

    Returns
    -------
    centers : ndarray, shape (K, D)
    labels : ndarray, shape (N,)
        Cluster of each sample, 0 … K − 1; every cluster is non-empty when x has at least
        K distinct samples.
    """
    data = _as_samples(x)
    centers = kmeans_plusplus(data, n_clusters, rng)
    scale = float(np.sqrt(np.mean(np.var(data, axis=0)))) or 1.0
    labels = np.zeros(data.shape[0], dtype=np.int64)
    for _ in range(max_iter):
        d2 = _squared_distances(data, centers)
        labels = np.argmin(d2, axis=1)
        counts = np.bincount(labels, minlength=n_clusters)
        sums = np.zeros_like(centers)
        np.add.at(sums, labels, data)
        new = np.where(counts[:, None] > 0, sums / np.maximum(counts, 1)[:, None], centers)
        for k in np.flatnonzero(counts == 0):  # re-seed empty clusters, farthest sample
            far = int(np.argmax(d2[np.arange(data.shape[0]), labels]))
            new[k] = data[far]
            d2[far] = 0.0
        shift = float(np.max(np.linalg.norm(new - centers, axis=1)))
        centers = new
        if shift <= tol * scale:
            break
    labels = np.argmin(_squared_distances(data, centers), axis=1)
    return centers, labels


def default_eps(x: ArrayLike, min_samples: int) -> float:
    """A DBSCAN radius from the data: the median distance to the ``min_samples``-th neighbour.

    This is the usual "k-distance" heuristic: at that radius half the samples are core
    samples. Units of ``x``.
    """
    data = _as_samples(x)
    k = min(max(int(min_samples), 1), data.shape[0] - 1)
    if k < 1:
        return 1.0
    distances, _ = cKDTree(data).query(data, k=k + 1)
    eps = float(np.median(distances[:, -1]))
    return eps if eps > 0.0 else 1.0


def dbscan(x: ArrayLike, eps: float, min_samples: int = 5) -> IntArray:
    """DBSCAN labels of the samples.

    Parameters
    ----------
    x : array_like, shape (N, D)
    eps : float
        Neighbourhood radius, units of x, > 0.
    min_samples : int
        Samples (itself included) within ``eps`` that make a sample a core sample, >= 1.

    Returns
    -------
    ndarray, shape (N,)
        Cluster 0 … C − 1 of each sample, numbered by first appearance, or −1 for noise.
    """
    data = _as_samples(x)
    if not np.isfinite(eps) or eps <= 0:
        raise ValueError(f"eps must be a finite number > 0, got {eps!r}")
    if int(min_samples) < 1:
        raise ValueError(f"min_samples must be >= 1, got {min_samples!r}")
    n = data.shape[0]
    tree = cKDTree(data)
    pairs = tree.query_pairs(eps, output_type="ndarray")
    counts = np.ones(n, dtype=np.int64)
    np.add.at(counts, pairs.ravel(), 1)
    core = counts >= int(min_samples)
    labels = np.full(n, -1, dtype=np.int64)
    if not core.any():
        return labels
    both = core[pairs[:, 0]] & core[pairs[:, 1]]
    core_pairs = pairs[both]
    graph = coo_matrix(
        (np.ones(core_pairs.shape[0]), (core_pairs[:, 0], core_pairs[:, 1])), shape=(n, n)
    )
    _, component = connected_components(graph, directed=False)
    labels[core] = component[core]
    # Border samples: nearest core sample within eps.
    border = np.flatnonzero(~core)
    if border.size:
        core_index = np.flatnonzero(core)
        distance, which = cKDTree(data[core_index]).query(data[border], distance_upper_bound=eps)
        attached = np.isfinite(distance)
        labels[border[attached]] = component[core_index[which[attached]]]
    # Renumber 0 … C − 1 by first appearance.
    clustered = labels >= 0
    _, first, inverse = np.unique(labels[clustered], return_index=True, return_inverse=True)
    rank = np.argsort(np.argsort(first))
    labels[clustered] = rank[inverse]
    return labels
