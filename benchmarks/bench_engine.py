"""The fast engine: ``xyc sim`` end to end on long runs, and a 256-scenario sweep.

Run on purpose, not as a test:  .venv/bin/python benchmarks/bench_engine.py [--repeat N]

Prints

* the compile time (a cold numba cache in a fresh process) and the warm-up time (a fresh
  process with the cache on disk), each on its own;
* ``xyc sim`` end to end (process start, configuration, CEAM gate, run, true contour error,
  metrics, printing) on a 40 s and a 4 s clover, best of N each; the steps per second are the
  360,000 steps between them divided by the difference in wall time (target >= 1,000,000);
* 256 scenarios x one 4 s clover at 10 kHz (M1, M2, M3 x Cases 0, 1, 2, Y mass and X
  viscous friction varied) through :func:`xy_contour_control.core.engine.run_batch`, true
  contour error and metrics included, after a warm-up batch: scenario-steps per second
  (target >= 5,000,000) and the process's peak resident memory (target < 1 GB);
* the same 256 points as an ``xyc sweep`` end to end (each point also loaded, checked and
  CEAM-gated, local worker processes), for reference.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

XYC = [sys.executable, "-m", "xy_contour_control.tools.cli"]


def wall(args: list[str], env: dict[str, str] | None = None) -> float:
    started = time.perf_counter()
    done = subprocess.run(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                          env=env, timeout=600)
    if done.returncode:
        raise SystemExit(f"{' '.join(args[2:])}: exit {done.returncode}\n{done.stderr[-2000:]}")
    return time.perf_counter() - started


def scenarios(count: int) -> list[object]:
    from xy_interfaces_py.config import load_config

    rng = np.random.default_rng(0)
    out = []
    for i in range(count):
        out.append(load_config(None, {
            "experiment.controller": ("M1", "M2", "M3")[i % 3],
            "experiment.case": str((i // 3) % 3),
            "plant.y.mass_kg": float(rng.uniform(10.0, 14.0)),
            "plant.x.viscous_n_s_per_m": float(rng.uniform(5.0, 40.0))}))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores")

    probe = XYC + ["sim", "--duration", "0.3"]
    with tempfile.TemporaryDirectory() as cache:
        cold = wall(probe, {**os.environ, "NUMBA_CACHE_DIR": cache})
    warm = min(wall(probe) for _ in range(args.repeat))
    print(f"xyc sim 0.3 s: {cold:.2f} s with a cold numba cache (compiles the kernels "
          f"`xyc sim` uses), {warm:.2f} s cached: compile time {cold - warm:.2f} s")

    long_s = min(wall(XYC + ["sim", "--duration", "40"]) for _ in range(args.repeat))
    short_s = min(wall(XYC + ["sim", "--duration", "4"]) for _ in range(args.repeat))
    rate = 360_000 / (long_s - short_s)
    print(f"xyc sim end to end: 40 s clover {long_s:.2f} s, 4 s clover {short_s:.2f} s: "
          f"{rate:,.0f} simulated steps/s (target 1,000,000)")

    from xy_contour_control.core.engine import run_batch

    configs = scenarios(256)
    started = time.perf_counter()
    run_batch(configs[:6])
    warm_up = time.perf_counter() - started
    best = float("inf")
    for _ in range(args.repeat):
        started = time.perf_counter()
        outcomes = run_batch(configs)
        best = min(best, time.perf_counter() - started)
    steps = sum(c.experiment.steps for c in configs)  # type: ignore[attr-defined]
    ok = sum(1 for o in outcomes if o.metrics is not None)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"batch of 256 scenarios x 40,000 steps ({ok} scored, true contour included): "
          f"{best:.2f} s, {steps / best:,.0f} scenario-steps/s (target 5,000,000); "
          f"warm-up {warm_up:.2f} s; peak RSS {peak:.0f} MB (target < 1,024)")

    with tempfile.TemporaryDirectory() as tmp:
        sweep = min(wall(XYC + ["sweep", "--controller", "M1,M2,M3", "--case", "0,1,2",
                                "--vary", "plant.x.viscous_n_s_per_m=5:40:28",
                                "--json", str(Path(tmp) / f"sweep{i}.json")])
                    for i in range(args.repeat))
    print(f"xyc sweep of 252 points end to end (load, check, CEAM gate, run, score, JSON): "
          f"{sweep:.2f} s, {252 * 40_000 / sweep:,.0f} scenario-steps/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
