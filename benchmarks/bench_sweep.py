"""A sweep's rate and memory against its number of points: ``xyc sweep`` of short points.

Run on purpose, not as a test:
    .venv/bin/python benchmarks/bench_sweep.py [--points 1000,10000,100000] [--workers N]

Each size runs ``xyc sweep --vary plant.x.mass_kg=10:30:A --vary plant.y.mass_kg=2:6:B
--duration 0.01`` (points of 100 steps, the issue's million-point sweep cut to the size) in a
fresh process, launch to exit, and prints per size: the wall time, points a second, the peak of
the summed RSS of the sweep and its worker processes (sampled every 0.1 s) and the size of the
results file. A rate that holds and a memory that does not grow with the points are what a
streaming sweep must show; the million-point target (issue 21) is 8,000 points a second and
under 1 GB.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def tree_rss_mb(pid: int) -> float:
    """The summed RSS of ``pid`` and its descendants [MB]."""
    total, todo = 0, [pid]
    while todo:
        p = todo.pop()
        try:
            with open(f"/proc/{p}/status", encoding="ascii") as stream:
                for line in stream:
                    if line.startswith("VmRSS:"):
                        total += int(line.split()[1])
            with open(f"/proc/{p}/task/{p}/children", encoding="ascii") as stream:
                todo.extend(int(c) for c in stream.read().split())
        except (OSError, ValueError):
            continue
    return total / 1024.0


def run(points: int, workers: int, folder: Path) -> tuple[float, float, int]:
    """One sweep of about ``points`` points: (wall s, peak tree RSS MB, results bytes)."""
    a = max(1, round(math.sqrt(points)))
    b = max(1, round(points / a))
    out = folder / f"sweep{points}.json"
    cmd = [str(Path(sys.executable).parent / "xyc"), "sweep", "--duration", "0.01", "--set",
           "experiment.window_start_s=0.0", "--vary", f"plant.x.mass_kg=10:30:{a}",
           "--vary", f"plant.y.mass_kg=2:6:{b}", "--json", str(out), "--workers", str(workers)]
    started = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    peak = 0.0
    while proc.poll() is None:
        peak = max(peak, tree_rss_mb(proc.pid))
        time.sleep(0.1)
    wall = time.perf_counter() - started
    err = proc.stderr.read() if proc.stderr else ""
    if proc.returncode != 0:
        raise SystemExit(f"xyc sweep exited {proc.returncode}: {err.strip()[-2000:]}")
    return wall, peak, out.stat().st_size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", default="1000,10000", help="sizes, comma-separated")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    sizes = [int(float(v)) for v in args.points.split(",")]
    print(f"{os.cpu_count()} cores, {args.workers} worker(s); points of 100 steps")
    print(f"{'points':>9} {'wall s':>8} {'points/s':>9} {'peak RSS MB':>12} {'file MB':>8}")
    with tempfile.TemporaryDirectory() as folder:
        for n in sizes:
            wall, peak, size = run(n, args.workers, Path(folder))
            a = max(1, round(math.sqrt(n)))
            made = a * max(1, round(n / a))
            print(f"{made:9,} {wall:8.1f} {made / wall:9,.0f} {peak:12.0f} {size / 1e6:8.1f}",
                  flush=True)
            (Path(folder) / f"sweep{n}.json").unlink()


if __name__ == "__main__":
    main()
