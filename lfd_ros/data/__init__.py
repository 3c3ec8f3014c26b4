"""Demonstration data (ROS-free): what a demonstration is, reading and writing bags,
message ⇄ numpy conversions, the TF tree, segmentation, preprocessing, and the synthetic
demonstrations behind the bundled bags.

The most used names are re-exported here and imported when first used, so
``from lfd_ros.data import read_demonstrations`` does not load every module:

>>> from lfd_ros.data import Demonstration, read_demonstrations, preprocess  # doctest: +SKIP
"""

from __future__ import annotations

import importlib
from typing import Any

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet, Source

#: Re-exported name → the module of this package that defines it.
_LAZY: dict[str, str] = {
    "read_demonstrations": "bags",
    "bag_info": "bags",
    "Preprocessing": "preprocessing",
    "preprocess": "preprocessing",
}

__all__ = ["Demonstration", "DemonstrationSet", "Source", *_LAZY]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'lfd_ros.data' has no attribute {name!r}")
    return getattr(importlib.import_module(f"lfd_ros.data.{module}"), name)
