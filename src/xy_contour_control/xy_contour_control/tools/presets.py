"""Robustness presets of ``xyc sweep --preset NAME``: one axis each, relative to the base.

Each preset is one sweep axis (a factor or a value) and the parameters it sets at each point,
computed from the base configuration, so a preset applies to any params file. Masses and
friction change in the *plant* only: the controllers keep their nominal values, which is what
a mismatch means. ``all`` runs every preset in one sweep.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from xy_interfaces_py.checks import number
from xy_interfaces_py.config import ExperimentConfig
from xy_interfaces_py.errors import InputError

from .sweep import ParameterSet

ALL_VARIANTS = ("M1", "M2", "M3", "M3-tracking")
M3_VARIANTS = ("M3", "M3-tracking")


@dataclass(frozen=True)
class Preset:
    """One axis: its label, what it means, the variants it applies to, and for a base and a
    variant the parameter sets along it."""

    axis: str
    description: str
    sets: Callable[[ExperimentConfig, str], list[ParameterSet]]
    variants: tuple[str, ...] = ALL_VARIANTS
    cases: tuple[str, ...] = ("0",)


def _factors(low: float, high: float, count: int) -> list[float]:
    return [round(float(v), 6) for v in np.linspace(low, high, count)]


def _scaled(names: Sequence[str], factors: Sequence[float], axis: str
            ) -> Callable[[ExperimentConfig, str], list[ParameterSet]]:
    def sets(base: ExperimentConfig, variant: str) -> list[ParameterSet]:
        values = base.values
        return [({axis: f}, {n: number(n, values[n]) * f for n in names}) for f in factors]
    return sets


def _y_bandwidth(base: ExperimentConfig, variant: str) -> list[ParameterSet]:
    """M3: the Y LADRC's omega_c and omega_o together; M1/M2: the Y position loop's KT
    (its bandwidth is proportional to k_p = KT / T_v)."""
    out: list[ParameterSet] = []
    ladrc, cascade = base.control.ladrc.y, base.control.cascade.y
    for f in _factors(0.8, 1.2, 5):
        if variant in M3_VARIANTS:
            params: dict[str, object] = {
                "control.ladrc.y.omega_c_rad_s": ladrc.omega_c_rad_s * f,
                "control.ladrc.y.omega_o_rad_s": ladrc.omega_o_rad_s * f}
        else:
            params = {"control.cascade.y.position_kt": cascade.position_kt * f}
        out.append(({"Y bandwidth factor": f}, params))
    return out


def _observer(base: ExperimentConfig, variant: str) -> list[ParameterSet]:
    """omega_o = k omega_c on both axes."""
    out: list[ParameterSet] = []
    for k in (2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0):
        params: dict[str, object] = {}
        for axis in ("x", "y"):
            omega_c = getattr(base.control.ladrc, axis).omega_c_rad_s
            params[f"control.ladrc.{axis}.omega_o_rad_s"] = k * omega_c
        out.append(({"omega_o / omega_c": k}, params))
    return out


def _values(name: str, values: Sequence[float], axis: str, scale: float = 1.0
            ) -> Callable[[ExperimentConfig, str], list[ParameterSet]]:
    """The values as shown on the axis; the parameter gets ``value / scale`` (um -> m)."""
    def sets(base: ExperimentConfig, variant: str) -> list[ParameterSet]:
        return [({axis: v}, {name: v / scale if scale != 1.0 else v}) for v in values]
    return sets


FRICTION = tuple(f"plant.{axis}.{name}" for axis in ("x", "y")
                 for name in ("coulomb_n", "static_n", "viscous_n_s_per_m"))

PRESETS: dict[str, Preset] = {
    "y-mass": Preset("Y mass factor", "Y moving mass x0.5-x1.5 (controllers keep 4 kg)",
                     _scaled(["plant.y.mass_kg"], _factors(0.5, 1.5, 11), "Y mass factor")),
    "x-mass": Preset("X mass factor", "X moving mass x0.5-x1.5 (controllers keep 21 kg)",
                     _scaled(["plant.x.mass_kg"], _factors(0.5, 1.5, 11), "X mass factor")),
    "friction": Preset("friction factor", "Coulomb, static and viscous friction of both axes "
                       "x0.5-x2", _scaled(FRICTION, _factors(0.5, 2.0, 7), "friction factor")),
    "encoder": Preset("encoder resolution [um]", "encoder resolution 0.1-5 um",
                      _values("plant.encoder_resolution_m", (0.1, 0.2, 0.5, 1.0, 2.0, 5.0),
                              "encoder resolution [um]", scale=1e6)),
    "delay": Preset("cross-axis delay [steps]", "cross-axis (coupling) delay 0-10 steps",
                    _values("experiment.coupling_delay_steps", (0, 1, 2, 4, 6, 8, 10),
                            "cross-axis delay [steps]")),
    "y-bandwidth": Preset("Y bandwidth factor", "Y loop bandwidth x0.8-x1.2 against X",
                          _y_bandwidth),
    "observer": Preset("omega_o / omega_c", "observer bandwidth 2-10 x omega_c (M3 only)",
                       _observer, M3_VARIANTS),
    "cases": Preset("case", "the paper's disturbance cases 0, 1, 2",
                    lambda base, variant: [({}, {})], cases=("0", "1", "2")),
}


def preset(name: str) -> Preset:
    if name not in PRESETS:
        raise InputError(f"no preset {name!r}; presets: {', '.join(PRESETS)}, all")
    return PRESETS[name]
