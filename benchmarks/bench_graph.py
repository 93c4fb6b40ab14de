"""Lockstep speed of the node graph, recorder and /clock on, and memory per node process.

Run on purpose, not as a test:  .venv/bin/python benchmarks/bench_graph.py [--duration S]
For each mode it runs ``xyc graph`` on the default experiment (M3, clover) for ``--duration``
simulated seconds (0.5 s = 5,000 steps) and prints the recorder's steps/s from the first to
the last step (start-up excluded), plus each node process's peak RSS and CPU time per step
(multi-process mode: where the time goes; start-up excluded).
Targets: multi-process >= 1,000 steps/s, single-process >= 3,000 steps/s, <= 100 MB a node.

``--live-view PAIRS``: the cost of the live view instead, PAIRS runs of each mode with and
without ``--live-view 0`` (no client connected), interleaved, each run's rate, mean and
median; ``--diagnostics PAIRS`` the same for ``/diagnostics`` (on, the default, against
``graph.diagnostics_period_s=0``); ``--mode`` one of the modes only.
"""

from __future__ import annotations

import argparse
import os
import random
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

XYC = Path(sys.executable).parent / "xyc"


def children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(p) for p in text.split()]


TICKS = os.sysconf("SC_CLK_TCK")


def sample(pid: int) -> tuple[str, float, float] | None:
    """A process's name, RSS [MB] and CPU time (user + system) [s]."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
        stat = Path(f"/proc/{pid}/stat").read_text()
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return None
    match = re.search(r"VmRSS:\s+(\d+) kB", status)
    if not match or len(cmd) < 2:  # (an exiting process has no command line any more)
        return None
    name = Path(cmd[1].decode()).name
    if b"axis:='y'" in cmd:
        name += " (y)"
    elif b"axis:='x'" in cmd:
        name += " (x)"
    fields = stat.rsplit(")", 1)[1].split()
    return name, int(match.group(1)) / 1024.0, (int(fields[11]) + int(fields[12])) / TICKS


def run(mode: str, duration: float, *extra: str
        ) -> tuple[float, dict[str, float], dict[str, float]]:
    """The recorder's rate, each process's peak RSS and its CPU from the first step on."""
    bag = Path(tempfile.mkdtemp(prefix="xyc_bench_")) / "bag"
    args = [str(XYC), "graph", "--duration", str(duration), "--bag", str(bag),
            "--domain-id", str(random.randint(1, 100)),
            "--set", f"experiment.window_start_s={min(0.2, duration / 4)}"]
    if mode == "single":
        args.append("--single-process")
    args += extra
    log = bag.parent / "stderr.txt"
    with open(log, "w") as err:
        proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=err,
                                env=dict(os.environ))
        peaks: dict[str, float] = {}
        cpu: dict[str, float] = {}
        at_start: dict[str, float] = {}
        while proc.poll() is None:
            stepping = "ready: stepping" in log.read_text()
            for pid in [proc.pid] + children(proc.pid):
                got = sample(pid)
                if got:
                    name, mb, seconds = got
                    peaks[name] = max(peaks.get(name, 0.0), mb)
                    cpu[name] = seconds
                    if not stepping:  # start-up: not counted
                        at_start[name] = seconds
            time.sleep(0.05)
    lines = log.read_text().splitlines()
    if proc.returncode != 0:
        raise SystemExit(f"{mode}: xyc graph failed:\n" + "\n".join(lines[-10:]))
    rates = [float(m.group(1).replace(",", "")) for line in lines
             if (m := re.search(r"recorder: \d+/\d+ steps, ([\d,]+) steps/s", line))]
    return rates[-1], peaks, {n: cpu[n] - at_start.get(n, 0.0) for n in cpu}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=0.5)
    parser.add_argument("--live-view", type=int, metavar="PAIRS", default=0)
    parser.add_argument("--diagnostics", type=int, metavar="PAIRS", default=0)
    parser.add_argument("--mode", choices=("multi", "single", "both"), default="both")
    args = parser.parse_args()
    modes = ("multi", "single") if args.mode == "both" else (args.mode,)
    if args.live_view:
        return compare(args.duration, args.live_view, modes, "the live view (no client)",
                       ("--live-view", "0"), ())
    if args.diagnostics:
        return compare(args.duration, args.diagnostics, modes, "/diagnostics", (),
                       ("--set", "graph.diagnostics_period_s=0"))
    print(f"{os.cpu_count()} cores; {args.duration:g} s of sim time "
          f"({round(args.duration / 1e-4):,} steps), recorder and /clock on")
    steps = round(args.duration / 1e-4)
    for mode in ("multi", "single"):
        rate, peaks, cpu = run(mode, args.duration)
        print(f"{mode}-process: {rate:,.0f} steps/s; CPU per step from the first step on "
              f"(the last samples miss each process's final 50 ms)")
        if mode == "multi":
            for name, mb in sorted(peaks.items()):
                if name != "xyc":
                    print(f"  {name:24} peak RSS {mb:6.1f} MB  CPU {1e6 * cpu[name] / steps:6.0f}"
                          " us/step")
            total = sum(v for n, v in cpu.items() if n != "xyc")
            print(f"  {'all nodes':24} {'':17} CPU {1e6 * total / steps:6.0f} us/step")
        else:
            print(f"  whole process            peak RSS {max(peaks.values()):6.1f} MB  CPU "
                  f"{1e6 * max(cpu.values()) / steps:6.0f} us/step")
    return 0


def compare(duration: float, pairs: int, modes: tuple[str, ...], what: str,
            on: tuple[str, ...], off: tuple[str, ...]) -> int:
    """Each mode with ``what`` on (options ``on``) and off (``off``), interleaved (the order
    alternating), each run's rate and the means."""
    print(f"{os.cpu_count()} cores; {duration:g} s of sim time; {pairs} pairs a mode, "
          f"with and without {what}")
    for mode in modes:
        rates: dict[str, list[float]] = {"without": [], "with": []}
        for i in range(pairs):
            order = ("without", "with") if i % 2 == 0 else ("with", "without")
            for kind in order:
                rates[kind].append(run(mode, duration, *(on if kind == "with" else off))[0])
        for kind, values in rates.items():
            ordered = sorted(values)
            median = (ordered[(len(values) - 1) // 2] + ordered[len(values) // 2]) / 2
            print(f"{mode}-process {kind:7} {what}: "
                  + " / ".join(f"{v:,.0f}" for v in values)
                  + f" steps/s (mean {sum(values) / len(values):,.0f}, median {median:,.0f})")
        change = sum(rates["with"]) / sum(rates["without"]) - 1.0
        print(f"{mode}-process: with {what} {change:+.1%} (means)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
