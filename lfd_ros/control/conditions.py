"""What a node logs about conditions that last (holding zero, waiting for a model, a
stream of refused messages): one line when a condition starts, one when it ends with its
duration, and while it lasts at most one reminder per ``interval`` — never one per tick.

::

    log = ConditionLog()
    line = log.update("state", "robot state is 0.52 s old", now)   # → the text: it starts
    line = log.update("state", "robot state is 0.53 s old", now + 0.005)  # → None
    line = log.update("state", None, now + 2.0)  # → "robot state is 0.53 s old: over after 2.0 s"

Texts may carry changing numbers (an age); the reminder logs the newest text. An update
that came too soon after the last line is not lost: :meth:`ConditionLog.due` gives its
reminder once the interval has passed, even if nothing more comes (a short burst of
refused messages is still said, within ``interval``).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ConditionLog", "LogLine"]


@dataclass(frozen=True)
class LogLine:
    """A line to log: ``text``, whether it reports the ``end`` of a condition (info)
    rather than its start or a reminder (warning), and the condition's ``key``."""

    text: str
    end: bool = False
    key: str = ""


@dataclass
class _Condition:
    key: str
    text: str
    started: float
    logged: float
    pending: bool = False  # an update not yet logged


class ConditionLog:
    """Conditions by key; see the module docstring.

    Parameters
    ----------
    interval : float, optional
        Shortest time between two lines about one lasting condition, s.
    """

    def __init__(self, interval: float = 1.0) -> None:
        self.interval = float(interval)
        self._active: dict[str, _Condition] = {}

    def active(self, key: str) -> str | None:
        """The newest text of the condition ``key``, None when it is not active."""
        condition = self._active.get(key)
        return None if condition is None else condition.text

    def update(self, key: str, text: str | None, now: float) -> LogLine | None:
        """The condition ``key`` holds with ``text`` (None: it does not hold) at ``now``
        (s, monotonic); the line to log now, if any."""
        condition = self._active.get(key)
        if text is None:
            if condition is None:
                return None
            del self._active[key]
            return LogLine(f"{condition.text}: over after {now - condition.started:.1f} s",
                           end=True, key=key)
        if condition is None:
            self._active[key] = _Condition(key, text, now, now)
            return LogLine(text, key=key)
        condition.text = text
        if now - condition.logged >= self.interval:
            return self._remind(condition, now)
        condition.pending = True
        return None

    def due(self, now: float) -> list[LogLine]:
        """The reminders of conditions updated since their last line, now that
        ``interval`` has passed since it (call it every fraction of the interval)."""
        return [self._remind(condition, now) for condition in self._active.values()
                if condition.pending and now - condition.logged >= self.interval]

    @staticmethod
    def _remind(condition: _Condition, now: float) -> LogLine:
        condition.logged, condition.pending = now, False
        return LogLine(f"{condition.text} (for {now - condition.started:.1f} s)",
                       key=condition.key)
