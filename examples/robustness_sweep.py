"""A robustness sweep plotted: the true contour error of M2 and M3 as the Y axis's moving
mass moves away from the 4 kg the controllers assume (a grid, as an xarray Dataset).

    python examples/robustness_sweep.py --out plots/            # 11 masses, 4 s runs
    python examples/robustness_sweep.py --out plots/ --points 5 --duration 0.5
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import xy_contour_control as xyc  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="folder of the figure")
    parser.add_argument("--points", type=int, default=11, help="masses from 2 kg to 6 kg")
    parser.add_argument("--duration", type=float, help="run length [s]")
    args = parser.parse_args()
    overrides = {} if args.duration is None else {
        "experiment.duration_s": args.duration,
        "experiment.window_start_s": min(0.2, args.duration / 4)}
    done = xyc.sweep(vary={"plant.y.mass_kg": f"2:6:{args.points}"},
                     controllers=["M2", "M3"], overrides=overrides)
    print("points:", done.counts)
    data = done.dataset().sel(case="0")
    figure, axes = plt.subplots(figsize=(6, 4))
    for variant in data["variant"].values:
        curve = data["contour_error_um.true.rms"].sel(variant=variant)
        axes.plot(data["plant.y.mass_kg"], curve, marker="o", label=str(variant))
        print(variant, " ".join(f"{v:.3f}" for v in curve.values), "um")
    axes.axvline(4.0, color="grey", linestyle=":", label="nominal 4 kg")
    axes.set_xlabel("Y moving mass [kg]")
    axes.set_ylabel("true contour error, rms [um]")
    axes.legend()
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "robustness_y_mass.png"
    figure.savefig(path, dpi=120, bbox_inches="tight")
    print(path)


if __name__ == "__main__":
    main()
