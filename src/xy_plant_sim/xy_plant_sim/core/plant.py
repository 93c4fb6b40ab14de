"""The X-Y plant: two PMLSM axes, the disturbance schedule and the encoders.

``XyPlant.step(force_x, force_y, t, dt)`` advances both axes from ``t`` to ``t + dt`` with the
commands held; ``measured()`` returns the encoder readings, quantised to the grating pitch
(0.5 um in the paper) by rounding to the nearest count.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from xy_interfaces_py.checks import positive
from xy_interfaces_py.config import DisturbanceEvent, ExperimentConfig, PlantParams
from xy_interfaces_py.errors import reported_as
from xy_interfaces_py.kernels import kernel

from .disturbance import DisturbanceSchedule, scenario
from .pmlsm import PmlsmAxis

#: Parameters of the plant that both axes share (the rest of an axis' are its own).
_SHARED = ("substeps", "bus_voltage_v", "current_loop_sigma_s")


#: 2^52: from here on every float is a whole number.
WHOLE = 4503599627370496.0


@kernel
def quantise(position_m: float, resolution_m: float) -> float:
    """An encoder reading [m]: the position rounded to the nearest count (a kernel). A
    position that is not finite reads as it is (the controllers' input guard handles it)."""
    counts = position_m / resolution_m + 0.5
    if not -WHOLE < counts < WHOLE:
        return counts * resolution_m  # already a whole number of counts, or not finite
    return math.floor(counts) * resolution_m


class XyPlant:
    """Both axes, their loads and their encoders, from the configuration's ``plant`` section
    and the run's disturbance events."""

    def __init__(self, params: PlantParams, events: Sequence[DisturbanceEvent] = ()) -> None:
        self.params = params
        axes = []
        for name in ("x", "y"):
            # an axis' own parameters are reported as x.<field>; the shared ones as they are
            with reported_as(f"{name}.", {n: n for n in _SHARED}):
                axes.append(PmlsmAxis(params.axis(name), params.electrical,
                                      params.bus_voltage_v, params.current_loop_sigma_s,
                                      params.substeps))
        self.axes = (axes[0], axes[1])
        self.events = tuple(events)
        self.schedule = DisturbanceSchedule(self.events)
        self.resolution_m = positive("encoder_resolution_m", params.encoder_resolution_m)
        self.load_force_n = (0.0, 0.0)  # load forces applied during the last step
        self.added_mass_kg = (0.0, 0.0)

    @classmethod
    def from_config(cls, config: ExperimentConfig) -> XyPlant:
        """The plant of an experiment: its ``plant`` section and every disturbance event
        (the paper's case, then the user's)."""
        return cls(config.plant, scenario(config.experiment.case, config.disturbance))

    def measured(self) -> tuple[float, float]:
        """Encoder readings [m]: the true positions rounded to the nearest count."""
        res = self.resolution_m
        x, y = self.axes
        return quantise(x.position_m, res), quantise(y.position_m, res)

    def step(self, force_x_n: float, force_y_n: float, t: float, dt: float) -> None:
        """Advance from ``t`` to ``t + dt`` [s] with the force commands [N] held."""
        x, y = self.axes
        fx, fy, mx, my = self.schedule.sample(t, x.position_m, y.position_m)
        self.load_force_n = (fx, fy)
        self.added_mass_kg = (mx, my)
        x.step(force_x_n, fx, mx, dt)
        y.step(force_y_n, fy, my, dt)
