"""Text reports of runs and analyses (pure formatting; micrometres, labelled).

The paper's Table 3 (:data:`PAPER_TABLE3`) is kept here, beside the table that compares with
it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from xy_interfaces_py.config import CASES

#: Table 3 of the paper: (eps_max, eps_rms) in um per controller and case.
PAPER_TABLE3 = {
    "M1": {"0": (18.0, 7.45), "1": (20.0, 9.50), "2": (24.5, 10.07)},
    "M2": {"0": (11.5, 5.11), "1": (14.0, 6.51), "2": (16.0, 7.06)},
    "M3": {"0": (8.0, 1.79), "1": (9.0, 1.62), "2": (7.5, 1.97)},
}
#: The paper's controllers (Table 3 has no others).
PAPER_CONTROLLERS = tuple(PAPER_TABLE3)

#: A metrics object (``xyc.metrics/1``) as JSON-like data.
Metrics = Mapping[str, Any]


def improvement(base: float, value: float) -> float:
    """Reduction of ``value`` relative to ``base`` [%] (positive = better)."""
    return 100.0 * (base - value) / base


def format_metrics(m: Metrics) -> str:
    c, a = m["contour_error_um"], m["axis_error_um"]
    return (f"{m['controller']} case {m['case']} {m['trajectory']}, {m['steps']} steps, "
            f"window {m['window_s'][0]:g}-{m['window_s'][1]:g} s\n"
            f"  contour error [um]  estimated: max {c['estimated']['max']:8.3f}  "
            f"rms {c['estimated']['rms']:8.3f}\n"
            f"                      true:      max {c['true']['max']:8.3f}  "
            f"rms {c['true']['rms']:8.3f}\n"
            f"  axis error [um]     x:         max {a['x']['max']:8.3f}  "
            f"rms {a['x']['rms']:8.3f}\n"
            f"                      y:         max {a['y']['max']:8.3f}  "
            f"rms {a['y']['rms']:8.3f}" + _format_forces(m.get("force_n")))


def _format_forces(forces: Mapping[str, Any] | None) -> str:
    """The force figures (:func:`..core.metrics.force_figures_n`), one line per axis."""
    if not forces:
        return ""

    def number(value: float | None) -> str:
        return f"{value:8.3f}" if value is not None else f"{'-':>8}"

    lines = [f"\n  {'force command [N]' if axis == 'x' else '':18}  {axis}:         rms "
             f"{number(f['rms'])}  change rms {number(f['change_rms'])}"
             for axis, f in forces.items()]
    return "".join(lines)


def format_table3(results: Sequence[Metrics]) -> str:
    by = {(r["controller"], r["case"]): r for r in results}
    lines = ["Contour error on the clover [um]: ours (first-order estimate eq. 4; true "
             "distance) vs paper Table 3",
             f"{'':4}{'case':>5} {'eps_max':>8} {'(true)':>8} {'paper':>7} "
             f"{'eps_rms':>8} {'(true)':>8} {'paper':>7}   {'d_max%':>7} {'paper':>7} "
             f"{'d_rms%':>7} {'paper':>7}"]
    for case in CASES:
        base = by[("M1", case)]["contour_error_um"]["estimated"]
        for controller in PAPER_CONTROLLERS:
            r = by[(controller, case)]["contour_error_um"]
            est, true = r["estimated"], r["true"]
            pmax, prms = PAPER_TABLE3[controller][case]
            line = (f"{controller:4}{case:>5} {est['max']:8.2f} {true['max']:8.2f} "
                    f"{pmax:7.2f} {est['rms']:8.2f} {true['rms']:8.2f} {prms:7.2f}")
            if controller != "M1":
                bmax, brms = PAPER_TABLE3["M1"][case]
                line += (f"   {improvement(base['max'], est['max']):7.1f} "
                         f"{improvement(bmax, pmax):7.1f} "
                         f"{improvement(base['rms'], est['rms']):7.1f} "
                         f"{improvement(brms, prms):7.1f}")
            lines.append(line)
    lines.append("d_*%: reduction relative to M1 in the same case (positive = better).")
    return "\n".join(lines)


def format_config(config: Mapping[str, object]) -> str:
    """The configuration a bag names, in one line."""
    keys = ("experiment.controller", "experiment.case", "experiment.trajectory",
            "experiment.duration_s", "experiment.period_s", "experiment.coupling_delay_steps",
            "plant.current_model", "control.ladrc.form")
    return "config (from the bag): " + ", ".join(
        f"{k.split('.', 1)[1]}={config[k]}" for k in keys if k in config)


def format_compare(bags: Sequence[str], results: Sequence[Metrics]) -> str:
    base = results[0]["contour_error_um"]["estimated"]
    lines = ["Contour and axis errors [um]; d_*%: reduction of the estimated eps relative to "
             "the first run",
             f"{'run':34} {'status':>10} {'eps_max':>8} {'eps_rms':>8} {'true max':>8} "
             f"{'true rms':>8} {'ex_rms':>8} {'ey_rms':>8} {'d_max%':>7} {'d_rms%':>7}"]
    for bag, r in zip(bags, results):
        c, a = r["contour_error_um"], r["axis_error_um"]
        name = f"{r['controller']} case {r['case']} ({Path(bag).name})"[:34]
        lines.append(f"{name:34} {r['status']:>10} {c['estimated']['max']:8.3f} "
                     f"{c['estimated']['rms']:8.3f} {c['true']['max']:8.3f} "
                     f"{c['true']['rms']:8.3f} {a['x']['rms']:8.3f} {a['y']['rms']:8.3f} "
                     f"{improvement(base['max'], c['estimated']['max']):7.1f} "
                     f"{improvement(base['rms'], c['estimated']['rms']):7.1f}")
    return "\n".join(lines)


def format_ceam(name: str, r: Mapping[str, Any]) -> str:
    """One controller's CEAM report (:func:`.ceam_report.report`) as text."""
    rt = r["routh"]
    lines = [f"== CEAM of {name} ({r['model']})",
             f"Routh table, order {rt['order']}, least stable path angle "
             f"{rt['path_angle_deg']:.0f} deg:"]
    for i, row in enumerate(rt["rows"]):
        shown = [v for v in row if v != 0.0] or [0.0]
        lines.append(f"  s^{rt['order'] - i:<3}" + "".join(f"{v:12.4g}" for v in shown))
    change = "" if rt["first_sign_change_row"] is None else (
        f", first sign change at s^{rt['order'] - rt['first_sign_change_row']}")
    lines.append(f"  verdict: {rt['verdict']} ({rt['sign_changes']} sign changes{change}); "
                 f"largest root real part {rt['max_root_real_part_per_s']:.1f} 1/s")
    lines += [f"  note: {note}" for note in rt["notes"]]
    if "ideal_observer" in r:
        io = r["ideal_observer"]
        lines.append("  ideal observer (38)-(39), 45 deg: L1..L5 = "
                     + ", ".join(f"{v:.4g}" for v in io["L"]) + f": {io['verdict']}")
    line = r["line"]
    lines.append(f"Disturbance force to contour error (line at {line['angle_deg']:.0f} deg):")
    for axis in ("x", "y"):
        parts = [f"{f} Hz {v['magnitude_um_per_n']:.4f} um/N {v['phase_deg']:+7.1f} deg"
                 for f, v in r["disturbance_to_contour_error"][axis].items()]
        lines.append(f"  D_{axis}: " + "; ".join(parts))
    lines.append(f"Predicted steady contour error on that line at {line['speed_mps'] * 1e3:g} "
                 f"mm/s: {line['steady_contour_error_um']:.4f} um")
    return "\n".join(lines)
