"""Disturbance scenarios as data.

A scenario is a list of :class:`~xy_interfaces_py.config.DisturbanceEvent` (the events a
params file describes are part of the typed configuration). Each event acts on one axis and
starts at a time or when the axis first reaches a position; it is one of

* ``force_step``: a constant force ``value`` [N];
* ``force_ramp``: a force growing at ``value`` [N/s] from the start;
* ``force_sine``: ``value * sin(2 pi f (t - t_start) + phase)`` [N];
* ``added_mass``: ``value`` [kg] added to the moving mass.

Loads are sampled once per control period and held over it (the plant integrates with the
force held), which at 10 kHz is exact enough for anything below a few hundred hertz.

The paper's cases (Section IV-A) and how we model them (the paper gives no more detail):

* Case 0, friction only: no events (friction is part of the plant).
* Case 1, "the Y-axis motor continuously pulls a 500 g weight in a fixed direction": a weight on a
  string over a pulley. Its gravity ``m g`` pulls the Y mover towards ``case1_direction`` for the
  whole run, and its mass moves with the mover: ``force_step`` of ``direction * m g`` plus
  ``added_mass`` ``m`` on Y from t = 0.
* Case 2, "two 500 g weights placed on each side of the Y mover" (a sudden disturbance, Fig. 9(l)
  speaks of "the sudden force on one side of Y-axis"): at ``case2_time_s`` the Y mass grows by
  both weights (``2 m``) and one weight's gravity ``m g`` pulls on one side (towards
  ``case1_direction``) from then on.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from xy_interfaces_py.config import DisturbanceEvent, DisturbanceParams
from xy_interfaces_py.errors import ConfigError

__all__ = ["DisturbanceEvent", "DisturbanceSchedule", "event_load", "paper_case", "scenario"]


def event_load(event: DisturbanceEvent, elapsed_s: float) -> float:
    """The event's force [N] or mass [kg] ``elapsed_s`` after it started."""
    if elapsed_s >= event.duration_s:
        return 0.0
    if event.kind == "force_ramp":
        return event.value * elapsed_s
    if event.kind == "force_sine":
        return event.value * math.sin(2.0 * math.pi * event.frequency_hz * elapsed_s
                                      + event.phase_rad)
    return event.value


def paper_case(case: str, weight_kg: float, gravity_mps2: float, direction: float,
               case2_time_s: float) -> list[DisturbanceEvent]:
    """The events of the paper's Case 0, 1 or 2 (see the module docstring)."""
    pull = direction * weight_kg * gravity_mps2
    if case == "0":
        return []
    if case == "1":
        return [DisturbanceEvent("case1_pull", "y", "force_step", pull),
                DisturbanceEvent("case1_mass", "y", "added_mass", weight_kg)]
    if case == "2":
        return [DisturbanceEvent("case2_mass", "y", "added_mass", 2.0 * weight_kg,
                                 start_time_s=case2_time_s),
                DisturbanceEvent("case2_pull", "y", "force_step", pull,
                                 start_time_s=case2_time_s)]
    raise ConfigError("case", "0, 1 or 2", case)


def scenario(case: str, params: DisturbanceParams) -> tuple[DisturbanceEvent, ...]:
    """Every event of a run: the paper's case, then the user-defined events."""
    return (*paper_case(case, params.weight_kg, params.gravity_mps2, params.direction,
                        params.case2_time_s), *params.user_events)


class DisturbanceSchedule:
    """Evaluates a list of events once per control period.

    ``sample(t, position_x, position_y)`` returns ``(force_x, force_y, mass_x, mass_y)``.
    Position-triggered events start at the first period whose start position has reached the
    trigger (crossed it from the side the axis started on).
    """

    def __init__(self, events: Sequence[DisturbanceEvent]) -> None:
        self.events = list(events)
        self._start: list[float | None] = [
            None if e.start_position_m is not None else e.start_time_s for e in self.events]
        self._side: list[float | None] = [None] * len(self.events)

    def sample(self, t: float, position_x: float, position_y: float
               ) -> tuple[float, float, float, float]:
        fx = fy = mx = my = 0.0
        for index, event in enumerate(self.events):
            start = self._start[index]
            pos = position_x if event.axis == "x" else position_y
            if start is None:
                assert event.start_position_m is not None
                side = pos - event.start_position_m
                first = self._side[index]
                if first is None:
                    self._side[index] = first = side if side != 0.0 else 0.0
                if side == 0.0 or first == 0.0 or (side > 0.0) != (first > 0.0):
                    self._start[index] = start = t
                else:
                    continue
            if t < start:
                continue
            load = event_load(event, t - start)
            if event.kind == "added_mass":
                if event.axis == "x":
                    mx += load
                else:
                    my += load
            elif event.axis == "x":
                fx += load
            else:
                fy += load
        return fx, fy, mx, my
