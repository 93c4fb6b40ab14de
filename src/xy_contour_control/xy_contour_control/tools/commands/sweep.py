"""``xyc sweep``: many offline runs over a grid or a sample of parameters."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from xy_interfaces_py.config import CASES, TRAJECTORIES
from xy_interfaces_py.errors import InputError

from .. import api
from ..arguments import count, seed
from .common import add_executor_options, check_writable, config_from, executor_options, items


def add(sub: Any) -> None:
    sw = sub.add_parser("sweep", help="many offline runs over a grid (--vary) or a sample "
                        "(--sample, --range) of parameters, controllers and cases")
    sw.add_argument("--config", metavar="FILE", help="ROS 2 params file (YAML): the base")
    sw.add_argument("--controller", metavar="LIST", help="e.g. M1,M2,M3,M3-tracking (M3 in "
                    "the tracking form); default M3, or the preset's")
    sw.add_argument("--case", metavar="LIST", help="e.g. 0,1,2 (default 0)")
    sw.add_argument("--preset", metavar="NAME", help="a robustness axis: y-mass, x-mass, "
                    "friction, encoder, delay, y-bandwidth, observer, cases, or all")
    sw.add_argument("--trajectory", choices=TRAJECTORIES)
    sw.add_argument("--duration", type=float, metavar="S", help="run length [s]")
    sw.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="override one parameter of the base, may repeat")
    sw.add_argument("--vary", action="append", default=[], metavar="NAME=START:STOP:N",
                    help="a grid axis: N values from START to STOP, or NAME=V1,V2,...")
    sw.add_argument("--sample", type=count("--sample"), metavar="N",
                    help="N parameter sets in the ranges")
    sw.add_argument("--range", action="append", default=[], metavar="NAME=LOW:HIGH")
    sw.add_argument("--method", choices=("lhs", "random"), default="lhs",
                    help="sampling: Latin hypercube (default) or uniform random")
    sw.add_argument("--seed", type=seed("--seed"), default=0)
    sw.add_argument("--json", required=True, metavar="OUT", help="results (xyc.sweep/1)")
    sw.add_argument("--csv", metavar="OUT", help="one row per point")
    sw.add_argument("--plot", metavar="DIR", help="curves (one parameter) or maps (two)")
    add_executor_options(sw)
    sw.add_argument("--chunk", type=count("--chunk"), default=32, metavar="N",
                    help="points per task (run together by the fast engine)")
    sw.add_argument("--resume", action="store_true",
                    help="finish the sweep in --json without redoing its finished points")
    sw.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from .. import sweep

    if args.csv is not None:
        api.make_parent(args.csv)
    check_writable(args.csv)
    if sum(map(bool, (args.vary, args.range, args.preset))) > 1:
        raise InputError("--vary (a grid), --range (a sample) and --preset do not mix: "
                         "choose one")
    if args.range and args.sample is None:
        raise InputError("--range needs --sample N")
    if args.sample is not None and not args.range:
        raise InputError("--sample needs --range NAME=LOW:HIGH")
    api.choices(args.controller, tuple(sweep.VARIANTS), "--controller")
    api.choices(args.case, CASES, "--case")
    vary = items(args.vary, "--vary", "NAME=START:STOP:N or NAME=V1,V2,...")
    ranges = items(args.range, "--range", "NAME=LOW:HIGH")
    # the base must load (its points are gated one by one); controllers and cases are lists
    base = config_from(args, gate=False, controller=None, case=None)
    try:
        done = api.sweep(base, vary=vary or None, sample=args.sample,
                         ranges=ranges or None, method=args.method, seed=args.seed,
                         preset=args.preset, controllers=args.controller, cases=args.case,
                         out=args.json, resume=args.resume, chunk=args.chunk, verbose=True,
                         **executor_options(args))
    except KeyboardInterrupt:
        print(f"\nxyc: interrupted; {args.json} holds the points finished so far (--resume "
              "finishes it)", file=sys.stderr)
        return 130
    print("sweep: " + ", ".join(f"{n} {s}" for s, n in done.counts.items()) + f"; {done.path}")
    if args.csv:
        sweep.write_csv(Path(args.csv), done.varied, done.points())
    if args.plot:
        from ..plots import plot_sweep

        document = {"varied": done.varied, "points": [sweep.plotted(p) for p in done.points()]}
        for path in plot_sweep(document, args.plot):
            print(path)
    return 0
