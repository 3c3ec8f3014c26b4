"""A ROS domain id of one's own: no other process of this machine uses it meanwhile.

A domain id ``d`` is held by binding the TCP port ``32768 + d`` for as long as it is used,
the convention of ``domain_coordinator`` (ament_cmake_ros), so the demo, the tests and
``colcon test`` runs of other packages coordinate with each other. The id in the
environment's ``ROS_DOMAIN_ID`` (the user's own ROS graph, perhaps a robot) is never taken.
"""

from __future__ import annotations

import contextlib
import os
import socket
from collections.abc import Iterator

#: Domain d is held by binding the port PORT_BASE + d (as domain_coordinator does).
PORT_BASE = 32768
#: Domain ids handed out: 1 … 100 (0 is ROS's default domain).
DOMAIN_IDS = range(1, 101)


def _user_domain_id() -> int | None:
    try:
        return int(os.environ.get("ROS_DOMAIN_ID", "0") or "0")
    except ValueError:
        return None


@contextlib.contextmanager
def unique_domain_id() -> Iterator[int]:
    """Hold a ROS domain id in 1 … 100 that no other cooperating process of this machine
    holds, and that is not the environment's ``ROS_DOMAIN_ID``.

    Yields
    ------
    int
        The domain id, held until the ``with`` block ends.

    Raises
    ------
    RuntimeError
        When every id is taken.
    """
    user = _user_domain_id()
    first = os.getpid() % len(DOMAIN_IDS)  # parallel processes start their search apart
    for offset in range(len(DOMAIN_IDS)):
        domain_id = DOMAIN_IDS[(first + offset) % len(DOMAIN_IDS)]
        if domain_id == user:
            continue
        holder = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            holder.bind(("", PORT_BASE + domain_id))
        except OSError:
            holder.close()
            continue
        try:
            yield domain_id
        finally:
            holder.close()
        return
    raise RuntimeError(f"no free ROS domain id in {DOMAIN_IDS.start}…{DOMAIN_IDS.stop - 1}: "
                       f"ports {PORT_BASE + DOMAIN_IDS.start}… are all bound")
