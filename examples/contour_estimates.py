"""Which contour error estimate should the coupling act on? For every controller and case, the
estimated and the true contour error with each estimate (``control.contour_estimate``: the
paper's tangent (4), the osculating circle, the foot point), on the nominal plant and with the
Y loop 10 % slower (the ``y-bandwidth`` preset at 0.9).

    python examples/contour_estimates.py                  # the 4 s clover: 54 runs
    python examples/contour_estimates.py --duration 0.5 --markdown
"""

from __future__ import annotations

import argparse

import pandas as pd

import xy_contour_control as xyc
from xy_interfaces_py.config import ESTIMATES


def table(duration: float | None, workers: int | None = None) -> pd.DataFrame:
    overrides = {} if duration is None else {
        "experiment.duration_s": duration,
        "experiment.window_start_s": min(0.2, duration / 4)}
    parts = []
    for controller in ("M1", "M2", "M3"):
        for plant, at in (("nominal", None), ("Y loop 10 % slower", 0.9)):
            base = xyc.configure(controller=controller, overrides=overrides,
                                 preset="y-bandwidth" if at else None, at=at)
            done = xyc.sweep(base, vary={"control.contour_estimate": list(ESTIMATES)},
                             controllers=[controller], cases="0,1,2", workers=workers)
            frame = done.frame()
            frame["plant"] = plant
            parts.append(frame)
    every = pd.concat(parts, ignore_index=True)
    every = every.rename(columns={"control.contour_estimate": "estimate",
                                  "contour_error_um.estimated.rms": "est_rms_um",
                                  "contour_error_um.true.rms": "true_rms_um",
                                  "contour_error_um.true.max": "true_max_um"})
    return every.pivot_table(index=["plant", "controller", "case"], columns="estimate",
                             values=["est_rms_um", "true_rms_um", "true_max_um"],
                             sort=False)[["est_rms_um", "true_rms_um", "true_max_um"]]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, help="run length [s]")
    parser.add_argument("--markdown", action="store_true", help="a Markdown table")
    parser.add_argument("--workers", type=int, help="local worker processes (default: one "
                        "per core; 1: in this process)")
    args = parser.parse_args()
    result = table(args.duration, args.workers)
    result = result.reindex(columns=list(ESTIMATES), level=1)
    if args.markdown:  # (a table for the docs, without a dependency for it)
        heads = ["plant", "controller", "case",
                 *(f"{figure} {estimate}" for figure, estimate in result.columns)]
        print("| " + " | ".join(heads) + " |")
        print("|" + " --- |" * len(heads))
        for index, row in result.iterrows():
            print("| " + " | ".join([*map(str, index), *(f"{v:.3f}" for v in row)]) + " |")
    else:
        print(result.to_string(float_format="{:.3f}".format))


if __name__ == "__main__":
    main()
