"""``xyc config``: the parameters as a commented params file."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from xy_interfaces_py.config import PARAMETERS
from xy_interfaces_py.parameters import dump_params_file

from .common import add_experiment_options, check_writable, config_from, graph_set, write_text


def add(sub: Any) -> None:
    config = sub.add_parser("config", help="print the parameters (defaults, or a file's and "
                            "the options') as a commented params file")
    add_experiment_options(config)
    config.add_argument("-o", "--output", metavar="OUT")
    config.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    custom = args.config or args.set or any(getattr(args, o) is not None for o in
                                            ("controller", "case", "trajectory", "duration"))
    values: dict[str, object] = dict(config_from(args).values) if custom else dict(
        PARAMETERS.defaults())
    graph = graph_set(args)
    if graph:  # the nodes' own parameters, checked, in the same file
        from xy_interfaces_py.config import GRAPH_PARAMETERS

        resolved = GRAPH_PARAMETERS.resolve(graph)
        values.update({name: resolved[name] for name in graph})
    text = dump_params_file(values, PARAMETERS)
    if args.output:
        check_writable(args.output)
        write_text(args.output, text)
    else:
        sys.stdout.write(text)
    return 0
