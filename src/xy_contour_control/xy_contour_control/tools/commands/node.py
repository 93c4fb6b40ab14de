"""``xyc node list``: a live graph's nodes, like ``ros2 node list``."""

from __future__ import annotations

import argparse
from typing import Any

from ..arguments import wait


def add(sub: Any) -> None:
    node = sub.add_parser("node", help="the nodes of a live graph (this ROS_DOMAIN_ID)")
    node_sub = node.add_subparsers(dest="node_command", required=True)
    nlist = node_sub.add_parser("list")
    nlist.add_argument("--wait", type=wait("--wait"), default=5.0, metavar="S",
                       help="discovery time at most [s] (less once every node of the "
                       "project's graph is seen)")
    node.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..ros_verbs import node_list

    return node_list(args.wait)
