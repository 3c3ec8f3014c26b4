"""Running one node as an executable: ``learner``, ``generator``, ``sim_robot``.

Ctrl-C and SIGTERM stop the node while its context is still valid, so a node can send its
last messages (the generator commands zero) before it is destroyed.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable
from functools import partial
from types import FrameType

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from lfd_ros.errors import LfdError
from lfd_ros.nodes.deadline import DeadlineLoop


class _StopRequestedError(Exception):
    """Raised in the main thread by SIGINT / SIGTERM."""


def _raise_stop(signum: int, frame: FrameType | None) -> None:
    raise _StopRequestedError(signum)


def run(factory: Callable[[], Node], args: list[str] | None = None,
        deadline_tick: bool = False) -> None:
    """Create the node with ROS arguments ``args`` (default ``sys.argv``), spin it until
    Ctrl-C / SIGTERM, call its ``on_shutdown()`` if it has one, and exit.

    ``deadline_tick``: the node's control tick is called by a
    :class:`~lfd_ros.nodes.deadline.DeadlineLoop` at its ``period`` instead of by its rclpy
    timer (the node provides ``period`` and ``detach_control_timer()``)."""
    rclpy.init(args=args if args is not None else sys.argv,
               signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _raise_stop)
    signal.signal(signal.SIGTERM, _raise_stop)
    node: Node | None = None
    status = 0
    try:
        node = factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        if deadline_tick:
            spin = DeadlineLoop(executor, node.period,  # type: ignore[attr-defined]
                                node.detach_control_timer()).spin_once  # type: ignore[attr-defined]
        else:
            spin = partial(executor.spin_once, timeout_sec=0.1)
        while rclpy.ok():
            spin()
    except _StopRequestedError:
        pass
    except (LfdError, ValueError) as err:
        print(f"{getattr(factory, '__name__', 'node')}: error: {err}", file=sys.stderr)
        status = 2
    finally:
        if node is not None:
            shutdown = getattr(node, "on_shutdown", None)
            if callable(shutdown):
                shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
    sys.exit(status)
