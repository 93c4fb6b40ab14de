"""``xyc``: the project's command line.

Every error a user can cause ends in one line on stderr (``xyc: error: ...``) and the exit code
of its kind (:data:`xy_interfaces_py.errors.EXIT_CODES`), never a traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import yaml

from xy_interfaces_py.contract import ensure_ros_environment
from xy_interfaces_py.errors import InputError, XycError
from xy_interfaces_py.experiment import CASES, CONTROLLERS, PARAMETERS, TRAJECTORIES
from xy_interfaces_py.parameters import dump_params_file

from .config import ExperimentConfig, load_config

#: Table 3 of the paper: (eps_max, eps_rms) in um per controller and case.
PAPER_TABLE3 = {
    "M1": {"0": (18.0, 7.45), "1": (20.0, 9.50), "2": (24.5, 10.07)},
    "M2": {"0": (11.5, 5.11), "1": (14.0, 6.51), "2": (16.0, 7.06)},
    "M3": {"0": (8.0, 1.79), "1": (9.0, 1.62), "2": (7.5, 1.97)},
}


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


def _write_json(path: str, payload: object) -> None:
    try:
        Path(path).write_text(json.dumps(payload, indent=2) + "\n", encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None


def _parse_set(items: Sequence[str]) -> dict[str, object]:
    out: dict[str, object] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or not name:
            raise InputError(f"--set expects NAME=VALUE, got {item!r}")
        out[name.strip()] = yaml.safe_load(text) if text.strip() else ""
    return out


def _add_experiment_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", metavar="FILE", help="ROS 2 params file (YAML)")
    parser.add_argument("--controller", choices=CONTROLLERS)
    parser.add_argument("--case", choices=CASES)
    parser.add_argument("--trajectory", choices=TRAJECTORIES)
    parser.add_argument("--duration", type=float, metavar="S", help="run length [s]")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="override one parameter (dotted name), may repeat")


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
        from xy_interfaces_py.experiment import load_values

        return ExperimentConfig(load_values(args.config, overrides))
    return load_config(args.config, overrides)


def _progress(label: str):  # type: ignore[no-untyped-def]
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


def _format_metrics(m: dict) -> str:  # type: ignore[type-arg]
    c, a = m["contour_error_um"], m["axis_error_um"]
    return (f"{m['controller']} case {m['case']} {m['trajectory']}, {m['steps']} steps, "
            f"window {m['window_s'][0]:g}-{m['window_s'][1]:g} s\n"
            f"  contour error [um]  estimated: max {c['estimated']['max']:8.3f}  "
            f"rms {c['estimated']['rms']:8.3f}\n"
            f"                      true:      max {c['true']['max']:8.3f}  "
            f"rms {c['true']['rms']:8.3f}\n"
            f"  axis error [um]     x:         max {a['x']['max']:8.3f}  "
            f"rms {a['x']['rms']:8.3f}\n"
            f"                      y:         max {a['y']['max']:8.3f}  "
            f"rms {a['y']['rms']:8.3f}")


def cmd_sim(args: argparse.Namespace) -> int:
    from .simulator import simulate

    _check_writable(args.json)
    _check_writable(args.trace)
    config = _config_from(args)
    trace = simulate(config, _progress(f"sim {config.controller} case {config.case}"))
    result = trace.metrics()
    print(_format_metrics(result))
    if args.json:
        _write_json(args.json, result)
    if args.trace:
        trace.write(args.trace)
    return 0


def _improvement(base: float, value: float) -> float:
    return 100.0 * (base - value) / base


def table3_rows(args: argparse.Namespace) -> list[dict]:  # type: ignore[type-arg]
    from .simulator import simulate

    results = []
    for case in CASES:
        for controller in CONTROLLERS:
            config = _config_from(args, controller=controller, case=case,
                                  trajectory="clover")
            trace = simulate(config, _progress(f"table3 {controller} case {case}"))
            results.append(trace.metrics())
    return results


def format_table3(results: list[dict]) -> str:  # type: ignore[type-arg]
    by = {(r["controller"], r["case"]): r for r in results}
    lines = ["Contour error on the clover [um]: ours (first-order estimate eq. 4; true "
             "distance) vs paper Table 3",
             f"{'':4}{'case':>5} {'eps_max':>8} {'(true)':>8} {'paper':>7} "
             f"{'eps_rms':>8} {'(true)':>8} {'paper':>7}   {'d_max%':>7} {'paper':>7} "
             f"{'d_rms%':>7} {'paper':>7}"]
    for case in CASES:
        base = by[("M1", case)]["contour_error_um"]["estimated"]
        for controller in CONTROLLERS:
            r = by[(controller, case)]["contour_error_um"]
            est, true = r["estimated"], r["true"]
            pmax, prms = PAPER_TABLE3[controller][case]
            line = (f"{controller:4}{case:>5} {est['max']:8.2f} {true['max']:8.2f} "
                    f"{pmax:7.2f} {est['rms']:8.2f} {true['rms']:8.2f} {prms:7.2f}")
            if controller != "M1":
                bmax, brms = PAPER_TABLE3["M1"][case]
                line += (f"   {_improvement(base['max'], est['max']):7.1f} "
                         f"{_improvement(bmax, pmax):7.1f} "
                         f"{_improvement(base['rms'], est['rms']):7.1f} "
                         f"{_improvement(brms, prms):7.1f}")
            lines.append(line)
    lines.append("d_*%: reduction relative to M1 in the same case (positive = better).")
    return "\n".join(lines)


def cmd_table3(args: argparse.Namespace) -> int:
    _check_writable(args.json)
    results = table3_rows(args)
    print(format_table3(results))
    if args.json:
        _write_json(args.json, results)
    return 0


def _default_bag(config: ExperimentConfig) -> str:
    stamp = time.strftime("%Y%m%d_%H%M%S")
    return str(Path("runs") / f"{stamp}_{config.controller}_case{config.case}")


def _first_difference(a: dict, b: dict) -> str | None:  # type: ignore[type-arg]
    import numpy as np

    from .simulator import TRACE_COLUMNS

    for name in TRACE_COLUMNS:
        if not np.array_equal(a[name], b[name]):
            k = int(np.flatnonzero(a[name] != b[name])[0])
            return f"{name} at step {k}: {a[name][k]!r} != {b[name][k]!r}"
    return None


def cmd_graph(args: argparse.Namespace) -> int:
    from .bag import trace_from_bag
    from .graph import run_multi_process, run_single_process

    _check_writable(args.json)
    config = _config_from(args)
    bag = Path(args.bag or _default_bag(config))
    if bag.exists():
        raise InputError(f"bag {bag} exists already; choose another --bag")
    bag.parent.mkdir(parents=True, exist_ok=True)
    mode = "single process" if args.single_process else "one process per node"
    print(f"graph: {config.controller} case {config.case} {config['experiment.trajectory']}, "
          f"{config.steps} steps, {mode}, bag {bag}", file=sys.stderr)
    started = time.perf_counter()
    if args.single_process:
        run_single_process(config, bag, args.domain_id)
    else:
        run_multi_process(config, bag, args.domain_id)
    wall = time.perf_counter() - started
    print(f"graph: {config.steps} steps in {wall:.1f} s ({config.steps / wall:,.0f} steps/s "
          "with start-up)", file=sys.stderr)
    trace = trace_from_bag(bag)
    result = trace.metrics()
    print(_format_metrics(result))
    if args.compare_offline:
        from .simulator import simulate

        difference = _first_difference(trace.data, simulate(config).data)
        if difference:
            print(f"offline comparison: DIFFERENT, first at {difference}")
            return 1
        print("offline comparison: the bag's trace equals xyc sim's, every sample of every "
              "signal")
    if args.json:
        _write_json(args.json, result)
    return 0


def _format_config(config: dict) -> str:  # type: ignore[type-arg]
    keys = ("experiment.controller", "experiment.case", "experiment.trajectory",
            "experiment.duration_s", "experiment.period_s", "experiment.coupling_delay_steps",
            "plant.current_model", "control.ladrc.form")
    return "config (from the bag): " + ", ".join(
        f"{k.split('.', 1)[1]}={config[k]}" for k in keys if k in config)


def cmd_score(args: argparse.Namespace) -> int:
    from .scoring import INCOMPLETE_EXIT, score_bag

    _check_writable(args.json)
    _check_writable(args.trace)
    scored = score_bag(args.bag, tuple(args.window) if args.window else None)
    result = scored.result
    print(_format_config(result["config"]))
    reason = f": {result['reason']}" if result["reason"] else ""
    print(f"status: {result['status']}{reason}")
    print(_format_metrics(result))
    if args.json:
        _write_json(args.json, result)
    if args.trace:
        scored.trace.write(args.trace)
    return 0 if result["status"] == "complete" else INCOMPLETE_EXIT


def cmd_compare(args: argparse.Namespace) -> int:
    from .scoring import INCOMPLETE_EXIT, score_bag

    _check_writable(args.json)
    results = [score_bag(bag).result for bag in args.bags]
    base = results[0]
    head = (f"{'run':34} {'status':>10} {'eps_max':>8} {'eps_rms':>8} {'true max':>8} "
            f"{'true rms':>8} {'ex_rms':>8} {'ey_rms':>8} {'d_max%':>7} {'d_rms%':>7}")
    print("Contour and axis errors [um]; d_*%: reduction of the estimated eps relative to "
          "the first run")
    print(head)
    for bag, r in zip(args.bags, results):
        c, a = r["contour_error_um"], r["axis_error_um"]
        b = base["contour_error_um"]["estimated"]
        name = f"{r['controller']} case {r['case']} ({Path(bag).name})"[:34]
        print(f"{name:34} {r['status']:>10} {c['estimated']['max']:8.3f} "
              f"{c['estimated']['rms']:8.3f} {c['true']['max']:8.3f} {c['true']['rms']:8.3f} "
              f"{a['x']['rms']:8.3f} {a['y']['rms']:8.3f} "
              f"{_improvement(b['max'], c['estimated']['max']):7.1f} "
              f"{_improvement(b['rms'], c['estimated']['rms']):7.1f}")
    if args.json:
        _write_json(args.json, results)
    return 0 if all(r["status"] == "complete" for r in results) else INCOMPLETE_EXIT


def cmd_plot(args: argparse.Namespace) -> int:
    from .plots import plot_runs
    from .scoring import score_bag

    traces = [score_bag(bag).trace for bag in args.bags]
    try:
        Path(args.out).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create {args.out}: {exc.strerror or exc}") from None
    for path in plot_runs(traces, args.out):
        print(path)
    return 0


def cmd_bag(args: argparse.Namespace) -> int:
    from .inspection import bag_echo, bag_info

    if args.bag_command == "info":
        bag_info(args.bag)
    else:
        if args.limit is not None and not (args.limit >= 1):
            raise InputError(f"--limit must be >= 1, got {args.limit}")
        bag_echo(args.bag, args.topic, args.limit, args.csv)
    return 0


def cmd_topic(args: argparse.Namespace) -> int:
    from .inspection import topic_echo, topic_list

    if args.topic_command == "list":
        topic_list(args.wait)
        return 0
    return topic_echo(args.topic, args.once, args.wait)


def cmd_ceam(args: argparse.Namespace) -> int:
    from . import ceam

    _check_writable(args.json)
    names = list(CONTROLLERS) if args.controller == "all" else [args.controller]
    configs = {}
    for name in names:
        configs[name] = _config_from(args, controller=name, gate=False)
    reports = {name: ceam.report(cfg) for name, cfg in configs.items()}
    for name, r in reports.items():
        rt = r["routh"]
        print(f"== CEAM of {name} ({r['model']})")
        print(f"Routh table, order {rt['order']}, least stable path angle "
              f"{rt['path_angle_deg']:.0f} deg:")
        for i, row in enumerate(rt["rows"]):
            shown = [v for v in row if v != 0.0] or [0.0]
            print(f"  s^{rt['order'] - i:<3}" + "".join(f"{v:12.4g}" for v in shown))
        change = "" if rt["first_sign_change_row"] is None else (
            f", first sign change at s^{rt['order'] - rt['first_sign_change_row']}")
        print(f"  verdict: {rt['verdict']} ({rt['sign_changes']} sign changes{change}); "
              f"largest root real part {rt['max_root_real_part_per_s']:.1f} 1/s")
        for note in rt["notes"]:
            print(f"  note: {note}")
        if "ideal_observer" in r:
            io = r["ideal_observer"]
            print("  ideal observer (38)-(39), 45 deg: L1..L5 = "
                  + ", ".join(f"{v:.4g}" for v in io["L"]) + f": {io['verdict']}")
        line = r["line"]
        print(f"Disturbance force to contour error (line at {line['angle_deg']:.0f} deg):")
        for axis in ("x", "y"):
            parts = [f"{f} Hz {v['magnitude_um_per_n']:.4f} um/N {v['phase_deg']:+7.1f} deg"
                     for f, v in r["disturbance_to_contour_error"][axis].items()]
            print(f"  D_{axis}: " + "; ".join(parts))
        print(f"Predicted steady contour error on that line at {line['speed_mps'] * 1e3:g} "
              f"mm/s: {line['steady_contour_error_um']:.4f} um")
    if args.plot:
        from . import ceam as model

        for path in model.plot(configs, args.plot):
            print(path)
    if args.json:
        _write_json(args.json, {"schema": "xyc.ceam/1", "controllers": reports})
    return 0


def cmd_config(args: argparse.Namespace) -> int:
    custom = args.config or args.set or any(getattr(args, o) is not None for o in
                                            ("controller", "case", "trajectory", "duration"))
    values = _config_from(args).values if custom else PARAMETERS.defaults()
    text = dump_params_file(values, PARAMETERS)
    if args.output:
        _check_writable(args.output)
        Path(args.output).write_text(text, encoding="utf-8")
    else:
        sys.stdout.write(text)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="xyc", description="xy-contour: contour control of "
                                     "an X-Y PMLSM stage (Wang et al., IEEE Access 2022)")
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("sim", help="run one experiment offline and print its metrics")
    _add_experiment_options(sim)
    sim.add_argument("--json", metavar="OUT", help="write the metrics (xyc.metrics/1)")
    sim.add_argument("--trace", metavar="OUT", help="write the per-step trace (CSV)")
    sim.set_defaults(func=cmd_sim)
    table3 = sub.add_parser("table3", help="M1, M2, M3 x Cases 0, 1, 2 beside Table 3")
    table3.add_argument("--config", metavar="FILE", help="ROS 2 params file (YAML)")
    table3.add_argument("--duration", type=float, metavar="S")
    table3.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    table3.add_argument("--json", metavar="OUT", help="write the list of metrics objects")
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
                       help="ROS_DOMAIN_ID (default: a fresh one per run)")
    graph.add_argument("--compare-offline", action="store_true",
                       help="also run xyc sim and check the bag's trace equals it exactly")
    graph.set_defaults(func=cmd_graph)
    score = sub.add_parser("score", help="score a recorded bag (directory or .mcap); exit 0 "
                           "complete, 6 scored but not complete, 5 unscorable")
    score.add_argument("bag", metavar="BAG")
    score.add_argument("--json", metavar="OUT")
    score.add_argument("--trace", metavar="OUT")
    score.add_argument("--window", nargs=2, type=float, metavar=("T0", "T1"))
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
    echo.add_argument("--limit", type=int, metavar="N")
    echo.add_argument("--csv", action="store_true", help="CSV, one row per message")
    bag.set_defaults(func=cmd_bag)
    topic = sub.add_parser("topic", help="inspect a live graph (this ROS_DOMAIN_ID)")
    topic_sub = topic.add_subparsers(dest="topic_command", required=True)
    tlist = topic_sub.add_parser("list")
    tlist.add_argument("--wait", type=float, default=1.0, metavar="S",
                       help="discovery time [s]")
    techo = topic_sub.add_parser("echo")
    techo.add_argument("topic", metavar="TOPIC")
    techo.add_argument("--once", action="store_true")
    techo.add_argument("--wait", type=float, default=5.0, metavar="S",
                       help="how long to look for a publisher [s]")
    topic.set_defaults(func=cmd_topic)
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
    args = parser.parse_args(argv)
    ensure_ros_environment()
    try:
        return int(args.func(args))
    except XycError as exc:
        print(f"xyc: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("xyc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
