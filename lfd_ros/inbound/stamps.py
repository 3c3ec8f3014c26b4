"""Header stamps in: when a state was measured, compared with its arrival and the clock.

A stamp is believed when it lies between :data:`STAMP_TOLERANCE` s after the message's
arrival and ``max_lag`` s before it: the state was measured then (``lag`` = arrival −
stamp is its age on arrival). Otherwise the stamps come from a clock that does not agree
with this one (simulated time, an unsynchronised robot PC) and the arrival is used; a
zero stamp (unset) means the arrival too.

Each decision is a *verdict*; :attr:`StampCheck.changed` says when a message's verdict
differs from the previous message's, so a node logs the decision once (with
:meth:`StampCheck.describe`), not per message.
"""

from __future__ import annotations

import math

__all__ = ["AHEAD", "BEHIND", "STAMPED", "STAMP_MAX_LAG", "STAMP_TOLERANCE", "UNSTAMPED",
           "StampCheck"]

#: How far a header stamp may lie after its arrival (clock granularity, s) and still be
#: taken as the same clock.
STAMP_TOLERANCE = 2e-3

#: A header stamp more than this far behind its arrival (s) is taken as another clock's.
STAMP_MAX_LAG = 1.0

UNSTAMPED, STAMPED, BEHIND, AHEAD = "unstamped", "stamped", "behind", "ahead"


class StampCheck:
    """The measurement time of each message of one topic; see the module docstring.

    Parameters
    ----------
    source : str
        The topic, for :meth:`describe`.
    max_lag : float, optional
        Largest lag believed, s.

    Attributes
    ----------
    verdict : str
        Of the last message: ``unstamped``, ``stamped`` (the stamp is used), ``behind``
        (more than ``max_lag`` behind: another clock) or ``ahead`` (in the future: another
        clock); ``""`` before one.
    lag : float
        Arrival wall time − stamp of the last message, s (nan when unstamped).
    changed : bool
        The last message's verdict differs from the one before it.
    """

    def __init__(self, source: str, max_lag: float = STAMP_MAX_LAG) -> None:
        self.source = source
        self.max_lag = float(max_lag)
        self.verdict = ""
        self.lag = math.nan
        self.changed = False

    def measured_at(self, received: float, received_wall: float, stamp: float) -> float:
        """When the message was measured, on the clock of ``received`` (s).

        Parameters
        ----------
        received : float
            Its arrival on the caller's clock (``time.monotonic``), s.
        received_wall : float
            Its arrival on the wall clock (what stamps are compared with), s.
        stamp : float
            Its header stamp, s since the epoch (0 when unset).
        """
        if stamp == 0.0 or not math.isfinite(stamp):
            verdict, lag, measured = UNSTAMPED, math.nan, received
        else:
            lag = received_wall - stamp
            if lag < -STAMP_TOLERANCE:
                verdict, measured = AHEAD, received
            elif lag > self.max_lag:
                verdict, measured = BEHIND, received
            else:
                verdict, measured = STAMPED, received - max(lag, 0.0)
        self.changed = verdict != self.verdict
        self.verdict, self.lag = verdict, lag
        return measured

    def describe(self) -> str:
        """The last decision as a sentence for the log."""
        if self.verdict == UNSTAMPED:
            return f"{self.source}: messages are not stamped: timed by their arrival"
        if self.verdict == STAMPED:
            return (f"{self.source}: stamps {self.lag:.3f} s before arrival: timed by their "
                    f"stamps")
        side = "behind" if self.verdict == BEHIND else "ahead of"
        return (f"{self.source}: stamps {abs(self.lag):.3f} s {side} this clock (beyond "
                f"{self.max_lag if self.verdict == BEHIND else STAMP_TOLERANCE} s): another "
                f"clock, timed by their arrival")
