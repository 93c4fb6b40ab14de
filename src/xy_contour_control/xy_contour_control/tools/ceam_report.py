"""The CEAM report and figures (``xyc ceam``): everything the analysis says about a
configured controller, with units, and the Bode diagram (like Fig. 6) and Fig. 3."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from xy_interfaces_py.config import ExperimentConfig
from xy_interfaces_py.controllers import kind
from xy_interfaces_py.errors import InputError

from ..core.ceam import ceam_m3_ideal, coupled_system, disturbance_gain, line_steady_state
from ..core.experiment import load_experiment
from ..core.routh import routh
from ..core.stability import stability

REPORT_FREQUENCIES_HZ = (1.0, 5.0, 22.0, 100.0)


def report(config: ExperimentConfig, theta: float | None = None,
           speed_mps: float | None = None) -> dict[str, Any]:
    """Everything ``xyc ceam`` prints, with units, for the configured controller (an
    InputError, one line, for a controller without a CEAM loop model)."""
    chosen = kind(config.experiment.controller)
    if not chosen.has_model:
        raise InputError(f"{chosen.name} has no CEAM loop model: CEAM cannot analyse it, and "
                         "the stability gate refuses it unless a run sets "
                         "experiment.stability_gate=false")
    if theta is None:
        theta = config.trajectory.line.angle_rad
    speed = speed_mps if speed_mps is not None else config.trajectory.line.speed_mps
    table, worst = stability(config)
    freqs = np.array(REPORT_FREQUENCIES_HZ)
    gains: dict[str, Any] = {}
    for axis in ("x", "y"):
        g = disturbance_gain(config, theta, axis, freqs)
        gains[axis] = {f"{f:g}": {"magnitude_um_per_n": float(abs(v) * 1e6),
                                  "phase_deg": float(np.degrees(np.angle(v)))}
                       for f, v in zip(freqs, g)}
    out: dict[str, Any] = {
        "controller": config.experiment.controller, "stable": table.stable,
        "routh": {"verdict": table.verdict, "path_angle_deg": math.degrees(worst),
                  "order": len(table.rows) - 1, "first_column": table.first_column(),
                  "rows": table.rows, "sign_changes": table.sign_changes,
                  "first_sign_change_row": table.first_change, "notes": table.notes,
                  "max_root_real_part_per_s": float(np.max(np.roots(
                      coupled_system(config, worst).characteristic()).real))},
        "line": {"angle_deg": math.degrees(theta), "speed_mps": speed,
                 "steady_contour_error_um": line_steady_state(config, theta, speed) * 1e6},
        "disturbance_to_contour_error": gains,
        "model": "continuous time, ideal current loop, viscous friction only, no encoder "
                 "quantisation, no sampling, coupling delay 0, " + (
                     "continuous LESO (23) with the gains (28)"
                     if kind(config.experiment.controller).is_ladrc
                     else "velocity filter as a first-order lag"),
    }
    if kind(config.experiment.controller).is_ladrc:
        poly = ceam_m3_ideal(config, math.pi / 4)
        ideal = routh(poly)
        out["ideal_observer"] = {"path_angle_deg": 45.0, "L": poly.tolist(),
                                 "routh_first_column": ideal.first_column(),
                                 "verdict": ideal.verdict}
    return out


def plot(configs: dict[str, ExperimentConfig], out: str | Path,
         theta: float = math.pi / 6) -> list[Path]:
    """Bode plots of the disturbance-to-contour-error components (Fig. 6) and the
    characteristic curves of Fig. 3."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    freqs = np.logspace(-1, 3, 400)
    fig, (mag, phase) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (name, cfg) in enumerate(configs.items()):
        for axis, style in (("y", "-"), ("x", "--")):
            g = disturbance_gain(cfg, theta, axis, freqs)
            mag.loglog(freqs, np.abs(g) * 1e6, style, color=colors[i % len(colors)],
                       label=f"{name}: eps / D_{axis}")
            phase.semilogx(freqs, np.degrees(np.unwrap(np.angle(g))), style,
                           color=colors[i % len(colors)])
    for f in (1.0, 5.0, 22.0):
        mag.axvline(f, color="grey", lw=0.5)
        phase.axvline(f, color="grey", lw=0.5)
    mag.set(ylabel="|eps / D| [um/N]", title=f"Disturbance force to contour error (line at "
            f"{math.degrees(theta):.0f} deg), CEAM")
    phase.set(xlabel="frequency [Hz]", ylabel="phase [deg]")
    mag.legend(fontsize=8)
    fig.tight_layout()
    written.append(out / "ceam_bode.png")
    fig.savefig(written[-1], dpi=150)
    plt.close(fig)

    base = next(iter(configs.values()))
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    values = dict(base.values)
    values.update({"experiment.controller": "M2", "control.cascade.y.position_kt": 0.125})
    ccs = np.linspace(0.0, 3.0, 31)
    ss_err = [abs(line_steady_state(load_experiment(None, {**values, "control.m2.cc": float(cc)}),
                                    theta, 0.05)) * 1e6 for cc in ccs]
    left.plot(ccs, ss_err)
    left.set(xlabel="CCC gain C_c", ylabel="steady contour error [um]",
             title="(a) contour error vs CCC gain\n(M2, 50 mm/s line, Y position gain halved)")
    kts = np.linspace(0.1, 0.6, 26)
    ex, ey = [], []
    f0 = np.array([0.5])
    for kt in kts:
        cfg = load_experiment(None, {**values, "control.cascade.y.position_kt": 0.25,
                                 "control.cascade.x.position_kt": float(kt)})
        ss = coupled_system(cfg, theta)
        ex.append(abs(ss.response("eps", "r_x", f0)[0]) * 0.0195 * 1e6)
        ey.append(abs(ss.response("eps", "r_y", f0)[0]) * 0.0195 * 1e6)
    right.plot(kts, ex, label="eps_x part (reference on X)")
    right.plot(kts, ey, label="eps_y part (reference on Y)")
    right.set(xlabel="X position loop KT", ylabel="contour error component [um]",
              title="(b) raising one axis' gain (M2, 0.5 Hz, 19.5 mm amplitude)")
    right.legend(fontsize=8)
    fig.tight_layout()
    written.append(out / "ceam_fig3.png")
    fig.savefig(written[-1], dpi=150)
    plt.close(fig)
    return written
