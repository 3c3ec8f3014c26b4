"""Motion models learned from demonstrations (ROS-free)."""

from typing import Any

from lfd_ros.models.base import MotionModel, StepResult
from lfd_ros.models.gmm import GaussianMixture
from lfd_ros.models.gmr import GaussianMixtureRegression, GMRDynamics
from lfd_ros.models.seds import SEDS, select_n_components

__all__ = [
    "DMP",
    "SEDS",
    "CartesianDMP",
    "GMRDynamics",
    "GaussianMixture",
    "GaussianMixtureRegression",
    "MotionModel",
    "StepResult",
    "select_n_components",
]

#: DMP models, imported on first access as ``lfd_ros.models.DMP`` / ``.CartesianDMP``.
_LAZY = {"DMP": "lfd_ros.models.dmp", "CartesianDMP": "lfd_ros.models.cartesian_dmp"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'lfd_ros.models' has no attribute {name!r}")
