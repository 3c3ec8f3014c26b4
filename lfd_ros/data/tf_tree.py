"""A recorded TF tree: time series of parent→child transforms, and chain look-ups.

A transform ``T_a_b = (t, q)`` maps coordinates in frame ``b`` to frame ``a``:
``p_a = R(q) p_b + t``. Chains compose as ``T_a_c = T_a_b ∘ T_b_c`` with
``(t1, q1) ∘ (t2, q2) = (t1 + R(q1) t2, q1 ⊗ q2)`` and invert as
``T_b_a = (−R(q̄) t, q̄)``. The pose of ``child`` in ``parent`` is ``T_parent_child``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from lfd_ros.data import quaternion
from lfd_ros.errors import MissingNameError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TransformSeries:
    """Samples of one edge ``parent → child``.

    Attributes
    ----------
    parent, child : str
        Frame ids.
    times : ndarray, shape (N,)
        Seconds, strictly increasing.
    transforms : ndarray, shape (N, 7)
        Translation (m) then unit quaternion ``(x, y, z, w)``.
    static : bool
        From ``/tf_static``: valid at every time.
    """

    parent: str
    child: str
    times: FloatArray
    transforms: FloatArray
    static: bool = False

    def at(self, times: FloatArray) -> FloatArray:
        """Transforms at ``times`` (M,), shape (M, 7): linear interpolation of the
        translation, slerp of the rotation, held constant outside the recorded span."""
        if self.static or self.times.size == 1:
            return np.broadcast_to(self.transforms[-1], (times.size, 7)).copy()
        upper = np.clip(np.searchsorted(self.times, times), 1, self.times.size - 1)
        lower = upper - 1
        span = self.times[upper] - self.times[lower]
        fraction = np.clip((times - self.times[lower]) / span, 0.0, 1.0)
        a, b = self.transforms[lower], self.transforms[upper]
        translation = a[:, :3] + fraction[:, None] * (b[:, :3] - a[:, :3])
        rotation = quaternion.slerp(a[:, 3:], b[:, 3:], fraction)
        return np.concatenate([translation, rotation], axis=1)


def compose(first: FloatArray, second: FloatArray) -> FloatArray:
    """``T1 ∘ T2`` for transforms of shape (..., 7)."""
    translation = first[..., :3] + quaternion.rotate(first[..., 3:], second[..., :3])
    rotation = quaternion.multiply(first[..., 3:], second[..., 3:])
    return np.concatenate([translation, rotation], axis=-1)


def invert(transform: FloatArray) -> FloatArray:
    """``T⁻¹`` for transforms of shape (..., 7)."""
    rotation = quaternion.conjugate(transform[..., 3:])
    translation = -quaternion.rotate(rotation, transform[..., :3])
    return np.concatenate([translation, rotation], axis=-1)


class TransformTree:
    """Edges of a TF tree recorded over time, with look-ups along chains of frames."""

    def __init__(self, edges: list[TransformSeries] | None = None) -> None:
        self._edges: dict[tuple[str, str], TransformSeries] = {}
        for edge in edges or []:
            self.add(edge)

    def add(self, edge: TransformSeries) -> None:
        """Add (or replace) the edge ``edge.parent → edge.child``."""
        self._edges[(edge.parent, edge.child)] = edge

    @property
    def edges(self) -> list[TransformSeries]:
        """Every edge, in insertion order."""
        return list(self._edges.values())

    @property
    def frames(self) -> list[str]:
        """Every frame id, sorted."""
        return sorted({frame for key in self._edges for frame in key})

    def chain(self, parent: str, child: str) -> list[tuple[TransformSeries, bool]]:
        """Edges from ``parent`` to ``child``, each with True when walked forward
        (parent→child) and False when walked backward (inverted).

        Raises
        ------
        MissingNameError
            A frame is not in the tree, or the two frames are not connected.
        """
        for frame in (parent, child):
            if frame not in self.frames:
                raise MissingNameError(
                    f"frame {frame!r} is not in the TF tree; frames: {', '.join(self.frames)}"
                )
        neighbours: dict[str, list[tuple[str, TransformSeries, bool]]] = {}
        for (a, b), edge in self._edges.items():
            neighbours.setdefault(a, []).append((b, edge, True))
            neighbours.setdefault(b, []).append((a, edge, False))
        previous: dict[str, tuple[str, TransformSeries, bool] | None] = {parent: None}
        queue = deque([parent])
        while queue:
            frame = queue.popleft()
            for other, edge, forward in neighbours.get(frame, []):
                if other not in previous:
                    previous[other] = (frame, edge, forward)
                    queue.append(other)
        if child not in previous:
            raise MissingNameError(f"frames {parent!r} and {child!r} are not connected by TF")
        steps: list[tuple[TransformSeries, bool]] = []
        frame = child
        while (link := previous[frame]) is not None:
            frame, edge, forward = link
            steps.append((edge, forward))
        return steps[::-1]

    def lookup(
        self, parent: str, child: str, times: FloatArray | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Pose of ``child`` in ``parent`` over time.

        Parameters
        ----------
        parent, child : str
            Frame ids; any chain of edges between them is composed.
        times : ndarray, shape (M,), optional
            Query times (s). Default: the sample times of the chain's dynamic edge with the
            most samples.

        Returns
        -------
        times : ndarray, shape (M,)
        transforms : ndarray, shape (M, 7)
            ``T_parent_child`` at each time: translation (m) then ``(x, y, z, w)``.
        """
        steps = self.chain(parent, child)
        if times is None:
            dynamic = [edge for edge, _ in steps if not edge.static]
            if not dynamic:
                times = np.array([0.0])
            else:
                times = max(dynamic, key=lambda edge: edge.times.size).times
        times = np.asarray(times, dtype=np.float64)
        result = np.zeros((times.size, 7))
        result[:, 6] = 1.0
        for edge, forward in steps:
            sample = edge.at(times)
            result = compose(result, sample if forward else invert(sample))
        result[:, 3:] = quaternion.make_continuous(quaternion.normalize(result[:, 3:]))
        return times, result
