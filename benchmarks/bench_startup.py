"""Where a short graph run's time goes: launch to exit of ``xyc graph --duration 0.01``.

Run on purpose, not as a test:  .venv/bin/python benchmarks/bench_startup.py [--repeat N]

Prints, as min / median / max of N runs:

1. ``xyc graph --duration 0.01`` (100 steps) launch to exit, one process per node and in one
   process (``--single-process``), each in a fresh interpreter as a user runs it;
2. the phases of the one-process-per-node run, from hooks on the launcher run in this
   process: the launcher's own start (imports, configuration), the processes spawned, every
   node's lifecycle service seen (a node's interpreter start, its imports, rclpy, its node and
   DDS discovery), configure and activate (the lifecycle calls), the 100 steps and the exits
   (activate done until every process ended), and what follows (scoring the bag, printing);
3. ``xyc sim`` of the default experiment launch to exit, interleaved with what it stands on:
   the interpreter with numpy and yaml, and numba's own start (its import and one kernel
   loaded from its cache: numba loads its registries, and with them ``scipy.linalg``, at
   the first kernel it loads);
4. the import of each node's module in a fresh interpreter (beyond the interpreter's own
   start, measured as ``python -c pass``).

Targets (issue 21): under 3 s launch to exit with one process per node, under 1.5 s in one.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

ARGS = ["graph", "--duration", "0.01", "--set", "experiment.window_start_s=0.0"]


def spread(values: list[float]) -> str:
    return f"{min(values):6.2f} {statistics.median(values):6.2f} {max(values):6.2f}"


def launch_to_exit(single: bool) -> float:
    """One ``xyc graph --duration 0.01`` in a fresh interpreter: wall seconds."""
    with tempfile.TemporaryDirectory() as folder:
        cmd = [sys.executable, "-c", "import sys; from xy_contour_control.tools.cli import "
               "main; sys.exit(main(sys.argv[1:]))", *ARGS, "--bag", f"{folder}/bag",
               *(["--single-process"] if single else [])]
        started = time.perf_counter()
        done = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - started
    if done.returncode != 0:
        raise SystemExit(f"xyc graph exited {done.returncode}: {done.stderr.strip()}")
    return wall


@contextlib.contextmanager
def hooks(marks: dict[str, float]) -> Iterator[None]:
    """Note the launcher's phases in ``marks`` (seconds on ``perf_counter``)."""
    from xy_graph.ros import launcher

    saved = (launcher._Processes.start, launcher._Manager.__init__,
             launcher._Manager.change_all, launcher._watch, launcher.run_multi_process)

    def start(self: Any, *args: Any, **kwargs: Any) -> None:
        marks.setdefault("spawn", time.perf_counter())
        saved[0](self, *args, **kwargs)
        marks["spawned"] = time.perf_counter()

    def init(self: Any, *args: Any, **kwargs: Any) -> None:
        saved[1](self, *args, **kwargs)
        marks["manager"] = time.perf_counter()
        for name, client in self.clients.items():
            ready = client.service_is_ready

            def seen(ready: Any = ready, name: str = name) -> bool:
                if ready():
                    marks.setdefault(f"ready {name}", time.perf_counter())
                    return True
                return False
            client.service_is_ready = seen

    def change_all(self: Any, label: str, *args: Any, **kwargs: Any) -> Any:
        marks.setdefault(f"{label} asked", time.perf_counter())
        out = saved[2](self, label, *args, **kwargs)
        marks.setdefault(f"{label} done", time.perf_counter())
        return out

    def watch(*args: Any, **kwargs: Any) -> Any:
        out = saved[3](*args, **kwargs)
        marks["exited"] = time.perf_counter()
        return out

    def run(*args: Any, **kwargs: Any) -> Any:
        out = saved[4](*args, **kwargs)
        marks["returned"] = time.perf_counter()
        return out

    launcher._Processes.start = start
    launcher._Manager.__init__ = init
    launcher._Manager.change_all = change_all
    launcher._watch = watch
    launcher.run_multi_process = run
    try:
        yield
    finally:
        (launcher._Processes.start, launcher._Manager.__init__, launcher._Manager.change_all,
         launcher._watch, launcher.run_multi_process) = saved


def phases() -> dict[str, float]:
    """One multi-process run in this process, hooked: each phase's seconds."""
    from xy_contour_control.tools import cli

    marks: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as folder, hooks(marks):
        marks["main"] = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()), \
                contextlib.redirect_stderr(io.StringIO()) as err:
            code = cli.main([*ARGS, "--bag", f"{folder}/bag"])
        marks["end"] = time.perf_counter()
    if code != 0:
        raise SystemExit(f"xyc graph exited {code}: {err.getvalue().strip()}")
    ready = max(v for k, v in marks.items() if k.startswith("ready "))
    first_ready = min(v for k, v in marks.items() if k.startswith("ready "))
    return {
        "launcher start (config, lease)": marks["spawn"] - marks["main"],
        "spawn the 6 processes": marks["spawned"] - marks["spawn"],
        "launcher's own rclpy node": marks["manager"] - marks["spawned"],
        "first node's service seen": first_ready - marks["manager"],
        "last node's service seen": ready - first_ready,
        "configure (all nodes)": marks["configure done"] - ready,
        "activate (all nodes)": marks["activate done"] - marks["configure done"],
        "100 steps and the exits": marks["exited"] - marks["activate done"],
        "launcher's clean-up": marks["returned"] - marks["exited"],
        "scoring and printing": marks["end"] - marks["returned"],
        "total": marks["end"] - marks["main"],
    }


def import_time(module: str) -> float:
    """Seconds to import ``module`` in a fresh interpreter, beyond ``python -c pass``."""
    code = ("import time; t = time.perf_counter(); import {m}; "
            "print(time.perf_counter() - t)")
    out = subprocess.run([sys.executable, "-c", code.format(m=module)], capture_output=True,
                         text=True, check=True)
    return float(out.stdout.strip())


#: numba's own start-up: its import and one kernel loaded from its disk cache (in a folder of
#: this benchmark's; the first run compiles it)
NUMBA_FLOOR = """
import numba
@numba.njit(cache=True)
def one(x):
    return x + 1.0
one(1.0)
"""


def wall_of(cmd: list[str], cwd: str | None = None) -> float:
    """Wall seconds of one process, launch to exit."""
    started = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, cwd=cwd)
    return time.perf_counter() - started


def sim_floors(repeat: int) -> dict[str, list[float]]:
    """``xyc sim`` of the default experiment beside what it stands on, interleaved."""
    folder = Path(tempfile.gettempdir()) / "xyc-bench-numba-floor"
    folder.mkdir(exist_ok=True)
    (folder / "floor.py").write_text(NUMBA_FLOOR)
    xyc = str(Path(sys.executable).parent / "xyc")
    cmds = {"python with numpy and yaml": [sys.executable, "-c", "import numpy, yaml"],
            "numba: import, one cached kernel": [sys.executable, "floor.py"],
            "xyc sim (the default 4 s clover)": [xyc, "sim"]}
    wall_of(cmds["numba: import, one cached kernel"], str(folder))  # (its cache made)
    out: dict[str, list[float]] = {name: [] for name in cmds}
    for _ in range(repeat):
        for name, cmd in cmds.items():
            out[name].append(wall_of(cmd, str(folder)))
    return out


def interpreter() -> float:
    started = time.perf_counter()
    subprocess.run([sys.executable, "-c", "pass"], check=True)
    return time.perf_counter() - started


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # (the launcher's own node)
    from xy_interfaces_py.topology import GRAPH

    print(f"python {sys.version.split()[0]}; {args.repeat} runs; seconds min / median / max")
    print("\nxyc graph --duration 0.01 (100 steps), launch to exit")
    for single in (False, True):
        walls = [launch_to_exit(single) for _ in range(args.repeat)]
        label = "one process" if single else "one process per node"
        print(f"  {label:38} {spread(walls)}")
    print("\nits phases, one process per node (launcher hooked in this process)")
    runs = [phases() for _ in range(args.repeat)]
    for name in runs[0]:
        print(f"  {name:38} {spread([r[name] for r in runs])}")
    print("\nxyc sim launch to exit, and the floor it stands on (interleaved)")
    for name, walls in sim_floors(args.repeat).items():
        print(f"  {name:38} {spread(walls)}")
    print("\nimports in a fresh interpreter")
    print(f"  {'python -c pass (whole process)':38} "
          f"{spread([interpreter() for _ in range(args.repeat)])}")
    modules = sorted({spec.node_class.split(':')[0] for spec in GRAPH}
                     | {"rclpy", "numpy", "xy_contour_control.tools.cli"})
    for module in modules:
        print(f"  {'import ' + module:38} "
              f"{spread([import_time(module) for _ in range(args.repeat)])}")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    sys.exit(main())
