"""The controllers' gains from the typed configuration: M1/M2 by the paper's tuning rules
(:mod:`.tuning`), M3 from its bandwidths. Errors of the tuning rules are reported under the
parameters' dotted names."""

from __future__ import annotations

from xy_interfaces_py.config import ExperimentConfig
from xy_interfaces_py.errors import reported_as

from .cascade import CascadeGains
from .ladrc import LadrcGains


def current_lag_s(config: ExperimentConfig) -> float:
    """Equivalent lag of the closed current loop: 2 T_sigma (electrical) or 0 (ideal)."""
    return 2.0 * config.plant.current_loop_sigma_s if config.plant.electrical else 0.0


def cascade_gains(config: ExperimentConfig, axis: str) -> CascadeGains:
    """M1/M2 gains of one axis by the paper's tuning rules (:mod:`.tuning`)."""
    cascade = config.control.cascade
    names = {"mass_kg": f"control.{axis}.nominal_mass_kg", "tau_v_s":
             "control.cascade.velocity_filter_s", "h": "control.cascade.velocity_h",
             "kt": f"control.cascade.{axis}.position_kt", "period_s": "experiment.period_s"}
    with reported_as(f"control.cascade.{axis}.", names):
        return CascadeGains.from_tuning(config.control.axis(axis).nominal_mass_kg,
                                        config.experiment.period_s, cascade.velocity_filter_s,
                                        cascade.velocity_h,
                                        getattr(cascade, axis).position_kt,
                                        current_lag_s(config))


def ladrc_gains(config: ExperimentConfig, axis: str) -> LadrcGains:
    p = getattr(config.control.ladrc, axis)
    return LadrcGains(omega_c=p.omega_c_rad_s, xi=p.xi, omega_o=p.omega_o_rad_s,
                      mass_kg=config.control.axis(axis).nominal_mass_kg,
                      form=config.control.ladrc.form)
