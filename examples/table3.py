"""Reproduce the paper's Table 3 in a DataFrame: M1, M2, M3 x Cases 0, 1, 2 on the four-leaf
clover, the estimated contour error (4) beside the paper's figures, and the true one.

    python examples/table3.py                 # the default 4 s experiment (a few seconds)
    python examples/table3.py --duration 0.5  # shorter
"""

from __future__ import annotations

import argparse

import xy_contour_control as xyc


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, help="run length [s] (default: the "
                        "experiment's)")
    args = parser.parse_args()
    overrides = {} if args.duration is None else {
        "experiment.duration_s": args.duration,
        "experiment.window_start_s": min(0.2, args.duration / 4)}
    table = xyc.table3(overrides=overrides)
    shown = table[["controller", "case", "eps_est_max_um", "paper_eps_max_um",
                   "eps_est_rms_um", "paper_eps_rms_um", "eps_true_rms_um"]]
    print(shown.to_string(index=False, float_format="{:.3f}".format))
    # the same figures as a controller x case grid
    print(table.pivot(index="controller", columns="case", values="eps_true_rms_um")
          .to_string(float_format="{:.3f}".format))


if __name__ == "__main__":
    main()
