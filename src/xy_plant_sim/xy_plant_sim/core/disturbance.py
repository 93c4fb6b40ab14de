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
from typing import Any

from xy_interfaces_py.config import DisturbanceEvent, DisturbanceParams
from xy_interfaces_py.errors import ConfigError
from xy_interfaces_py.kernels import kernel

__all__ = ["DisturbanceEvent", "DisturbanceSchedule", "event_load", "event_table", "paper_case",
           "sample_loads", "scenario"]


#: Event kinds by their code in an event table (:func:`event_table`).
KINDS = ("force_step", "force_ramp", "force_sine", "added_mass")
#: Columns of an event table, one row per event.
EVENT_COLUMNS = ("axis", "kind", "value", "start_time_s", "start_position_m", "duration_s",
                 "frequency_hz", "phase_rad")


@kernel
def load_after(kind: float, value: float, frequency_hz: float, phase_rad: float,
               duration_s: float, elapsed_s: float) -> float:
    """An event's force [N] or mass [kg] ``elapsed_s`` after it started (``kind`` its code in
    :data:`KINDS`). A kernel: plain floats, compiled as it is by the fast engine."""
    if elapsed_s >= duration_s:
        return 0.0
    if kind == 1.0:
        return value * elapsed_s
    if kind == 2.0:
        return value * math.sin(2.0 * math.pi * frequency_hz * elapsed_s + phase_rad)
    return value


def event_load(event: DisturbanceEvent, elapsed_s: float) -> float:
    """The event's force [N] or mass [kg] ``elapsed_s`` after it started."""
    return load_after(float(KINDS.index(event.kind)), event.value, event.frequency_hz,
                      event.phase_rad, event.duration_s, elapsed_s)


def event_table(events: Sequence[DisturbanceEvent]) -> list[list[float]]:
    """The events as rows of floats (:data:`EVENT_COLUMNS`; axis 0 = X, 1 = Y; a start
    position of NaN: the event starts at its time)."""
    return [[0.0 if e.axis == "x" else 1.0, float(KINDS.index(e.kind)), e.value, e.start_time_s,
             math.nan if e.start_position_m is None else e.start_position_m, e.duration_s,
             e.frequency_hz, e.phase_rad] for e in events]


def initial_event_state(table: Sequence[Sequence[float]]) -> list[list[float]]:
    """Per event ``[start time, side]``: a time-triggered event's start is known; a
    position-triggered one's is NaN until the axis reaches its position, and its side (the
    sign of ``position - trigger`` at the first sample) is NaN until sampled."""
    return [[row[3] if row[4] != row[4] else math.nan, math.nan] for row in table]


@kernel
def sample_loads(t: float, position_x: float, position_y: float, table: Any, state: Any
                 ) -> tuple[float, float, float, float]:
    """``(force_x, force_y, mass_x, mass_y)`` of every event at ``t`` (a kernel: the same code
    runs on lists here and on arrays in the fast engine). Updates ``state``
    (:func:`initial_event_state`; ``table`` and ``state`` are lists of rows here, 2-D arrays
    there): a position-triggered event starts at the first period
    whose start position has reached the trigger (crossed it from the side the axis started
    on)."""
    fx = fy = mx = my = 0.0
    for index in range(len(table)):
        row = table[index]
        own = state[index]
        start = own[0]
        pos = position_x if row[0] == 0.0 else position_y
        if start != start:
            side = pos - row[4]
            first = own[1]
            if first != first:
                first = side if side != 0.0 else 0.0
                own[1] = first
            if side == 0.0 or first == 0.0 or (side > 0.0) != (first > 0.0):
                start = t
                own[0] = t
            else:
                continue
        if t < start:
            continue
        load = load_after(row[1], row[2], row[6], row[7], row[5], t - start)
        if row[1] == 3.0:
            if row[0] == 0.0:
                mx += load
            else:
                my += load
        elif row[0] == 0.0:
            fx += load
        else:
            fy += load
    return fx, fy, mx, my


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
    """Evaluates a list of events once per control period (:func:`sample_loads`).

    ``sample(t, position_x, position_y)`` returns ``(force_x, force_y, mass_x, mass_y)``.
    """

    def __init__(self, events: Sequence[DisturbanceEvent]) -> None:
        self.events = list(events)
        self.table = event_table(self.events)
        self.state = initial_event_state(self.table)

    def sample(self, t: float, position_x: float, position_y: float
               ) -> tuple[float, float, float, float]:
        return sample_loads(t, position_x, position_y, self.table, self.state)
