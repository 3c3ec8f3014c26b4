"""What ``fit`` accepts, and the checks every model shares.

``fit(demonstrations)`` takes any of

* a :class:`~lfd_ros.data.demonstration.Demonstration`;
* a :class:`~lfd_ros.data.demonstration.DemonstrationSet`, or a sequence of demonstrations (one
  skill: same dimension names);
* raw arrays: ``fit(times, positions)`` with ``times`` (T,) in s and ``positions`` (T, D).

Raw arrays go through :class:`Demonstration`, so every input gets the same validation
(empty, NaN/inf, non-increasing times, shapes) and raises
:class:`~lfd_ros.errors.DemonstrationError`, a ValueError.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet
from lfd_ros.errors import DemonstrationError

FloatArray = NDArray[np.float64]

DemonstrationsLike = Demonstration | DemonstrationSet | Sequence[Demonstration] | ArrayLike


def as_demonstration_set(
    demonstrations: DemonstrationsLike, positions: ArrayLike | None = None
) -> DemonstrationSet:
    """Normalise the inputs of ``fit`` to a :class:`DemonstrationSet`.

    Raises
    ------
    DemonstrationError
        No demonstration, invalid samples, or arrays without ``positions``.
    """
    if positions is not None:
        if isinstance(demonstrations, (Demonstration, DemonstrationSet)):
            raise DemonstrationError(
                "positions: give either demonstrations or (times, positions), not both"
            )
        return DemonstrationSet([Demonstration(times=demonstrations, positions=positions)])
    if isinstance(demonstrations, DemonstrationSet):
        return demonstrations
    if isinstance(demonstrations, Demonstration):
        return DemonstrationSet([demonstrations])
    if isinstance(demonstrations, Sequence) and not isinstance(demonstrations, (str, bytes)):
        items = list(demonstrations)
        if items and all(isinstance(item, Demonstration) for item in items):
            return DemonstrationSet(items)
        if not items:
            raise DemonstrationError("demonstrations: the demonstration set is empty")
    raise DemonstrationError(
        "demonstrations: expected a Demonstration, a DemonstrationSet, a sequence of "
        f"Demonstration or (times, positions) arrays, got {type(demonstrations).__name__}"
    )


def derivatives(demo: Demonstration) -> tuple[FloatArray, FloatArray]:
    """Velocities and accelerations of a demonstration, shape (T, D) each.

    Measured/estimated ones are used when the demonstration has them. Otherwise finite
    differences: on a uniform grid with T ≥ 5, fourth-order central stencils
    ``(y₋₂ − 8y₋₁ + 8y₊₁ − y₊₂)/12h`` and ``(−y₋₂ + 16y₋₁ − 30y + 16y₊₁ − y₊₂)/12h²``;
    otherwise (and next to the ends) second-order ones — ``np.gradient`` and the
    three-point second difference ``2 [(y₊ − y)/h₊ − (y − y₋)/h₋] / (h₊ + h₋)`` — with
    the end accelerations extrapolated linearly.
    """
    times, positions = demo.times, demo.positions
    n = demo.n_samples
    if demo.velocities is None and demo.accelerations is None and n >= 5:
        steps = np.diff(times)
        h = (times[-1] - times[0]) / (n - 1)
        if np.ptp(steps) <= 1e-9 * h:
            return _uniform_derivatives(positions, h)
    if demo.velocities is not None:
        velocities = np.asarray(demo.velocities)
    else:
        velocities = np.gradient(positions, times, axis=0, edge_order=2 if n >= 3 else 1)
    if demo.accelerations is not None:
        return velocities, np.asarray(demo.accelerations)
    if n < 3:
        return velocities, np.zeros_like(positions)
    if demo.velocities is not None:
        return velocities, np.gradient(velocities, times, axis=0, edge_order=2)
    return velocities, _second_difference(times, positions)


def _second_difference(times: FloatArray, positions: FloatArray) -> FloatArray:
    """Three-point second derivative on any grid (T ≥ 3), ends extrapolated linearly."""
    steps = np.diff(times)[:, None]
    slopes = np.diff(positions, axis=0) / steps
    accelerations = np.empty_like(positions)
    accelerations[1:-1] = 2.0 * np.diff(slopes, axis=0) / (steps[1:] + steps[:-1])
    if positions.shape[0] >= 4:
        accelerations[0] = 2.0 * accelerations[1] - accelerations[2]
        accelerations[-1] = 2.0 * accelerations[-2] - accelerations[-3]
    else:
        accelerations[0] = accelerations[-1] = accelerations[1]
    return accelerations


def _uniform_derivatives(y: FloatArray, h: float) -> tuple[FloatArray, FloatArray]:
    """Fourth-order central differences inside, second-order next to the ends (T ≥ 5)."""
    velocities = np.empty_like(y)
    accelerations = np.empty_like(y)
    outer = y[4:] - y[:-4]
    inner = y[3:-1] - y[1:-3]
    velocities[2:-2] = (8.0 * inner - outer) / (12.0 * h)
    accelerations[2:-2] = (
        16.0 * (y[3:-1] + y[1:-3]) - 30.0 * y[2:-2] - (y[4:] + y[:-4])
    ) / (12.0 * h * h)
    velocities[1] = (y[2] - y[0]) / (2.0 * h)
    velocities[-2] = (y[-1] - y[-3]) / (2.0 * h)
    velocities[0] = (-3.0 * y[0] + 4.0 * y[1] - y[2]) / (2.0 * h)
    velocities[-1] = (3.0 * y[-1] - 4.0 * y[-2] + y[-3]) / (2.0 * h)
    accelerations[1] = (y[2] - 2.0 * y[1] + y[0]) / (h * h)
    accelerations[-2] = (y[-1] - 2.0 * y[-2] + y[-3]) / (h * h)
    accelerations[0] = 2.0 * accelerations[1] - accelerations[2]
    accelerations[-1] = 2.0 * accelerations[-2] - accelerations[-3]
    return velocities, accelerations


def check_positive(name: str, value: object) -> float:
    """``value`` as a float, or ValueError naming ``name`` unless finite and > 0."""
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {value!r}") from None
    if not (math.isfinite(number) and number > 0.0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return number


def check_in_range(name: str, value: object, low: float, high: float, unit: str = "") -> float:
    """``value`` as a float, or ValueError naming ``name`` unless in ``[low, high]``."""
    number = check_positive(name, value) if low > 0 else check_nonnegative(name, value)
    if not low <= number <= high:
        raise ValueError(f"{name} must be in [{low:g}, {high:g}]{' ' + unit if unit else ''}, "
                         f"got {value!r}")
    return number


def check_nonnegative(name: str, value: object) -> float:
    """``value`` as a float, or ValueError naming ``name`` unless finite and ≥ 0."""
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a non-negative number, got {value!r}") from None
    if not (math.isfinite(number) and number >= 0.0):
        raise ValueError(f"{name} must be a non-negative finite number, got {value!r}")
    return number


def check_vector(name: str, value: ArrayLike, size: int) -> FloatArray:
    """``value`` as a float array of shape (size,), or ValueError naming ``name``."""
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a vector of {size} numbers, got {value!r}") from None
    if array.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {np.shape(value)}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} has a NaN or inf value: {array.tolist()}")
    return array
