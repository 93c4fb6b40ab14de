"""The offline simulator: the core objects in one loop, no ROS.

Step ``k`` (time ``t_k = k T``), in the order the node graph runs it:

1. the plant's encoders give ``p_k`` (measured state stamped ``k``);
2. the coupling law computes ``eps_k`` and the compensation from ``p*_k`` and ``p_k``;
3. each axis controller steps on ``(p*_k, p_k, compensation_{k-d})`` and returns its force
   command stamped ``k`` (``d`` = ``experiment.coupling_delay_steps``; before step ``d`` the
   delayed compensation is zero);
4. the plant integrates from ``t_k`` to ``t_{k+1}`` with both commands held.

The run records one row per step (see :data:`TRACE_COLUMNS`).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from xy_plant_sim.plant import XyPlant

from . import metrics
from .config import ExperimentConfig
from .contour import true_contour_error
from .coupling import ZERO, CouplingLaw
from .trajectory import reference_table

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
            self.eps_true = true_contour_error(self.config.trajectory(), self.data["t"],
                                               self.data["meas_x"], self.data["meas_y"])
        return self.eps_true

    def metrics(self, window: tuple[float, float] | None = None) -> dict[str, object]:
        """The ``xyc.metrics/1`` object of this run."""
        t0, t1 = window if window is not None else self.config.window()
        d = self.data
        scored = metrics.score(d["t"], {"eps_est": d["eps_est"],
                                        "eps_true": self.true_contour_error(),
                                        "ex": d["ref_x"] - d["meas_x"],
                                        "ey": d["ref_y"] - d["meas_y"]}, t0, t1)
        cfg = self.config
        return {"schema": "xyc.metrics/1", "controller": cfg.controller, "case": cfg.case,
                "trajectory": cfg["experiment.trajectory"], "steps": self.steps,
                "period_s": cfg.period_s, **scored, "status": "complete"}

    def write(self, path: str) -> None:
        """Write the trace as CSV (header of :data:`TRACE_COLUMNS` plus ``eps_true``, every
        value with 17 significant digits so that it reads back bit for bit)."""
        columns = list(TRACE_COLUMNS) + ["eps_true"]
        table = np.column_stack([self.data[c] for c in TRACE_COLUMNS]
                                + [self.true_contour_error()])
        np.savetxt(path, table, delimiter=",", header=",".join(columns), comments="",
                   fmt="%.17g")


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
    data["t"] = np.arange(n, dtype=np.float64) * config.period_s
    data["theta"] = np.arctan2(raw["ref_vy"], raw["ref_vx"])
    plant = config.plant()
    for axis, params in (("x", plant.x), ("y", plant.y)):
        friction = np.asarray([params.friction_n(v) for v in raw[f"vel_{axis}"].tolist()],
                              dtype=np.float64)
        data[f"{axis}_friction_n"] = friction
        inv_true = 1.0 / (params.mass_kg + raw[f"{axis}_added_mass_kg"])
        inv_nominal = 1.0 / float(config[f"control.{axis}.nominal_mass_kg"])  # type: ignore
        data[f"{axis}_disturbance_mps2"] = ((raw[f"{axis}_load_n"] - friction) * inv_true
                                            + raw[f"{axis}_force_n"]
                                            * (inv_true - inv_nominal))
    return data


def simulate(config: ExperimentConfig,
             progress: Callable[[int, int], None] | None = None) -> Trace:
    """Run the experiment offline and return its trace."""
    started = time.perf_counter()
    n = config.steps
    dt = config.period_s
    t = np.arange(n, dtype=np.float64) * dt
    ref = reference_table(config.trajectory(), n, dt)
    rx, ry = ref.x.tolist(), ref.y.tolist()
    rvx, rvy, rax, ray = ref.vx.tolist(), ref.vy.tolist(), ref.ax.tolist(), ref.ay.tolist()
    times = t.tolist()
    plant = XyPlant(config.plant())
    ax_x, ax_y = plant.axes
    ctrl_x, ctrl_y = config.axis_controller("x"), config.axis_controller("y")
    coupling = CouplingLaw(config.controller, config.coupling_gains())
    delay = config.delay_steps
    pending: deque[tuple[tuple[float, float, float], tuple[float, float, float]]] = deque(
        [(ZERO, ZERO)] * delay)
    rows: list[tuple[float, ...]] = []
    append = rows.append
    report_every = max(1, n // 20)
    for k in range(n):
        mx, my = plant.measured()
        eps, comp_x, comp_y = coupling.step(rx[k], ry[k], rvx[k], rvy[k], mx, my)
        if delay:
            pending.append((comp_x, comp_y))
            use_x, use_y = pending.popleft()
        else:
            use_x, use_y = comp_x, comp_y
        fx = ctrl_x.step(rx[k], rvx[k], rax[k], mx, use_x[0], use_x[1], use_x[2], dt)
        fy = ctrl_y.step(ry[k], rvy[k], ray[k], my, use_y[0], use_y[1], use_y[2], dt)
        px, vx, py, vy = ax_x.position_m, ax_x.velocity_mps, ax_y.position_m, ax_y.velocity_mps
        plant.step(fx, fy, times[k], dt)
        (load_x, load_y), (mass_x, mass_y) = plant.load_force_n, plant.added_mass_kg
        append((mx, my, px, py, vx, vy, fx, fy, eps, *use_x, *use_y,
                *ctrl_x.state(), *ctrl_y.state(), ax_x.force_n, ax_y.force_n, load_x, load_y,
                mass_x, mass_y))
        if progress is not None and (k + 1) % report_every == 0:
            progress(k + 1, n)
    table: NDArray[np.float64] = np.asarray(rows, dtype=np.float64)
    raw: dict[str, NDArray[np.float64]] = {
        "ref_x": ref.x, "ref_y": ref.y, "ref_vx": ref.vx, "ref_vy": ref.vy,
        "ref_ax": ref.ax, "ref_ay": ref.ay}
    for index, name in enumerate(RAW_COLUMNS):
        raw[name] = table[:, index]
    data = derive_trace(config, raw)
    return Trace(config=config, data=data, wall_s=time.perf_counter() - started)
