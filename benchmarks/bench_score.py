"""Scoring speed and memory: ``xyc score`` of a bag, end to end, in a process of its own.

Run on purpose, not as a test:

    .venv/bin/python benchmarks/bench_score.py BAG [BAG ...] [--repeat N] [--before SRC]

Prints, per bag and per code, the wall time of ``xyc score BAG`` (launch to exit: imports,
reading, the trace, the metrics) and the process's peak resident memory, as min / median /
max of N runs. ``--before SRC`` (a checkout of the code before, e.g. a ``git worktree``)
runs that code the same way, interleaved run by run with this one (the machine's noise then
falls on both alike), and prints the ratio of the medians. Target (issue 21): the default
40,000-step bag 10 times faster than before and under 200 MB; a 10-times-longer bag in at
most 10 times the time, in the same memory.

A bag to score: ``scripts/main.sh`` leaves one under ``runs/``; a long one:
``xyc graph --single-process --duration 40 --bag /tmp/long``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

PACKAGES = ("xy_contour_control", "xy_interfaces_py", "xy_graph", "xy_plant_sim")
#: the scorer's code (``tools.cli.main``) in a fresh interpreter, exit code kept
SCORE = ("import sys; from xy_contour_control.tools.cli import main; "
         "sys.exit(main(['score', sys.argv[1]]))")


def run_measured(bag: Path, source: Path | None) -> tuple[float, float]:
    """One ``xyc score`` under ``wait4``: (wall s, peak RSS MB of that process alone)."""
    env = dict(os.environ)
    if source is not None:
        env["PYTHONPATH"] = os.pathsep.join(str(source / "src" / p) for p in PACKAGES)
    started = time.perf_counter()
    process = subprocess.Popen([sys.executable, "-c", SCORE, str(bag)], env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    assert process.stderr is not None
    err = process.stderr.read()
    _, status, usage = os.wait4(process.pid, 0)
    wall = time.perf_counter() - started
    process.returncode = os.waitstatus_to_exitcode(status)
    if process.returncode not in (0, 6):
        raise SystemExit(f"xyc score {bag} exited {process.returncode}: "
                         f"{err.decode().strip()}")
    return wall, usage.ru_maxrss / 1024


def spread(values: list[float]) -> str:
    return (f"{min(values):7.2f} {statistics.median(values):7.2f} {max(values):7.2f}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bags", nargs="+", type=Path)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--before", type=Path, help="a checkout of the code before")
    args = parser.parse_args()
    codes: list[tuple[str, Path | None]] = [("this", None)]
    if args.before is not None:
        codes.insert(0, ("before", args.before))
    print(f"python {sys.version.split()[0]}; {args.repeat} runs each, interleaved; "
          "wall s and peak RSS MB as min / median / max")
    print(f"{'bag':34} {'code':7} {'wall s':>23} {'RSS MB':>23}")
    for bag in args.bags:
        walls: dict[str, list[float]] = {name: [] for name, _ in codes}
        peaks: dict[str, list[float]] = {name: [] for name, _ in codes}
        for _ in range(args.repeat):
            for name, source in codes:
                wall, peak = run_measured(bag, source)
                walls[name].append(wall)
                peaks[name].append(peak)
        for name, _ in codes:
            print(f"{str(bag)[-34:]:34} {name:7} {spread(walls[name])} "
                  f"{spread(peaks[name])}")
        if args.before is not None:
            ratio = statistics.median(walls["before"]) / statistics.median(walls["this"])
            print(f"{'':34} {'ratio':7} {ratio:7.1f}x faster (medians)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
