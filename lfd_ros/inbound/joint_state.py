"""``sensor_msgs/JointState`` in: the named joints of one arm, or a refusal that says why.

The rules (unique names, one finite position per name, velocities and efforts per name or
ignored) and the selector live in :mod:`lfd_ros.data.joint_selector`, which the bag
reader shares; the nodes take it from here, with NaN/inf positions refused.
"""

from __future__ import annotations

from lfd_ros.data.conversions import check_names
from lfd_ros.data.joint_selector import JointReading, JointSelector

__all__ = ["JointReading", "JointSelector", "check_names"]
