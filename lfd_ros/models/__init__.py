"""Motion models learned from demonstrations (ROS-free), behind one interface
(:class:`MotionModel`)."""

from lfd_ros.models.base import MotionModel, StepResult
from lfd_ros.models.cartesian_dmp import CartesianDMP
from lfd_ros.models.dmp import DMP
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
