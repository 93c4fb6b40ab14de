"""What ROS latency costs in contour error: the graph free-running at several rates.

Run on purpose, not as a test:
    .venv/bin/python benchmarks/latency_study.py [--duration S] [--rates 500,1000,...]
        [--controllers M1,M2,M3] [--out docs/latency]
For each controller and mode (one process per node, all in one process) it runs
``xyc graph --realtime-rate HZ`` at each rate, and the lockstep run as the reference, scores
each bag (``xyc score --json``) and writes ``latency.json`` and ``latency.png``: the true
contour error rms and the command age against the rate, the lockstep value as a line; runs
that a safety limit tripped are marked. It prints, per mode, the highest rate with less than
1 % late steps on both axes.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
from pathlib import Path

XYC = Path(sys.executable).parent / "xyc"


def run(controller: str, mode: str, rate: float | None, duration: float) -> dict[str, object]:
    bag = Path(tempfile.mkdtemp(prefix="xyc_latency_")) / "bag"
    args = [str(XYC), "graph", "--controller", controller, "--duration", str(duration),
            "--set", f"experiment.window_start_s={duration / 3:g}", "--bag", str(bag),
            "--domain-id", str(random.randint(1, 100))]
    if mode == "single":
        args.append("--single-process")
    if rate is not None:
        args += ["--realtime-rate", str(rate)]
    subprocess.run(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   env=dict(os.environ), timeout=3600, check=False)
    out = bag.parent / "score.json"
    subprocess.run([str(XYC), "score", str(bag), "--json", str(out)],
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=600,
                   check=False)
    if not out.exists():
        return {"controller": controller, "mode": mode, "rate_hz": rate, "status": "no bag"}
    result = json.loads(out.read_text())
    point = {"controller": controller, "mode": mode, "rate_hz": rate,
             "status": result["status"], "reason": result["reason"],
             "true_rms_um": result["contour_error_um"]["true"]["rms"],
             "steps_scored": result["steps_scored"]}
    if "realtime" in result:
        point["realtime"] = result["realtime"]
    return point


def plot(points: list[dict[str, object]], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    colors = {"M1": "tab:blue", "M2": "tab:orange", "M3": "tab:green"}
    styles = {"multi": "-", "single": "--"}
    for controller in sorted({str(p["controller"]) for p in points}):
        for mode in ("multi", "single"):
            mine = [p for p in points if p["controller"] == controller and p["mode"] == mode]
            free = sorted((p for p in mine if p["rate_hz"] is not None and "realtime" in p),
                          key=lambda p: float(p["rate_hz"]))  # type: ignore[arg-type]
            lock = [p for p in mine if p["rate_hz"] is None]
            if not free:
                continue
            color, style = colors.get(controller, "black"), styles[mode]
            rates = [float(p["rate_hz"]) for p in free]  # type: ignore[arg-type]
            label = f"{controller}, {mode}-process"
            axes[0].plot(rates, [p["true_rms_um"] for p in free], style + "o", color=color,
                         ms=4, label=label)
            tripped = [(float(p["rate_hz"]), p["true_rms_um"]) for p in free  # type: ignore
                       if p["status"] != "complete"]
            if tripped:
                axes[0].plot(*zip(*tripped), "x", color="red", ms=9)
            if lock:
                axes[0].axhline(float(lock[0]["true_rms_um"]), color=color, ls=":", lw=0.8)
            ages = [p["realtime"]["command_age_steps"]["x"] for p in free]  # type: ignore
            axes[1].plot(rates, [a["mean"] for a in ages], style + "o", color=color, ms=4,
                         label=label)
            late = [100.0 * p["realtime"]["late_steps"]["x"] / max(1, int(p["steps_scored"]))
                    for p in free]  # type: ignore[index]
            axes[2].plot(rates, late, style + "o", color=color, ms=4, label=label)
    axes[0].set(xscale="log", yscale="log", xlabel="rate [steps/s]",
                ylabel="true contour error rms [um]",
                title="Contour error (dotted: lockstep; x: a limit tripped)")
    axes[1].set_yscale("symlog", linthresh=0.1)
    axes[1].set(xscale="log", xlabel="rate [steps/s]", ylabel="mean command age, x [steps]",
                title="How old the applied command is")
    axes[1].set_ylim(bottom=0.0)
    axes[2].set(xscale="log", xlabel="rate [steps/s]", ylabel="late steps, x [%]",
                title="Steps without their own command")
    axes[2].axhline(1.0, color="gray", lw=0.8)
    rates = sorted({float(p["rate_hz"]) for p in points  # type: ignore[arg-type]
                    if p["rate_hz"] is not None})
    for ax in axes:
        ax.grid(alpha=0.3, which="major")
        ax.set_xticks(rates, [f"{r:,.0f}" for r in rates])
        ax.minorticks_off() if ax is not axes[0] else ax.xaxis.set_minor_locator(
            matplotlib.ticker.NullLocator())
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    path = out / "latency.png"
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=0.3)
    parser.add_argument("--rates", default="250,500,1000,2000,4000")
    parser.add_argument("--controllers", default="M1,M2,M3")
    parser.add_argument("--out", default="docs/latency")
    parser.add_argument("--replot", action="store_true", help="only redraw OUT/latency.json")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.replot:
        points = json.loads((out / "latency.json").read_text())
        print(plot(points, out))
        report(points)
        return 0
    rates = [float(r) for r in args.rates.split(",")]
    points = []
    for controller in args.controllers.split(","):
        for mode in ("multi", "single"):
            for rate in [None, *rates]:
                point = run(controller, mode, rate, args.duration)
                points.append(point)
                rt = point.get("realtime", {})
                late = rt.get("late_steps", {}) if isinstance(rt, dict) else {}
                where = "lockstep" if rate is None else f"{rate:,.0f}/s"
                rms = float(point.get("true_rms_um", float("nan")))  # type: ignore[arg-type]
                print(f"{controller} {mode:6} {where:>9}  {point['status']:9} true rms "
                      f"{rms:8.3f} um  late x {late.get('x', '-')}", flush=True)
    (out / "latency.json").write_text(json.dumps(points, indent=1))
    print(plot(points, out))
    report(points)
    return 0


def fine(point: dict[str, object]) -> bool:
    """Complete, with less than 1 % late steps on both axes."""
    rt = point.get("realtime")
    if point["status"] != "complete" or not isinstance(rt, dict):
        return False
    steps = max(1, int(point["steps_scored"]))  # type: ignore[call-overload]
    return all(100.0 * v / steps < 1.0 for v in rt["late_steps"].values())


def report(points: list[dict[str, object]]) -> None:
    """Per mode, the highest rate at which every controller tried had < 1 % late steps."""
    for mode in ("multi", "single"):
        mine = [p for p in points if p["mode"] == mode and p["rate_hz"] is not None]
        rates = sorted({float(p["rate_hz"]) for p in mine})  # type: ignore[arg-type]
        good = [r for r in rates if all(fine(p) for p in mine if p["rate_hz"] == r)]
        print(f"{mode}-process: highest rate with < 1 % late steps for every controller: "
              + (f"{max(good):,.0f} steps/s" if good else "none of those tried"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
