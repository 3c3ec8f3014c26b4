"""The robots shipped with lfd_ros, as URDF (kinematics only): the Franka Emika Panda (the
robot of the bundled ``arm_7dof`` bag) and the KUKA LBR iiwa 14 R820."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from lfd_ros.errors import RobotDescriptionError
from lfd_ros.kinematics.chain import SerialChain
from lfd_ros.kinematics.urdf import MAX_URDF_BYTES, chain_from_urdf

__all__ = ["BUNDLED_ROBOTS", "bundled_chain", "bundled_urdf", "is_urdf_text", "load_chain"]

#: name → (base link, flange link)
BUNDLED_ROBOTS: dict[str, tuple[str, str]] = {
    "panda": ("panda_link0", "panda_link8"),
    "iiwa14": ("iiwa_link_0", "iiwa_link_ee"),
}


def bundled_urdf(name: str) -> str:
    """The URDF text of the bundled robot ``name`` (one of :data:`BUNDLED_ROBOTS`)."""
    if name not in BUNDLED_ROBOTS:
        raise RobotDescriptionError(f"robot {name!r} is not bundled (bundled: "
                                    f"{', '.join(BUNDLED_ROBOTS)})")
    return (resources.files("lfd_ros.kinematics") / "robots" / f"{name}.urdf").read_text()


def bundled_chain(name: str, base_link: str | None = None,
                  tip_link: str | None = None) -> SerialChain:
    """The chain of the bundled robot ``name``, base to flange unless links are given."""
    base, tip = BUNDLED_ROBOTS.get(name, (None, None))
    text = bundled_urdf(name)
    return chain_from_urdf(text, base_link or str(base), tip_link or str(tip),
                           source=f"bundled robot {name}")


def is_urdf_text(robot: str) -> bool:
    """Whether ``robot`` is a URDF document itself (what ``/robot_description`` carries),
    not a robot's name or a file's path."""
    return robot.lstrip().startswith("<")


def load_chain(robot: str, base_link: str = "", tip_link: str = "") -> SerialChain:
    """The chain of ``robot``: a bundled robot's name (:data:`BUNDLED_ROBOTS`), the path of
    a URDF file, or a URDF document (:func:`is_urdf_text`: the ``/robot_description`` of a
    running robot stack); ``base_link`` and ``tip_link`` ("" = a bundled robot's base and
    flange; a URDF file or document needs both).

    Raises
    ------
    RobotDescriptionError
        Unknown robot, unreadable file, links not given for a file, or what
        :func:`~lfd_ros.kinematics.urdf.chain_from_urdf` refuses.
    """
    if robot in BUNDLED_ROBOTS:
        return bundled_chain(robot, base_link or None, tip_link or None)
    if is_urdf_text(robot):
        if not (base_link and tip_link):
            raise RobotDescriptionError("a robot description (URDF text) needs base_link and "
                                        "tip_link (the links the chain runs between)")
        return chain_from_urdf(robot, base_link, tip_link, source="robot description")
    path = Path(robot).expanduser()
    if not path.is_file():
        raise RobotDescriptionError(f"robot {robot!r} is neither a bundled robot ("
                                    f"{', '.join(BUNDLED_ROBOTS)}) nor a URDF file")
    if not (base_link and tip_link):
        raise RobotDescriptionError(f"{path}: base_link and tip_link are needed with a URDF "
                                    "file (the links the chain runs between)")
    try:
        size = path.stat().st_size
        if size > MAX_URDF_BYTES:
            raise RobotDescriptionError(f"{path}: {size} bytes, more than the "
                                        f"{MAX_URDF_BYTES} a robot description may have")
        text = path.read_bytes()
    except OSError as err:
        raise RobotDescriptionError(f"{path}: cannot be read ({err.strerror})") from None
    return chain_from_urdf(text, base_link, tip_link, source=str(path))
