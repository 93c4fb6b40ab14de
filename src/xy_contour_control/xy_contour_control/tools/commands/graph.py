"""``xyc graph``: the experiment as the ROS 2 node graph, recorded to a bag and scored."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from xy_interfaces_py.errors import XycError

from .. import api
from ..arguments import count, number
from ..report import format_metrics
from .common import (
    add_experiment_options,
    check_writable,
    config_from,
    format_realtime,
    graph_set,
    write_json,
)


def add(sub: Any) -> None:
    graph = sub.add_parser("graph", help="run the experiment as the ROS 2 node graph, record "
                           "a bag and score it")
    add_experiment_options(graph)
    graph.add_argument("--bag", metavar="DIR", help="bag directory to create (default: "
                       "runs/<date>_<time>_<controller>_case<case>)")
    graph.add_argument("--json", metavar="OUT", help="write the metrics (xyc.metrics/1)")
    graph.add_argument("--single-process", action="store_true",
                       help="every node in this process on one executor")
    graph.add_argument("--domain-id", type=int, metavar="N",
                       help="ROS_DOMAIN_ID (refused if in use; default: a free one, locked "
                       "for the run); --set graph.NAME=VALUE sets the nodes' parameters "
                       "(graph.timeout_s, graph.startup_timeout_s, graph.run_id, ...)")
    graph.add_argument("--compare-offline", action="store_true",
                       help="also run xyc sim and check the bag's trace equals it exactly")
    graph.add_argument("--realtime-rate", type=number("--realtime-rate", 0.0, None, True, "Hz"),
                       metavar="HZ",
                       help="free-running: the plant steps on a wall-clock timer at HZ steps/s "
                       "and never waits (1 / experiment.period_s is true real time); the "
                       "metrics gain a 'realtime' section (graph.realtime_rate_hz)")
    graph.add_argument("--live-view", nargs="?", const=0, metavar="PORT",
                       type=count("--live-view", 0, 65535),
                       help="serve the run live to Foxglove on ws://127.0.0.1:PORT (no PORT or "
                       "0: a free one, printed; graph.live_view_port)")
    graph.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from xy_graph.ros.launcher import RunFailed

    check_writable(args.json)
    config = config_from(args)
    bag = Path(args.bag) if args.bag else api.default_bag(config)
    ends = bool(getattr(args, "ends_process", False))
    if ends:  # (the program of this process: its stacks on demand, its end bounded)
        import faulthandler

        from xy_graph.ros.node import STACKS_SIGNAL

        faulthandler.register(STACKS_SIGNAL, all_threads=True)
    try:
        done = api.run_graph(config, bag=bag, single_process=args.single_process,
                             domain_id=args.domain_id, graph=graph_set(args), bounded=ends)
    except RunFailed:  # (tripped, aborted, truncated: the bag holds the run up to its end)
        if bag.exists():
            written = ""
            if args.json:  # the metrics of what was run, with its status and reason
                try:
                    write_json(args.json, dict(api.score(bag).metrics.document))
                    written = f" (written to {args.json})"
                except XycError as exc:  # (the run's own error is the one to exit with)
                    written = f" ({args.json} not written: {exc})"
            print(f"graph: the bag holds the run up to its end; its metrics: xyc score {bag}"
                  f"{written}", file=sys.stderr)
        raise
    result = dict(done.metrics.document)
    if "realtime" in result:
        print(format_realtime(result))
    print(format_metrics(result))
    if args.compare_offline:
        difference = api.offline_difference(done)
        if difference:
            print(f"offline comparison: DIFFERENT, first at {difference}")
            return 1
        print("offline comparison: the bag's trace equals xyc sim's, every sample of every "
              "signal")
    if args.json:
        write_json(args.json, result)
    return 0
