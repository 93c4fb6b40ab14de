"""``xyc param list|get|set|dump``: a live node's parameters, like ``ros2 param``."""

from __future__ import annotations

import argparse
from typing import Any

from ..arguments import timeout
from .common import check_writable


def add(sub: Any) -> None:
    param = sub.add_parser("param", help="a live node's parameters, as ros2 param (this "
                           "ROS_DOMAIN_ID; xyc graph prints the one it leased)")
    param_sub = param.add_subparsers(dest="param_command", required=True)
    for verb, text in (("list", "the node's parameters"), ("get", "one parameter's value"),
                       ("set", "change a parameter through the node's own checks (the gains "
                        "it owns, the CEAM gate); applied at its next step and recorded"),
                       ("dump", "the experiment's parameters as the node holds them, as a "
                        "params file")):
        p = param_sub.add_parser(verb, help=text)
        p.add_argument("node", metavar="NODE", help="e.g. /axis_x")
        if verb in ("get", "set"):
            p.add_argument("name", metavar="NAME")
        if verb == "set":
            p.add_argument("value", metavar="VALUE", help="YAML: 500.0, true, abc")
        if verb == "dump":
            p.add_argument("-o", "--output", metavar="OUT.yaml")
        p.add_argument("--timeout", type=timeout("--timeout"), default=5.0, metavar="S",
                       help="how long to wait for the node and each answer [s]")
    param.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from .. import ros_verbs

    verb = args.param_command
    if verb == "list":
        return ros_verbs.param_list(args.node, args.timeout)
    if verb == "get":
        return ros_verbs.param_get(args.node, args.name, args.timeout)
    if verb == "set":
        return ros_verbs.param_set(args.node, args.name, args.value, args.timeout)
    check_writable(args.output)
    return ros_verbs.param_dump(args.node, args.timeout, args.output)
