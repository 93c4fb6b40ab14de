"""Tune M3's gains offline, then run the tuned gains on the ROS 2 node graph and check that
the graph's bag equals the offline run of the same gains, every sample of every signal.

    python examples/tune_then_graph.py --bag runs/tuned          # a 60 s tuning budget
    python examples/tune_then_graph.py --bag runs/tuned --budget 10 --duration 0.3
"""

from __future__ import annotations

import argparse
from pathlib import Path

import xy_contour_control as xyc
from xy_contour_control.tools.api import offline_difference


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bag", type=Path, required=True, help="the graph run's bag (new)")
    parser.add_argument("--budget", type=float, default=60.0, help="tuning time [s]")
    parser.add_argument("--duration", type=float, help="run length [s]")
    parser.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (default: a free one)")
    args = parser.parse_args()
    overrides = {} if args.duration is None else {
        "experiment.duration_s": args.duration,
        "experiment.window_start_s": min(0.2, args.duration / 4)}
    tuned = xyc.tune(controller="M3", cases="0", time_budget_s=args.budget, generations=3,
                     population=3, overrides=overrides)
    print(f"tuned: objective {tuned.start_objective:.4f} -> {tuned.objective:.4f} um")
    for knob, value in tuned.knobs.items():
        print(f"  {knob:22} {value:.6g}")
    offline = xyc.simulate(tuned.config)
    run = xyc.run_graph(tuned.config, bag=args.bag, single_process=True,
                        domain_id=args.domain_id)
    print(f"offline true rms {offline.metrics.eps_true_rms_um:.4f} um, graph "
          f"{run.metrics.eps_true_rms_um:.4f} um")
    difference = offline_difference(run)
    print("graph == offline, bit for bit" if difference is None else
          f"graph differs from offline: {difference}")
    raise SystemExit(0 if difference is None else 1)


if __name__ == "__main__":
    main()
