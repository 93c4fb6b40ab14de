"""``xyc tune``: gains that minimise the contour error, or (``--fit``) a calibrated plant."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from xy_interfaces_py.config import CASES, CONTROLLERS
from xy_interfaces_py.errors import InputError

from .. import api
from ..arguments import count, number, seed
from .common import (
    add_executor_options,
    check_writable,
    config_from,
    executor_options,
    items,
    write_json,
)


def add(sub: Any) -> None:
    tn = sub.add_parser("tune", help="gains that minimise the contour error over the cases "
                        "(differential evolution), written as a params file")
    tn.add_argument("--config", metavar="FILE", help="ROS 2 params file (YAML): the start")
    tn.add_argument("--controller", choices=CONTROLLERS, default="M3")
    tn.add_argument("--case", default="0,1,2", metavar="LIST")
    tn.add_argument("--duration", type=float, metavar="S", help="run length [s]")
    tn.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    tn.add_argument("--objective", choices=("true_rms", "est_rms", "true_max", "est_max"),
                    default="true_rms")
    tn.add_argument("--combine", choices=("worst", "mean"), default="worst",
                    help="over the cases")
    tn.add_argument("--noise-weight", type=number("--noise-weight", 0.0), default=0.0,
                    metavar="W",
                    help="um of objective per N of force change rms")
    tn.add_argument("--time-budget", type=number("--time-budget", 0.0, None, True, "s"),
                    default=600.0, metavar="S")
    tn.add_argument("--generations", type=count("--generations"), default=30, metavar="N")
    tn.add_argument("--population", type=count("--population"), default=6, metavar="N",
                    help="population per knob (scipy's popsize)")
    tn.add_argument("--seed", type=seed("--seed"), default=0)
    add_executor_options(tn)
    tn.add_argument("--fit", action="append", default=[], metavar="FIGURE=VALUE",
                    help="calibrate: make this figure of the run match (e.g. "
                    "eps_est_rms_um=7.45); needs --free")
    tn.add_argument("--free", action="append", default=[], metavar="NAME=LOW:HIGH",
                    help="calibrate: a plant or disturbance parameter to fit")
    tn.add_argument("-o", "--output", required=True, metavar="OUT.yaml",
                    help="the tuned params file")
    tn.add_argument("--json", metavar="OUT")
    tn.set_defaults(func=run)


def _search(args: argparse.Namespace) -> dict[str, Any]:
    return {"time_budget_s": args.time_budget, "generations": args.generations,
            "population": args.population, "seed": args.seed, "verbose": True,
            **executor_options(args)}


def run(args: argparse.Namespace) -> int:
    from ..tune import KNOBS, OBJECTIVES

    check_writable(args.output)
    check_writable(args.json)
    base = config_from(args, case=None)  # the start must pass every rule
    fit = items(args.fit, "--fit", "FIGURE=VALUE")
    free = items(args.free, "--free", "NAME=LOW:HIGH")
    cases = api.choices(args.case, CASES, "--case")  # (all checked before it is announced)
    if fit or free:
        targets = api.fit_targets(fit)
        api.parse_ranges(free)
        if not (fit and free):
            raise InputError("a calibration needs both --fit FIGURE=VALUE and --free "
                             "NAME=LOW:HIGH")
        goal = "fit " + ", ".join(f"{n}={v:g}" for n, v in targets)
        knobs = list(free)
    else:
        goal = (f"{args.combine} {args.objective} + {args.noise_weight:g} x force change "
                "rms [N]")
        knobs = [k.label for k, _ in KNOBS[args.controller]]
    print(f"tune: {args.controller} over case(s) {','.join(cases or [])}, {goal}; knobs: "
          f"{', '.join(knobs)}; budget {args.time_budget:g} s", file=sys.stderr)
    try:
        if fit:
            return _calibrate(args, api.calibrate(base, fit=fit, free=free,
                                                  controller=args.controller, cases=args.case,
                                                  **_search(args)))
        result = api.tune(base, controller=args.controller, cases=args.case,
                          objective=args.objective, combine=args.combine,
                          noise_weight=args.noise_weight, **_search(args))
    except KeyboardInterrupt:
        print("xyc: interrupted; nothing written", file=sys.stderr)
        return 130
    result.write(args.output)
    _searched(result, args.output)
    for label, value in result.knobs.items():
        print(f"  {label:22} {value:.6g}")
    kind, stat = OBJECTIVES[args.objective]
    print(f"  {'case':6}" + "".join(f"{name + ' ' + kind + ' ' + stat + ' [um]':>24}"
                                    for name in result.runs))
    for i, case in enumerate(result.cases):
        print(f"  {case:6}" + "".join(
            f"{r[i]['metrics']['contour_error_um'][kind][stat]:24.4f}" if r[i]["metrics"]
            else f"{r[i]['status']:>24}" for r in result.runs.values()))
    if args.json:
        write_json(args.json, result.document())
    return 0


def _searched(result: api.TuneResult | api.Calibration, output: str) -> None:
    runs = result.evaluations * len(result.cases)
    print(f"tune: {result.evaluations} candidates ({runs} runs), {result.generations} "
          f"generations in {result.wall_s:.0f} s (stopped by {result.stopped_by}); objective "
          f"{result.start_objective:.4f} -> {result.objective:.4f}; wrote {output}")


def _calibrate(args: argparse.Namespace, result: api.Calibration) -> int:
    """What the calibrated plant predicts for every controller and case, beside Table 3."""
    result.write(args.output)
    _searched(result, args.output)
    for name, value in result.knobs.items():
        print(f"  {name:22} {value:.6g}")
    print(f"  calibrated plant, every controller and case (estimate (4), true) [um] beside "
          f"Table 3:\n  {'':4}{'case':>5} {'eps_max':>8} {'paper':>7} {'eps_rms':>8} "
          f"{'paper':>7} {'true rms':>9}")
    for row in result.predictions:
        shown = (f"{row['eps_est_max_um']:8.2f} {row['paper_eps_max_um']:7.2f} "
                 f"{row['eps_est_rms_um']:8.2f} {row['paper_eps_rms_um']:7.2f} "
                 f"{row['eps_true_rms_um']:9.2f}" if row["status"] == "ok" else
                 f"{row['status']:>8}")
        print(f"  {row['controller']:4}{row['case']:>5} {shown}")
    print(f"  wrote {args.output}")
    if args.json:
        write_json(args.json, result.document())
    return 0
