"""What ``fit`` accepts, and the checks every model shares.

``fit(demonstrations)`` takes any of

* a :class:`~lfd_ros.data.demonstration.Demonstration`;
* a :class:`~lfd_ros.data.demonstration.DemonstrationSet`, or a sequence (any iterable) of
  demonstrations (one skill: same dimension names);
* raw arrays: ``fit(times, positions)`` with ``times`` (T,) in s and ``positions`` (T, D).

Raw arrays go through :class:`Demonstration`, so every input gets the same validation
(empty, NaN/inf, non-increasing times, shapes) and raises
:class:`~lfd_ros.errors.DemonstrationError`, a ValueError.

Velocities and accelerations come from the one policy every model uses,
:func:`lfd_ros.data.model_inputs.model_inputs`. The scalar and vector checks here
(:func:`check_positive`, :func:`check_in_range`, :func:`check_nonnegative`,
:func:`check_vector`) are shared by every model, the dynamical systems' control-loop path
included (``check_vector(..., copy=False)``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet
from lfd_ros.errors import DemonstrationError

FloatArray = NDArray[np.float64]

DemonstrationsLike = (
    Demonstration | DemonstrationSet | Sequence[Demonstration] | Iterable[Demonstration] | ArrayLike
)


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
    if isinstance(demonstrations, Iterable) and not isinstance(
        demonstrations, (str, bytes, np.ndarray)
    ):
        items = list(demonstrations)
        if not items:
            raise DemonstrationError("demonstrations: the demonstration set is empty")
        bad = sorted({type(item).__name__ for item in items if not isinstance(item, Demonstration)})
        if not bad:
            return DemonstrationSet(items)
        raise DemonstrationError(
            f"demonstrations: expected Demonstration objects, got {', '.join(bad)} (raw "
            f"arrays go as fit(times, positions))"
        )
    raise DemonstrationError(
        "demonstrations: expected a Demonstration, a DemonstrationSet, a sequence of "
        f"Demonstration or (times, positions) arrays, got {type(demonstrations).__name__}"
    )


def check_positive(name: str, value: object) -> float:
    """``value`` as a float, or ValueError naming ``name`` unless finite and > 0."""
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a positive number, got {value!r}") from err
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
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a non-negative number, got {value!r}") from err
    if not (math.isfinite(number) and number >= 0.0):
        raise ValueError(f"{name} must be a non-negative finite number, got {value!r}")
    return number


def check_vector(name: str, value: ArrayLike, size: int, *, copy: bool = True) -> FloatArray:
    """``value`` as a float array of shape (size,), or ValueError naming ``name``.

    Shared by every model (start, goal, state, velocity, loaded vectors). A float64
    ndarray of the right shape is checked without conversion — the control loop's case —
    and returned as is when ``copy=False`` (the caller must not keep it); anything else
    is converted to a new array.

    Raises
    ------
    ValueError
        Not numeric, a shape other than (size,), or a NaN/inf component.
    """
    if value.__class__ is np.ndarray and value.dtype == np.float64 and value.shape == (size,):
        array = value.copy() if copy else value  # type: ignore[union-attr]
    else:
        try:
            array = np.array(value, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise ValueError(f"{name} must be a vector of {size} numbers, got {value!r}") from err
        if array.shape != (size,):
            raise ValueError(f"{name} must have shape ({size},), got {np.shape(value)}")
    # One dot product tells NaN/inf apart in the common case; overflow of huge finite
    # values falls back to the elementwise test.
    if not math.isfinite(float(array.dot(array))) and not np.isfinite(array).all():
        raise ValueError(f"{name} has a NaN or inf value: {array.tolist()}")
    return array
