"""Taking the newest message of a subscription that no executor spins.

The generator reads its robot state this way: at tick time, from a subscription of a
helper node that is never spun, so no callback per state message competes with the control
timer. rclpy has no public call for "take one message now" outside an executor; this module
is the one place that relies on the one it has, ``subscription.handle.take_message(msg_type,
raw)`` (what ``rclpy.executors`` and ``rclpy.wait_for_message`` call): it returns
``(message, info)`` for the oldest waiting sample, or ``None`` when none is waiting, with
``info["received_timestamp"]`` the reception time in ns (system clock). Pinned by
``test/test_latest_message.py``.
"""

from __future__ import annotations

from typing import Any

from rclpy.qos import HistoryPolicy
from rclpy.subscription import Subscription

__all__ = ["take_latest"]


def take_latest(subscription: Subscription, raw: bool = False) -> tuple[Any, float] | None:
    """The newest message waiting in ``subscription``, and its reception time.

    Every waiting message is taken, and the newest is returned: at most ``depth`` takes for
    a ``KEEP_LAST`` history of that depth (no more can wait: with the depth 1 of a state
    subscription, one take), until the queue is empty for ``KEEP_ALL``.

    Parameters
    ----------
    subscription : rclpy.subscription.Subscription
        A subscription that no executor spins (its callback is never called).
    raw : bool, optional
        Return the serialized message (``bytes``, CDR) instead of the message object;
        taking it is about three times cheaper than converting it to Python.

    Returns
    -------
    tuple or None
        ``(message, received_wall)``: the message (or its bytes) and its reception time,
        s since the epoch (the system clock); None when no message was waiting.
    """
    qos = subscription.qos_profile
    takes = qos.depth if qos.history == HistoryPolicy.KEEP_LAST and qos.depth > 0 else None
    newest = None
    handle = subscription.handle
    with handle:
        while takes is None or takes > 0:
            taken = handle.take_message(subscription.msg_type, raw)
            if taken is None:
                break
            newest = taken
            if takes is not None:
                takes -= 1
    if newest is None:
        return None
    message, info = newest
    return message, info["received_timestamp"] * 1e-9
