"""Demonstrations: time-stamped samples of one recorded motion, and sets of them.

A :class:`Demonstration` holds ``T`` samples of a ``D``-dimensional state:

- ``times``: shape ``(T,)``, seconds, strictly increasing;
- ``positions``: shape ``(T, D)``, in the units of the source (rad for joints, m for
  Cartesian positions, unitless for quaternion components);
- ``velocities`` / ``accelerations``: optional, shape ``(T, D)``, units per s / per s².

A :class:`DemonstrationSet` is the demonstrations of one skill; all share the same
dimension names, in the same order.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.errors import DemonstrationError, MissingNameError

FloatArray = NDArray[np.float64]

#: Fewest samples a demonstration may have: a motion needs a start and an end.
MIN_SAMPLES = 2


@dataclass(frozen=True)
class Source:
    """Where a demonstration came from.

    Attributes
    ----------
    path : str
        Bag path (file or rosbag2 folder), or a free-form origin such as ``"synthetic"``.
    topic : str
        Topic the samples were read from ("" when not from a bag).
    start_time, end_time : float
        Span of the samples in the bag's clock, in seconds.
    """

    path: str = ""
    topic: str = ""
    start_time: float = 0.0
    end_time: float = 0.0

    def describe(self) -> str:
        """One-line human-readable origin, e.g. ``bags/reach topic /pose [3.0, 7.5] s``."""
        where = self.path or "<memory>"
        if self.topic:
            where += f" topic {self.topic}"
        return f"{where} [{self.start_time:.3f}, {self.end_time:.3f}] s"


def _as_samples(name: str, values: ArrayLike, n_samples: int | None, label: str) -> FloatArray:
    array = np.asarray(values, dtype=np.float64)
    if array.ndim == 1 and n_samples is not None and array.shape[0] == n_samples:
        array = array[:, None]
    if array.ndim != 2:
        raise DemonstrationError(f"{label}: {name} must have shape (T, D), got {array.shape}")
    if n_samples is not None and array.shape[0] != n_samples:
        raise DemonstrationError(
            f"{label}: {name} has {array.shape[0]} samples but times has {n_samples}"
        )
    return array


def _check_finite(name: str, array: FloatArray, label: str) -> None:
    bad = ~np.isfinite(array)
    if bad.any():
        sample = int(np.argwhere(bad)[0][0])
        raise DemonstrationError(
            f"{label}: {name} has a NaN or inf value at sample {sample}"
        )


@dataclass(frozen=True, eq=False)
class Demonstration:
    """One recorded motion.

    Parameters
    ----------
    times : array_like, shape (T,)
        Sample times in seconds, strictly increasing.
    positions : array_like, shape (T, D)
        Positions. A 1-D array of length T is taken as one dimension.
    names : sequence of str, length D
        Dimension names: joint names, or ``x, y, z, qx, qy, qz, qw`` for poses.
        Defaults to ``q0 … q{D-1}``.
    velocities, accelerations : array_like, shape (T, D), optional
        Time derivatives when they were measured or estimated.
    frame_id : str
        Frame the positions are expressed in ("" for joint space).
    source : Source
        Origin of the samples.
    label : str
        Short name used in error messages, e.g. ``"demonstration 3 of bags/reach"``.

    Raises
    ------
    DemonstrationError
        Empty or too short (fewer than 2 samples), NaN/inf, non-increasing times,
        shapes that do not agree, or a wrong number of names.
    """

    times: FloatArray
    positions: FloatArray
    names: tuple[str, ...] = ()
    velocities: FloatArray | None = None
    accelerations: FloatArray | None = None
    frame_id: str = ""
    source: Source = field(default_factory=Source)
    label: str = "demonstration"

    def __post_init__(self) -> None:
        label = self.label
        times = np.asarray(self.times, dtype=np.float64)
        if times.ndim != 1:
            raise DemonstrationError(f"{label}: times must have shape (T,), got {times.shape}")
        if times.size == 0:
            raise DemonstrationError(f"{label}: the demonstration is empty (no samples)")
        if times.size < MIN_SAMPLES:
            raise DemonstrationError(
                f"{label}: too few samples ({times.size}); at least {MIN_SAMPLES} are needed"
            )
        _check_finite("times", times[:, None], label)
        steps = np.diff(times)
        if (steps <= 0).any():
            sample = int(np.argmax(steps <= 0)) + 1
            raise DemonstrationError(
                f"{label}: times are not strictly increasing at sample {sample} "
                f"({times[sample - 1]:.6f} s then {times[sample]:.6f} s)"
            )
        positions = _as_samples("positions", self.positions, times.size, label)
        if positions.shape[1] == 0:
            raise DemonstrationError(f"{label}: positions have no dimensions")
        _check_finite("positions", positions, label)
        names = tuple(self.names) or tuple(f"q{i}" for i in range(positions.shape[1]))
        if len(names) != positions.shape[1]:
            raise DemonstrationError(
                f"{label}: {len(names)} names for {positions.shape[1]} dimensions"
            )
        if len(set(names)) != len(names):
            raise DemonstrationError(f"{label}: dimension names repeat: {names}")
        derivatives = {}
        for name in ("velocities", "accelerations"):
            value = getattr(self, name)
            if value is None:
                derivatives[name] = None
                continue
            array = _as_samples(name, value, times.size, label)
            if array.shape != positions.shape:
                raise DemonstrationError(
                    f"{label}: {name} shape {array.shape} differs from positions "
                    f"{positions.shape}"
                )
            _check_finite(name, array, label)
            derivatives[name] = array
        for array in (times, positions, *[a for a in derivatives.values() if a is not None]):
            array.flags.writeable = False
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "names", names)
        for name, array in derivatives.items():
            object.__setattr__(self, name, array)

    @property
    def n_samples(self) -> int:
        """Number of samples T."""
        return int(self.times.shape[0])

    @property
    def n_dims(self) -> int:
        """Number of dimensions D."""
        return int(self.positions.shape[1])

    @property
    def duration(self) -> float:
        """``times[-1] - times[0]`` in seconds."""
        return float(self.times[-1] - self.times[0])

    @property
    def start(self) -> FloatArray:
        """First position, shape (D,)."""
        return self.positions[0]

    @property
    def goal(self) -> FloatArray:
        """Last position, shape (D,)."""
        return self.positions[-1]

    @property
    def mean_rate(self) -> float:
        """Mean sample rate in Hz, ``(T - 1) / duration``."""
        return (self.n_samples - 1) / self.duration

    def replace(self, **changes: object) -> Demonstration:
        """A copy with the given fields changed (validated again)."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]

    def select(self, names: Sequence[str]) -> Demonstration:
        """Keep the named dimensions, in the given order.

        Raises
        ------
        MissingNameError
            A name is not a dimension of this demonstration.
        """
        index = _indices_of(names, self.names, self.label)
        return self.replace(
            positions=self.positions[:, index],
            names=tuple(names),
            velocities=None if self.velocities is None else self.velocities[:, index],
            accelerations=None if self.accelerations is None else self.accelerations[:, index],
        )

    def __repr__(self) -> str:
        return (
            f"Demonstration({self.label!r}, {self.n_samples} samples, "
            f"{self.duration:.3f} s, names={list(self.names)})"
        )


def _indices_of(wanted: Sequence[str], available: Sequence[str], label: str) -> list[int]:
    missing = [name for name in wanted if name not in available]
    if missing:
        raise MissingNameError(
            f"{label}: no dimension named {', '.join(missing)}; "
            f"available: {', '.join(available)}"
        )
    return [list(available).index(name) for name in wanted]


class DemonstrationSet(Sequence[Demonstration]):
    """The demonstrations of one skill: one or more, all with the same dimension names.

    Parameters
    ----------
    demonstrations : iterable of Demonstration
        At least one.

    Raises
    ------
    DemonstrationError
        No demonstrations, or dimension names that differ between demonstrations.
    """

    def __init__(self, demonstrations: Iterable[Demonstration]) -> None:
        self._demos = tuple(demonstrations)
        if not self._demos:
            raise DemonstrationError("the demonstration set is empty")
        first = self._demos[0]
        for demo in self._demos[1:]:
            if demo.names != first.names:
                raise DemonstrationError(
                    f"{demo.label} has dimensions {list(demo.names)} but {first.label} "
                    f"has {list(first.names)}: demonstrations of one skill must share them"
                )

    @property
    def names(self) -> tuple[str, ...]:
        """Dimension names shared by every demonstration."""
        return self._demos[0].names

    @property
    def n_dims(self) -> int:
        """Number of dimensions D."""
        return self._demos[0].n_dims

    @property
    def frame_id(self) -> str:
        """Frame of the first demonstration."""
        return self._demos[0].frame_id

    def __len__(self) -> int:
        return len(self._demos)

    @overload
    def __getitem__(self, index: int) -> Demonstration: ...

    @overload
    def __getitem__(self, index: slice) -> DemonstrationSet: ...

    def __getitem__(self, index: int | slice) -> Demonstration | DemonstrationSet:
        if isinstance(index, slice):
            return DemonstrationSet(self._demos[index])
        return self._demos[index]

    def __iter__(self) -> Iterator[Demonstration]:
        return iter(self._demos)

    def map(self, function: Callable[[Demonstration], Demonstration]) -> DemonstrationSet:
        """Apply ``function(Demonstration) -> Demonstration`` to each demonstration."""
        return DemonstrationSet(function(demo) for demo in self._demos)

    def select(self, names: Sequence[str]) -> DemonstrationSet:
        """Keep the named dimensions of every demonstration."""
        return DemonstrationSet(demo.select(names) for demo in self._demos)

    def __repr__(self) -> str:
        return f"DemonstrationSet({len(self)} demonstrations, names={list(self.names)})"
