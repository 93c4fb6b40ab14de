"""A run's trace: one row per step, the columns every tool reads (pure).

The offline simulator records it directly; the bag reader rebuilds the very same trace from a
bag (``xy_contour_control.tools.rebuild``). :func:`derive_trace` adds the columns that follow
from the recorded ones, identically for both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from xy_interfaces_py.config import ExperimentConfig
from xy_interfaces_py.errors import InputError
from xy_interfaces_py.kernels import runnable
from xy_plant_sim.core.pmlsm import friction_samples

from . import metrics
from .contour import true_contour_error
from .experiment import trajectory

#: Columns of a trace, one row per step k. Positions [m], velocities [m/s], forces [N],
#: accelerations [m/s^2]. ``*_state0..2`` are the controller's internal state after step k:
#: for M3 the corrected LESO estimate (z1 [m], z2 [m/s], z3 [m/s^2]); for M1/M2 the filtered
#: velocity [m/s], the velocity-PI integrator [N] and the velocity reference [m/s].
#: ``*_load_n`` is the external load force, ``*_added_mass_kg`` the load mass riding on the
#: mover and ``*_friction_n`` the friction force at t_k;
#: ``*_disturbance_mps2`` is the total disturbance acceleration a_L of (22) that the LESO's z3
#: estimates: ``(load - friction) / M_true + F (1 / M_true - 1 / M_nominal)`` with ``F`` the
#: motor force actually applied (``x_force_n``) and ``M_true`` including added load mass.
TRACE_COLUMNS = (
    "t", "ref_x", "ref_y", "ref_vx", "ref_vy", "ref_ax", "ref_ay", "theta",
    "meas_x", "meas_y", "true_x", "true_y", "vel_x", "vel_y",
    "cmd_x", "cmd_y", "eps_est",
    "comp_x_p", "comp_x_v", "comp_x_a", "comp_y_p", "comp_y_v", "comp_y_a",
    "x_state0", "x_state1", "x_state2", "y_state0", "y_state1", "y_state2",
    "x_force_n", "y_force_n", "x_load_n", "y_load_n", "x_added_mass_kg", "y_added_mass_kg",
    "x_friction_n", "y_friction_n", "x_disturbance_mps2", "y_disturbance_mps2",
)


@dataclass
class Trace:
    """A run: ``data[name]`` is the column ``name`` (see :data:`TRACE_COLUMNS`)."""

    config: ExperimentConfig
    data: dict[str, NDArray[np.float64]]
    eps_true: NDArray[np.float64] | None = None
    wall_s: float = 0.0

    @property
    def steps(self) -> int:
        return len(self.data["t"])

    def true_contour_error(self) -> NDArray[np.float64]:
        """Signed shortest distance of the measured point to the reference curve [m]."""
        if self.eps_true is None:
            self.eps_true = true_contour_error(trajectory(self.config), self.data["t"],
                                               self.data["meas_x"], self.data["meas_y"])
        return self.eps_true

    def metrics(self, window: tuple[float, float] | None = None) -> dict[str, object]:
        """The ``xyc.metrics/1`` object of this run."""
        t0, t1 = window if window is not None else self.config.experiment.window()
        d = self.data
        scored = metrics.score(d["t"], {"eps_est": d["eps_est"],
                                        "eps_true": self.true_contour_error(),
                                        "ex": d["ref_x"] - d["meas_x"],
                                        "ey": d["ref_y"] - d["meas_y"],
                                        "cmd_x": d["cmd_x"], "cmd_y": d["cmd_y"]}, t0, t1)
        return metrics_document(self.config, self.steps, scored)

    def write(self, path: str) -> None:
        """Write the trace as CSV (header of :data:`TRACE_COLUMNS` plus ``eps_true``, every
        value with 17 significant digits so that it reads back bit for bit)."""
        columns = list(TRACE_COLUMNS) + ["eps_true"]
        table = np.column_stack([self.data[c] for c in TRACE_COLUMNS]
                                + [self.true_contour_error()])
        try:
            np.savetxt(path, table, delimiter=",", header=",".join(columns), comments="",
                       fmt="%.17g")
        except OSError as exc:
            raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None


def metrics_document(config: ExperimentConfig, steps: int, scored: dict[str, object]
                     ) -> dict[str, object]:
    """The ``xyc.metrics/1`` object of a run of ``steps`` steps of ``config`` whose figures
    are ``scored`` (:func:`.metrics.score`)."""
    exp = config.experiment
    return {"schema": "xyc.metrics/1", "controller": exp.controller, "case": exp.case,
            "trajectory": exp.trajectory, "steps": steps, "period_s": exp.period_s,
            **scored, "status": "complete"}


#: What a run records per step, beside the reference; the other columns are derived from these.
RAW_COLUMNS = (
    "meas_x", "meas_y", "true_x", "true_y", "vel_x", "vel_y", "cmd_x", "cmd_y", "eps_est",
    "comp_x_p", "comp_x_v", "comp_x_a", "comp_y_p", "comp_y_v", "comp_y_a",
    "x_state0", "x_state1", "x_state2", "y_state0", "y_state1", "y_state2",
    "x_force_n", "y_force_n", "x_load_n", "y_load_n", "x_added_mass_kg", "y_added_mass_kg")


def derive_trace(config: ExperimentConfig, raw: dict[str, NDArray[np.float64]]
                 ) -> dict[str, NDArray[np.float64]]:
    """The full trace (:data:`TRACE_COLUMNS`) from the recorded columns (:data:`RAW_COLUMNS`
    and the reference). Used by the offline simulator and by the bag reader alike."""
    n = len(raw["meas_x"])
    data = dict(raw)
    data["t"] = np.arange(n, dtype=np.float64) * config.experiment.period_s
    data["theta"] = np.arctan2(raw["ref_vy"], raw["ref_vx"])
    for axis in ("x", "y"):
        params = config.plant.axis(axis)
        velocity = np.ascontiguousarray(raw[f"vel_{axis}"], dtype=np.float64)
        friction = np.empty_like(velocity)
        runnable(friction_samples)(velocity, friction, params.viscous_n_s_per_m,
                                   params.coulomb_n, params.static_n,
                                   params.stribeck_velocity_mps,
                                   1.0 / params.friction_smoothing_mps)
        data[f"{axis}_friction_n"] = friction
        inv_true = 1.0 / (params.mass_kg + raw[f"{axis}_added_mass_kg"])
        inv_nominal = 1.0 / config.control.axis(axis).nominal_mass_kg
        data[f"{axis}_disturbance_mps2"] = ((raw[f"{axis}_load_n"] - friction) * inv_true
                                            + raw[f"{axis}_force_n"]
                                            * (inv_true - inv_nominal))
    return data
