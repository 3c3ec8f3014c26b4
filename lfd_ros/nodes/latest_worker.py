"""A worker thread that runs the newest job handed to it: a job submitted while another
waits replaces it (nothing queues up), so the work a control thread hands off — a path
preview, markers — never piles up behind a slow one."""

from __future__ import annotations

import threading
from collections.abc import Callable

from rclpy.impl.rcutils_logger import RcutilsLogger

__all__ = ["CLOSE_TIMEOUT", "LatestWorker"]

#: s :meth:`LatestWorker.close` waits for a job under way.
CLOSE_TIMEOUT = 10.0


class LatestWorker:
    """Runs submitted jobs one at a time on its own thread, newest first; see the module
    docstring. A job that raises is logged on ``logger`` (with ``what``), never re-raised.

    Attributes
    ----------
    done : int
        Jobs run so far (those replaced before they ran are not counted).
    """

    def __init__(self, name: str, logger: RcutilsLogger, what: str) -> None:
        self._logger, self._what = logger, what
        self._job: Callable[[], None] | None = None
        self._wake = threading.Condition()
        self._closed = False
        self.done = 0
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, job: Callable[[], None]) -> None:
        """Run ``job`` on the worker, replacing one that has not started yet."""
        with self._wake:
            self._job = job
            self._wake.notify()

    def idle(self) -> bool:
        """Nothing waiting (a job may be running)."""
        return self._job is None

    def _run(self) -> None:
        while True:
            with self._wake:
                while self._job is None and not self._closed:
                    self._wake.wait()
                if self._closed:
                    return
                job, self._job = self._job, None
            try:
                job()
            except Exception as err:  # a view must not end the worker
                self._logger.error(f"{self._what}: {type(err).__name__}: {err}")
            self.done += 1

    def close(self, timeout: float = CLOSE_TIMEOUT) -> None:
        """Stop the worker: a waiting job is dropped, one under way is waited for (up to
        ``timeout`` s), so nothing publishes through a node being destroyed (rclpy
        crashed when a publisher was destroyed while another thread published on it)."""
        with self._wake:
            self._closed = True
            self._job = None
            self._wake.notify()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout)
            if self._thread.is_alive():
                self._logger.warning(f"{self._what}: a job still runs after {timeout} s")
