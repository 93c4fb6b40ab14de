"""``xyc score``: a recorded bag scored from the bag alone."""

from __future__ import annotations

import argparse
from typing import Any

from .. import api
from ..arguments import number
from ..report import format_config, format_metrics
from .common import check_writable, format_realtime, write_json


def add(sub: Any) -> None:
    score = sub.add_parser("score", help="score a recorded bag (directory or .mcap); exit 0 "
                           "complete, 6 scored but not complete, 5 unscorable")
    score.add_argument("bag", metavar="BAG")
    score.add_argument("--json", metavar="OUT")
    score.add_argument("--trace", metavar="OUT")
    score.add_argument("--window", nargs=2, type=number("--window", 0.0, unit="s"),
                       metavar=("T0", "T1"))
    score.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..scoring import INCOMPLETE_EXIT

    check_writable(args.json)
    check_writable(args.trace)
    scored = api.score(args.bag, tuple(args.window) if args.window else None)
    result = dict(scored.metrics.document)
    print(format_config(result["config"]))
    reason = f": {result['reason']}" if result["reason"] else ""
    print(f"status: {result['status']}{reason}")
    if "realtime" in result:
        print(format_realtime(result))
    for change in result.get("parameter_changes", []):
        values = ", ".join(f"{k} = {v}" for k, v in change["values"].items())
        print(f"changed at step {change['step']} ({change['t_s']:.4f} s) by "
              f"{change['node']}: {values}")
    print(format_metrics(result))
    if args.json:
        write_json(args.json, result)
    if args.trace:
        scored.write_trace(args.trace)
    return 0 if result["status"] == "complete" else INCOMPLETE_EXIT
