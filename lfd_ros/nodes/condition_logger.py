"""A node's log of lasting conditions (:class:`lfd_ros.control.conditions.ConditionLog`
on the node's logger): a refused input, a hold, a wait — logged when it starts, at most
once a second while it lasts, and when it ends with its duration; never once per message
or tick."""

from __future__ import annotations

import time
from typing import Any

from lfd_ros.control.conditions import ConditionLog, LogLine

__all__ = ["ConditionLogger"]


class ConditionLogger:
    """Logs conditions of ``node`` on its logger; a timer of the node (4 per ``interval``)
    says the reminders that are due (:meth:`ConditionLog.due`).

    Parameters
    ----------
    node : rclpy.node.Node
        Whose logger the lines go to: a start or reminder at the level given, an end at
        info.
    interval : float, optional
        Shortest time between two lines about one lasting condition, s.
    """

    def __init__(self, node: Any, interval: float = 1.0) -> None:
        self._logger = node.get_logger()
        self._log = ConditionLog(interval)
        self._levels: dict[str, str] = {}
        node.create_timer(interval / 4, self.flush)

    def flush(self) -> None:
        """Log the reminders that are due."""
        for line in self._log.due(time.monotonic()):
            self._emit(line, self._levels.get(line.key, "warning"))

    def update(self, key: str, text: str | None, level: str = "warning",
               now: float | None = None) -> None:
        """The condition ``key`` holds with ``text`` (None: it does not); logs if due."""
        self._levels[key] = level
        line = self._log.update(key, text, time.monotonic() if now is None else now)
        if line is not None:
            self._emit(line, level)

    def _emit(self, line: LogLine, level: str) -> None:
        # One call site per severity: rclpy refuses a call site whose severity changes.
        if line.end or level == "info":
            self._logger.info(line.text)
        elif level == "error":
            self._logger.error(line.text)
        else:
            self._logger.warning(line.text)

    def refused(self, key: str, err: Exception) -> None:
        """An input of ``key`` (its topic or service) was refused with ``err``."""
        self.update(key, f"refused: {err}")

    def accepted(self, key: str) -> None:
        """An input of ``key`` was taken: a refusal condition on it is over."""
        if self._log.active(key) is not None:
            self.update(key, None)

    def active(self, key: str) -> str | None:
        """The newest text of the condition ``key`` (None: not active)."""
        return self._log.active(key)
