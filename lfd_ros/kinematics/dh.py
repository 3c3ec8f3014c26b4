"""A serial chain from a Denavit–Hartenberg table (the fallback when no URDF is at hand).

Each row gives ``a`` (m), ``d`` (m), ``alpha`` (rad) and ``theta`` (rad, the joint's
offset), ``type`` (revolute, the default, or prismatic), ``lower``/``upper`` and
``velocity`` limits. Joint ``i`` contributes, with :math:`q_i` added to ``theta``
(revolute) or to ``d`` (prismatic),

- ``convention: standard``: :math:`T_i = R_z(\\theta_i)\\,T_z(d_i)\\,T_x(a_i)\\,R_x(\\alpha_i)`
  (the joint turns about the z axis of the frame before it);
- ``convention: modified`` (Craig's): :math:`T_i = R_x(\\alpha_i)\\,T_x(a_i)\\,R_z(\\theta_i)
  \\,T_z(d_i)` (``a`` and ``alpha`` of the link before the joint, as Franka documents the
  Panda).

An optional ``tip`` (``xyz`` m, ``rpy`` rad) is a fixed transform after the last joint
(a flange). The table is a mapping (a parsed YAML or JSON file)::

    convention: modified
    base_link: panda_link0
    tip_link: panda_flange
    joints:
      - {name: panda_joint1, a: 0.0, d: 0.333, alpha: 0.0, lower: -2.8973, upper: 2.8973}
      ...
    tip: {xyz: [0.0, 0.0, 0.107]}
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from lfd_ros.errors import RobotDescriptionError
from lfd_ros.kinematics.chain import FloatArray, JointKind, SerialChain
from lfd_ros.kinematics.urdf import rpy_matrix

__all__ = ["chain_from_dh"]


def _transform(rotation: FloatArray | None = None, translation: Any = (0.0, 0.0, 0.0)
               ) -> FloatArray:
    out = np.eye(4)
    if rotation is not None:
        out[:3, :3] = rotation
    out[:3, 3] = translation
    return out


def _number(row: Mapping[str, Any], key: str, default: float, where: str) -> float:
    value = row.get(key, default)
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise RobotDescriptionError(f"{where}: {key} {value!r} is not a number") from None
    if math.isnan(number) or (math.isinf(number) and key not in ("lower", "upper",
                                                                    "velocity")):
        raise RobotDescriptionError(f"{where}: {key} is {number}")
    return number


def chain_from_dh(table: Mapping[str, Any], source: str = "DH table") -> SerialChain:
    """The chain of the DH ``table`` (see the module docstring).

    Raises
    ------
    RobotDescriptionError
        An unknown convention or joint type, a missing or non-numeric value, no joints.
    """
    if not isinstance(table, Mapping):
        raise RobotDescriptionError(f"{source}: a DH table is a mapping, got "
                                    f"{type(table).__name__}")
    convention = table.get("convention", "standard")
    if convention not in ("standard", "modified"):
        raise RobotDescriptionError(f"{source}: convention {convention!r}: standard or modified")
    rows = table.get("joints")
    if not isinstance(rows, list) or not rows:
        raise RobotDescriptionError(f"{source}: joints: a list of at least one row is needed")
    names, kinds, origins, lower, upper, velocity = [], [], [], [], [], []
    tail = np.eye(4)  # standard: the previous row's part after its joint
    for index, row in enumerate(rows):
        where = f"{source}: joints[{index}]"
        if not isinstance(row, Mapping):
            raise RobotDescriptionError(f"{where}: a row is a mapping")
        a, d = _number(row, "a", 0.0, where), _number(row, "d", 0.0, where)
        alpha, theta = _number(row, "alpha", 0.0, where), _number(row, "theta", 0.0, where)
        kind = str(row.get("type", "revolute"))
        if kind not in ("revolute", "prismatic"):
            raise RobotDescriptionError(f"{where}: type {kind!r}: revolute or prismatic")
        link = _transform(rpy_matrix(0.0, 0.0, theta), (0.0, 0.0, 0.0)) \
            @ _transform(None, (0.0, 0.0, d))
        twist = _transform(None, (a, 0.0, 0.0)) @ _transform(rpy_matrix(alpha, 0.0, 0.0))
        if convention == "modified":
            origins.append(twist @ link)
        else:
            origins.append(tail)
            tail = link @ twist
        names.append(str(row.get("name", f"joint{index + 1}")))
        kinds.append(JointKind(kind))
        lower.append(_number(row, "lower", -math.inf, where))
        upper.append(_number(row, "upper", math.inf, where))
        velocity.append(_number(row, "velocity", math.inf, where))
    tip_spec = table.get("tip") or {}
    if not isinstance(tip_spec, Mapping):
        raise RobotDescriptionError(f"{source}: tip: a mapping with xyz and rpy")
    try:
        xyz = np.array(tip_spec.get("xyz", (0.0, 0.0, 0.0)), dtype=float).reshape(3)
        rpy = np.array(tip_spec.get("rpy", (0.0, 0.0, 0.0)), dtype=float).reshape(3)
    except (TypeError, ValueError):
        raise RobotDescriptionError(f"{source}: tip: xyz and rpy are 3 numbers each") from None
    tip = (tail if convention == "standard" else np.eye(4)) @ _transform(rpy_matrix(*rpy), xyz)
    try:
        return SerialChain(names=tuple(names), kinds=tuple(kinds), origins=np.array(origins),
                           axes=np.tile([0.0, 0.0, 1.0], (len(names), 1)), tip=tip,
                           lower=np.array(lower), upper=np.array(upper),
                           velocity=np.array(velocity),
                           base_link=str(table.get("base_link", "base")),
                           tip_link=str(table.get("tip_link", "tip")))
    except RobotDescriptionError as err:  # name the description
        raise RobotDescriptionError(f"{source}: {err}") from None
