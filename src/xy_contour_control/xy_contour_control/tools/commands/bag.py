"""``xyc bag info|echo|recover``: inspect a bag, like ``ros2 bag``."""

from __future__ import annotations

import argparse
from typing import Any

from xy_interfaces_py import contract

from ..arguments import count


def add(sub: Any) -> None:
    bag = sub.add_parser("bag", help="inspect a bag (like ros2 bag)")
    bag_sub = bag.add_subparsers(dest="bag_command", required=True)
    info = bag_sub.add_parser("info", help="duration, messages per topic, types, status")
    info.add_argument("bag", metavar="BAG")
    echo = bag_sub.add_parser("echo", help="decoded messages of one topic")
    echo.add_argument("bag", metavar="BAG")
    echo.add_argument("topic", metavar="TOPIC")
    echo.add_argument("--limit", type=count("--limit"), metavar="N")
    echo.add_argument("--csv", action="store_true", help="CSV, one row per message")
    recover = bag_sub.add_parser("recover", help="a complete, indexed bag of what survived "
                                 "of a damaged one (a killed recorder, a full disk)")
    recover.add_argument("bag", metavar="BAG")
    recover.add_argument("--out", required=True, metavar="DIR", help="the new bag (must not "
                         "exist)")
    bag.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..inspection import bag_echo, bag_info

    if args.bag_command == "info":
        bag_info(args.bag)
    elif args.bag_command == "recover":
        from ..recover import recover

        done = recover(args.bag, args.out)
        total = sum(done.counts.values())
        steps = done.counts.get(contract.STATE, 0)
        print(f"recovered {total} messages ({steps} steps of {contract.STATE}) into "
              f"{done.bag}; reading stopped at: {done.problem}")
        print(f"score it: xyc score {done.bag}")
    else:
        bag_echo(args.bag, args.topic, args.limit, args.csv)
    return 0
