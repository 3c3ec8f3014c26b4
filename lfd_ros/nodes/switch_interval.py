"""The interpreter's GIL switch interval in a process whose control thread shares the GIL
with worker threads (the model intake, the recorder).

While another thread holds the GIL, a thread that wants it waits up to the switch
interval (Python's default 5 ms: a whole period at 200 Hz) each time it takes it back —
after each sleep, wait or publish. :func:`shorten_switch_interval` lowers it, for the whole
process, to :data:`SWITCH_INTERVAL`, so the control thread waits at most that long.
"""

from __future__ import annotations

import sys

__all__ = ["SWITCH_INTERVAL", "shorten_switch_interval"]

#: s: the longest the control thread waits for a worker thread to let go of the GIL.
SWITCH_INTERVAL = 2e-4


def shorten_switch_interval() -> None:
    """Lower the process's switch interval to :data:`SWITCH_INTERVAL` (never raise it)."""
    sys.setswitchinterval(min(sys.getswitchinterval(), SWITCH_INTERVAL))
