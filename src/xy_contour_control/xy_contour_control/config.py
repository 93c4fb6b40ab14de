"""The experiment's parameters: declared once, read from one ROS 2 params file.

The same file configures the offline simulator (``xyc sim``) and every node of the graph. The
packaged default is ``config/experiment.yaml`` (generated from the table below by
``xyc config``; a test keeps the two equal). A user file overlays the defaults; unknown names,
wrong types and out-of-range values are refused with one line naming the parameter.

Default gains and why (the paper gives tuning rules but no numbers):

* M1: from the tuning rules in :mod:`.tuning` with a 0.5 ms velocity filter (the 0.5 um encoder
  differentiated at 10 kHz has a 5 mm/s velocity quantum), ``h = 5`` (``M_r = 1.5``) and
  ``KT = 0.25``. This gives ``k_p`` = 273 1/s on both axes: the closed position loop has a double
  pole near 545 rad/s.
* M2: ``C_c = 1`` and ``C_x = C_y = 270`` 1/s, about ``k_p``: along the path normal the position
  gain doubles, i.e. ``KT = 0.5``, ``xi = 0.71`` in that direction.
* M3: ``omega_c = 550`` rad/s and ``xi = 1``, the same double pole as M1, so that M1 and M3 are
  compared at equal bandwidth; ``omega_o = 5 omega_c`` (Gao's 3-10 rule); ``m_x = m_y = 0.5``
  and ``C_x = C_y = 0.5 omega_c^2`` = 151250 1/s^2, which together double the normal-direction
  stiffness (``xi = 0.71`` along the normal), the same coupling strength as M2.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from xy_interfaces_py.errors import ConfigError
from xy_interfaces_py.experiment import AXES, CASES, PARAMETERS, load_values
from xy_interfaces_py.parameters import ParamValue
from xy_plant_sim.plant import PlantConfig

from .cascade import CascadeAxisController, CascadeGains
from .coupling import CouplingGains, CouplingLaw
from .ladrc import LadrcAxisController, LadrcGains
from .trajectory import Trajectory, make_trajectory

__all__ = ["AXES", "CASES", "DEFAULT_CONFIG", "PARAMETERS", "ExperimentConfig", "load_config"]

DEFAULT_CONFIG = Path(__file__).parent / "config" / "experiment.yaml"


@dataclass(frozen=True)
class ExperimentConfig:
    """A validated experiment, built by :func:`load_config`."""

    values: Mapping[str, ParamValue]

    def __getitem__(self, name: str) -> ParamValue:
        return self.values[name]

    @property
    def controller(self) -> str:
        return str(self.values["experiment.controller"])

    @property
    def case(self) -> str:
        return str(self.values["experiment.case"])

    @property
    def period_s(self) -> float:
        return float(self.values["experiment.period_s"])  # type: ignore[arg-type]

    @property
    def steps(self) -> int:
        return max(1, int(round(float(self.values["experiment.duration_s"])  # type: ignore
                                / self.period_s)))

    @property
    def delay_steps(self) -> int:
        return int(self.values["experiment.coupling_delay_steps"])  # type: ignore[arg-type]

    def window(self) -> tuple[float, float]:
        end = round((self.steps - 1) * self.period_s, 12)
        start = float(self.values["experiment.window_start_s"])  # type: ignore[arg-type]
        if not (start < end):
            raise ConfigError("experiment.window_start_s",
                              f"a start before the last sample at {end:g} s (a short run needs "
                              "--set experiment.window_start_s=...)", start)
        return start, end

    def trajectory(self) -> Trajectory:
        return make_trajectory(str(self.values["experiment.trajectory"]), dict(self.values))

    def plant(self) -> PlantConfig:
        return PlantConfig.from_params(self.values, self.case)

    def current_lag_s(self) -> float:
        """Equivalent lag of the closed current loop: 2 T_sigma (electrical) or 0 (ideal)."""
        if self.values["plant.current_model"] == "electrical":
            return 2.0 * float(self.values["plant.current_loop_sigma_s"])  # type: ignore
        return 0.0

    def cascade_gains(self, axis: str) -> CascadeGains:
        v = self.values
        return CascadeGains.from_tuning(
            float(v[f"control.{axis}.nominal_mass_kg"]), self.period_s,  # type: ignore
            float(v["control.cascade.velocity_filter_s"]),  # type: ignore[arg-type]
            float(v["control.cascade.velocity_h"]),  # type: ignore[arg-type]
            float(v[f"control.cascade.{axis}.position_kt"]), self.current_lag_s())  # type: ignore

    def ladrc_gains(self, axis: str) -> LadrcGains:
        v = self.values
        p = f"control.ladrc.{axis}."
        return LadrcGains(omega_c=float(v[p + "omega_c_rad_s"]),  # type: ignore[arg-type]
                          xi=float(v[p + "xi"]),  # type: ignore[arg-type]
                          omega_o=float(v[p + "omega_o_rad_s"]),  # type: ignore[arg-type]
                          mass_kg=float(v[f"control.{axis}.nominal_mass_kg"]),  # type: ignore
                          form=str(v["control.ladrc.form"]))

    def coupling_gains(self) -> CouplingGains:
        v = self.values
        if self.controller == "M2":
            return CouplingGains(cc=float(v["control.m2.cc"]),  # type: ignore[arg-type]
                                 cx=float(v["control.m2.cx"]),  # type: ignore[arg-type]
                                 cy=float(v["control.m2.cy"]))  # type: ignore[arg-type]
        if self.controller == "M3":
            return CouplingGains(*(float(v[f"control.m3.{n}"])  # type: ignore[arg-type]
                                   for n in ("cc", "cx", "cy", "mx", "my")))
        return CouplingGains()

    def force_limit_n(self, axis: str) -> float:
        return float(self.values[f"plant.{axis}.peak_force_n"])  # type: ignore[arg-type]

    @property
    def max_bad_steps(self) -> int:
        return int(self.values["control.max_bad_input_steps"])  # type: ignore[arg-type]

    def axis_controller(self, axis: str) -> CascadeAxisController | LadrcAxisController:
        """The configured controller of one axis (M1/M2: cascade, M3: LADRC)."""
        if self.controller == "M3":
            return LadrcAxisController(axis, self.ladrc_gains(axis), self.force_limit_n(axis),
                                       self.period_s, self.max_bad_steps)
        return CascadeAxisController(axis, self.cascade_gains(axis), self.force_limit_n(axis),
                                     self.max_bad_steps)


def load_config(path: str | Path | None = None,
                overrides: Mapping[str, object] | None = None) -> ExperimentConfig:
    """Defaults, overlaid by the params file ``path`` (if any), overlaid by ``overrides``
    (flat dotted names). Every value is checked; the result is validated as a whole (the
    plant, trajectory and controllers are built once to check their constructors)."""
    config = ExperimentConfig(load_values(path, overrides))
    config.plant()
    config.trajectory()
    config.window()
    for axis in AXES:
        config.axis_controller(axis)
    CouplingLaw(config.controller, config.coupling_gains())
    from .ceam import check_stable  # the stability gate (ceam imports this module)

    check_stable(config)
    return config
