"""Offline simulator speed and memory: a 4 s clover (40,000 steps at 10 kHz).

Run on purpose, not as a test:  .venv/bin/python benchmarks/bench_sim.py [--repeat N]
Prints simulated steps per second of both engines (best of N runs, the loop only and with
scoring) and the process's peak resident memory. Targets: >= 100,000 steps/s for M3 with the
reference engine, peak RSS < 300 MB. The fast engine's figures for long runs and batches are
``benchmarks/bench_engine.py``'s.
"""

from __future__ import annotations

import argparse
import itertools
import resource
import sys
import time

from xy_contour_control.core.experiment import load_experiment as load_config
from xy_contour_control.core.simulator import simulate


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(f"python {sys.version.split()[0]}; 4 s clover, 40,000 steps, best of {args.repeat}")
    print(f"{'engine':9} {'controller':10} {'plant':10} {'loop steps/s':>13} "
          f"{'with scoring':>13}")
    for engine, controller in itertools.product(("reference", "fast"), ("M3", "M2", "M1")):
        for model in ("ideal", "electrical"):
            if model == "electrical" and controller != "M3":
                continue
            config = load_config(None, {"experiment.controller": controller,
                                        "plant.current_model": model})
            best_loop = best_total = float("inf")
            for _ in range(args.repeat):
                started = time.perf_counter()
                trace = simulate(config, engine=engine)
                loop = time.perf_counter() - started
                trace.metrics()
                best_loop = min(best_loop, loop)
                best_total = min(best_total, time.perf_counter() - started)
            n = config.experiment.steps
            print(f"{engine:9} {controller:10} {model:10} {n / best_loop:13,.0f} "
                  f"{n / best_total:13,.0f}")
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"peak RSS {peak_mb:.0f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
