"""What a node says on ``/diagnostics`` (pure: no rclpy): its readings, each against its
limit where it has one, and the level they come to.

A node reports about once a second of wall time (``graph.diagnostics_period_s``), not per
step: its step and rate, the messages it rejected, its watchdog's margin, and what it alone
knows (an axis: its following error against the limit that trips it; the coupling node: the
contour error estimate against its limit; the plant: how far it is ahead of the recorder; the
recorder: the bag's size and how far it is behind). The level follows the ROS convention
(``diagnostic_msgs/DiagnosticStatus``): OK; WARN when a reading is at :data:`NEAR` of its
limit or more, or the watchdog's margin is below :data:`NEAR_WATCHDOG` of its timeout; ERROR
once the run ended on a fault (the reason is the message).

Values are strings, as a ``KeyValue`` holds them; lengths in micrometres, labelled ``_um``
(a report's unit: the code's are SI).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

OK, WARN, ERROR = 0, 1, 2
#: A reading at this fraction of its limit or more is near it (WARN).
NEAR = 0.8
#: A watchdog margin below this fraction of its timeout is near it (WARN).
NEAR_WATCHDOG = 0.5
#: The prefix of every status's name (``xy_contour/<node>``).
PREFIX = "xy_contour/"


@dataclass(frozen=True)
class Reading:
    """One value a node reports; ``limit``: where it trips or stops (None: no limit)."""

    key: str
    value: float
    limit: float | None = None
    #: the factor from the SI value to the reported unit (1e6: metres as micrometres)
    scale: float = 1.0
    #: the reported unit, appended to the key (``following_error_um``)
    unit: str = ""

    @property
    def fraction(self) -> float:
        """``|value| / limit`` (0 without a limit; inf for a non-finite value)."""
        if self.limit is None or self.limit <= 0.0:
            return 0.0
        if not math.isfinite(self.value):
            return math.inf
        return abs(self.value) / self.limit

    def pairs(self) -> list[tuple[str, str]]:
        """The key-values of the reading (its limit beside it)."""
        unit = f"_{self.unit}" if self.unit else ""
        out = [(f"{self.key}{unit}", _number(self.value * self.scale))]
        if self.limit is not None:
            out.append((f"{self.key}_limit{unit}", _number(self.limit * self.scale)))
        return out


@dataclass(frozen=True)
class Report:
    """One ``DiagnosticStatus``: level, name, message, hardware id and key-values."""

    level: int
    name: str
    message: str
    hardware_id: str
    values: tuple[tuple[str, str], ...]


def report(node: str, run_id: str, phase: str, step: int, steps: int, rate: float,
           rejected: int, watchdog_margin_s: float, watchdog_s: float,
           readings: Sequence[Reading] = (), status: str | None = None,
           failure: str | None = None) -> Report:
    """The report of a node: ``phase`` the run's (handshake, stepping, ...), ``step`` of
    ``steps`` done at ``rate`` steps/s since its last report, ``rejected`` messages, the
    watchdog's ``watchdog_margin_s`` before it would end the run (of ``watchdog_s``),
    ``readings``, and once the run ended its ``status`` and the ``failure`` that ended it
    (this node's or another's: the run's reason)."""
    values = [("phase", phase), ("step", str(step)), ("steps", str(steps)),
              ("rate_steps_per_s", _number(rate)), ("messages_rejected", str(rejected))]
    if status is None:
        values.append(("watchdog_margin_s", _number(watchdog_margin_s)))
    for reading in readings:
        values += reading.pairs()
    if status is not None:
        values.append(("run_status", status))
    if failure:
        return Report(ERROR, PREFIX + node, failure, run_id, tuple(values))
    near = [r for r in readings if r.fraction >= NEAR]
    if near:
        worst = max(near, key=lambda r: r.fraction)
        what = (f"{worst.key.replace('_', ' ')} at {worst.fraction:.0%} of its limit"
                if math.isfinite(worst.fraction) else f"{worst.key.replace('_', ' ')} not finite")
        return Report(WARN, PREFIX + node, what, run_id, tuple(values))
    if status is None and phase == "stepping" and watchdog_margin_s < NEAR_WATCHDOG * watchdog_s:
        return Report(WARN, PREFIX + node, f"no progress for {watchdog_s - watchdog_margin_s:.1f}"
                      f" s (the watchdog ends the run at {watchdog_s:g} s)", run_id,
                      tuple(values))
    if status is not None:
        message = f"run {status} at step {step}"
    elif phase == "stepping":
        message = f"step {step} of {steps}, {rate:,.0f} steps/s"
    else:
        message = phase
    return Report(OK, PREFIX + node, message, run_id, tuple(values))


def _number(value: float) -> str:
    """A value as text: integers as such, others to 6 significant digits."""
    if isinstance(value, int) or (math.isfinite(value) and value == int(value)
                                  and abs(value) < 1e15):
        return str(int(value))
    return f"{value:.6g}"
