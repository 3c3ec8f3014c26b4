"""lfd_ros: learning robot motions from demonstration, for ROS 2 Jazzy.

The package's core (this package, except :mod:`lfd_ros.nodes`) is ROS-free: it imports
numpy and scipy only, and reads and writes bags with ``rosbags``.
"""

import os

# The models do small-matrix algebra (2×2 to 14×14) in tight loops, where a multi-threaded
# BLAS only adds overhead (measured: SEDS fits ~10× slower on 2 cores). Pin it to one
# thread unless the user chose otherwise; this must happen before numpy is imported.
for _variable in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet, Source  # noqa: E402
from lfd_ros.errors import (  # noqa: E402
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
