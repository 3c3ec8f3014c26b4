"""Motion models learned from demonstrations (ROS-free)."""

from lfd_ros.models.base import MotionModel, StepResult

__all__ = ["MotionModel", "StepResult"]
