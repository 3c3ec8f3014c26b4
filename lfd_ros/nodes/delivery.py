"""Seeing a node's last messages delivered before its publishers go away.

A publisher destroyed right after ``publish`` may drop what it has not sent, or what a
reliable subscriber has not acknowledged yet: the last zero of a node that is shutting down
must not die with it. :func:`wait_for_delivery` waits for the acknowledgements, with a
bound, and never raises.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from rclpy.duration import Duration

__all__ = ["ZERO_DELIVERY_TIMEOUT", "wait_for_delivery"]

#: s a node waits, per publisher, for its subscribers to acknowledge its last zero.
ZERO_DELIVERY_TIMEOUT = 0.5


def wait_for_delivery(publishers: Iterable[Any],
                      timeout: float = ZERO_DELIVERY_TIMEOUT) -> list[str]:
    """Wait until every subscriber of each of ``publishers`` has acknowledged what was
    published, up to ``timeout`` s per publisher; return the topics that were not (or could
    not say). Call it before the publishers go away, never in a control tick."""
    unacknowledged = []
    for publisher in publishers:
        try:
            acknowledged = publisher.wait_for_all_acked(Duration(seconds=timeout))
        except Exception:  # a publisher that cannot say: counted as not acknowledged
            acknowledged = False
        if not acknowledged:
            unacknowledged.append(publisher.topic_name)
    return unacknowledged
