"""Robot kinematics (ROS-free): a serial chain's forward kinematics and geometric Jacobian,
built from a URDF (``robot_description``) or a DH table, and the bundled arms.

    from lfd_ros.kinematics import bundled_chain
    panda = bundled_chain("panda")
    panda.position(np.zeros(7))     # the flange at q = 0: [0.088, 0, 0.926] m
    panda.position_jacobian(q)      # (3, 7), m/rad
"""

from lfd_ros.kinematics.bundled import (
    BUNDLED_ROBOTS,
    bundled_chain,
    bundled_urdf,
    is_urdf_text,
    load_chain,
)
from lfd_ros.kinematics.chain import JointKind, SerialChain
from lfd_ros.kinematics.dh import chain_from_dh
from lfd_ros.kinematics.urdf import chain_from_urdf

__all__ = ["BUNDLED_ROBOTS", "JointKind", "SerialChain", "bundled_chain", "bundled_urdf",
           "chain_from_dh", "chain_from_urdf", "is_urdf_text", "load_chain"]
