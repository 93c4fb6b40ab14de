"""Every row of the README's stop and fault tables, N times, against real processes.

Run on purpose, not as a test (a row takes 3-25 s; 17 rows x 20 runs is about an hour)::

    .venv/bin/python benchmarks/stress_stops.py --repeat 20 [--load] [--row NAME ...]
                                                 [--json OUT]

``--load`` runs a CPU-bound process beside the graph for the whole run (the machine has two
cores: the graph's six processes then share one and a half). For each row it prints how many
runs held every promise of the row (``tests/tools/stops.py``: exit codes, the bag's status
and reason, what it kept), the time from the fault to its detection (min / median / max)
and, for the rows about a bag, the steps it kept against the steps the plant made, and how
many runs left Fast DDS files in ``/dev/shm`` that no process maps (a leak: stale port files
slow down every later participant on the machine); every failure's first line is printed as
it happens and kept in ``--json`` with its whole message (the graph's stderr). The rows are the
tests' own (``tests/test_stops.py`` runs each once).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.conftest import leased_domain  # noqa: E402  (the tests' domains and leases)
from tests.tools.stops import ROWS, Outcome, Row  # noqa: E402

SHM = Path("/dev/shm")
#: How long a run's shared memory may take to go once the row is over (a reaper's poll)
SETTLE_S = 1.0


def shm_files() -> set[str]:
    """The Fast DDS files in /dev/shm now."""
    try:
        return {p.name for p in SHM.iterdir() if "fastrtps_" in p.name}
    except OSError:
        return set()


def left_behind(before: set[str]) -> list[str]:
    """The Fast DDS files made since ``before`` that are still there, once no process maps
    them (files a live process maps belong to a run still going: the load, another user)."""
    from xy_graph.core.domains import mapped_shm

    deadline = time.monotonic() + SETTLE_S
    while True:
        busy = mapped_shm()
        new = sorted(n for n in shm_files() - before if n not in busy)
        if not new or time.monotonic() > deadline:
            return new
        time.sleep(0.1)


def run_row(row: Row, index: int) -> tuple[bool, Outcome | None, str, str]:
    """Whether the row held, its outcome, a failure's first line and its whole message
    (with the graph's stderr the row's assertion carries)."""
    with tempfile.TemporaryDirectory(prefix=f"xyc_stress_{row.name}_") as folder:
        try:
            with leased_domain() as domain:  # (given back after the row: 340 runs need more
                outcome = row.run(Path(folder), domain)  # than the 100 ids)
        except AssertionError as exc:
            first = (str(exc).strip().splitlines() or ["assertion failed"])[0][:300]
            where = traceback.extract_tb(exc.__traceback__)[-1]
            return (False, None, f"{first} ({Path(where.filename).name}:{where.lineno})",
                    str(exc))
        except Exception as exc:  # noqa: BLE001 - a benchmark reports, it does not stop
            return False, None, f"{type(exc).__name__}: {exc}"[:300], traceback.format_exc()
    return True, outcome, "", ""


def spread(values: list[float]) -> str:
    if not values:
        return "-"
    return (f"{min(values):.2f} / {statistics.median(values):.2f} / {max(values):.2f}")


#: The CPU-bound process of ``--load``: it spins until its parent is gone (a stress run killed
#: by SIGTERM or SIGKILL runs no ``finally``, and a hog left behind loads every later run).
HOG = """
import os
parent = os.getppid()
while os.getppid() == parent:
    for _ in range(1_000_000):
        pass
"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--load", action="store_true", help="a CPU-bound process beside")
    parser.add_argument("--row", action="append", choices=[r.name for r in ROWS])
    parser.add_argument("--json", help="every run's result")
    args = parser.parse_args(argv)
    if not args.repeat >= 1:
        parser.error("--repeat must be >= 1")
    rows = [r for r in ROWS if not args.row or r.name in args.row]
    hog = (subprocess.Popen([sys.executable, "-c", HOG]) if args.load else None)
    results: dict[str, list[dict[str, object]]] = {}
    started = time.monotonic()
    try:
        for row in rows:
            for i in range(args.repeat):
                before = shm_files()
                ok, outcome, why, detail = run_row(row, i)
                left = left_behind(before)
                results.setdefault(row.name, []).append(
                    {"passed": ok, "why": why, "detail": detail, "shm_left": left,
                     **(outcome.__dict__ if outcome else {})})
                mark = "ok" if ok else f"FAILED: {why}"
                if left:
                    mark += f"; left {len(left)} file(s) in /dev/shm: {', '.join(left[:4])}"
                print(f"{row.name} {i + 1}/{args.repeat}: {mark}"
                      + (f" ({outcome})" if outcome else ""), file=sys.stderr, flush=True)
    finally:
        if hog is not None:
            hog.kill()
            hog.wait()
    beside = ", with a CPU-bound process beside" if args.load else ""
    print(f"stop and fault rows, {args.repeat} runs each{beside} "
          f"({(time.monotonic() - started) / 60:.0f} min)")
    print(f"{'row':22} {'passed':>7}  {'detected [s] min / median / max':33} "
          f"{'steps kept of made (worst)':>26}  {'runs leaving /dev/shm files':>27}")
    failures = 0
    for row in rows:
        runs = results[row.name]
        passed = sum(bool(r["passed"]) for r in runs)
        failures += len(runs) - passed
        detect = [float(r["detect_s"]) for r in runs  # type: ignore[arg-type]
                  if r.get("detect_s") is not None]
        kept = [(int(r["kept"]), int(r["made"])) for r in runs  # type: ignore[call-overload]
                if r.get("kept") is not None and r.get("made") is not None]
        worst = min(kept, key=lambda km: km[0] - km[1]) if kept else None
        leaky = sum(bool(r["shm_left"]) for r in runs)
        print(f"{row.name:22} {passed:>3}/{len(runs):<3}  {spread(detect):33} "
              f"{f'{worst[0]} of {worst[1]}' if worst else '-':>26}  {leaky:>27}")
    if args.json:
        Path(args.json).write_text(json.dumps({"repeat": args.repeat, "load": args.load,
                                               "rows": results}, indent=1))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
