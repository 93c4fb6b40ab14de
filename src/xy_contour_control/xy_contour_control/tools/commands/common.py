"""What the ``xyc`` verbs share: the experiment's options and their configuration, ``--set``,
the executor and engine options, progress lines, JSON output."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from xy_interfaces_py.config import CASES, CONTROLLERS, ENGINES, TRAJECTORIES, ExperimentConfig
from xy_interfaces_py.errors import InputError
from xy_interfaces_py.parameters import load_yaml

from ..api import check_writable, configure
from ..arguments import count, timeout

__all__ = ["check_writable"]


def write_text(path: str, text: str) -> None:
    try:
        Path(path).write_text(text, encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None


def write_json(path: str, payload: object) -> None:
    write_text(path, json.dumps(payload, indent=2) + "\n")


def parse_set(items: Sequence[str]) -> dict[str, object]:
    """``--set NAME=VALUE`` items (VALUE in YAML) by their dotted names."""
    out: dict[str, object] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or not name:
            raise InputError(f"--set expects NAME=VALUE, got {item!r}")
        try:
            out[name.strip()] = (load_yaml(text, f"--set {name.strip()}") if text.strip()
                                  else "")
        except yaml.YAMLError:
            raise InputError(f"--set {name.strip()}: {text!r} is not a YAML value") from None
    return out


def add_experiment_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", metavar="FILE", help="ROS 2 params file (YAML)")
    parser.add_argument("--controller", choices=CONTROLLERS)
    parser.add_argument("--case", choices=CASES)
    parser.add_argument("--trajectory", choices=TRAJECTORIES)
    parser.add_argument("--duration", type=float, metavar="S", help="run length [s]")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="override one parameter (dotted name), may repeat")


def graph_set(args: argparse.Namespace) -> dict[str, object]:
    """The ``--set graph.NAME=VALUE`` items (node parameters of a graph run; the experiment's
    loader checks them, :func:`config_from`), ``--realtime-rate`` and ``--live-view``."""
    values = {k: v for k, v in parse_set(args.set).items() if k.startswith("graph.")}
    if getattr(args, "realtime_rate", None) is not None:
        values["graph.realtime_rate_hz"] = args.realtime_rate
    if getattr(args, "live_view", None) is not None:
        values["graph.live_view_port"] = args.live_view
    return values


def config_from(args: argparse.Namespace, gate: bool = True,
                **fixed: object) -> ExperimentConfig:
    """The configuration of the experiment's options (``fixed`` replaces an option)."""
    options: dict[str, Any] = {}
    for option in ("controller", "case", "trajectory", "duration"):
        value = fixed.get(option, getattr(args, option, None))
        if value is not None:
            options[option] = value
    return configure(args.config, overrides=parse_set(args.set), gate=gate, **options)


def progress(label: str) -> Callable[[int, int], None]:
    """A progress line on stderr (redrawn on a terminal; only the last line otherwise)."""
    started = time.perf_counter()
    interactive = sys.stderr.isatty()

    def report(done: int, total: int) -> None:
        if not interactive and done != total:
            return
        rate = done / max(time.perf_counter() - started, 1e-9)
        end = "\n" if done == total else "\r"
        print(f"{label}: {done}/{total} steps, {rate:,.0f} steps/s", end=end, file=sys.stderr,
              flush=True)

    return report


def label(config: ExperimentConfig) -> str:
    return f"{config.experiment.controller} case {config.experiment.case}"


def format_realtime(result: Mapping[str, Any]) -> str:
    """The ``realtime`` section of a free-running run's metrics, in lines."""
    rt = result["realtime"]
    ages = rt["command_age_steps"]
    return (f"real time: {rt['rate_hz']:,.0f} steps/s asked, {rt['achieved_hz']:,.0f} "
            f"achieved, wall {rt['wall_s']:.2f} s, {rt['deadline_misses']} deadline misses\n"
            + "\n".join(f"  {axis}: {rt['late_steps'][axis]} late steps, command age "
                        f"[steps] mean {a['mean']:.3f} p99 {a['p99']:g} max {a['max']}"
                        for axis, a in ages.items()))


def add_executor_options(parser: argparse.ArgumentParser) -> None:
    """Where a study's runs go: local workers, or a Dask cluster."""
    parser.add_argument("--workers", type=count("--workers"), metavar="N",
                        help="local worker processes (default: one per core; 1: in this "
                        "process)")
    parser.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on a Dask cluster "
                        "(default: DASK_SCHEDULER_ADDRESS if set, else local workers)")
    parser.add_argument("--connect-timeout", type=timeout("--connect-timeout"), default=10.0,
                        metavar="S",
                        help="how long to try to reach the scheduler [s]")


def executor_options(args: argparse.Namespace) -> dict[str, Any]:
    """The API's keywords of :func:`add_executor_options`."""
    return {"workers": args.workers, "scheduler": args.scheduler,
            "connect_timeout_s": args.connect_timeout}


def add_engine_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--engine", choices=ENGINES, default="fast",
                        help="fast: compiled (default); reference: the plain-Python loop over "
                        "the core objects (the same bits, about 20 times slower)")


def items(values: Sequence[str], option: str, form: str) -> dict[str, str]:
    """``NAME=TEXT`` options (``--vary``, ``--range``, ``--fit``, ``--free``) by name; a name
    given twice is refused."""
    out: dict[str, str] = {}
    for item in values:
        name, sep, text = item.partition("=")
        if not sep or not name.strip():
            raise InputError(f"{option} expects {form}, got {item!r}")
        if name.strip() in out:
            raise InputError(f"{option} {name.strip()} is given twice")
        out[name.strip()] = text
    return out
