"""The control math of the robot loop (ROS-free): the control step the generator calls
each tick, the safety filter every command passes, delay handling (state age, Smith
prediction), the checks a model passes before it may drive the robot, and a delayed
simulated robot to test them against.

>>> from lfd_ros.control import ControlSettings, ControlStep, SafetyFilter  # doctest: +SKIP
"""

from lfd_ros.control.safety import SafetyFilter, SafetyLimits
from lfd_ros.control.step import ControlOutput, ControlSettings, ControlStep, StateSample

__all__ = [
    "ControlOutput",
    "ControlSettings",
    "ControlStep",
    "SafetyFilter",
    "SafetyLimits",
    "StateSample",
]
