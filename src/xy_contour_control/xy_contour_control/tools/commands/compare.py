"""``xyc compare``: several bags side by side."""

from __future__ import annotations

import argparse
from typing import Any

from .. import api
from ..report import format_compare
from .common import check_writable, write_json


def add(sub: Any) -> None:
    compare = sub.add_parser("compare", help="several runs side by side")
    compare.add_argument("bags", nargs="+", metavar="BAG")
    compare.add_argument("--json", metavar="OUT")
    compare.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..scoring import INCOMPLETE_EXIT

    check_writable(args.json)
    results = [dict(api.score(bag).metrics.document) for bag in args.bags]
    print(format_compare(args.bags, results))
    if args.json:
        write_json(args.json, results)
    return 0 if all(r["status"] == "complete" for r in results) else INCOMPLETE_EXIT
