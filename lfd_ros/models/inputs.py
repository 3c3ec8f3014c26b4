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
included (``check_vector(..., copy=False)``); so are the per-axis checks of the control
laws (:func:`check_per_axis`: a scalar or one value per axis, each in range;
:func:`check_limit`: an optional positive limit).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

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


def _first_bad(name: str, array: FloatArray, good: NDArray[np.bool_], requirement: str,
               scalar: bool) -> None:
    """ValueError naming ``name`` (and the first bad index unless ``scalar``) where ``good``
    is False; nothing when every entry is good."""
    if good.all():
        return
    index = tuple(int(i) for i in np.argwhere(~good)[0])
    label = name if scalar else f"{name}[{', '.join(map(str, index))}]"
    raise ValueError(f"{label} = {array[index]}: must be {requirement}")


def check_per_axis(name: str, value: float | ArrayLike, size: int | tuple[int, ...] | None,
                   *, low: float | None = 0.0, low_open: bool = False,
                   finite: bool = True) -> FloatArray:
    """A scalar (the same for every axis) or one value per axis, checked entry by entry.

    Parameters
    ----------
    name : str
        The field, for the error message.
    value : float or array_like
        A number, or an array that broadcasts to ``size``.
    size : int, tuple of int or None
        D (the result is (D,)) or a full shape to broadcast to; None: keep the shape of
        ``value`` (a settings check before the size is known).
    low : float or None
        Each entry must be ≥ ``low`` (> ``low`` with ``low_open``); None: no bound.
    low_open : bool
        Whether ``low`` itself is refused.
    finite : bool
        Whether ±inf is refused (NaN always is).

    Returns
    -------
    ndarray
        A new float array of shape ``size`` (or the shape of ``value``).

    Raises
    ------
    ValueError
        Not numeric, a shape that does not broadcast, or an entry out of range, naming
        ``name`` and, for an array, the first bad index (``kp[1] = -2.0: must be a finite
        number >= 0``).
    """
    shape = (size,) if isinstance(size, int) else size
    what = ("numbers" if shape is None else f"{shape[0]} numbers" if len(shape) == 1
            else f"of shape {shape}")
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a number or {what}, got {value!r}") from err
    scalar = array.ndim == 0
    if shape is None:
        array = array.copy()
    else:
        try:
            array = np.broadcast_to(array, shape).copy()
        except ValueError as err:
            raise ValueError(f"{name} must be a number or {what}, got shape "
                             f"{array.shape}") from err
    good = np.isfinite(array) if finite else ~np.isnan(array)
    requirement = "a finite number" if finite else "a number"
    if low is not None:
        good &= (array > low) if low_open else (array >= low)
        requirement += f" {'>' if low_open else '>='} {low:g}"
    if not finite:
        requirement += " (inf: no limit)" if low is not None else " (±inf: no limit)"
    _first_bad(name, array, good, requirement, scalar)
    return array


def check_limit(name: str, value: float | ArrayLike | None,
                size: int | None = None) -> FloatArray | None:
    """An optional positive limit: None (no limit), or a number or one per axis, each > 0
    (``inf``: no limit on that axis).

    Parameters
    ----------
    name : str
        The field, for the error message.
    value : float, array_like or None
        The limit.
    size : int, optional
        D, to broadcast to (D,); None: keep the shape of ``value``.

    Returns
    -------
    ndarray or None
        The limit as a new float array, or None for no limit.

    Raises
    ------
    ValueError
        Not numeric, a shape that does not broadcast to ``size``, or an entry NaN or ≤ 0,
        naming ``name`` (and the index for an array).
    """
    if value is None:
        return None
    return check_per_axis(name, value, size, low=0.0, low_open=True, finite=False)


def finite_or_none(values: ArrayLike | None, size: int) -> FloatArray | None:
    """``values`` as a float copy (size,) if it is one and finite, else None (never
    raises: for holding on the last good value)."""
    if values is None:
        return None
    try:
        array = np.array(values, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    return array if array.shape == (size,) and np.isfinite(array).all() else None


def model_array(data: dict[str, Any], key: str, shape: tuple[int, ...] | None = None
                ) -> FloatArray:
    """The numeric array ``data[key]`` of a model dict, of ``shape`` when given, finite.

    Raises
    ------
    ValueError
        Naming ``key``: missing, not numeric, of another shape, or NaN/inf values.
    """
    if key not in data:
        raise ValueError(f"{key}: missing from the model dict")
    try:
        array = np.asarray(data[key], dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{key}: not a numeric array ({error})") from error
    if shape is not None and array.shape != shape:
        raise ValueError(f"{key}: must have shape {shape}, got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{key}: NaN or inf values")
    return array
