"""``xyc sim``: one experiment offline, its metrics printed."""

from __future__ import annotations

import argparse
from typing import Any

from .. import api
from ..report import format_metrics
from .common import (
    add_engine_option,
    add_experiment_options,
    check_writable,
    config_from,
    label,
    progress,
    write_json,
)


def add(sub: Any) -> None:
    sim = sub.add_parser("sim", help="run one experiment offline and print its metrics")
    add_experiment_options(sim)
    sim.add_argument("--json", metavar="OUT", help="write the metrics (xyc.metrics/1)")
    sim.add_argument("--trace", metavar="OUT", help="write the per-step trace (CSV)")
    add_engine_option(sim)
    sim.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_writable(args.json)
    check_writable(args.trace)
    config = config_from(args)
    done = api.simulate(config, engine=args.engine, trace=bool(args.trace),
                        progress=progress(f"sim {label(config)}"))
    print(format_metrics(dict(done.metrics.document)))
    if args.json:
        write_json(args.json, done.metrics.document)
    if args.trace:
        done.write_trace(args.trace)
    return 0
