"""Distances between a reproduced trajectory and a demonstration, and errors of a
dynamical system's velocities (ROS-free; they need only :mod:`lfd_ros.data`, so the models
use them to choose their size and the evaluation to score them).

* :func:`dtw_distance` (alias :func:`dtw`) — exact dynamic time warping (Sakoe & Chiba
  1978) with the Euclidean distance, the reference paper's metric (Sec. IV.A):
  trajectories may differ in length (:mod:`~lfd_ros.metrics.time_warping`).
* :func:`fastdtw_distance` / :func:`fastdtw_path` — FastDTW (Salvador & Chan 2007), the
  multi-resolution approximation of the same DTW (an upper bound on it) in O(n·radius)
  time and memory (:mod:`~lfd_ros.metrics.time_warping`).
* :func:`rmse` — root-mean-square error on a common time grid
  (:mod:`~lfd_ros.metrics.pointwise`).
* :func:`edot` — the velocity error measure of SEDS (Khansari-Zadeh & Billard 2011)
  (:mod:`~lfd_ros.metrics.velocity`).
* :func:`swept_error_area` — the swept error area, SEA (Khansari-Zadeh & Billard 2014)
  (:mod:`~lfd_ros.metrics.area`).

All take arrays of shape (T, D) (a 1-D array is one dimension) or
:class:`~lfd_ros.data.demonstration.Demonstration` objects (their positions; for
:func:`edot`, velocity arrays), checked by :mod:`~lfd_ros.metrics.paths`. See
``docs/metrics.md``.
"""

from lfd_ros.metrics.area import swept_error_area
from lfd_ros.metrics.pointwise import rmse
from lfd_ros.metrics.time_warping import dtw, dtw_distance, fastdtw_distance, fastdtw_path
from lfd_ros.metrics.velocity import edot

__all__ = [
    "dtw",
    "dtw_distance",
    "edot",
    "fastdtw_distance",
    "fastdtw_path",
    "rmse",
    "swept_error_area",
]
