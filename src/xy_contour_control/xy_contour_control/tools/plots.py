"""Figures like the paper's, from scored runs (PNG, matplotlib, micrometres on error axes).

* ``path.png``: reference and actual paths over the whole clover, with zoomed insets at the
  four leaf tips (Fig. 9(a)-(b));
* ``contour_error.png``: contour error over time, the estimate (4) and the true distance
  (Fig. 9(c));
* ``error_contour.png``: the uniaxial error contour, e_x against e_y (Fig. 9(d));
* ``axis_errors.png``: rms and max axis error per axis and run (Fig. 10);
* ``commands.png``: force commands per axis and, for M3, the observer's disturbance estimate
  z3 against the disturbance actually applied.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from xy_interfaces_py.controllers import kind

from ..core.trace import Trace

UM = 1e6
MM = 1e3


def _labels(runs: Sequence[Trace]) -> list[str]:
    labels = [f"{r.config.experiment.controller} case {r.config.experiment.case}"
              for r in runs]
    if len(set(labels)) < len(labels):
        labels = [f"{lbl} ({i + 1})" for i, lbl in enumerate(labels)]
    return labels


def _window(trace: Trace) -> Any:
    t0 = trace.config.experiment.window_start_s
    return trace.data["t"] >= min(t0, trace.data["t"][-1])


def plot_runs(traces: Sequence[Trace], out: str | Path) -> list[Path]:
    """Write the figures for ``traces`` (one or several runs overlaid) into ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    labels = _labels(traces)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    written: list[Path] = []

    def save(fig: Any, name: str) -> None:
        path = out / name
        fig.savefig(path, dpi=150, bbox_inches="tight")
        plt.close(fig)
        written.append(path)

    # --- path with zooms at the leaf tips ---------------------------------------------
    first = traces[0].data
    fig = plt.figure(figsize=(13, 6.5))
    grid = fig.add_gridspec(2, 4)
    ax = fig.add_subplot(grid[:, :2])
    ax.plot(first["ref_x"] * MM, first["ref_y"] * MM, color="black", lw=1.0, label="reference")
    for i, tr in enumerate(traces):
        d = tr.data
        ax.plot(d["meas_x"] * MM, d["meas_y"] * MM, color=colors[i % len(colors)], lw=0.8,
                label=labels[i])
    ax.set(xlabel="x [mm]", ylabel="y [mm]", title="Path: reference and actual",
           aspect="equal")
    ax.legend(loc="upper center", fontsize=8)
    half = 40e-6
    for n, (tx, ty) in enumerate(_leaf_tips(first)[:4]):
        zoom = fig.add_subplot(grid[n // 2, 2 + n % 2])
        overlaid: list[Trace | None] = [None, *traces]
        for i, run in enumerate(overlaid):
            d = first if run is None else run.data
            xs, ys = (d["ref_x"], d["ref_y"]) if run is None else (d["meas_x"], d["meas_y"])
            near = np.hypot(xs - tx, ys - ty) < 4 * half
            zoom.plot((xs[near] - tx) * UM, (ys[near] - ty) * UM, lw=1.2,
                      color="black" if run is None else colors[(i - 1) % len(colors)])
        zoom.set_xlim(-half * UM, half * UM)
        zoom.set_ylim(-half * UM, half * UM)
        zoom.set_aspect("equal")
        zoom.set_title(f"leaf tip ({tx * MM:.1f}, {ty * MM:.1f}) mm", fontsize=8)
        zoom.set_xlabel("x - tip [um]", fontsize=7)
        zoom.set_ylabel("y - tip [um]", fontsize=7)
        zoom.tick_params(labelsize=6)
        ax.plot(tx * MM, ty * MM, "s", mfc="none", color="grey", ms=8)
    fig.tight_layout()
    save(fig, "path.png")

    # --- contour error over time: the estimate (4) above, the true distance below ------
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    for i, tr in enumerate(traces):
        d = tr.data
        c = colors[i % len(colors)]
        top.plot(d["t"], d["eps_est"] * UM, color=c, lw=0.4, label=labels[i])
        bottom.plot(d["t"], tr.true_contour_error() * UM, color=c, lw=0.4, label=labels[i])
    top.set(ylabel="estimate (4) [um]",
            title="Contour error (positive: the stage is right of the path)")
    bottom.set(xlabel="time [s]", ylabel="true distance [um]")
    for ax in (top, bottom):
        ax.axhline(0.0, color="grey", lw=0.5)
        ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    save(fig, "contour_error.png")

    # --- uniaxial error contour --------------------------------------------------------
    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    for i, tr in enumerate(traces):
        d = tr.data
        m = _window(tr)
        ax.plot((d["ref_x"] - d["meas_x"])[m] * UM, (d["ref_y"] - d["meas_y"])[m] * UM,
                color=colors[i % len(colors)], lw=0.7, label=labels[i])
    ax.set(xlabel="e_x [um]", ylabel="e_y [um]", title="Uniaxial error contour",
           aspect="equal")
    ax.legend(fontsize=8)
    save(fig, "error_contour.png")

    # --- axis error bars ---------------------------------------------------------------
    fig, ax = plt.subplots(figsize=(7, 4.5))
    width = 0.8 / max(len(traces), 1)
    groups = ["e_rms x", "e_rms y", "e_max x", "e_max y"]
    for i, tr in enumerate(traces):
        d = tr.data
        m = _window(tr)
        ex, ey = (d["ref_x"] - d["meas_x"])[m] * UM, (d["ref_y"] - d["meas_y"])[m] * UM
        values = [np.sqrt(np.mean(ex ** 2)), np.sqrt(np.mean(ey ** 2)), np.max(np.abs(ex)),
                  np.max(np.abs(ey))]
        pos = np.arange(len(groups)) + (i - (len(traces) - 1) / 2) * width
        ax.bar(pos, values, width, color=colors[i % len(colors)], label=labels[i])
    ax.set_xticks(np.arange(len(groups)), groups)
    ax.set(ylabel="axis error [um]", title="Uniaxial errors (metrics window)")
    ax.legend(fontsize=8)
    save(fig, "axis_errors.png")

    # --- commands and disturbance estimate ---------------------------------------------
    has_m3 = any(kind(tr.config.experiment.controller).is_ladrc for tr in traces)
    rows = 2 if has_m3 else 1
    fig, axes = plt.subplots(rows, 2, figsize=(11, 3.8 * rows), squeeze=False, sharex=True)
    for j, axis in enumerate(("x", "y")):
        ax = axes[0][j]
        for i, tr in enumerate(traces):
            ax.plot(tr.data["t"], tr.data[f"cmd_{axis}"], color=colors[i % len(colors)],
                    lw=0.6, label=labels[i])
        ax.set(ylabel=f"{axis} force command [N]", title=f"{axis.upper()} axis command")
        ax.legend(fontsize=7)
        if has_m3:
            ax = axes[1][j]
            for i, tr in enumerate(traces):
                if not kind(tr.config.experiment.controller).is_ladrc:
                    continue  # (the LESO's disturbance estimate: LADRC controllers only)
                c = colors[i % len(colors)]
                ax.plot(tr.data["t"], tr.data[f"{axis}_state2"], color=c, lw=0.6,
                        label=f"{labels[i]} z3 (LESO)")
                ax.plot(tr.data["t"], tr.data[f"{axis}_disturbance_mps2"], color="black",
                        lw=0.6, ls="--", label=f"{labels[i]} applied a_L")
            ax.set(xlabel="time [s]", ylabel="disturbance [m/s^2]",
                   title=f"{axis.upper()}: observer estimate vs applied")
            ax.legend(fontsize=7)
        else:
            axes[0][j].set_xlabel("time [s]")
    save(fig, "commands.png")
    return written


def _leaf_tips(d: dict[str, Any]) -> list[tuple[float, float]]:
    """Points of the reference farthest from the origin, one per quadrant."""
    r = np.hypot(d["ref_x"], d["ref_y"])
    angle = np.arctan2(d["ref_y"], d["ref_x"])
    tips = []
    for quadrant in (0, 1, 2, 3):
        lo = -np.pi + quadrant * np.pi / 2
        mask = (angle >= lo) & (angle < lo + np.pi / 2)
        if mask.any():
            k = np.flatnonzero(mask)[np.argmax(r[mask])]
            tips.append((float(d["ref_x"][k]), float(d["ref_y"][k])))
    order = sorted(tips, key=lambda p: (-(p[1] > 0), -(p[0] > 0)))
    return order


#: A sweep map larger than this names no point that did not run (a cross marks each)
MAP_LABELLED_CELLS = 400
#: About how many ticks an axis of a sweep map has at most
MAP_TICKS = 12


def plot_sweep(document: dict[str, Any], out: str | Path) -> list[Path]:
    """Figures of an ``xyc.sweep/1`` result: with one varied parameter, curves of the estimated
    and true contour error and the X force change against it (one line per controller and
    case); with two, heat maps of the true contour error rms per controller and case. Points
    that did not run (unstable, refused, tripped) are gaps, marked with a cross."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    varied = document["varied"]
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for p in document["points"]:
        groups.setdefault((p["variant"], p["case"]), []).append(p)

    def figure(p: dict[str, Any], path: tuple[str, ...]) -> float:
        value: Any = p.get("metrics")
        for key in path:
            value = None if value is None else value.get(key)
        return float(value) if value is not None else float("nan")

    written: list[Path] = []
    if any("preset" in p for p in document["points"]):
        written.append(_plot_presets(document, out, figure))
    elif len(varied) == 1:
        name = varied[0]
        panels = (("contour_error_um", "estimated", "rms"), ("contour_error_um", "true", "rms"),
                  ("force_n", "x", "change_rms"))
        labels = ("estimated eps rms [um]", "true eps rms [um]", "X force change rms [N]")
        fig, axes = plt.subplots(len(panels), 1, figsize=(8, 9), sharex=True)
        for (controller, case), pts in sorted(groups.items()):
            pts = sorted(pts, key=lambda p: p["coordinates"][name])
            xs = [p["coordinates"][name] for p in pts]
            for ax, panel in zip(axes, panels):
                ys = [figure(p, panel) for p in pts]
                line, = ax.plot(xs, ys, marker="o", ms=3, label=f"{controller} case {case}")
                bad = [x for x, p in zip(xs, pts) if p["status"] != "ok"]
                ax.plot(bad, [0.0] * len(bad), "x", color=line.get_color())
        for ax, label in zip(axes, labels):
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=7)
        axes[0].set_title("Sweep (x: did not run: unstable, refused or tripped)")
        axes[-1].set_xlabel(name)
        path = out / "sweep.png"
        fig.tight_layout()
        fig.savefig(path, dpi=130)
        plt.close(fig)
        written.append(path)
    elif len(varied) == 2:
        a, b = varied
        n = len(groups)
        cols = min(n, 3)
        rows = -(-n // cols)
        fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 4 * rows), squeeze=False)
        for ax, ((controller, case), pts) in zip(axes.flat, sorted(groups.items())):
            xs = sorted({p["coordinates"][a] for p in pts})
            ys = sorted({p["coordinates"][b] for p in pts})
            col = {x: i for i, x in enumerate(xs)}
            row = {y: i for i, y in enumerate(ys)}
            grid = np.full((len(ys), len(xs)), np.nan)
            for p in pts:
                grid[row[p["coordinates"][b]], col[p["coordinates"][a]]] = figure(
                    p, ("contour_error_um", "true", "rms"))
            image = ax.pcolormesh(np.arange(len(xs) + 1), np.arange(len(ys) + 1), grid,
                                  shading="flat")
            bad = [(col[p["coordinates"][a]] + 0.5, row[p["coordinates"][b]] + 0.5,
                    p["status"]) for p in pts if p["status"] != "ok"]
            if len(xs) * len(ys) <= MAP_LABELLED_CELLS:  # each point that did not run named
                for x, y, status in bad:
                    ax.text(x, y, f"x\n{status}", ha="center", va="center", fontsize=8)
            elif bad:  # a large map: a cross on each, in one call
                ax.plot([x for x, _, _ in bad], [y for _, y, _ in bad], "x", ls="none",
                        color="white", ms=3)
            for values, set_ticks in ((xs, ax.set_xticks), (ys, ax.set_yticks)):
                step = max(1, len(values) // MAP_TICKS)
                set_ticks(np.arange(0, len(values), step) + 0.5,
                          [f"{v:.3g}" for v in values[::step]], fontsize=7)
            ax.set(xlabel=a, ylabel=b, title=f"{controller} case {case}: true eps rms [um]")
            fig.colorbar(image, ax=ax)
        for ax in list(axes.flat)[n:]:
            ax.set_visible(False)
        path = out / "sweep_map.png"
        fig.tight_layout()
        fig.savefig(path, dpi=130)
        plt.close(fig)
        written.append(path)
    return written


def _plot_presets(document: dict[str, Any], out: Path,
                  figure: Any) -> Path:
    """One panel per robustness preset: true (solid) and estimated (dashed) contour error rms
    against the preset's axis, one colour per controller variant."""
    import matplotlib.pyplot as plt

    presets: dict[str, list[dict[str, Any]]] = {}
    for p in document["points"]:
        presets.setdefault(p["preset"], []).append(p)
    variants = sorted({p["variant"] for p in document["points"]})
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    cols = min(len(presets), 4)
    rows = -(-len(presets) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), squeeze=False)
    for ax, (name, pts) in zip(axes.flat, presets.items()):
        axis = next(iter(pts[0]["coordinates"]), "case")
        for i, variant in enumerate(variants):
            mine = [p for p in pts if p["variant"] == variant]
            if not mine:
                continue
            mine.sort(key=lambda p: float(p["coordinates"].get(axis, p["case"])))
            xs = [float(p["coordinates"].get(axis, p["case"])) for p in mine]
            color = colors[i % len(colors)]
            ax.plot(xs, [figure(p, ("contour_error_um", "true", "rms")) for p in mine], "-o",
                    ms=3, color=color, label=variant)
            ax.plot(xs, [figure(p, ("contour_error_um", "estimated", "rms")) for p in mine],
                    "--", lw=0.8, color=color)
            bad = [x for x, p in zip(xs, mine) if p["status"] != "ok"]
            ax.plot(bad, [0.0] * len(bad), "x", color=color)
        if axis == "encoder resolution [um]":
            ax.set_xscale("log")
        ax.set(xlabel=axis, ylabel="eps rms [um]", title=name)
        ax.set_ylim(bottom=0.0)
        ax.grid(alpha=0.3)
    axes.flat[0].legend(fontsize=7)
    for ax in list(axes.flat)[len(presets):]:
        ax.set_visible(False)
    fig.suptitle("Robustness: true contour error rms (solid) and the estimate (4) (dashed); "
                 "x: did not run", fontsize=10)
    fig.tight_layout()
    path = out / "robustness.png"
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def plot_command_age(runs: Sequence[tuple[str, Sequence[Any], float]], out: str | Path
                     ) -> Path:
    """``command_age.png`` of free-running runs (label, the plant's applied records
    (:class:`~xy_interfaces_py.contract.Applied`), period [s]): per axis the age of the
    command applied at each step over simulated time, and its histogram."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .scoring import command_ages

    fig, axes = plt.subplots(2, 2, figsize=(12, 6), gridspec_kw={"width_ratios": [3, 1]})
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (label, applied, period_s) in enumerate(runs):
        ages = command_ages(list(applied))
        t = np.arange(len(applied)) * period_s
        for row, (axis, age) in enumerate(ages.items()):
            color = colors[i % len(colors)]
            axes[row, 0].step(t, age, where="post", lw=0.7, color=color, label=label)
            top = int(age.max()) if len(age) else 0
            axes[row, 1].hist(age, bins=np.arange(-0.5, top + 1.5), color=color, alpha=0.6,
                              label=label, log=True)
            axes[row, 0].set(ylabel=f"{axis}: command age [steps]")
            axes[row, 1].set(xlabel=f"{axis}: command age [steps]", ylabel="steps")
    axes[1, 0].set(xlabel="t [s] (simulated)")
    axes[0, 0].legend(fontsize=8)
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    fig.suptitle("Real time: how old the command the plant applied was (0: the step's own)",
                 fontsize=10)
    fig.tight_layout()
    path = Path(out) / "command_age.png"
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
