"""Models from a topic, made ready off the control thread: the control thread only swaps a
reference between two ticks.

Three stages, none on the thread that ticks:

1. **receive and parse** — in a child process (:mod:`lfd_ros.nodes.model_receiver`), which
   owns the subscription to the model topic: a large message never enters this process's
   Python (taking a 139 MB message held the GIL 0.36 s, parsing it seconds);
2. **rebuild and prepare** — on the intake's worker thread: the model is rebuilt from the
   child's checked dict (its arrays arrive in their own buffers, read with the GIL
   released), then the node's ``prepare`` vets it (names, outputs, bounds, dry run) from
   a *snapshot* of the newest state and builds what will run it (the control step);
3. **hand over** — the control thread calls :meth:`ModelIntake.take` at the start of a
   tick and installs what it returns (a reference swap, a few µs).

A model *file* set while the node runs (``load_file``) takes the same way: a one-shot child
(``model_receiver --file``) reads, parses and checks it, a thread of its own rebuilds and
prepares it, the tick installs it. ``topic`` may be empty (files only: no receiver).

The state reader takes from a subscription and belongs to the control thread: the worker
asks for a snapshot (:meth:`ModelIntake.snapshot`), the control thread gives it between
ticks (:meth:`ModelIntake.offer_state` while :attr:`~ModelIntake.wants_state`), the
worker never reads the state itself.

Newest wins: the child parses the newest message after each parse, and a model prepared
here while a newer one has come from the child is dropped (logged) before it is handed
over; at most one prepared model waits for the control thread. The GIL: the worker's
Python still competes with the control thread for it, so the process's switch interval is
lowered (:mod:`lfd_ros.nodes.switch_interval`: the control thread waits at most that long for a
worker to let go).
"""

from __future__ import annotations

import io
import os
import select
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any, Generic, TypeVar

from rclpy.node import Node

from lfd_ros.inbound.model_json import MAX_MODEL_BYTES, build_model
from lfd_ros.models.base import MotionModel
from lfd_ros.nodes.model_receiver import read_frame
from lfd_ros.nodes.switch_interval import shorten_switch_interval

__all__ = ["ModelIntake"]

Prepared = TypeVar("Prepared")

_PACKAGE_ROOT = str(Path(__file__).resolve().parents[2])


#: s the intake's threads are waited for when it closes (each logs through the node).
JOIN_TIMEOUT = 10.0


class ModelIntake(Generic[Prepared]):
    """The models of ``topic`` for ``node``, received in a child process and prepared on a
    worker thread; see the module docstring.

    Parameters
    ----------
    node : rclpy.node.Node
        Its context's domain, its name and namespace (the topic is resolved against them).
    topic : str
        The model topic (``std_msgs/String``, latched); "" for none (files only).
    prepare : callable
        ``prepare(model, origin) -> Prepared | None`` on the worker thread: the vetted
        model and what runs it, or None when refused (``prepare`` logs why).
    max_bytes : int, optional
        Largest model message taken, bytes (``max_model_bytes``; a larger one is refused
        by its size, unparsed).

    Attributes
    ----------
    origin : str
        ``topic <name>``, how the log lines name the source.
    ready : bool
        The child is subscribed: models published from now on reach it (logged once).
    received : int
        Frames the child has sent (models and refusals).
    superseded : int
        Prepared models dropped for a newer one.
    """

    def __init__(self, node: Node, topic: str,
                 prepare: Callable[[MotionModel, str], Prepared | None],
                 max_bytes: int = MAX_MODEL_BYTES) -> None:
        self._logger = node.get_logger()
        self._prepare = prepare
        self._name = node.get_name()
        self.origin = f"topic {topic}" if topic else ""
        self.received = self.superseded = 0
        self.ready = False
        self._ready: Prepared | None = None
        self._lock = threading.Lock()
        self._handling = threading.Lock()  # one model prepared at a time (topic or file)
        self.wants_state = False
        self._snapshot: Any = None
        self._snapshot_given = threading.Event()
        self._closing = False
        self._max_bytes = int(max_bytes)
        self._files: list[subprocess.Popen[bytes]] = []
        self._file_threads: list[threading.Thread] = []
        shorten_switch_interval()
        self._env = {**os.environ,
                     "PYTHONPATH": os.pathsep.join(filter(None, (
                         _PACKAGE_ROOT, os.environ.get("PYTHONPATH"))))}
        self._child: subprocess.Popen[bytes] | None = None
        self._thread: threading.Thread | None = None
        if not topic:
            return
        self._child = subprocess.Popen(
            [sys.executable, "-m", "lfd_ros.nodes.model_receiver",
             str(node.context.get_domain_id()), node.resolve_topic_name(topic),
             f"{self._name}_model_receiver", node.get_namespace(), str(self._max_bytes)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=self._env)
        assert self._child.stdout is not None
        self._frames = io.FileIO(self._child.stdout.fileno(), "rb", closefd=False)
        self._thread = threading.Thread(target=self._run, name=f"{self._name}_intake",
                                        daemon=True)
        self._thread.start()

    def load_file(self, path: str) -> None:
        """(Any thread; returns at once.) Read, parse and check the model file ``path`` in
        a one-shot child, prepare it on a thread of its own and hand it to the tick like a
        model from the topic; a refusal is logged (the running model stays)."""
        thread = threading.Thread(target=self._load_file, args=(path,), daemon=True,
                                  name=f"{self._name}_model_file")
        with self._lock:
            self._file_threads = [t for t in self._file_threads if t.is_alive()] + [thread]
        thread.start()

    # ------------------------------------------------------------ control thread

    def take(self) -> Prepared | None:
        """(Control thread, start of a tick.) The prepared model to install, once; None
        when there is none."""
        if self._ready is None:
            return None
        with self._lock:
            ready, self._ready = self._ready, None
        return ready

    def offer_state(self, message: Any) -> None:
        """(Control thread, between ticks, while :attr:`wants_state`.) The newest state
        message, for the worker's dry run."""
        self._snapshot = message
        self.wants_state = False
        self._snapshot_given.set()

    # ------------------------------------------------------------ worker thread

    def snapshot(self, timeout: float) -> Any:
        """(Worker.) The newest state message as the control thread gives it (its last
        one when no tick comes within ``timeout`` s)."""
        self._snapshot_given.clear()
        self.wants_state = True
        self._snapshot_given.wait(timeout)
        self.wants_state = False
        return self._snapshot

    def _newer_waiting(self) -> bool:
        """A frame from the topic's receiver is waiting to be read."""
        return self._child is not None and bool(select.select([self._frames], [], [], 0.0)[0])

    def _load_file(self, path: str) -> None:
        origin = f"file {path}"
        try:
            child = subprocess.Popen(
                [sys.executable, "-m", "lfd_ros.nodes.model_receiver", "--file", path,
                 str(self._max_bytes)],
                stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, env=self._env)
        except OSError as err:
            self._logger.error(f"rejected a model from {origin}: cannot start its reader "
                               f"({err})")
            return
        with self._lock:
            self._files.append(child)
        try:
            assert child.stdout is not None
            frame = read_frame(io.FileIO(child.stdout.fileno(), "rb", closefd=False))
        except Exception as err:
            frame = None
            self._logger.error(f"model intake: unreadable frame from the reader of {origin} "
                               f"({type(err).__name__}: {err})")
        finally:
            child.wait()
            if child.stdout is not None:
                child.stdout.close()
            with self._lock:
                self._files.remove(child)
        if frame is None:
            if not self._closing:
                self._logger.error(f"rejected a model from {origin}: its reader exited "
                                   f"({child.returncode}) without an answer")
            return
        kind, payload = frame
        if kind == "refused":
            self._logger.error(f"rejected a model: {payload}")
            return
        try:
            self._handle(payload, origin)
        except Exception as err:  # the thread must end with a log line, never a trace
            self._logger.error(f"rejected a model from {origin}: "
                               f"{type(err).__name__}: {err}")

    def _run(self) -> None:
        while True:
            try:
                frame = read_frame(self._frames)
            except Exception as err:  # a broken frame: the child is of no use any more
                frame = None
                self._logger.error(f"model intake: unreadable frame from the receiver "
                                   f"({type(err).__name__}: {err})")
            if frame is None:
                if not self._closing:
                    self._logger.error(f"model intake: the receiver of {self.origin} "
                                       f"exited ({self._child.poll()}); no more models "
                                       f"from it")
                return
            kind, payload = frame
            if kind == "ready":
                self.ready = True
                self._logger.info(f"model receiver ready: models from {self.origin}")
                continue
            self.received += 1
            if kind == "refused":
                self._logger.error(f"rejected a model: {payload}")
                continue
            try:
                self._handle(payload, self.origin)
            except Exception as err:  # the worker must go on
                self._logger.error(f"rejected a model from {self.origin}: "
                                   f"{type(err).__name__}: {err}")

    def _handle(self, data: dict[str, Any], origin: str) -> None:
        with self._handling:
            if self._newer_waiting():
                self._drop(origin, "before it was prepared")
                return
            try:
                model = build_model(data, origin)
            except ValueError as err:  # ModelFormatError, whatever the builder raised
                self._logger.error(f"rejected a model: {err}")
                return
            prepared = self._prepare(model, origin)
            if prepared is None:
                return
            if self._newer_waiting():
                self._drop(origin, "after it was prepared")
                return
            with self._lock:
                if self._ready is not None:
                    self.superseded += 1  # never installed: the newer one replaces it
                self._ready = prepared

    def _drop(self, origin: str, when: str) -> None:
        self.superseded += 1
        self._logger.info(f"a model from {origin} was superseded by a newer one {when}")

    def close(self) -> None:
        """Stop the child (its stdin closes, then SIGTERM, then SIGKILL) and the worker."""
        self._closing = True
        self._snapshot_given.set()
        with self._lock:
            readers = list(self._files)
        for reader in readers:  # file readers still at work
            reader.kill()
        with self._lock:
            file_threads = list(self._file_threads)
        for thread in file_threads:  # they log through the node: done before it goes
            thread.join(timeout=JOIN_TIMEOUT)
        child = self._child
        if child is None:
            return
        try:
            if child.stdin is not None:
                child.stdin.close()
        except OSError:
            pass
        try:
            child.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            child.terminate()
            try:
                child.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                child.kill()
                child.wait()
        assert self._thread is not None
        # The child's end of file ends it. It logs through the node, so it must be done
        # before the node is destroyed: rcl's rosout publisher of a node being destroyed
        # while another thread logs through it crashed the process (CI, under load).
        self._thread.join(timeout=JOIN_TIMEOUT)
        if child.stdout is not None and not self._thread.is_alive():
            child.stdout.close()
