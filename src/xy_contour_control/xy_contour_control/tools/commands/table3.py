"""``xyc table3``: M1, M2, M3 x Cases 0, 1, 2 beside the paper's Table 3."""

from __future__ import annotations

import argparse
from typing import Any

from .. import api
from ..report import format_table3
from .common import add_engine_option, check_writable, config_from, progress, write_json


def add(sub: Any) -> None:
    table3 = sub.add_parser("table3", help="M1, M2, M3 x Cases 0, 1, 2 beside Table 3")
    table3.add_argument("--config", metavar="FILE", help="ROS 2 params file (YAML)")
    table3.add_argument("--duration", type=float, metavar="S")
    table3.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    table3.add_argument("--json", metavar="OUT", help="write the list of metrics objects")
    add_engine_option(table3)
    table3.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_writable(args.json)
    base = config_from(args, gate=False, trajectory="clover")
    results = [dict(r.metrics.document) for r in
               api.table3_runs(base, engine=args.engine, progress=progress)]
    print(format_table3(results))
    if args.json:
        write_json(args.json, results)
    return 0
