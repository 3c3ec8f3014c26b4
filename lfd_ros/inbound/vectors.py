"""Number vectors in: ``std_msgs/Float64MultiArray`` goals, commands and forces, and
parameter lists that must fit a model's dimensions.

A vector is taken when it has exactly one finite value per dimension; a parameter list
when it has none (no limit), one (for every dimension) or one per dimension.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.errors import InputError

FloatArray = NDArray[np.float64]

__all__ = ["check_multi_array", "check_per_dimension", "check_vector"]


def check_vector(values: ArrayLike, source: str, names: Sequence[str],
                 field: str = "data") -> FloatArray:
    """``values`` as a finite (D,) array, one value per name of ``names``.

    Raises
    ------
    InputError
        Another count (the names listed), or a NaN/inf value (its index and name).
    """
    vector = np.array(values, dtype=np.float64).reshape(-1)
    if vector.size != len(names):
        raise InputError(source, field, f"{vector.size} values; needs {len(names)} "
                         f"({', '.join(names)})")
    bad = np.flatnonzero(~np.isfinite(vector))
    if bad.size:
        i = int(bad[0])
        raise InputError(source, field, f"{names[i]} is {vector[i]}", index=i)
    return vector


def check_multi_array(msg: Any, source: str, names: Sequence[str]) -> FloatArray:
    """The values of a ``std_msgs/Float64MultiArray`` from ``layout.data_offset`` on, one
    finite value per name of ``names`` (:func:`check_vector`).

    Raises
    ------
    InputError
        ``layout.data_offset`` beyond the data, or what :func:`check_vector` refuses.
    """
    data = msg.data
    offset = int(msg.layout.data_offset)
    if offset > len(data):
        raise InputError(source, "layout.data_offset", f"{offset} is beyond the "
                         f"{len(data)} values")
    return check_vector(np.asarray(data, dtype=np.float64)[offset:], source, names)


def check_per_dimension(parameter: str, values: Sequence[float], names: Sequence[str]
                        ) -> None:
    """Refuse a parameter list (limits, bounds) that cannot fit a model of dimensions
    ``names``: it must have 0, 1 or ``len(names)`` values.

    Raises
    ------
    InputError
        ``parameter <name>: has 7 values; the model has 2 dimensions (x, y): give 1 value
        for all, 2 (one per dimension) or [] for none``.
    """
    count, n_dims = len(values), len(names)
    if count in (0, 1, n_dims):
        return
    raise InputError(f"parameter {parameter}", "length",
                     f"has {count} values; the model has {n_dims} dimension"
                     f"{'s' if n_dims != 1 else ''} ({', '.join(names)}): give 1 value for "
                     f"all, {n_dims} (one per dimension) or [] for none")
