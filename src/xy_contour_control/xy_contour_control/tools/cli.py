"""``xyc``: the project's command line: the parser and the entry point. Each verb is a module
of :mod:`.commands` (its options, and a ``run`` that calls the Python API, :mod:`.api`, and
prints).

Every error a user can cause ends in one line on stderr (``xyc: error: ...``) and the exit code
of its kind (:data:`xy_interfaces_py.errors.EXIT_CODES`), never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from xy_graph.core.environment import check_ros_environment, ensure_ros_environment
from xy_interfaces_py.errors import XycError

from .arguments import Parser
from .commands import VERBS


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="xyc", description="xy-contour: contour control of "
                                     "an X-Y PMLSM stage (Wang et al., IEEE Access 2022)")
    sub = parser.add_subparsers(dest="command", required=True)
    for verb in VERBS:
        importlib.import_module(f"{__package__}.commands.{verb}").add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    ensure_ros_environment()
    try:
        args = parser.parse_args(argv)  # (a refused number is an InputError: one line)
        args.ends_process = argv is None  # (the program itself, not a call from Python)
        if args.command in ("topic", "graph", "node", "param"):  # (they start rcl here)
            check_ros_environment(domain=args.command != "graph")
        return int(args.func(args))
    except XycError as exc:
        print(f"xyc: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("xyc: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader of our output went away (`| head`): not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
