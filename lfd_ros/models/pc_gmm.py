"""Physically-consistent Gaussian mixture (PC-GMM) of Figueroa & Billard (CoRL 2018).

A Gaussian mixture on positions ``x_i ∈ ℝ^D`` whose number of components and clustering
come from a distance-dependent Chinese restaurant process (dd-CRP, Blei & Frazier 2011)
with a *physically consistent* similarity that also looks at the velocities ``ẋ_i``: two
points moving in opposite directions are never linked, however close they are.

**Prior over clusterings.** Every point ``i`` draws a link ``c_i`` to a point ``j``::

    p(c_i = j) = α / Z_i        (j = i, a self-link)
    p(c_i = j) = s_ij / Z_i     (j ≠ i),        Z_i = α + Σ_{j ≠ i} s_ij

    s_ij = ½ (1 + ẋ_iᵀ ẋ_j / (‖ẋ_i‖ ‖ẋ_j‖)) · exp(−l ‖x_i − x_j‖²)

with the concentration ``α > 0`` and the length scale ``l > 0`` (units 1 / x²). The
clusters ("tables") are the connected components of the link graph (links taken as
undirected edges). A zero velocity has no direction: its cosine is taken as 0, so its
direction term is ½ with every other point. Similarities below ``1e-12`` times the
largest of a point's row are dropped (a sparse neighbour list; such a link would have a
prior probability of at most ``1e-12`` relative to the best one).

**Likelihood.** The positions of a table ``T`` (``n`` points) are ``N(μ_T, Σ_T)`` with the
Normal-inverse-Wishart prior ``Σ_T ~ IW(Λ0, ν0)``, ``μ_T | Σ_T ~ N(μ0, Σ_T / κ0)``;
``(μ_T, Σ_T)`` are integrated out. With the table's statistics of the centred positions
``y = x − μ0`` (count ``n``, sum ``s = Σ y``, sum of outer products ``Q = Σ y yᵀ``)::

    κ_n = κ0 + n,   ν_n = ν0 + n,   Λ_n = Λ0 + Q − s sᵀ / κ_n

    log p(X_T) = −(n D / 2) log π + log Γ_D(ν_n / 2) − log Γ_D(ν0 / 2)
                 + (ν0 / 2) log |Λ0| − (ν_n / 2) log |Λ_n| + (D / 2) log (κ0 / κ_n)

(Murphy 2007, "Conjugate Bayesian analysis of the Gaussian distribution"; ``Γ_D`` the
multivariate gamma function). It equals the product of the multivariate Student-t
predictive densities of the table's points taken one after the other.

**Default hyperparameters** (:meth:`NIWPrior.from_data`, :func:`default_length_scale`;
all derived from the data, so the model is free of units), with ``σ̄² = tr(cov x) / D``
the mean per-coordinate variance of the positions used:

* ``μ0`` the mean of the positions; ``κ0 = 0.01``, a vague prior on the means (a
  cluster's mean is its points' mean; ``κ0 = 1`` would pull the clusters towards the
  data's centre, and gives somewhat more of them on LASA: 7.5 on average against 6.4);
* ``ν0 = D + 8`` and ``Λ0 = (ν0 − D − 1) σ̄² I``: the prior mean of a covariance is
  ``E[Σ] = Λ0 / (ν0 − D − 1) = σ̄² I``, an isotropic blob as wide as the whole data, worth
  ``ν0 − D − 1 = 7`` pseudo-observations. The evidence of Gaussians on points along a
  curve always gains about ``n log 2`` nats from halving a cluster's extent along the
  curve, so a weak prior (``ν0 = D + 2`` with ``E[Σ] = (0.2 σ̄)² I``) gives 19–38 clusters
  on a LASA shape of 400 points; this one gives 5–9, a cluster per segment or bend. The
  price: structure thinner than the prior's width (two close parallel passes) is not
  resolved by the likelihood, only by the velocities in the similarity.
  Isotropic rather than the data covariance, so that a nearly straight demonstration
  set (a nearly singular covariance) still allows clusters across its thin direction;
* ``l = 1 / (2 h²)`` with ``h = 0.2 σ̄``: the position term halves at ``0.24 σ̄``, so a
  point links mostly to the points near it along its own and the neighbouring
  demonstrations (with ``h = 0.03 σ̄`` the demonstrations of a shape can hardly link
  across the gaps between them, and K runs to 14–165; ``h = 0.1 σ̄`` gives the same K as
  0.2), and a table grows by chains of such links;
* ``α = 1``: the self-link weight against a neighbour sum ``Σ_j s_ij`` of tens; K hardly
  depends on it (6.2, 6.4 and 6.8 clusters on average over LASA for α = 0.1, 1, 10): the
  evidence dominates.

**Inference: collapsed Gibbs sampling over the links.** The chain starts from a draw of
the dd-CRP prior; each sweep visits every point ``i`` once, in a random order: remove its
link (which may split its table in two: the points whose chain of links reaches ``i``
leave with it); then for every candidate ``j`` (``i`` itself and its neighbour list)::

    p(c_i = j | c_−i, X) ∝ p(c_i = j) · [ p(X_{A ∪ B}) / (p(X_A) p(X_B)) ]

where the bracket (the evidence ratio of joining ``i``'s table ``A`` with ``j``'s table
``B``) is there only when ``B ≠ A``; it is the same for every ``j`` of one table, so the
sampler draws a table with weight ``Σ_{j ∈ B} s_ij`` times the ratio (``A`` also has the
self-link's ``α``), then the point within it. It keeps the sufficient statistics and
evidence of every table, updating them on every split and merge. The links form a
functional graph (each point one outgoing link; each table exactly one cycle): removing
``c_i`` splits the table unless following the links from ``c_i`` comes back to ``i``, and
the part that leaves is ``i``'s subtree of reverse links — both found in time
proportional to a path or subtree, not to N.

The log posterior ``log p(c, X) = Σ_i log p(c_i) + Σ_T log p(X_T)`` (nats, ``x`` in its
units) is recorded for the initial state and after every sweep. On LASA shapes (400
points) the chain reaches its stationary level in 1–11 sweeps (median 3) and then
wanders within some 50 nats; the model returned is the **MAP sample over the chain**
(the highest log posterior), not the last sample. K is whatever that sample has. A lone
point whose velocity disagrees with all its neighbours (a demonstration's first sample,
say) can form a table of its own: a component of prior ``1 / N`` with about the prior's
width.

**Output mixture.** For every table ``k`` of the MAP sample (numbered in the order of
their first point): ``π_k = n_k / N``, ``μ_k = μ0 + s_k / κ_n`` (the posterior mean) and
``Σ_k = Λ_n / (ν_n − D − 1) + ε I`` (the posterior mean, ``ε = reg_covar · σ̄²``), positive
definite since ``Λ0`` is.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import gammaln, logsumexp

from lfd_ros.models.gmm import gaussian_log_density

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

__all__ = [
    "NIWPrior",
    "PhysicallyConsistentGMM",
    "default_length_scale",
    "physical_similarity",
]

_LOG_PI = math.log(math.pi)
#: Similarities below this fraction of the largest in a point's row are dropped.
_TRUNCATION = 1e-12
#: Defaults of the data-derived prior (see the module docstring).
_KAPPA0 = 0.01
_SCALE_FRACTION = 1.0
_NU_EXTRA = 8.0
_LENGTH_FRACTION = 0.2


def _spread(x: FloatArray) -> float:
    """``σ̄ = sqrt(tr(cov x) / D)``, the RMS per-coordinate standard deviation (units of x);
    1 when the points all coincide."""
    variance = float(np.mean(np.var(x, axis=0)))
    return math.sqrt(variance) if variance > 0 else 1.0


def _log_multigamma(a: FloatArray, d: int) -> FloatArray:
    """``log Γ_D(a) = D (D − 1) / 4 · log π + Σ_{j=1..D} log Γ(a + (1 − j) / 2)``."""
    a = np.asarray(a, dtype=np.float64)
    terms = gammaln(a[..., None] + 0.5 * (1.0 - np.arange(1, d + 1)))
    return 0.25 * d * (d - 1) * _LOG_PI + terms.sum(axis=-1)


def _log_det(m: FloatArray) -> FloatArray:
    """``log |M|`` of a stack (..., D, D) of symmetric positive definite matrices."""
    d = m.shape[-1]
    if d == 1:
        return np.log(m[..., 0, 0])
    if d == 2:
        return np.log(m[..., 0, 0] * m[..., 1, 1] - m[..., 0, 1] * m[..., 1, 0])
    return np.linalg.slogdet(m)[1]


def _log_det_small(m: list[list[float]]) -> float:
    """``log |M|`` of one small symmetric positive definite matrix (a list of rows) by an
    in-place Cholesky factorisation in plain Python (faster than numpy below D ≈ 8)."""
    d = len(m)
    log_det = 0.0
    for j in range(d):
        row_j = m[j]
        pivot = row_j[j] - sum(v * v for v in row_j[:j])
        root = math.sqrt(pivot)
        log_det += math.log(pivot)
        row_j[j] = root
        for i in range(j + 1, d):
            row_i = m[i]
            row_i[j] = (row_i[j] - sum(a * b for a, b in zip(row_i[:j], row_j[:j]))) / root
    return log_det


@dataclass(frozen=True)
class NIWPrior:
    """Normal-inverse-Wishart prior ``Σ ~ IW(Λ0, ν0)``, ``μ | Σ ~ N(μ0, Σ / κ0)``.

    Parameters
    ----------
    mean : ndarray, shape (D,)
        ``μ0``, units of x.
    kappa : float
        ``κ0 > 0``, the prior's weight on ``μ0`` in pseudo-observations.
    nu : float
        ``ν0 > D − 1`` degrees of freedom.
    scale : ndarray, shape (D, D)
        ``Λ0``, symmetric positive definite, units of x².
    """

    mean: FloatArray
    kappa: float
    nu: float
    scale: FloatArray

    @classmethod
    def from_data(cls, x: ArrayLike, *, kappa: float = _KAPPA0, nu: float | None = None,
                  scale_fraction: float = _SCALE_FRACTION) -> NIWPrior:
        """The default data-derived prior of positions ``x`` (N, D): ``μ0 = mean(x)``,
        ``κ0 = kappa``, ``ν0 = nu`` (default ``D + _NU_EXTRA``) and
        ``Λ0 = (ν0 − D − 1) (scale_fraction · σ̄)² I`` with ``σ̄² = tr(cov x) / D``, so that
        the prior mean of a covariance is ``E[Σ] = (scale_fraction · σ̄)² I`` (see the
        module docstring for why)."""
        data = np.asarray(x, dtype=np.float64)
        d = data.shape[1]
        nu0 = float(d + _NU_EXTRA) if nu is None else float(nu)
        sigma = scale_fraction * _spread(data)
        return cls(mean=data.mean(axis=0), kappa=float(kappa), nu=nu0,
                   scale=(nu0 - d - 1.0) * sigma**2 * np.eye(d))

    @property
    def n_dims(self) -> int:
        """D."""
        return int(self.mean.shape[0])

    def posterior_scale(self, count: ArrayLike, total: FloatArray,
                        outer: FloatArray) -> FloatArray:
        """``Λ_n = Λ0 + Q − s sᵀ / (κ0 + n)`` of statistics of ``y = x − μ0``.

        Parameters
        ----------
        count : array_like, shape (M,)
            ``n`` of each set.
        total : ndarray, shape (M, D)
            ``s = Σ y`` of each set.
        outer : ndarray, shape (M, D, D)
            ``Q = Σ y yᵀ`` of each set.

        Returns
        -------
        ndarray, shape (M, D, D)
        """
        kappa_n = self.kappa + np.asarray(count, dtype=np.float64)
        return (self.scale + outer
                - total[:, :, None] * total[:, None, :] / kappa_n[:, None, None])

    def log_evidence_stats(self, count: ArrayLike, total: FloatArray,
                           outer: FloatArray) -> FloatArray:
        """``log p(X)`` (the module docstring's equation) of sets given by the statistics
        of their centred points ``y = x − μ0`` (see :meth:`posterior_scale`); 0 for an
        empty set. Shape (M,), in nats with x in its own units."""
        n = np.asarray(count, dtype=np.float64)
        d = self.n_dims
        kappa_n = self.kappa + n
        nu_n = self.nu + n
        log_det0 = float(_log_det(self.scale))
        return (-0.5 * n * d * _LOG_PI
                + _log_multigamma(0.5 * nu_n, d) - _log_multigamma(0.5 * self.nu, d)
                + 0.5 * self.nu * log_det0
                - 0.5 * nu_n * _log_det(self.posterior_scale(n, total, outer))
                + 0.5 * d * (math.log(self.kappa) - np.log(kappa_n)))

    def log_evidence(self, x: ArrayLike) -> float:
        """``log p(x_1, …, x_n)``, the marginal likelihood of one set of points (n, D)
        with ``(μ, Σ)`` integrated out, nats."""
        y = np.asarray(x, dtype=np.float64).reshape(-1, self.n_dims) - self.mean
        return float(self.log_evidence_stats(
            [len(y)], y.sum(axis=0)[None], (y.T @ y)[None])[0])


def physical_similarity(positions: FloatArray, velocities: FloatArray,
                        length_scale: float) -> FloatArray:
    """``s_ij = ½ (1 + cos ∠(ẋ_i, ẋ_j)) · exp(−l ‖x_i − x_j‖²)``, shape (N, N).

    A zero velocity has cosine 0 with everything (direction term ½). The diagonal is 1 for
    a nonzero velocity and ½ for a zero one; the sampler does not use it (a self-link has
    the weight α).

    Parameters
    ----------
    positions : ndarray, shape (N, D), units of x.
    velocities : ndarray, shape (N, D), any units (only their directions count).
    length_scale : float
        ``l > 0``, units 1 / x².
    """
    speed = np.linalg.norm(velocities, axis=1)
    unit = velocities / np.where(speed > 0, speed, 1.0)[:, None]
    cosine = np.clip(unit @ unit.T, -1.0, 1.0)
    squared = np.sum(positions**2, axis=1)
    distance2 = np.maximum(squared[:, None] + squared[None, :]
                           - 2.0 * positions @ positions.T, 0.0)
    return 0.5 * (1.0 + cosine) * np.exp(-length_scale * distance2)


def default_length_scale(positions: ArrayLike) -> float:
    """``l = 1 / (2 h²)``, ``h = 0.2 σ̄`` with ``σ̄² = tr(cov x) / D`` (units 1 / x²)."""
    h = _LENGTH_FRACTION * _spread(np.asarray(positions, dtype=np.float64))
    return 1.0 / (2.0 * h * h)


class _LinkSampler:
    """The dd-CRP link state and its collapsed Gibbs sweeps (internal).

    Tables live in slots ``0 … N − 1`` (at most N tables at a time). A slot's statistics
    are a packed row ``[n, s_1 … s_D, Q_11, Q_12 … Q_DD]`` (``Q``'s upper triangle, row
    by row) of the centred points it holds, as Python floats (a handful of tables take
    part in each update, and scalar arithmetic on them is faster than numpy calls); an
    empty slot has a zero row and evidence 0.

    Parameters
    ----------
    y : ndarray, shape (N, D)
        Centred positions ``x − μ0``.
    neighbours : list of ndarray
        Per point ``i``: the points ``j ≠ i`` it may link to.
    similarities : list of ndarray
        Per point: ``s_ij > 0`` of those neighbours.
    alpha : float
        ``α``, the weight of a self-link.
    prior : NIWPrior
    rng : numpy.random.Generator
    """

    def __init__(self, y: FloatArray, neighbours: list[IntArray],
                 similarities: list[FloatArray], alpha: float, prior: NIWPrior,
                 rng: np.random.Generator) -> None:
        n, d = y.shape
        self.n = n
        self.neighbours = neighbours
        self.similarities = similarities
        self.alpha = alpha
        self.log_alpha = math.log(alpha)
        self.log_norm = math.fsum(math.log(alpha + float(s.sum())) for s in similarities)
        self.prior = prior
        self.rng = rng
        upper = np.triu_indices(d)
        self.features = np.hstack([np.ones((n, 1)), y, (y[:, :, None] * y[:, None, :])
                                   [:, upper[0], upper[1]]])
        self.row_evidence = _row_evidence_function(prior, n)
        self.set_links(np.arange(n), np.full(n, self.log_alpha))

    # -- bookkeeping ---------------------------------------------------------------------

    @property
    def links(self) -> IntArray:
        """``c_i`` of every point, shape (N,)."""
        return np.array(self._links, dtype=np.intp)

    def set_links(self, links: ArrayLike, log_weight: ArrayLike) -> None:
        """Replace the links (and their log prior weights ``log α`` or ``log s_ij``) and
        rebuild every table from them."""
        self._links: list[int] = np.asarray(links, dtype=np.intp).tolist()
        self._log_weight: list[float] = np.asarray(log_weight, dtype=np.float64).tolist()
        self.rebuild()

    def rebuild(self) -> None:
        """Tables (labels, statistics, evidence) and the reverse links recomputed from the
        links alone."""
        self._children: list[set[int]] = [set() for _ in range(self.n)]
        for i, j in enumerate(self._links):
            if i != j:
                self._children[j].add(i)
        self.labels = _components(np.array(self._links, dtype=np.intp))
        rows = np.zeros_like(self.features)
        np.add.at(rows, self.labels, self.features)
        self.stats: list[list[float]] = rows.tolist()
        self.log_ev = [self.row_evidence(row) for row in self.stats]
        self._free = [k for k in range(self.n - 1, -1, -1) if self.stats[k][0] == 0.0]

    def draw_from_prior(self) -> None:
        """Links drawn from the dd-CRP prior ``p(c_i = j) ∝ α or s_ij``, tables rebuilt."""
        links = np.arange(self.n)
        log_weight = np.full(self.n, self.log_alpha)
        for i, (neighbours, similarity) in enumerate(zip(self.neighbours, self.similarities)):
            cumulative = np.cumsum(similarity)
            total = self.alpha + (float(cumulative[-1]) if len(cumulative) else 0.0)
            target = self.rng.random() * total - self.alpha
            if target >= 0.0:
                k = min(int(np.searchsorted(cumulative, target, side="right")),
                        len(cumulative) - 1)
                links[i] = neighbours[k]
                log_weight[i] = math.log(float(similarity[k]))
        self.set_links(links, log_weight)

    def log_posterior(self) -> float:
        """``log p(c, Y) = Σ_i (log w_{i c_i} − log Z_i) + Σ_T log p(Y_T)`` (nats, units
        of y), ``w`` the weight ``α`` or ``s_ij`` of the link."""
        return math.fsum(self._log_weight) - self.log_norm + math.fsum(self.log_ev)

    # -- Gibbs ---------------------------------------------------------------------------

    def sweep(self) -> None:
        """One collapsed Gibbs update of every link, in a random order."""
        order = self.rng.permutation(self.n).tolist()
        uniforms = self.rng.random((self.n, 2)).tolist()
        for i, (u_table, u_point) in zip(order, uniforms):
            self._update(i, u_table, u_point)

    def _split_off(self, i: int, old: int) -> list[int] | None:
        """With ``c_i`` removed (``i`` a root): the points whose chain of links reaches
        ``i`` when that no longer includes ``old`` (the table falls in two), else None.

        The links form a functional graph: every table has exactly one cycle. Following
        the links from ``old`` either comes back to ``i`` (``i`` was on the cycle, and the
        table stays whole) or ends on the table's cycle elsewhere; then ``i``'s part is
        its subtree of reverse links, found by a depth-first search.
        """
        links = self._links
        seen = set()
        u = old
        while u != i:
            if u in seen:
                break
            seen.add(u)
            u = links[u]
        else:
            return None
        children = self._children
        part = [i]
        stack = [i]
        while stack:
            for v in children[stack.pop()]:
                part.append(v)
                stack.append(v)
        return part

    def _update(self, i: int, u_table: float, u_point: float) -> None:
        """Resample ``c_i`` from its conditional given the other links (uniforms given)."""
        links, labels, stats, log_ev = self._links, self.labels, self.stats, self.log_ev
        evidence = self.row_evidence
        a = int(labels[i])
        old = links[i]
        members: IntArray | None = None  # points of i's table, when known
        if old != i:
            links[i] = i
            self._children[old].discard(i)
            part = self._split_off(i, old)
            if part is not None:  # the link held the table together: i's part leaves
                members = np.array(part, dtype=np.intp)
                b = self._free.pop()
                labels[members] = b
                split = self.features[members].sum(axis=0).tolist()
                rest = [p - q for p, q in zip(stats[a], split)]
                stats[b], stats[a] = split, rest
                log_ev[b], log_ev[a] = evidence(split), evidence(rest)
                a = b
        neighbours, similarity = self.neighbours[i], self.similarities[i]
        tables = labels[neighbours]
        weight = np.bincount(tables, weights=similarity, minlength=self.n)
        present = weight.nonzero()[0]
        # Tables i may join, the log of their weight Σ_{j ∈ T} s_ij times the evidence
        # ratio, and the merged statistics. i's own table also has the self-link α.
        options = [a]
        log_p = [math.log(self.alpha + float(weight[a]))]
        merged: list[tuple[list[float], float]] = [([], 0.0)]
        own, own_ev = stats[a], log_ev[a]
        for t, w in zip(present.tolist(), weight[present].tolist()):
            if t == a:
                continue
            row = [p + q for p, q in zip(own, stats[t])]
            value = evidence(row)
            options.append(t)
            log_p.append(math.log(w) + value - own_ev - log_ev[t])
            merged.append((row, value))
        choice = 0
        if len(options) > 1:
            top = max(log_p)
            cumulative = list(itertools.accumulate(math.exp(v - top) for v in log_p))
            choice = min(bisect.bisect_right(cumulative, u_table * cumulative[-1]),
                         len(options) - 1)
        t = options[choice]
        # The point within the chosen table, ∝ s_ij (or α for i itself).
        target = u_point * (float(weight[t]) + (self.alpha if t == a else 0.0))
        if t == a and target < self.alpha:
            j, log_w = i, self.log_alpha
        else:
            if t == a:
                target -= self.alpha
            inside = (tables == t).nonzero()[0]
            cumulative_s = np.cumsum(similarity[inside])
            k = min(int(np.searchsorted(cumulative_s, target, side="right")),
                    len(inside) - 1)
            j, log_w = int(neighbours[inside[k]]), math.log(float(similarity[inside[k]]))
            self._children[j].add(i)
        links[i] = j
        self._log_weight[i] = log_w
        if t != a:  # join table t: i's table empties into it
            if members is None:
                members = (labels == a).nonzero()[0]
            labels[members] = t
            stats[t], log_ev[t] = merged[choice]
            stats[a], log_ev[a] = [0.0] * len(own), 0.0
            self._free.append(a)


def _row_evidence_function(prior: NIWPrior, n_max: int) -> Callable[[list[float]], float]:
    """``log p(Y)`` of a packed statistics row ``[n, s, upper(Q)]`` (see
    :class:`_LinkSampler`) as a scalar function, for 0 … n_max points."""
    d = prior.n_dims
    counts = np.arange(n_max + 1, dtype=np.float64)
    half_nu = (0.5 * (prior.nu + counts)).tolist()
    zero = np.zeros((n_max + 1, d))
    constant = (prior.log_evidence_stats(counts, zero, np.zeros((n_max + 1, d, d)))
                + 0.5 * (prior.nu + counts) * float(_log_det(prior.scale))).tolist()
    kappa0 = float(prior.kappa)
    upper = list(zip(*np.triu_indices(d)))
    scale0 = [float(prior.scale[p, q]) for p, q in upper]

    if d == 2:
        l00, l01, l11 = scale0

        def evidence2(row: list[float]) -> float:
            n = int(row[0] + 0.5)
            if n == 0:
                return 0.0
            kappa_n = kappa0 + n
            s0, s1 = row[1], row[2]
            a = l00 + row[3] - s0 * s0 / kappa_n
            b = l01 + row[4] - s0 * s1 / kappa_n
            c = l11 + row[5] - s1 * s1 / kappa_n
            return constant[n] - half_nu[n] * math.log(a * c - b * b)

        return evidence2

    if d == 3:
        m00, m01, m02, m11, m12, m22 = scale0

        def evidence3(row: list[float]) -> float:
            n = int(row[0] + 0.5)
            if n == 0:
                return 0.0
            kappa_n = kappa0 + n
            s0, s1, s2 = row[1] / kappa_n, row[2] / kappa_n, row[3] / kappa_n
            a = m00 + row[4] - s0 * row[1]
            b = m01 + row[5] - s0 * row[2]
            c = m02 + row[6] - s0 * row[3]
            e = m11 + row[7] - s1 * row[2]
            f = m12 + row[8] - s1 * row[3]
            i = m22 + row[9] - s2 * row[3]
            det = a * (e * i - f * f) - b * (b * i - c * f) + c * (b * f - c * e)
            return constant[n] - half_nu[n] * math.log(det)

        return evidence3

    def evidence(row: list[float]) -> float:
        n = int(row[0] + 0.5)
        if n == 0:
            return 0.0
        kappa_n = kappa0 + n
        s = row[1 : 1 + d]
        scale = [[0.0] * d for _ in range(d)]
        for (p, q), l0, value in zip(upper, scale0, row[1 + d :]):
            scale[p][q] = scale[q][p] = l0 + value - s[p] * s[q] / kappa_n
        return constant[n] - half_nu[n] * _log_det_small(scale)

    return evidence


def _components(links: IntArray) -> IntArray:
    """Connected components of the graph of edges ``i — c_i`` (union-find): labels (N,)
    numbered in the order of their smallest point index."""
    n = len(links)
    parent = list(range(n))

    def find(u: int) -> int:
        while parent[u] != u:
            parent[u] = parent[parent[u]]
            u = parent[u]
        return u

    for i, j in enumerate(np.asarray(links).tolist()):
        ri, rj = find(i), find(j)
        if ri != rj:
            parent[max(ri, rj)] = min(ri, rj)
    _, labels = np.unique([find(i) for i in range(n)], return_inverse=True)
    return labels.astype(np.intp)


class PhysicallyConsistentGMM:
    """Physically-consistent Gaussian mixture on positions, K found by a dd-CRP sampler.

    Parameters
    ----------
    concentration : float
        ``α > 0``, the weight of a self-link (a new table); larger gives more clusters.
    length_scale : float or None
        ``l > 0`` of the similarity, units 1 / x²; ``None``: :func:`default_length_scale`.
    n_sweeps : int
        Gibbs sweeps over all the links, >= 1 (LASA shapes settle in 1–11; the MAP sample
        over all of them is kept).
    max_points : int
        At most this many points are clustered, >= 2: with N larger, every
        ``⌈N / max_points⌉``-th point (the first included). A sweep's cost grows like
        N² (400 points: some 0.02 s a sweep on a LASA shape), and K slowly with N (5.7,
        6.4, 7.3 clusters on average over LASA at 200, 400, 800 points).
    reg_covar : float
        Scale-free regularisation ε / σ̄² added to every covariance, >= 0.
    random_state : int or None
        Seed of the sampler's numpy Generator (same seed, same data: same model).

    Attributes
    ----------
    n_components_ : int
        K, the number of tables of the MAP sample.
    priors_ : ndarray, shape (K,)
    means_ : ndarray, shape (K, D)
        Units of x.
    covariances_ : ndarray, shape (K, D, D)
        Symmetric positive definite, units of x².
    labels_ : ndarray, shape (M,)
        Component of every point used (M <= max_points).
    links_ : ndarray, shape (M,)
        The dd-CRP link ``c_i`` of every point used, as an index into the used points.
    sample_indices_ : ndarray, shape (M,)
        Indices of the points used into the given arrays.
    log_posterior_ : list of float
        ``log p(c, X)`` (nats, x in its units) of the initial state and after every sweep.
    best_sweep_ : int
        Sweep of the MAP sample (0: the initial state).
    n_sweeps_ : int
        Sweeps run.
    length_scale_ : float
        ``l`` used.
    prior_ : NIWPrior
        The Normal-inverse-Wishart prior used (units of x).
    """

    def __init__(self, concentration: float = 1.0, length_scale: float | None = None,
                 n_sweeps: int = 20, max_points: int = 400, reg_covar: float = 1e-6,
                 random_state: int | None = 0) -> None:
        self.concentration = concentration
        self.length_scale = length_scale
        self.n_sweeps = n_sweeps
        self.max_points = max_points
        self.reg_covar = reg_covar
        self.random_state = random_state

    # -- fitting -------------------------------------------------------------------------

    def _check(self, positions: ArrayLike,
               velocities: ArrayLike) -> tuple[FloatArray, FloatArray]:
        x = np.asarray(positions, dtype=np.float64)
        v = np.asarray(velocities, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] == 0:
            raise ValueError(f"positions must have shape (N, D), got {x.shape}")
        if v.shape != x.shape:
            raise ValueError(f"velocities must have the shape of positions {x.shape}, "
                             f"got {v.shape}")
        if x.shape[0] < 2:
            raise ValueError(f"positions must hold at least 2 points, got {x.shape[0]}")
        if not np.isfinite(x).all():
            raise ValueError("positions has NaN or inf values")
        if not np.isfinite(v).all():
            raise ValueError("velocities has NaN or inf values")
        alpha = self.concentration
        if not _is_number(alpha) or not math.isfinite(alpha) or alpha <= 0:
            raise ValueError(f"concentration must be a finite number > 0, got {alpha!r}")
        scale = self.length_scale
        if scale is not None and (not _is_number(scale) or not math.isfinite(scale)
                                  or scale <= 0):
            raise ValueError(f"length_scale must be None or a finite number > 0, "
                             f"got {scale!r}")
        if not _is_integer(self.n_sweeps) or self.n_sweeps < 1:
            raise ValueError(f"n_sweeps must be an integer >= 1, got {self.n_sweeps!r}")
        if not _is_integer(self.max_points) or self.max_points < 2:
            raise ValueError(f"max_points must be an integer >= 2, got {self.max_points!r}")
        reg = self.reg_covar
        if not _is_number(reg) or not math.isfinite(reg) or reg < 0:
            raise ValueError(f"reg_covar must be a finite number >= 0, got {reg!r}")
        seed = self.random_state
        if seed is not None and not _is_integer(seed):
            raise ValueError(f"random_state must be an integer or None, got {seed!r}")
        return x, v

    def fit(self, positions: ArrayLike, velocities: ArrayLike) -> PhysicallyConsistentGMM:
        """Cluster positions (N, D) with their velocities (N, D); returns ``self``.

        Only the velocities' directions count; a zero velocity is allowed (its direction
        term is ½ with every point).

        Raises
        ------
        ValueError
            Bad shapes, fewer than 2 points, NaN/inf, or a bad hyperparameter (the message
            names the argument).
        """
        x_all, v_all = self._check(positions, velocities)
        stride = max(1, math.ceil(len(x_all) / int(self.max_points)))
        self.sample_indices_ = np.arange(0, len(x_all), stride)
        x = x_all[self.sample_indices_]
        v = v_all[self.sample_indices_]
        rng = np.random.default_rng(self.random_state)

        self.prior_ = NIWPrior.from_data(x)
        self.length_scale_ = (default_length_scale(x) if self.length_scale is None
                              else float(self.length_scale))
        neighbours, similarities = _neighbours(physical_similarity(x, v, self.length_scale_))
        sampler = _LinkSampler(x - self.prior_.mean, neighbours, similarities,
                               float(self.concentration), self.prior_, rng)
        sampler.draw_from_prior()

        best = sampler.log_posterior()
        best_links, best_labels = sampler.links.copy(), sampler.labels.copy()
        trace = [best]
        self.best_sweep_ = 0
        for sweep in range(1, int(self.n_sweeps) + 1):
            sampler.sweep()
            value = sampler.log_posterior()
            trace.append(value)
            if value > best:
                best = value
                best_links, best_labels = sampler.links.copy(), sampler.labels.copy()
                self.best_sweep_ = sweep
        self.n_sweeps_ = int(self.n_sweeps)
        self.log_posterior_ = trace
        self.links_ = best_links
        self._set_mixture(x, best_labels)
        return self

    def _set_mixture(self, x: FloatArray, labels: IntArray) -> None:
        """``π_k``, ``μ_k``, ``Σ_k`` of the tables ``labels`` (posterior means)."""
        n, d = x.shape
        _, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
        order = np.argsort(first)
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        self.labels_ = rank[inverse].astype(np.intp)
        k = len(order)
        y = x - self.prior_.mean
        count = np.bincount(self.labels_, minlength=k)
        total = np.zeros((k, d))
        np.add.at(total, self.labels_, y)
        outer = np.zeros((k, d, d))
        np.add.at(outer, self.labels_, y[:, :, None] * y[:, None, :])
        prior = self.prior_
        scale = prior.posterior_scale(count, total, outer)
        epsilon = float(self.reg_covar) * _spread(x) ** 2
        covariances = scale / (prior.nu + count - d - 1.0)[:, None, None] + epsilon * np.eye(d)
        self.n_components_ = k
        self.priors_ = count / n
        self.means_ = prior.mean + total / (prior.kappa + count)[:, None]
        self.covariances_ = 0.5 * (covariances + np.swapaxes(covariances, 1, 2))

    # -- evaluation ----------------------------------------------------------------------

    def predict_proba(self, positions: ArrayLike) -> FloatArray:
        """Posteriors ``γ_k(x) = π_k N(x; μ_k, Σ_k) / Σ_j π_j N(x; μ_j, Σ_j)``, shape
        (N, K), rows summing to 1."""
        if not hasattr(self, "means_"):
            raise ValueError("PhysicallyConsistentGMM is not fitted: call fit first")
        x = np.asarray(positions, dtype=np.float64)
        d = self.means_.shape[1]
        if x.ndim != 2 or x.shape[1] != d:
            raise ValueError(f"positions must have shape (N, {d}), got {x.shape}")
        if not np.isfinite(x).all():
            raise ValueError("positions has NaN or inf values")
        log_joint = np.log(self.priors_) + gaussian_log_density(x, self.means_,
                                                                self.covariances_)
        return np.exp(log_joint - logsumexp(log_joint, axis=1, keepdims=True))

    def predict(self, positions: ArrayLike) -> IntArray:
        """Most probable component of every position, shape (N,)."""
        return np.argmax(self.predict_proba(positions), axis=1)


def _neighbours(similarity: FloatArray) -> tuple[list[IntArray], list[FloatArray]]:
    """Per point ``i``: the points ``j ≠ i`` it may link to (``s_ij > 0`` and
    ``s_ij ≥ 1e-12 max_j s_ij``) and their similarities."""
    s = similarity.copy()
    np.fill_diagonal(s, 0.0)
    keep = (s >= _TRUNCATION * s.max(axis=1, keepdims=True)) & (s > 0)
    neighbours = [np.flatnonzero(row) for row in keep]
    return neighbours, [s[i, j] for i, j in enumerate(neighbours)]


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, bool)


def _is_integer(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)
