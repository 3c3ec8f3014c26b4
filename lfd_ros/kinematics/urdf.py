"""The serial chain between two links of a URDF (the ``robot_description`` of a ROS robot).

Read: ``<joint>`` elements with ``type`` (revolute, continuous, prismatic, fixed),
``<parent link>``, ``<child link>``, ``<origin xyz rpy>`` (default zero), ``<axis xyz>``
(default 1 0 0) and ``<limit lower upper velocity>``. Links, inertias, meshes and
transmissions are not needed for kinematics and are ignored. The URDF ``rpy`` is a
rotation about the fixed axes x, then y, then z: :math:`R = R_z(y)\\,R_y(p)\\,R_x(r)`.
Fixed joints on the way are folded into the next joint's origin (or the tip transform);
a floating or planar joint, or a mimic joint, on the way is refused.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from lfd_ros.errors import RobotDescriptionError
from lfd_ros.kinematics.chain import FloatArray, JointKind, SerialChain, rotation_about

__all__ = ["MAX_URDF_BYTES", "chain_from_urdf", "rpy_matrix"]

#: Largest robot description read, bytes (a URDF with meshes inlined is still far below).
MAX_URDF_BYTES = 16 * 1024 * 1024

_MOVING = {"revolute": JointKind.REVOLUTE, "continuous": JointKind.REVOLUTE,
           "prismatic": JointKind.PRISMATIC}


def rpy_matrix(roll: float, pitch: float, yaw: float) -> FloatArray:
    """URDF fixed-axis roll-pitch-yaw, rad → rotation matrix (3, 3)."""
    unit = np.eye(3)
    return (rotation_about(unit[2], np.float64(yaw)) @ rotation_about(unit[1], np.float64(pitch))
            @ rotation_about(unit[0], np.float64(roll)))


@dataclass
class _Joint:
    name: str
    kind: str
    parent: str
    child: str
    origin: FloatArray
    axis: FloatArray
    lower: float
    upper: float
    velocity: float
    mimic: bool


def _numbers(text: str | None, count: int, default: tuple[float, ...], where: str) -> list[float]:
    if text is None:
        return list(default)
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        raise RobotDescriptionError(f"{where}: {text!r} is not {count} numbers") from None
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise RobotDescriptionError(f"{where}: {text!r} is not {count} finite numbers")
    return values


def _joint(element: ET.Element, source: str) -> _Joint:
    name = element.get("name") or ""
    where = f"{source}: joint {name!r}"
    kind = element.get("type") or ""
    links = {}
    for tag in ("parent", "child"):
        child = element.find(tag)
        link = None if child is None else child.get("link")
        if not link:
            raise RobotDescriptionError(f"{where}: no <{tag} link=…>")
        links[tag] = link
    origin = np.eye(4)
    found = element.find("origin")
    if found is not None:
        origin[:3, 3] = _numbers(found.get("xyz"), 3, (0.0, 0.0, 0.0), f"{where}: origin xyz")
        origin[:3, :3] = rpy_matrix(*_numbers(found.get("rpy"), 3, (0.0, 0.0, 0.0),
                                              f"{where}: origin rpy"))
    axis_element = element.find("axis")
    axis = np.array(_numbers(None if axis_element is None else axis_element.get("xyz"), 3,
                             (1.0, 0.0, 0.0), f"{where}: axis xyz"))
    lower, upper, velocity = -math.inf, math.inf, math.inf
    limit = element.find("limit")
    if kind in ("revolute", "prismatic"):
        if limit is None:
            raise RobotDescriptionError(f"{where}: a {kind} joint needs <limit>")
        lower = _numbers(limit.get("lower"), 1, (0.0,), f"{where}: limit lower")[0]
        upper = _numbers(limit.get("upper"), 1, (0.0,), f"{where}: limit upper")[0]
    if limit is not None and limit.get("velocity") is not None:
        velocity = _numbers(limit.get("velocity"), 1, (0.0,), f"{where}: limit velocity")[0]
    return _Joint(name, kind, links["parent"], links["child"], origin, axis, lower, upper,
                  velocity, element.find("mimic") is not None)


def chain_from_urdf(text: str | bytes, base_link: str, tip_link: str,
                    source: str = "robot_description") -> SerialChain:
    """The chain from ``base_link`` to ``tip_link`` of the URDF ``text``.

    Parameters
    ----------
    text : str or bytes
        The URDF XML (at most :data:`MAX_URDF_BYTES`).
    base_link, tip_link : str
        Link names; the tip must be a descendant of the base.
    source : str
        Named in errors (the file or topic the description came from).

    Raises
    ------
    RobotDescriptionError
        Not XML, not a ``<robot>``, a joint malformed, a link missing, no path from the
        base to the tip, or a joint on the path the chain cannot take.
    """
    size = len(text.encode() if isinstance(text, str) else text)
    if size > MAX_URDF_BYTES:
        raise RobotDescriptionError(f"{source}: {size} bytes, more than the {MAX_URDF_BYTES} "
                                    "a robot description may have")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        raise RobotDescriptionError(f"{source}: not valid XML ({err})") from None
    if root.tag != "robot":
        raise RobotDescriptionError(f"{source}: the root element is <{root.tag}>, not <robot>")
    joints = [_joint(element, source) for element in root.iter("joint")
              if element.get("type") is not None]  # <joint> inside <transmission> has no type
    by_child: dict[str, _Joint] = {}
    for joint in joints:
        if joint.child in by_child:
            raise RobotDescriptionError(f"{source}: link {joint.child!r} is the child of two "
                                        f"joints ({by_child[joint.child].name!r}, {joint.name!r})")
        by_child[joint.child] = joint
    links = {j.parent for j in joints} | {j.child for j in joints} \
        | {link.get("name") for link in root.iter("link")}
    for link, role in ((base_link, "base_link"), (tip_link, "tip_link")):
        if link not in links:
            raise RobotDescriptionError(f"{source}: {role} {link!r} is not a link of the robot "
                                        f"(links: {', '.join(sorted(str(k) for k in links))})")
    path: list[_Joint] = []
    link = tip_link
    while link != base_link:
        joint = by_child.get(link)
        if joint is None:
            raise RobotDescriptionError(f"{source}: {tip_link!r} is not below {base_link!r} "
                                        "(no chain of joints leads from the base to the tip)")
        path.append(joint)
        link = joint.parent
    path.reverse()
    return _chain(path, base_link, tip_link, source)


def _chain(path: list[_Joint], base_link: str, tip_link: str, source: str) -> SerialChain:
    names, kinds, origins, axes, lower, upper, velocity = [], [], [], [], [], [], []
    pending = np.eye(4)  # fixed joints since the last moving one
    for joint in path:
        if joint.kind == "fixed":
            pending = pending @ joint.origin
            continue
        if joint.kind not in _MOVING:
            raise RobotDescriptionError(f"{source}: joint {joint.name!r} is {joint.kind!r}; a "
                                        "chain takes revolute, continuous, prismatic and fixed")
        if joint.mimic:
            raise RobotDescriptionError(f"{source}: joint {joint.name!r} mimics another; a "
                                        "mimic joint on the chain is not supported")
        names.append(joint.name)
        kinds.append(_MOVING[joint.kind])
        origins.append(pending @ joint.origin)
        axes.append(joint.axis)
        lower.append(joint.lower)
        upper.append(joint.upper)
        velocity.append(joint.velocity)
        pending = np.eye(4)
    if not names:
        raise RobotDescriptionError(f"{source}: no moving joint between {base_link!r} and "
                                    f"{tip_link!r}")
    try:
        return SerialChain(names=tuple(names), kinds=tuple(kinds), origins=np.array(origins),
                           axes=np.array(axes), tip=pending, lower=np.array(lower),
                           upper=np.array(upper), velocity=np.array(velocity),
                           base_link=base_link, tip_link=tip_link)
    except RobotDescriptionError as err:  # name the description
        raise RobotDescriptionError(f"{source}: {err}") from None
