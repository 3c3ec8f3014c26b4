"""A bag written on its own thread while messages come in: the recorder's writer.

:class:`BagStream` opens a rosbag2 (mcap) bag at ``<final parent>/.writing/<name>`` and
writes what it is handed (:meth:`~BagStream.put_serialized`: CDR bytes as a subscription
received them; :meth:`~BagStream.put_message`: a function building a message of the bag's
typestore, called on the writer thread) as it comes, closing an mcap chunk and fsyncing
the file every :data:`FLUSH_PERIOD` s (:meth:`lfd_ros.data.bags.BagWriter.flush`), so a
process killed mid-recording leaves a bag readable up to its last chunk. A hand-over is
one queue append: whoever hands over (the control tick, a subscription callback) never
waits for the disk.

:meth:`~BagStream.close` ends the stream: the writer thread runs the given ``before_close``
(the recorder waits there for the messages still in flight and writes its stop marker),
writes what is left in the queue, closes the bag (summary, footer, ``metadata.yaml``) and
renames it to its final path, then calls ``on_done`` with the path, the per-topic counts
and the error ("" when none). The thread is not a daemon: the interpreter does not end
before the bag is complete.
"""

from __future__ import annotations

import contextlib
import queue
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from lfd_ros.data import bags

__all__ = ["FLUSH_PERIOD", "BagStream"]

#: s between the chunks written to the disk while recording (what a SIGKILL may lose).
FLUSH_PERIOD = 0.25
#: s the writer rests between batches (it takes everything handed over meanwhile at once:
#: few wake-ups, a small share of the GIL next to the control thread).
BATCH_PERIOD = 0.02

_CLOSE = object()


class BagStream:
    """One bag being written on a thread; see the module docstring.

    Parameters
    ----------
    path : Path
        The bag's final path; it is written in ``path.parent / ".writing" / path.name``
        first.
    on_done : callable
        ``on_done(path, counts, error)``, called on the writer thread when the bag is
        closed (``counts``: messages per topic; ``error``: "" or why it failed).
    """

    def __init__(self, path: Path, on_done: Callable[[Path, dict[str, int], str], None]
                 ) -> None:
        self.path = path
        self.partial = path.parent / ".writing" / path.name
        self.counts: dict[str, int] = {}
        self.error = ""
        self._on_done = on_done
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self.partial.parent.mkdir(parents=True, exist_ok=True)
        self._bag = bags.BagWriter(self.partial, overwrite=True)
        self._bag.__enter__()
        self._thread = threading.Thread(target=self._run, name=f"bag_stream {path.name}",
                                        daemon=False)
        self._thread.start()

    @property
    def writing(self) -> bool:
        """The bag is not closed yet."""
        return self._thread.is_alive()

    @property
    def types(self) -> Any:
        """Message classes of the bag's typestore."""
        return self._bag.types

    def put_serialized(self, topic: str, msgtype: str, nanoseconds: int, data: bytes) -> None:
        """Hand over a serialised (CDR) message, bag time ``nanoseconds``."""
        self._queue.put((topic, msgtype, nanoseconds, data))

    def put_message(self, topic: str, msgtype: str, seconds: float,
                    build: Callable[[Any], Any]) -> None:
        """Hand over a message ``build(types)`` builds on the writer thread, bag time
        ``seconds``."""
        self._queue.put((topic, msgtype, round(seconds * 1e9), build))

    def close(self, before_close: Callable[[], None] = lambda: None) -> None:
        """End the stream (see the module docstring); returns at once."""
        self._queue.put((_CLOSE, before_close))

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until the bag is closed; True when it is."""
        self._thread.join(timeout)
        return not self.writing

    def _write(self, item: tuple[str, str, int, Any]) -> None:
        topic, msgtype, nanoseconds, payload = item
        if isinstance(payload, bytes):
            self._bag.write_serialized(topic, msgtype, payload, nanoseconds)
        else:
            self._bag.write(topic, msgtype, payload(self._bag.types), nanoseconds * 1e-9)
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def _run(self) -> None:
        try:
            next_flush = time.monotonic() + FLUSH_PERIOD
            closing = None
            while closing is None:
                time.sleep(BATCH_PERIOD)
                while True:
                    try:
                        item = self._queue.get_nowait()
                    except queue.Empty:
                        break
                    if item[0] is _CLOSE:
                        closing = item[1]
                        break
                    self._write(item)
                if time.monotonic() >= next_flush:
                    self._bag.flush()
                    next_flush = time.monotonic() + FLUSH_PERIOD
            closing()
            while True:  # what was handed over before (and during) before_close
                try:
                    self._write(self._queue.get_nowait())
                except queue.Empty:
                    break
            self._bag.__exit__(None, None, None)
            self.partial.rename(self.path)
            with contextlib.suppress(OSError):  # another bag may be being written
                self.partial.parent.rmdir()
        except Exception as err:  # reported through on_done; the node goes on
            self.error = f"{self.path}: {type(err).__name__}: {err}"
        self._on_done(self.path, dict(self.counts), self.error)
