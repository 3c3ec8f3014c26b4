"""lfd_ros: learning robot motions from demonstration, for ROS 2 Jazzy.

The package's core (this package, except :mod:`lfd_ros.nodes`) is ROS-free: it imports
numpy and scipy only, and reads and writes bags with ``rosbags``.
"""

from lfd_ros.demonstration import Demonstration, DemonstrationSet, Source
from lfd_ros.errors import (
    BagError,
    DemonstrationError,
    LfdError,
    MissingNameError,
    TopicNotFoundError,
    UnsupportedMessageTypeError,
)

__version__ = "0.1.0"

__all__ = [
    "BagError",
    "Demonstration",
    "DemonstrationError",
    "DemonstrationSet",
    "LfdError",
    "MissingNameError",
    "Source",
    "TopicNotFoundError",
    "UnsupportedMessageTypeError",
    "__version__",
]
