"""``xyc``: the project's command line.

Every error a user can cause ends in one line on stderr (``xyc: error: ...``) and the exit code
of its kind (:data:`xy_interfaces_py.errors.EXIT_CODES`), never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import yaml

from xy_graph.core.environment import check_ros_environment, ensure_ros_environment
from xy_interfaces_py import contract
from xy_interfaces_py.config import (
    CASES,
    CONTROLLERS,
    ENGINES,
    PARAMETERS,
    TRAJECTORIES,
    ExperimentConfig,
    load_config,
)
from xy_interfaces_py.errors import InputError, XycError
from xy_interfaces_py.parameters import dump_params_file, load_yaml

from ..core.experiment import load_experiment
from .arguments import Parser, count, number, seed, timeout, wait
from .report import Metrics, format_compare, format_config, format_metrics, format_table3


def _check_writable(path: str | None) -> None:
    """Refuse an output path before a long run rather than after it."""
    if path is None:
        return
    target = Path(path)
    if target.is_dir():
        raise InputError(f"cannot write {path}: it is a directory")
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"cannot write {path}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK) or (target.exists() and not os.access(target, os.W_OK)):
        raise InputError(f"cannot write {path}: permission denied")


def _write_text(path: str, text: str) -> None:
    try:
        Path(path).write_text(text, encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None


def _write_json(path: str, payload: object) -> None:
    _write_text(path, json.dumps(payload, indent=2) + "\n")


def _write_params(path: str, config: ExperimentConfig) -> None:
    """A configuration as a commented params file every entry point reads."""
    _write_text(path, dump_params_file(dict(config.values), PARAMETERS))


def _parse_set(items: Sequence[str]) -> dict[str, object]:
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


def _add_experiment_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", metavar="FILE", help="ROS 2 params file (YAML)")
    parser.add_argument("--controller", choices=CONTROLLERS)
    parser.add_argument("--case", choices=CASES)
    parser.add_argument("--trajectory", choices=TRAJECTORIES)
    parser.add_argument("--duration", type=float, metavar="S", help="run length [s]")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="override one parameter (dotted name), may repeat")


def _graph_set(args: argparse.Namespace) -> dict[str, object]:
    """The ``--set graph.NAME=VALUE`` items (node parameters of a graph run; the experiment's
    loader checks them, :func:`_config_from`), and ``--realtime-rate``."""
    values = {k: v for k, v in _parse_set(args.set).items() if k.startswith("graph.")}
    if getattr(args, "realtime_rate", None) is not None:
        values["graph.realtime_rate_hz"] = args.realtime_rate
    if getattr(args, "live_view", None) is not None:
        values["graph.live_view_port"] = args.live_view
    return values


def format_realtime(result: Mapping[str, Any]) -> str:
    """The ``realtime`` section of a free-running run's metrics, in lines."""
    rt = result["realtime"]
    ages = rt["command_age_steps"]
    return (f"real time: {rt['rate_hz']:,.0f} steps/s asked, {rt['achieved_hz']:,.0f} "
            f"achieved, wall {rt['wall_s']:.2f} s, {rt['deadline_misses']} deadline misses\n"
            + "\n".join(f"  {axis}: {rt['late_steps'][axis]} late steps, command age "
                        f"[steps] mean {a['mean']:.3f} p99 {a['p99']:g} max {a['max']}"
                        for axis, a in ages.items()))


def _config_from(args: argparse.Namespace, gate: bool = True,
                 **fixed: object) -> ExperimentConfig:
    overrides = _parse_set(args.set)
    for option, name in (("controller", "experiment.controller"), ("case", "experiment.case"),
                         ("trajectory", "experiment.trajectory"),
                         ("duration", "experiment.duration_s")):
        value = fixed.get(option, getattr(args, option, None))
        if value is not None:
            overrides[name] = value
    if not gate:  # analyse a configuration even if it is unstable
        return load_config(args.config, overrides)
    return load_experiment(args.config, overrides)


def _progress(label: str) -> Callable[[int, int], None]:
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


def _label(config: ExperimentConfig) -> str:
    return f"{config.experiment.controller} case {config.experiment.case}"


def cmd_sim(args: argparse.Namespace) -> int:
    from ..core.simulator import simulate

    _check_writable(args.json)
    _check_writable(args.trace)
    config = _config_from(args)
    trace = simulate(config, _progress(f"sim {_label(config)}"), args.engine,
                     full=bool(args.trace))
    result = trace.metrics()
    print(format_metrics(result))
    if args.json:
        _write_json(args.json, result)
    if args.trace:
        trace.write(args.trace)
    return 0


def table3_rows(args: argparse.Namespace) -> list[Metrics]:
    from ..core.simulator import simulate

    results: list[Metrics] = []
    for case in CASES:
        for controller in CONTROLLERS:
            config = _config_from(args, controller=controller, case=case,
                                  trajectory="clover")
            trace = simulate(config, _progress(f"table3 {controller} case {case}"),
                             args.engine, full=False)
            results.append(trace.metrics())
    return results


def cmd_table3(args: argparse.Namespace) -> int:
    _check_writable(args.json)
    results = table3_rows(args)
    print(format_table3(results))
    if args.json:
        _write_json(args.json, results)
    return 0


def _default_bag(config: ExperimentConfig) -> str:
    stamp = time.strftime("%Y%m%d_%H%M%S")
    exp = config.experiment
    return str(Path("runs") / f"{stamp}_{exp.controller}_case{exp.case}")


def _first_difference(a: Mapping[str, Any], b: Mapping[str, Any]) -> str | None:
    import numpy as np

    from ..core.trace import TRACE_COLUMNS

    for name in TRACE_COLUMNS:
        if not np.array_equal(a[name], b[name]):
            k = int(np.flatnonzero(a[name] != b[name])[0])
            return f"{name} at step {k}: {a[name][k]!r} != {b[name][k]!r}"
    return None


#: Bytes a graph run's bag takes per step (measured: 421 B/step for the default experiment),
#: with a margin.
BAG_BYTES_PER_STEP = 500


def _check_disk(folder: Path, steps: int) -> None:
    """Refuse a run whose bag cannot fit on the disk, with the figure it would need."""
    import shutil

    need = steps * BAG_BYTES_PER_STEP
    free = shutil.disk_usage(folder).free
    if need > free:
        raise InputError(f"a run of {steps:,} steps records a bag of about {need / 1e9:,.1f} "
                         f"GB and {folder} has {free / 1e9:,.1f} GB free; shorten it or "
                         "choose another --bag")


def _ahead(config: ExperimentConfig) -> threading.Thread:
    """A thread that does the scoring's start-up (:func:`.scoring.prepare`); a failure there
    is left for the scoring itself to meet."""
    from .scoring import prepare

    def run() -> None:
        try:
            prepare(config)
        except Exception:  # noqa: BLE001 (the scoring reports it, in its own words)
            pass

    thread = threading.Thread(target=run, name="xyc-scoring-ahead", daemon=True)
    thread.start()
    return thread


def _check_port(port: int) -> None:
    """Refuse a live-view port that is taken before anything starts (one line, exit 3; the
    recorder refuses it too, should it be taken in between)."""
    if port <= 0:
        return
    import socket

    from ..ros.live_view import HOST

    with socket.socket() as probe:
        try:
            probe.bind((HOST, port))
        except OSError as exc:
            raise InputError(f"live view: cannot serve on {HOST}:{port}: "
                             f"{exc.strerror or exc}") from None


def cmd_graph(args: argparse.Namespace) -> int:
    from xy_graph.ros.launcher import (
        RunFailed,
        graph_values,
        run_multi_process,
        run_single_process,
    )

    from .rebuild import trace_from_bag

    _check_writable(args.json)
    config = _config_from(args)
    graph = graph_values(_graph_set(args))
    _check_port(int(graph.get("graph.live_view_port", -1)))  # type: ignore[call-overload]
    from ..ros.bag_writer import check_new_bag

    bag = Path(args.bag or _default_bag(config))
    check_new_bag(bag, make_parent=True)
    mode = "single process" if args.single_process else "one process per node"
    steps = config.experiment.steps
    _check_disk(bag.parent, steps)
    print(f"graph: {_label(config)} {config.experiment.trajectory}, {steps} steps, {mode}, "
          f"bag {bag}", file=sys.stderr)
    started = time.perf_counter()
    ends = bool(getattr(args, "ends_process", False))
    if ends:  # (the program of this process: its stacks on demand, its end bounded)
        import faulthandler

        from xy_graph.ros.node import STACKS_SIGNAL

        faulthandler.register(STACKS_SIGNAL, all_threads=True)
    # the scoring's start-up (numba, its kernels, the path table) done while the nodes run
    # in their own processes (in one process it would take the nodes' interpreter)
    ahead = None if args.single_process else _ahead(config)
    try:
        if args.single_process:
            run_single_process(config, bag, args.domain_id, graph=graph, bounded=ends)
        else:
            run_multi_process(config, bag, args.domain_id, graph=graph, bounded=ends)
    except RunFailed:  # (tripped, aborted, truncated: the bag holds the run up to its end)
        if bag.exists():
            written = ""
            if args.json:  # the metrics of what was run, with its status and reason
                from .scoring import score_bag

                if ahead is not None:
                    ahead.join()
                try:
                    _write_json(args.json, score_bag(bag).result)
                    written = f" (written to {args.json})"
                except XycError as exc:  # (the run's own error is the one to exit with)
                    written = f" ({args.json} not written: {exc})"
            print(f"graph: the bag holds the run up to its end; its metrics: xyc score {bag}"
                  f"{written}", file=sys.stderr)
        raise
    wall = time.perf_counter() - started
    print(f"graph: {steps} steps in {wall:.1f} s ({steps / wall:,.0f} steps/s with start-up)",
          file=sys.stderr)
    if ahead is not None:
        ahead.join()
    if graph.get("graph.realtime_rate_hz"):
        from .scoring import score_bag

        scored = score_bag(bag)  # (a free run's controllers may not finish their last steps)
        trace, result = scored.trace, scored.result
        print(format_realtime(result))
    else:
        trace = trace_from_bag(bag)
        result = trace.metrics()
    print(format_metrics(result))
    if args.compare_offline:
        from ..core.simulator import simulate
        from .rebuild import read_for_trace, rebuild

        changes = rebuild(read_for_trace(bag)).changes  # run-time changes: offline at their steps
        difference = _first_difference(trace.data, simulate(config, changes=changes).data)
        if difference:
            print(f"offline comparison: DIFFERENT, first at {difference}")
            return 1
        print("offline comparison: the bag's trace equals xyc sim's, every sample of every "
              "signal")
    if args.json:
        _write_json(args.json, result)
    return 0


def cmd_score(args: argparse.Namespace) -> int:
    from .scoring import INCOMPLETE_EXIT, score_bag

    _check_writable(args.json)
    _check_writable(args.trace)
    scored = score_bag(args.bag, tuple(args.window) if args.window else None)
    result = scored.result
    print(format_config(result["config"]))
    reason = f": {result['reason']}" if result["reason"] else ""
    print(f"status: {result['status']}{reason}")
    if "realtime" in result:
        print(format_realtime(result))
    for change in result.get("parameter_changes", []):
        values = ", ".join(f"{k} = {v}" for k, v in change["values"].items())
        print(f"changed at step {change['step']} ({change['t_s']:.4f} s) by "
              f"{change['node']}: {values}")
    print(format_metrics(result))
    if args.json:
        _write_json(args.json, result)
    if args.trace:
        scored.trace.write(args.trace)
    return 0 if result["status"] == "complete" else INCOMPLETE_EXIT


def cmd_compare(args: argparse.Namespace) -> int:
    from .scoring import INCOMPLETE_EXIT, score_bag

    _check_writable(args.json)
    results = [score_bag(bag).result for bag in args.bags]
    print(format_compare(args.bags, results))
    if args.json:
        _write_json(args.json, results)
    return 0 if all(r["status"] == "complete" for r in results) else INCOMPLETE_EXIT


def cmd_plot(args: argparse.Namespace) -> int:
    from .plots import plot_runs
    from .scoring import score_bag

    scored = [score_bag(bag) for bag in args.bags]
    traces = [s.trace for s in scored]
    try:
        Path(args.out).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create {args.out}: {exc.strerror or exc}") from None
    for path in plot_runs(traces, args.out):
        print(path)
    free = [(str(bag), s.rebuilt.applied, s.trace.config.experiment.period_s)
            for bag, s in zip(args.bags, scored) if s.rebuilt.applied]
    if free:  # real-time runs: the command age over time and its histogram
        from .plots import plot_command_age

        print(plot_command_age(free, args.out))
    return 0


def cmd_bag(args: argparse.Namespace) -> int:
    from .inspection import bag_echo, bag_info

    if args.bag_command == "info":
        bag_info(args.bag)
    elif args.bag_command == "recover":
        from .recover import recover

        done = recover(args.bag, args.out)
        total = sum(done.counts.values())
        steps = done.counts.get(contract.STATE, 0)
        print(f"recovered {total} messages ({steps} steps of {contract.STATE}) into "
              f"{done.bag}; reading stopped at: {done.problem}")
        print(f"score it: xyc score {done.bag}")
    else:
        bag_echo(args.bag, args.topic, args.limit, args.csv)
    return 0


def cmd_topic(args: argparse.Namespace) -> int:
    from .inspection import topic_echo, topic_list

    if args.topic_command == "list":
        topic_list(args.wait)
        return 0
    if args.topic_command == "hz":
        from .ros_verbs import topic_hz

        return topic_hz(args.topic, args.window, args.count, args.timeout)
    return topic_echo(args.topic, args.once, args.wait)


def cmd_param(args: argparse.Namespace) -> int:
    from . import ros_verbs

    verb = args.param_command
    if verb == "list":
        return ros_verbs.param_list(args.node, args.timeout)
    if verb == "get":
        return ros_verbs.param_get(args.node, args.name, args.timeout)
    if verb == "set":
        return ros_verbs.param_set(args.node, args.name, args.value, args.timeout)
    _check_writable(args.output)
    return ros_verbs.param_dump(args.node, args.timeout, args.output)


def cmd_node(args: argparse.Namespace) -> int:
    from .ros_verbs import node_list

    return node_list(args.wait)


def cmd_ceam(args: argparse.Namespace) -> int:
    from . import ceam_report
    from .report import format_ceam

    _check_writable(args.json)
    names = list(CONTROLLERS) if args.controller == "all" else [args.controller]
    configs = {}
    for name in names:
        configs[name] = _config_from(args, controller=name, gate=False)
    reports = {name: ceam_report.report(cfg) for name, cfg in configs.items()}
    for name, r in reports.items():
        print(format_ceam(name, r))
    if args.plot:
        for path in ceam_report.plot(configs, args.plot):
            print(path)
    if args.json:
        _write_json(args.json, {"schema": "xyc.ceam/1", "controllers": reports})
    return 0


def cmd_config(args: argparse.Namespace) -> int:
    custom = args.config or args.set or any(getattr(args, o) is not None for o in
                                            ("controller", "case", "trajectory", "duration"))
    values: dict[str, object] = dict(_config_from(args).values) if custom else dict(
        PARAMETERS.defaults())
    graph = _graph_set(args)
    if graph:  # the nodes' own parameters, checked, in the same file
        from xy_interfaces_py.config import GRAPH_PARAMETERS

        resolved = GRAPH_PARAMETERS.resolve(graph)
        values.update({name: resolved[name] for name in graph})
    text = dump_params_file(values, PARAMETERS)
    if args.output:
        _check_writable(args.output)
        _write_text(args.output, text)
    else:
        sys.stdout.write(text)
    return 0


def _list(text: str, choices: Sequence[str], option: str) -> list[str]:
    items = [v.strip() for v in text.split(",") if v.strip()]
    bad = [v for v in items if v not in choices]
    if bad or not items:
        raise InputError(f"{option} expects a comma-separated list of {', '.join(choices)}, "
                         f"got {text!r}")
    return items


def _preset_points(name: str, base: ExperimentConfig, variants: list[str] | None,
                   cases: list[str] | None) -> tuple[list[dict[str, Any]], list[str]]:
    """The points of one preset or of ``all`` (``--controller``/``--case`` narrow them)."""
    from . import sweep
    from .presets import PRESETS, preset

    if name != "all":
        preset(name)  # an unknown name is refused with the list of presets
    names = list(PRESETS) if name == "all" else [name]
    points: list[dict[str, Any]] = []
    for key in names:
        p = PRESETS[key]
        chosen = [v for v in p.variants if variants is None or v in variants]
        these = sweep.points(chosen, p.cases if key == "cases" or cases is None else cases,
                             partial(p.sets, base), preset=key)
        for point in these:
            point["index"] = len(points)
            points.append(point)
    if not points:
        raise InputError(f"preset {name} has no point for --controller {','.join(variants or [])}")
    return points, [PRESETS[k].axis for k in names]


def cmd_sweep(args: argparse.Namespace) -> int:
    from . import sweep
    from .executors import executor_for

    for path in (args.json, args.csv):
        if path is not None and not Path(path).parent.exists():
            try:  # a study's folder, like a bag's, is made for it
                Path(path).parent.mkdir(parents=True)
            except OSError as exc:
                raise InputError(f"cannot create {Path(path).parent}: {exc.strerror or exc}"
                                 ) from None
    _check_writable(args.json)
    _check_writable(args.csv)
    if sum(map(bool, (args.vary, args.range, args.preset))) > 1:
        raise InputError("--vary (a grid), --range (a sample) and --preset do not mix: "
                         "choose one")
    if args.range and args.sample is None:
        raise InputError("--range needs --sample N")
    # the base must load (its points are gated one by one); controllers and cases are lists
    base = _config_from(args, gate=False, controller=None, case=None)
    variants = _list(args.controller, tuple(sweep.VARIANTS), "--controller") \
        if args.controller else None
    cases = _list(args.case, CASES, "--case") if args.case else None
    points: Sequence[dict[str, Any]]
    if args.preset:
        points, varied = _preset_points(args.preset, base, variants, cases)
        n_sets = len({json.dumps(p["coordinates"], sort_keys=True) for p in points})
    else:
        per_set = len(variants or ["M3"]) * len(cases or ["0"])
        if args.sample is not None:
            ranges = [sweep.parse_range(r) for r in args.range]
            sweep.check_size(args.sample * per_set, Path(args.json).parent)
            sets: Any = sweep.SampleSets(ranges, args.sample, args.seed, args.method)
            varied = [name for name, _, _ in ranges]
        else:
            axes = [sweep.parse_vary(v) for v in args.vary]
            sweep.check_size(math.prod(len(values) for _, values in axes) * per_set,
                             Path(args.json).parent)
            sets, varied = sweep.GridSets(axes), [name for name, _ in axes]
        points = sweep.Plan(variants or ["M3"], cases or ["0"], lambda variant: sets)
        n_sets = len(sets)
    out = Path(args.json)
    if not args.resume and out.exists():
        raise InputError(f"{out} exists: --resume finishes it, or choose another --json")
    base_overrides = {k: v for k, v in base.values.items() if PARAMETERS.defaults().get(k) != v}
    study = sweep.Sweep(dict(base.values), base_overrides, varied, points, out, args.resume)
    where = (f"on the Dask cluster at {args.scheduler or os.environ['DASK_SCHEDULER_ADDRESS']}"
             if args.scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") else
             f"{args.workers or os.cpu_count()} local worker(s)")
    n_controllers, n_cases = (len(study.header[k]) for k in ("controllers", "cases"))
    print(f"sweep: {len(points)} points ({n_controllers} controller(s) x {n_cases} "
          f"case(s) x {n_sets} parameter set(s)), {study.finished} already done, {where}",
          file=sys.stderr)
    progress = sweep.Progress(len(points), study.finished)
    executor = executor_for(args.scheduler, args.workers, args.connect_timeout)
    try:
        summary = study.run(executor, args.chunk, progress)
    except KeyboardInterrupt:
        print(f"\nxyc: interrupted; {out} holds the points finished so far (--resume "
              "finishes it)", file=sys.stderr)
        return 130
    print("sweep: " + ", ".join(f"{n} {s}" for s, n in summary.counts.items()) + f"; {out}")
    if args.csv:
        sweep.write_csv(Path(args.csv), varied, summary.points())
    if args.plot:
        from .plots import plot_sweep

        document = {"varied": varied, "points": [sweep.plotted(p) for p in summary.points()]}
        for path in plot_sweep(document, args.plot):
            print(path)
    return 0


def _fit_targets(items: Sequence[str]) -> tuple[tuple[str, float], ...]:
    from .sweep import FIGURES

    out = []
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or name not in FIGURES:
            raise InputError(f"--fit expects FIGURE=VALUE with FIGURE one of "
                             f"{', '.join(FIGURES)}, got {item!r}")
        try:
            value = float(text)
        except ValueError:
            raise InputError(f"--fit {item!r}: {text!r} is not a number") from None
        if not (value > 0 and math.isfinite(value)):
            raise InputError(f"--fit {item!r}: the target must be a finite number > 0")
        out.append((name, value))
    return tuple(out)


def _report_calibration(args: argparse.Namespace, base: ExperimentConfig,
                        fitted: Mapping[str, object],
                        fit: Sequence[tuple[str, float]]) -> int:
    """What the calibrated plant predicts for every controller and case, beside Table 3."""
    from . import sweep
    from .executors import executor_for
    from .report import PAPER_TABLE3

    values = {**base.values, **fitted}
    points = sweep.points(list(CONTROLLERS), list(CASES),
                          lambda variant: [({}, {})])
    executor = executor_for(args.scheduler, args.workers, args.connect_timeout)
    results: dict[int, dict[str, Any]] = {}
    try:
        for _, chunk in executor.run(sweep.run_chunk, [(values, [p]) for p in points]):
            for r in chunk:
                results[r["index"]] = r
    finally:
        executor.close()
    print(f"  calibrated plant, every controller and case (estimate (4), true) [um] beside "
          f"Table 3:\n  {'':4}{'case':>5} {'eps_max':>8} {'paper':>7} {'eps_rms':>8} "
          f"{'paper':>7} {'true rms':>9}")
    rows = []
    for p in points:
        r = results[p["index"]]
        f = sweep.figures(r.get("metrics"))
        pmax, prms = PAPER_TABLE3[p["controller"]][p["case"]]
        rows.append({"controller": p["controller"], "case": p["case"], "status": r["status"],
                     **f, "paper_eps_max_um": pmax, "paper_eps_rms_um": prms})
        shown = (f"{f['eps_est_max_um']:8.2f} {pmax:7.2f} {f['eps_est_rms_um']:8.2f} "
                 f"{prms:7.2f} {f['eps_true_rms_um']:9.2f}" if r["status"] == "ok" else
                 f"{r['status']:>8}")
        print(f"  {p['controller']:4}{p['case']:>5} {shown}")
    _write_params(args.output, load_config(None, values))
    print(f"  wrote {args.output}")
    if args.json:
        _write_json(args.json, {"schema": "xyc.calibration/1", "controller": args.controller,
                                "fit": dict(fit), "parameters": dict(fitted),
                                "predictions": rows})
    return 0


def cmd_tune(args: argparse.Namespace) -> int:

    from . import sweep
    from .executors import executor_for, mapper
    from .tune import KNOBS, OBJECTIVES, Objective, tune

    _check_writable(args.output)
    _check_writable(args.json)
    base = _config_from(args, case=None)  # the start must pass every rule
    cases = tuple(_list(args.case, CASES, "--case"))
    fit, free = _fit_targets(args.fit), tuple(sweep.parse_range(f) for f in args.free)
    if bool(fit) != bool(free):
        raise InputError("a calibration needs both --fit FIGURE=VALUE and --free NAME=LOW:HIGH")
    objective = Objective(dict(base.values), args.controller, cases, args.objective,
                          args.combine, args.noise_weight, fit, free)
    knobs = [n for n, _, _ in free] if fit else [k.label for k, _ in KNOBS[args.controller]]
    goal = ("fit " + ", ".join(f"{n}={v:g}" for n, v in fit)) if fit else (
        f"{args.combine} {args.objective} + {args.noise_weight:g} x force change rms [N]")
    print(f"tune: {args.controller} over case(s) {','.join(cases)}, {goal}; knobs: "
          f"{', '.join(knobs)}; budget {args.time_budget:g} s", file=sys.stderr)

    def progress(generation: int, best: float, elapsed: float) -> None:
        print(f"tune: generation {generation}, best {best:.4f}, {elapsed:.0f} s",
              file=sys.stderr, flush=True)

    executor = executor_for(args.scheduler, args.workers, args.connect_timeout)
    try:
        result = tune(objective, base, mapper(executor), args.seed, args.population,
                      args.generations, args.time_budget, progress)
    except KeyboardInterrupt:
        print("xyc: interrupted; nothing written", file=sys.stderr)
        return 130
    finally:
        executor.close()
    if not fit:
        _write_params(args.output, load_experiment(None, {**base.values,
                                                          **result.parameters}))
    print(f"tune: {result.evaluations} candidates ({result.evaluations * len(cases)} runs), "
          f"{result.generations} generations in "
          f"{result.wall_s:.0f} s (stopped by {result.stopped_by}); objective "
          f"{result.start_objective:.4f} -> {result.objective:.4f}; wrote {args.output}")
    for label, value in zip(knobs, result.x):
        print(f"  {label:22} {value:.6g}")
    if fit:
        return _report_calibration(args, base, result.parameters, fit)
    kind, stat = OBJECTIVES[args.objective]
    rows = {"start": objective.case_scores({}), "tuned": objective.case_scores(
        result.parameters)}
    print(f"  {'case':6}" + "".join(f"{name + ' ' + kind + ' ' + stat + ' [um]':>24}"
                                    for name in rows))
    for i, case in enumerate(cases):
        print(f"  {case:6}" + "".join(
            f"{r[i]['metrics']['contour_error_um'][kind][stat]:24.4f}" if r[i]["metrics"]
            else f"{r[i]['status']:>24}" for r in rows.values()))
    if args.json:
        _write_json(args.json, {"schema": "xyc.tune/1", "controller": args.controller,
                                "cases": list(cases), "objective": args.objective,
                                "combine": args.combine, "noise_weight": args.noise_weight,
                                "knobs": dict(zip(knobs, result.x)),
                                "parameters": result.parameters,
                                "objective_value": result.objective,
                                "start_objective_value": result.start_objective,
                                "evaluations": result.evaluations, "wall_s": result.wall_s,
                                "stopped_by": result.stopped_by, "runs": rows})
    return 0


def _add_executor_options(parser: argparse.ArgumentParser) -> None:
    """Where a study's runs go: local workers, or a Dask cluster."""
    parser.add_argument("--workers", type=count("--workers"), metavar="N",
                        help="local worker processes (default: one per core; 1: in this "
                        "process)")
    parser.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on a Dask cluster "
                        "(default: DASK_SCHEDULER_ADDRESS if set, else local workers)")
    parser.add_argument("--connect-timeout", type=timeout("--connect-timeout"), default=10.0,
                        metavar="S",
                        help="how long to try to reach the scheduler [s]")


def _add_engine_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--engine", choices=ENGINES, default="fast",
                        help="fast: compiled (default); reference: the plain-Python loop over "
                        "the core objects (the same bits, about 20 times slower)")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="xyc", description="xy-contour: contour control of "
                                     "an X-Y PMLSM stage (Wang et al., IEEE Access 2022)")
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("sim", help="run one experiment offline and print its metrics")
    _add_experiment_options(sim)
    sim.add_argument("--json", metavar="OUT", help="write the metrics (xyc.metrics/1)")
    sim.add_argument("--trace", metavar="OUT", help="write the per-step trace (CSV)")
    _add_engine_option(sim)
    sim.set_defaults(func=cmd_sim)
    table3 = sub.add_parser("table3", help="M1, M2, M3 x Cases 0, 1, 2 beside Table 3")
    table3.add_argument("--config", metavar="FILE", help="ROS 2 params file (YAML)")
    table3.add_argument("--duration", type=float, metavar="S")
    table3.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    table3.add_argument("--json", metavar="OUT", help="write the list of metrics objects")
    _add_engine_option(table3)
    table3.set_defaults(func=cmd_table3)
    graph = sub.add_parser("graph", help="run the experiment as the ROS 2 node graph, record "
                           "a bag and score it")
    _add_experiment_options(graph)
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
    graph.set_defaults(func=cmd_graph)
    score = sub.add_parser("score", help="score a recorded bag (directory or .mcap); exit 0 "
                           "complete, 6 scored but not complete, 5 unscorable")
    score.add_argument("bag", metavar="BAG")
    score.add_argument("--json", metavar="OUT")
    score.add_argument("--trace", metavar="OUT")
    score.add_argument("--window", nargs=2, type=number("--window", 0.0, unit="s"),
                       metavar=("T0", "T1"))
    score.set_defaults(func=cmd_score)
    compare = sub.add_parser("compare", help="several runs side by side")
    compare.add_argument("bags", nargs="+", metavar="BAG")
    compare.add_argument("--json", metavar="OUT")
    compare.set_defaults(func=cmd_compare)
    plot = sub.add_parser("plot", help="figures of one or several runs (PNG)")
    plot.add_argument("bags", nargs="+", metavar="BAG")
    plot.add_argument("--out", required=True, metavar="DIR")
    plot.set_defaults(func=cmd_plot)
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
    bag.set_defaults(func=cmd_bag)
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
    topic.set_defaults(func=cmd_topic)
    node = sub.add_parser("node", help="the nodes of a live graph (this ROS_DOMAIN_ID)")
    node_sub = node.add_subparsers(dest="node_command", required=True)
    nlist = node_sub.add_parser("list")
    nlist.add_argument("--wait", type=wait("--wait"), default=5.0, metavar="S",
                       help="discovery time at most [s] (less once every node of the "
                       "project's graph is seen)")
    node.set_defaults(func=cmd_node)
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
    param.set_defaults(func=cmd_param)
    sw = sub.add_parser("sweep", help="many offline runs over a grid (--vary) or a sample "
                        "(--sample, --range) of parameters, controllers and cases")
    sw.add_argument("--config", metavar="FILE", help="ROS 2 params file (YAML): the base")
    sw.add_argument("--controller", metavar="LIST", help="e.g. M1,M2,M3,M3-tracking (M3 in "
                    "the tracking form); default M3, or the preset's")
    sw.add_argument("--case", metavar="LIST", help="e.g. 0,1,2 (default 0)")
    sw.add_argument("--preset", metavar="NAME", help="a robustness axis: y-mass, x-mass, "
                    "friction, encoder, delay, y-bandwidth, observer, cases, or all")
    sw.add_argument("--trajectory", choices=TRAJECTORIES)
    sw.add_argument("--duration", type=float, metavar="S", help="run length [s]")
    sw.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="override one parameter of the base, may repeat")
    sw.add_argument("--vary", action="append", default=[], metavar="NAME=START:STOP:N",
                    help="a grid axis: N values from START to STOP, or NAME=V1,V2,...")
    sw.add_argument("--sample", type=count("--sample"), metavar="N",
                    help="N parameter sets in the ranges")
    sw.add_argument("--range", action="append", default=[], metavar="NAME=LOW:HIGH")
    sw.add_argument("--method", choices=("lhs", "random"), default="lhs",
                    help="sampling: Latin hypercube (default) or uniform random")
    sw.add_argument("--seed", type=seed("--seed"), default=0)
    sw.add_argument("--json", required=True, metavar="OUT", help="results (xyc.sweep/1)")
    sw.add_argument("--csv", metavar="OUT", help="one row per point")
    sw.add_argument("--plot", metavar="DIR", help="curves (one parameter) or maps (two)")
    _add_executor_options(sw)
    sw.add_argument("--chunk", type=count("--chunk"), default=32, metavar="N",
                    help="points per task (run together by the fast engine)")
    sw.add_argument("--resume", action="store_true",
                    help="finish the sweep in --json without redoing its finished points")
    sw.set_defaults(func=cmd_sweep)
    tn = sub.add_parser("tune", help="gains that minimise the contour error over the cases "
                        "(differential evolution), written as a params file")
    tn.add_argument("--config", metavar="FILE", help="ROS 2 params file (YAML): the start")
    tn.add_argument("--controller", choices=CONTROLLERS, default="M3")
    tn.add_argument("--case", default="0,1,2", metavar="LIST")
    tn.add_argument("--duration", type=float, metavar="S", help="run length [s]")
    tn.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    tn.add_argument("--objective", choices=("true_rms", "est_rms", "true_max", "est_max"),
                    default="true_rms")
    tn.add_argument("--combine", choices=("worst", "mean"), default="worst",
                    help="over the cases")
    tn.add_argument("--noise-weight", type=number("--noise-weight", 0.0), default=0.0,
                    metavar="W",
                    help="um of objective per N of force change rms")
    tn.add_argument("--time-budget", type=number("--time-budget", 0.0, None, True, "s"),
                    default=600.0, metavar="S")
    tn.add_argument("--generations", type=count("--generations"), default=30, metavar="N")
    tn.add_argument("--population", type=count("--population"), default=6, metavar="N",
                    help="population per knob (scipy's popsize)")
    tn.add_argument("--seed", type=seed("--seed"), default=0)
    _add_executor_options(tn)
    tn.add_argument("--fit", action="append", default=[], metavar="FIGURE=VALUE",
                    help="calibrate: make this figure of the run match (e.g. "
                    "eps_est_rms_um=7.45); needs --free")
    tn.add_argument("--free", action="append", default=[], metavar="NAME=LOW:HIGH",
                    help="calibrate: a plant or disturbance parameter to fit")
    tn.add_argument("-o", "--output", required=True, metavar="OUT.yaml",
                    help="the tuned params file")
    tn.add_argument("--json", metavar="OUT")
    tn.set_defaults(func=cmd_tune)
    ceam_p = sub.add_parser("ceam", help="the contour error analysis model: Routh table, "
                            "disturbance gains, predictions, Bode plots")
    ceam_p.add_argument("--config", metavar="FILE")
    ceam_p.add_argument("--controller", choices=(*CONTROLLERS, "all"), default="all")
    ceam_p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    ceam_p.add_argument("--json", metavar="OUT")
    ceam_p.add_argument("--plot", metavar="DIR", help="write ceam_bode.png and ceam_fig3.png")
    ceam_p.set_defaults(func=cmd_ceam)
    config = sub.add_parser("config", help="print the parameters (defaults, or a file's and "
                            "the options') as a commented params file")
    _add_experiment_options(config)
    config.add_argument("-o", "--output", metavar="OUT")
    config.set_defaults(func=cmd_config)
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
