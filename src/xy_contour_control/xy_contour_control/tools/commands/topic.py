"""``xyc topic list|echo|hz``: a live graph's topics, like ``ros2 topic``."""

from __future__ import annotations

import argparse
from typing import Any

from ..arguments import count, timeout, wait


def add(sub: Any) -> None:
    topic = sub.add_parser("topic", help="inspect a live graph (this ROS_DOMAIN_ID)")
    topic_sub = topic.add_subparsers(dest="topic_command", required=True)
    tlist = topic_sub.add_parser("list")
    tlist.add_argument("--wait", type=wait("--wait"), default=1.0, metavar="S",
                       help="discovery time [s]")
    techo = topic_sub.add_parser("echo")
    techo.add_argument("topic", metavar="TOPIC")
    techo.add_argument("--once", action="store_true")
    techo.add_argument("--wait", type=wait("--wait"), default=5.0, metavar="S",
                       help="how long to look for a publisher [s]")
    thz = topic_sub.add_parser("hz", help="the rate of a topic, as ros2 topic hz")
    thz.add_argument("topic", metavar="TOPIC")
    thz.add_argument("--window", type=timeout("--window"), default=1.0, metavar="S",
                     help="wall time a rate is taken over [s]")
    thz.add_argument("--count", type=count("--count"), default=5, metavar="N",
                     help="rates to print, then exit")
    thz.add_argument("--timeout", type=timeout("--timeout"), default=5.0, metavar="S",
                     help="how long to look for a publisher [s]")
    topic.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..inspection import topic_echo, topic_list

    if args.topic_command == "list":
        topic_list(args.wait)
        return 0
    if args.topic_command == "hz":
        from ..ros_verbs import topic_hz

        return topic_hz(args.topic, args.window, args.count, args.timeout)
    return topic_echo(args.topic, args.once, args.wait)
