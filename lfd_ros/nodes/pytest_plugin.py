"""The pytest side of the launch-free harness: the ``ros`` fixture.

Enable it in a ``conftest.py``::

    pytest_plugins = ["lfd_ros.nodes.pytest_plugin"]

Then a test takes ``ros``, a fresh :class:`~lfd_ros.nodes.harness.RosHarness` (own
``rclpy.Context``, own ROS domain id, one executor), shut down after the test.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from lfd_ros.nodes.harness import RosHarness


@pytest.fixture
def ros() -> Iterator[RosHarness]:
    """A fresh :class:`RosHarness` per test."""
    harness = RosHarness()
    try:
        yield harness
    finally:
        harness.shutdown()
