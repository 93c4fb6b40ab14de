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
from xy_interfaces_py.parameters import ParamSpec

from .disturbance import DisturbanceEvent, DisturbanceSchedule, events_from_params, paper_case
from .pmlsm import PmlsmAxis, PmlsmParams

#: Table 2 of the paper, and the values we chose where the paper gives none.
#: force_constant: X 144 N / 1.6 A = 90 N/A, which also equals sqrt(3) * 52 V/(m/s) (EMF
#: constant). For Y the two disagree: 22 N / 1.65 A = 13.3 N/A but sqrt(3) * 34.6 = 59.9 N/A.
#: We take the EMF value 59.9 N/A: with 13.3 N/A the 88 N peak force would need 6.6 A, i.e.
#: 83 V across 12.5 ohm, far above the 24 V bus. Only the electrical model uses it.
#: Friction: the paper gives none. Coulomb force about 1.5 % of the moving weight plus cable
#: drag, viscous coefficient of a few N s/m, as is typical of linear guides; Stribeck is off
#: (static_n == coulomb_n) by default.
AXIS_TABLE: dict[str, dict[str, float]] = {
    "x": dict(mass_kg=21.0, continuous_force_n=144.0, peak_force_n=216.0, resistance_ohm=19.2,
              inductance_h=6.47e-3, emf_constant_v_s_per_m=52.0, rated_current_a=1.6,
              pole_pitch_m=0.036, force_constant_n_per_a=90.0, viscous_n_s_per_m=10.0,
              coulomb_n=3.0, static_n=3.0, stribeck_velocity_mps=1e-3,
              friction_smoothing_mps=1e-4),
    "y": dict(mass_kg=4.0, continuous_force_n=22.0, peak_force_n=88.0, resistance_ohm=12.5,
              inductance_h=5.19e-3, emf_constant_v_s_per_m=34.6, rated_current_a=1.65,
              pole_pitch_m=0.015, force_constant_n_per_a=59.9, viscous_n_s_per_m=4.0,
              coulomb_n=1.0, static_n=1.0, stribeck_velocity_mps=1e-3,
              friction_smoothing_mps=1e-4),
}

_AXIS_DOC: dict[str, tuple[str, str]] = {
    "mass_kg": ("moving mass (mover and its load, Table 2)", "kg"),
    "continuous_force_n": ("continuous force (Table 2)", "N"),
    "peak_force_n": ("peak force, the saturation of the force command (Table 2)", "N"),
    "resistance_ohm": ("stator resistance (Table 2)", "ohm"),
    "inductance_h": ("inductance (Table 2)", "H"),
    "emf_constant_v_s_per_m": ("back-EMF constant (Table 2)", "V s/m"),
    "rated_current_a": ("rated current (Table 2)", "A"),
    "pole_pitch_m": ("pole pitch (Table 2)", "m"),
    "force_constant_n_per_a": ("force constant; Y: EMF-based value, see docs", "N/A"),
    "viscous_n_s_per_m": ("viscous friction coefficient B (assumed)", "N s/m"),
    "coulomb_n": ("Coulomb friction force (assumed)", "N"),
    "static_n": ("static (Stribeck peak) friction; = coulomb_n turns Stribeck off", "N"),
    "stribeck_velocity_mps": ("Stribeck velocity", "m/s"),
    "friction_smoothing_mps": ("tanh regularisation velocity of Coulomb friction", "m/s"),
}

_NONNEGATIVE = ("viscous_n_s_per_m", "coulomb_n", "static_n")


def plant_parameters() -> list[ParamSpec]:
    """The declared parameters of the plant and the disturbance scenarios."""
    specs = [
        ParamSpec("plant.substeps", 2, "RK4 sub-steps per control period", "", 1, 1000,
                  read_only=True),
        ParamSpec("plant.current_model", "ideal",
                  "ideal: unit current loop (eq. 2); electrical: L di/dt = V - R i - Ke v",
                  choices=("ideal", "electrical"), read_only=True),
        ParamSpec("plant.bus_voltage_v", 24.0, "DC bus voltage (electrical model)", "V", 0.0,
                  exclusive_minimum=True),
        ParamSpec("plant.current_loop_sigma_s", 1.5e-4,
                  "small time constant of the current loop (Siemens optimum tuning)", "s", 0.0,
                  exclusive_minimum=True),
        ParamSpec("plant.encoder_resolution_m", 5e-7, "encoder (grating) resolution", "m",
                  0.0, exclusive_minimum=True),
    ]
    for axis, table in AXIS_TABLE.items():
        for name, default in table.items():
            description, unit = _AXIS_DOC[name]
            specs.append(ParamSpec(f"plant.{axis}.{name}", default, f"{axis.upper()}: "
                                   + description, unit, 0.0,
                                   exclusive_minimum=name not in _NONNEGATIVE))
    specs += [
        ParamSpec("disturbance.weight_kg", 0.5, "mass of one weight of Cases 1 and 2", "kg",
                  0.0),
        ParamSpec("disturbance.gravity_mps2", 9.80665, "gravity acting on the weights",
                  "m/s^2", 0.0),
        ParamSpec("disturbance.direction", -1.0,
                  "direction (+1 or -1 along Y) in which the weights pull", "", -1.0, 1.0),
        ParamSpec("disturbance.case2_time_s", 1.0, "when Case 2's weights land", "s", 0.0),
        ParamSpec("disturbance.events", [],
                  "names of user-defined events, each described by "
                  "disturbance.event.<name>.{kind,axis,value,...}"),
    ]
    return specs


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
