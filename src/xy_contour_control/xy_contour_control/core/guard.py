"""Inputs that are not finite are not data.

:class:`InputGuard` sits in front of a core object's ``step``: a step whose inputs hold a NaN or
an infinity is replaced by the last good inputs (hold), for at most ``max_bad_steps``
consecutive steps; one more and it raises :class:`~xy_interfaces_py.errors.SafetyTrip`.
Nothing non-finite ever reaches an integrator or observer state.
"""

from __future__ import annotations

import math

from xy_interfaces_py.errors import ConfigError, SafetyTrip


class InputGuard:
    def __init__(self, source: str, size: int, max_bad_steps: int = 10) -> None:
        if not (isinstance(max_bad_steps, int) and max_bad_steps >= 0):
            raise ConfigError("max_bad_steps", "an integer >= 0", max_bad_steps)
        self.source = source
        self.max_bad_steps = max_bad_steps
        self.last_good: tuple[float, ...] = (0.0,) * size
        self.bad_steps = 0
        self.total_bad_steps = 0

    def good(self, values: tuple[float, ...]) -> None:
        """Record finite inputs (the fast path of a step)."""
        self.bad_steps = 0
        self.last_good = values

    def filter(self, values: tuple[float, ...]) -> tuple[float, ...]:
        """Return ``values`` if all are finite, else the last good values (or trip)."""
        if all(math.isfinite(v) for v in values):
            self.good(values)
            return values
        self.bad_steps += 1
        self.total_bad_steps += 1
        if self.bad_steps > self.max_bad_steps:
            raise SafetyTrip(self.source, f"non-finite input for {self.bad_steps} consecutive "
                             f"steps (limit {self.max_bad_steps}): {values}")
        return self.last_good
