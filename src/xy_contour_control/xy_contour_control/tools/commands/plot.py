"""``xyc plot``: figures of one or several runs."""

from __future__ import annotations

import argparse
from typing import Any

from .. import api


def add(sub: Any) -> None:
    plot = sub.add_parser("plot", help="figures of one or several runs (PNG)")
    plot.add_argument("bags", nargs="+", metavar="BAG")
    plot.add_argument("--out", required=True, metavar="DIR")
    plot.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    for path in api.plot(args.bags, args.out):
        print(path)
    return 0
