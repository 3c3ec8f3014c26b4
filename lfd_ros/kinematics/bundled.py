"""The robots shipped with lfd_ros, as URDF (kinematics only): the Franka Emika Panda (the
robot of the bundled ``arm_7dof`` bag) and the KUKA LBR iiwa 14 R820."""

from __future__ import annotations

from importlib import resources

from lfd_ros.errors import RobotDescriptionError
from lfd_ros.kinematics.chain import SerialChain
from lfd_ros.kinematics.urdf import chain_from_urdf

__all__ = ["BUNDLED_ROBOTS", "bundled_chain", "bundled_urdf"]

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
