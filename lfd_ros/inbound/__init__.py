"""Everything a node takes, checked in one place before anything uses it (ROS-free).

Each check returns the value the node may use or raises one typed error,
:class:`lfd_ros.errors.InputError` (``ModelFormatError`` for model text), whose one-line
message names the topic, the field and the index: :mod:`~lfd_ros.inbound.joint_state`
(unique names, one finite position per name), :mod:`~lfd_ros.inbound.geometry` (finite
poses, twists and wrenches, unit quaternions), :mod:`~lfd_ros.inbound.vectors`
(Float64MultiArray goals and commands, parameter lists per model dimension),
:mod:`~lfd_ros.inbound.goals` (PointStamped / PoseStamped goals: frame and coordinates),
:mod:`~lfd_ros.inbound.stamps` (header stamps against arrival and the clock),
:mod:`~lfd_ros.inbound.model_json` (size limit, any parser or builder failure).
"""

from lfd_ros.data.conversions import check_names
from lfd_ros.inbound.geometry import (
    check_pose,
    check_quaternion,
    check_twist,
    check_wrench,
)
from lfd_ros.inbound.goals import point_coordinates, pose_coordinates, stamped_goal
from lfd_ros.inbound.joint_state import JointReading, JointSelector
from lfd_ros.inbound.model_json import MAX_MODEL_BYTES, parse_model_json, read_model_file
from lfd_ros.inbound.stamps import StampCheck
from lfd_ros.inbound.vectors import check_multi_array, check_per_dimension, check_vector

__all__ = ["MAX_MODEL_BYTES", "JointReading", "JointSelector", "StampCheck", "check_multi_array",
           "check_names", "check_per_dimension", "check_pose", "check_quaternion",
           "check_twist", "check_vector", "check_wrench", "parse_model_json",
           "point_coordinates", "pose_coordinates", "read_model_file", "stamped_goal"]
