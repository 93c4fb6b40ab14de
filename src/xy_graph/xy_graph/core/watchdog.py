"""The watchdog of a node (pure: times are arguments, on the steady clock).

Two deadlines:

* before the run's first step: ``startup_timeout_s`` from the node's start (a node whose
  peers never come ends the run, naming who is missing);
* once stepping: ``timeout_s`` without progress (a peer died, sim time stopped), timed from
  the run's start, so that a slow start-up is the start-up deadline's business.

A node whose own process did not run for more than ``stall_s`` (stopped, swapped out: the
gap between two of its ticks says so) moves both deadlines by the time it lost: its peers are
not to blame for it, and the ticks after it read what came in the meantime.
"""

from __future__ import annotations

import enum


class Alarm(enum.Enum):
    """What :meth:`Watchdog.tick` found."""

    STARTUP = "startup"  # the first step did not come within startup_timeout_s
    STALLED = "stalled"  # no progress for timeout_s while stepping


class Watchdog:
    def __init__(self, timeout_s: float, startup_timeout_s: float, now_s: float,
                 stall_s: float) -> None:
        if not (timeout_s > 0 and startup_timeout_s > 0 and stall_s > 0):
            raise ValueError("the watchdog's timeouts must be > 0")
        self.timeout_s = timeout_s
        self.startup_timeout_s = startup_timeout_s
        self.stall_s = stall_s
        self._born = now_s
        self._last_tick = now_s
        self._progress = 0
        self._since: float | None = None  # when progress last moved (None: not stepping)

    def tick(self, now_s: float, stepping: bool, progress: int) -> Alarm | None:
        """Check at ``now_s`` (the node's regular tick): whether the run is under way
        (``stepping``) and how far it got. An alarm once a deadline passed, else None."""
        gap, self._last_tick = now_s - self._last_tick, now_s
        if gap > self.stall_s:  # this process did not run: the deadlines move by the loss
            self._born += gap
            if self._since is not None:
                self._since += gap
        if not stepping:
            if now_s - self._born > self.startup_timeout_s:
                return Alarm.STARTUP
            return None
        if self._since is None or progress != self._progress:
            self._progress, self._since = progress, now_s
            return None
        if now_s - self._since > self.timeout_s:
            return Alarm.STALLED
        return None

    def margin_s(self, now_s: float, stepping: bool) -> float:
        """Steady seconds left before the deadline that applies now (the start-up one before
        the first step, else the one of no progress) would pass, as of ``now_s``."""
        if not stepping or self._since is None:
            return self.startup_timeout_s - (now_s - self._born)
        return self.timeout_s - (now_s - self._since)

    def started_s(self, now_s: float) -> float:
        """Steady seconds since the node started, less the time its process did not run."""
        return now_s - self._born
