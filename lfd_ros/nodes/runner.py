"""Running one node as an executable: ``learner``, ``generator``, ``sim_robot``.

Ctrl-C and SIGTERM stop the node while its context is still valid, so a node can send its
last messages (the generator commands zero) before it is destroyed. The signal handler only
records the request (:class:`StopRequest`); the spin loop checks it after every
``spin_once`` (at most 0.1 s apart, a control period with the deadline loop) and leaves.
Nothing is raised into the code the signal interrupts: an exception raised from a signal
handler lands wherever the main thread happens to be — inside rclpy's task bookkeeping or a
destructor, where it is swallowed ("Exception ignored in …") and the stop is lost. From the
first stop signal on, further Ctrl-C / SIGTERM are ignored: the shutdown (the zero command,
destroying the node and the context) runs to its end and the exit status stays as it was
(0 after a stop); SIGKILL still ends the process at once.

The shutdown has a deadline (the node's ``shutdown_timeout`` attribute in s if it has one,
e.g. ``teleop_mapping``, which may wait for a recording to be written; else
:data:`SHUTDOWN_TIMEOUT`): if ``on_exit``, destroying the node and the context take
longer, :mod:`faulthandler`'s watchdog — a C thread, which needs no GIL and so fires even
inside a hung rclpy or Fast DDS call — writes every thread's Python traceback to stderr and
ends the process with status 1. Ctrl-C never leaves a node hanging, and the log says where
it hung (once in some 40 runs of ``test/test_two_hosts.py`` a ``sim_robot`` was still alive
30 s after its SIGINT, with nothing in its log).

Transport: unless ``FASTDDS_BUILTIN_TRANSPORTS`` is set, the nodes run Fast DDS on UDPv4
only, without its shared-memory transport (:func:`configure_transport`,
``docs/transport.md``): a same-host peer killed at the wrong moment leaves a shared-memory
port locked, and every publish to it then blocks for 1 s, the generator's watchdog tick
included.
"""

from __future__ import annotations

import faulthandler
import os
import signal
import sys
import threading
from collections.abc import Callable, MutableMapping
from functools import partial
from types import FrameType

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from lfd_ros.errors import LfdError
from lfd_ros.nodes.deadline import DeadlineLoop


class StopRequest:
    """A stop asked for by SIGINT / SIGTERM: the handler sets it, the spin loop reads it.

    ``signum`` is the first stop signal received (None before one)."""

    def __init__(self) -> None:
        self._event = threading.Event()
        self.signum: int | None = None

    def handle(self, signum: int, frame: FrameType | None) -> None:
        """The signal handler: ignore further stop signals, then record the request."""
        _ignore_stop_signals()  # first: a second Ctrl-C must not interrupt the shutdown
        self.signum = signum
        self._event.set()

    @property
    def requested(self) -> bool:
        """Whether a stop signal has arrived."""
        return self._event.is_set()


#: The signals that stop a node.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

#: Longest the shutdown (``on_exit``, destroying the node and the context) may take, s,
#: unless the node says otherwise (its ``shutdown_timeout``).
SHUTDOWN_TIMEOUT = 15.0

#: Fast DDS's environment variable choosing the transports a participant creates.
TRANSPORT_VARIABLE = "FASTDDS_BUILTIN_TRANSPORTS"

#: The nodes' transports when the user has not chosen: UDPv4 only (``docs/transport.md``).
DEFAULT_TRANSPORTS = "UDPv4"


def configure_transport(environ: MutableMapping[str, str] | None = None) -> str:
    """Select Fast DDS's builtin transports for the nodes of this process.

    Sets ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` unless the variable is already set (any value,
    e.g. ``DEFAULT`` for Fast DDS's UDPv4 + shared memory, is left as it is). Call it before
    ``rclpy.init``: Fast DDS reads it when the participant is created. Peers on default
    settings, on this host or others, still match (over UDP). A Fast DDS XML profile
    (``FASTRTPS_DEFAULT_PROFILES_FILE``) whose participant brings its own transports
    (``useBuiltinTransports`` false) takes precedence: Fast DDS reads the variable only for
    builtin transports.

    Parameters
    ----------
    environ : MutableMapping[str, str], optional
        The environment to set it in; default ``os.environ`` (which C code, Fast DDS
        included, reads).

    Returns
    -------
    str
        The value in effect.
    """
    environ = os.environ if environ is None else environ
    return environ.setdefault(TRANSPORT_VARIABLE, DEFAULT_TRANSPORTS)


def _ignore_stop_signals() -> None:
    """From now on SIGINT and SIGTERM do nothing, until the process ends (SIG_IGN, unlike
    a Python handler, also holds while the interpreter finalises)."""
    for signum in STOP_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)


def run(factory: Callable[[], Node], args: list[str] | None = None,
        deadline_tick: bool = False) -> None:
    """Create the node with ROS arguments ``args`` (default ``sys.argv``), spin it until
    Ctrl-C / SIGTERM, call its ``on_exit()`` if it has one, and exit.

    ``deadline_tick``: the node's control tick is called by a
    :class:`~lfd_ros.nodes.deadline.DeadlineLoop` at its ``period`` instead of by its rclpy
    timer (the node provides ``period`` and ``detach_control_timer()``)."""
    configure_transport()
    rclpy.init(args=args if args is not None else sys.argv,
               signal_handler_options=SignalHandlerOptions.NO)
    stop = StopRequest()
    for signum in STOP_SIGNALS:
        signal.signal(signum, stop.handle)
    node: Node | None = None
    executor: SingleThreadedExecutor | None = None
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
        while rclpy.ok() and not stop.requested:
            spin()
    except (LfdError, ValueError) as err:
        _ignore_stop_signals()
        print(f"{getattr(factory, '__name__', 'node')}: error: {err}", file=sys.stderr)
        status = 2
    finally:
        _ignore_stop_signals()  # stopping now, however the loop ended
        # A teardown that hangs: tracebacks to stderr, then exit status 1 (module docstring).
        faulthandler.dump_traceback_later(
            float(getattr(node, "shutdown_timeout", SHUTDOWN_TIMEOUT)), exit=True)
        if node is not None:
            shutdown = getattr(node, "on_exit", None)
            if callable(shutdown):
                shutdown()
            if executor is not None:  # out of the executor before it is destroyed
                executor.remove_node(node)
            node.destroy_node()
        if executor is not None:  # before the context goes: its guard conditions need it
            executor.shutdown(timeout_sec=1.0)
        rclpy.try_shutdown()
        faulthandler.cancel_dump_traceback_later()
    sys.exit(status)
