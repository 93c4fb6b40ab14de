"""The X-Y plant: two PMLSM axes, the disturbance schedule and the encoders.

``XyPlant.step(force_x, force_y, t, dt)`` advances both axes from ``t`` to ``t + dt`` with the
commands held; ``measured()`` returns the encoder readings, quantised to the grating pitch
(0.5 um in the paper) by rounding to the nearest count.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields

from xy_interfaces_py.checks import positive
from xy_interfaces_py.experiment import AXIS_TABLE

from .disturbance import DisturbanceEvent, DisturbanceSchedule, events_from_params, paper_case
from .pmlsm import PmlsmAxis, PmlsmParams


@dataclass(frozen=True)
class PlantConfig:
    """Everything the plant needs, built from flat parameters by :meth:`from_params`."""

    x: PmlsmParams
    y: PmlsmParams
    substeps: int
    electrical: bool
    bus_voltage_v: float
    current_loop_sigma_s: float
    encoder_resolution_m: float
    events: tuple[DisturbanceEvent, ...]

    @classmethod
    def from_params(cls, values: Mapping[str, object], case: str) -> PlantConfig:
        axes = {}
        for axis in AXIS_TABLE:
            kwargs = {f.name: values[f"plant.{axis}.{f.name}"] for f in fields(PmlsmParams)
                      if f.name != "axis"}
            axes[axis] = PmlsmParams(axis=axis, **kwargs)  # type: ignore[arg-type]
        events = paper_case(case, float(values["disturbance.weight_kg"]),  # type: ignore
                            float(values["disturbance.gravity_mps2"]),  # type: ignore
                            float(values["disturbance.direction"]),  # type: ignore
                            float(values["disturbance.case2_time_s"]))  # type: ignore
        events += events_from_params(list(values["disturbance.events"]),  # type: ignore
                                     values)
        return cls(x=axes["x"], y=axes["y"], substeps=int(values["plant.substeps"]),  # type: ignore
                   electrical=values["plant.current_model"] == "electrical",
                   bus_voltage_v=float(values["plant.bus_voltage_v"]),  # type: ignore
                   current_loop_sigma_s=float(values["plant.current_loop_sigma_s"]),  # type: ignore
                   encoder_resolution_m=float(values["plant.encoder_resolution_m"]),  # type: ignore
                   events=tuple(events))


class XyPlant:
    """Both axes, their loads and their encoders."""

    def __init__(self, config: PlantConfig) -> None:
        self.config = config
        self.axes = tuple(
            PmlsmAxis(p, config.electrical, config.bus_voltage_v, config.current_loop_sigma_s,
                      config.substeps) for p in (config.x, config.y))
        self.schedule = DisturbanceSchedule(list(config.events))
        self.resolution_m = positive("plant.encoder_resolution_m", config.encoder_resolution_m)
        self.load_force_n = (0.0, 0.0)  # load forces applied during the last step
        self.added_mass_kg = (0.0, 0.0)

    def measured(self) -> tuple[float, float]:
        """Encoder readings [m]: the true positions rounded to the nearest count."""
        res = self.resolution_m
        x, y = self.axes
        return (math.floor(x.position_m / res + 0.5) * res,
                math.floor(y.position_m / res + 0.5) * res)

    def step(self, force_x_n: float, force_y_n: float, t: float, dt: float) -> None:
        """Advance from ``t`` to ``t + dt`` [s] with the force commands [N] held."""
        x, y = self.axes
        fx, fy, mx, my = self.schedule.sample(t, x.position_m, y.position_m)
        self.load_force_n = (fx, fy)
        self.added_mass_kg = (mx, my)
        x.step(force_x_n, fx, mx, dt)
        y.step(force_y_n, fy, my, dt)
