"""``xyc ceam``: the contour error analysis model of each controller."""

from __future__ import annotations

import argparse
from typing import Any

from xy_interfaces_py.config import CONTROLLERS

from .. import api
from ..report import format_ceam
from .common import check_writable, parse_set, write_json


def add(sub: Any) -> None:
    ceam_p = sub.add_parser("ceam", help="the contour error analysis model: Routh table, "
                            "disturbance gains, predictions, Bode plots")
    ceam_p.add_argument("--config", metavar="FILE")
    ceam_p.add_argument("--controller", choices=(*CONTROLLERS, "all"), default="all")
    ceam_p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    ceam_p.add_argument("--json", metavar="OUT")
    ceam_p.add_argument("--plot", metavar="DIR", help="write ceam_bode.png and ceam_fig3.png")
    ceam_p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_writable(args.json)
    reports = api.ceam(params=args.config, overrides=parse_set(args.set),
                       controllers=args.controller, plot=args.plot)
    plots = reports.pop("plots", [])
    for name, r in reports.items():
        print(format_ceam(name, r))
    for path in plots:
        print(path)
    if args.json:
        write_json(args.json, {"schema": "xyc.ceam/1", "controllers": reports})
    return 0
