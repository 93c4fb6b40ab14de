"""What the CEAM stability gate costs a sweep's point, in one process.

Run on purpose, not as a test:
    .venv/bin/python benchmarks/bench_gate.py [--points 320] [--repeat 3]

Points of a mass sweep (``plant.x.mass_kg`` and ``plant.y.mass_kg`` varied, as in
``bench_sweep.py``) for M1 and M3, each derived from the default configuration. Prints, per
controller, the CPU time a point (best of ``--repeat``) of: the screen of a sweep's chunk
(``core.stability.screen``, 32 points at once), the screen of one point alone
(``clearly_stable``), and the 19 Routh tables with their roots that decide the sets the screen
does not pass (``core.stability.stability``, on a tenth of the points).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Sequence

from xy_contour_control.core.stability import clearly_stable, screen, stability
from xy_interfaces_py.config import ExperimentConfig, derive, load_config

CHUNK = 32


def per_point_us(work: Callable[[Sequence[ExperimentConfig]], object],
                 configs: Sequence[ExperimentConfig], repeat: int) -> float:
    """The best CPU time of ``work(configs)`` over ``repeat`` runs, a point [us]."""
    best = float("inf")
    for _ in range(repeat):
        start = time.process_time()
        work(configs)
        best = min(best, time.process_time() - start)
    return best / len(configs) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--points", type=int, default=320)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    for controller in ("M1", "M3"):
        base = load_config(None, {"experiment.controller": controller})
        configs = [derive(base, {"plant.x.mass_kg": 10.0 + 20.0 * k / args.points,
                                 "plant.y.mass_kg": 2.0 + 4.0 * (k % 17) / 17})
                   for k in range(args.points)]
        passed = sum(screen(configs))

        def chunks(cs: Sequence[ExperimentConfig]) -> None:
            for first in range(0, len(cs), CHUNK):
                screen(cs[first:first + CHUNK])

        def alone(cs: Sequence[ExperimentConfig]) -> None:
            for c in cs:
                clearly_stable(c)

        def tables(cs: Sequence[ExperimentConfig]) -> None:
            for c in cs:
                stability(c)

        few = configs[:max(1, len(configs) // 10)]
        print(f"{controller}: {len(configs)} points, {passed} screened stable; CPU a point: "
              f"screen in chunks of {CHUNK} {per_point_us(chunks, configs, args.repeat):.0f} us, "
              f"alone {per_point_us(alone, configs, args.repeat):.0f} us, "
              f"Routh tables {per_point_us(tables, few, args.repeat):.0f} us")


if __name__ == "__main__":
    main()
