"""Score recorded bags and compare them in a DataFrame; without bags, record M2 and M3 on the
node graph first.

    python examples/score_and_compare.py runs/A runs/B      # bags you have
    python examples/score_and_compare.py --record runs/cmp --duration 0.5
"""

from __future__ import annotations

import argparse
from pathlib import Path

import xy_contour_control as xyc


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bags", nargs="*", type=Path)
    parser.add_argument("--record", type=Path, help="record M2 and M3 into this folder")
    parser.add_argument("--duration", type=float, default=0.5, help="run length [s]")
    parser.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (default: a free one)")
    args = parser.parse_args()
    bags = list(args.bags)
    if args.record is not None:
        for controller in ("M2", "M3"):
            bag = args.record / controller
            xyc.run_graph(controller=controller, case="1", duration=args.duration,
                          overrides={"experiment.window_start_s": min(0.2, args.duration / 4)},
                          bag=bag, single_process=True, domain_id=args.domain_id)
            bags.append(bag)
    if not bags:
        parser.error("give bags, or --record FOLDER")
    table = xyc.compare(bags)
    print(table[["bag", "controller", "case", "status", "eps_est_rms_um", "eps_true_rms_um",
                 "ex_rms_um", "ey_rms_um"]].to_string(index=False,
                                                      float_format="{:.3f}".format))
    best = table.loc[table["eps_true_rms_um"].idxmin()]
    print(f"smallest true contour error: {best['controller']} ({best['bag']})")
    # one run's trace, as a DataFrame with units
    trace = xyc.score(bags[-1]).frame()
    print(trace[["t", "eps_est", "eps_true"]].describe().to_string())
    print("units:", {k: trace.attrs["units"][k] for k in ("t", "eps_est", "eps_true")})


if __name__ == "__main__":
    main()
