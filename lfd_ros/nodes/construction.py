"""A node whose construction fails is destroyed before the error leaves it.

A node's ``__init__`` that raises (a bad parameter, a model file refused) leaves a
half-built rclpy node behind: its handle, its publishers, the ``/rosout`` publisher rcl
registered under the node's name. In a process that goes on — a test session, a launcher
that retries — that registration outlives the error, and the next node of the same name
logs to the dead one's ``/rosout`` publisher: its lines never reach ``/rosout`` (seen in
the test suite: a refused ``assistance_model_file`` at construction silenced every later
``teleop_mapping``'s ``/rosout`` in the same process). :func:`destroyed_on_failure`
destroys the half-built node (its ``destroy_node`` closes what it has started: workers,
child processes) and re-raises.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, TypeVar

__all__ = ["destroyed_on_failure"]

Init = TypeVar("Init", bound=Callable[..., None])


def destroyed_on_failure(init: Init) -> Init:
    """Wrap a node's ``__init__``: whatever it raises, ``self.destroy_node()`` runs first
    (its own failure on a node rclpy never finished building is ignored)."""

    @functools.wraps(init)
    def constructed(self: Any, *args: Any, **kwargs: Any) -> None:
        try:
            init(self, *args, **kwargs)
        except BaseException:
            try:
                self.destroy_node()
            except Exception:  # nothing to destroy, or already destroyed
                pass
            raise

    return constructed  # type: ignore[return-value]
