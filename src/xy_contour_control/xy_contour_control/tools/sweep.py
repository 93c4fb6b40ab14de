"""``xyc sweep``: many offline runs over a grid or a sample of parameters.

A sweep is a base configuration (the params file, ``--set`` and the experiment options), the
controllers and cases to run, and the parameter sets: a grid (``--vary NAME=START:STOP:N`` or
``--vary NAME=V1,V2,...``, all combinations) or a sample (``--sample N`` of ``--range
NAME=LOW:HIGH``, Latin hypercube or uniform random, seeded). Every point is loaded with every
rule ``xyc sim`` applies; a point the CEAM gate finds unstable is recorded as ``unstable`` with
the Routh entry, not run and not dropped; a point whose values break a rule is ``refused``; a
run that trips a safety limit is ``tripped``.

Results (``xyc.sweep/1`` JSON, rewritten after every finished chunk so that an interrupted
sweep leaves a valid partial file; ``--resume`` finishes it without redoing finished points)
hold the base configuration, the varied names (the axes) and per point its coordinates on
them, the parameters it sets, its controller (and variant: ``M3-tracking`` is M3 in the
tracking form), case,
status, stability verdict, the ``xyc.metrics/1`` object (force figures included) and the
``xyc sim`` command that replays it. Metrics only, no traces: memory stays bounded.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import shlex
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from xy_interfaces_py.config import PARAMETERS, load_config
from xy_interfaces_py.errors import ConfigError, InputError
from xy_interfaces_py.reading import Each, Maybe, check_shape, load_json, load_yaml, read_text

from ..core import experiment
from ..core.stability import check_stable
from .executors import Executor

SCHEMA = "xyc.sweep/1"
FINISHED = ("ok", "unstable", "refused", "tripped")
Point = dict[str, Any]
#: A parameter set: where it sits on the sweep's axes (``coordinates``, what plots use) and the
#: parameters it sets. For a grid both are the same; a preset's axis may set several
#: parameters at once (a friction factor scales every friction parameter).
ParameterSet = tuple[dict[str, object], dict[str, object]]
#: What ``--controller`` accepts: the paper's controllers and M3 in the tracking form.
VARIANTS: dict[str, tuple[str, dict[str, object]]] = {
    "M1": ("M1", {}), "M2": ("M2", {}), "M3": ("M3", {}),
    "M3-tracking": ("M3", {"control.ladrc.form": "tracking"})}


def _spec(name: str) -> Any:
    if name not in PARAMETERS:
        import difflib

        close = difflib.get_close_matches(name, PARAMETERS.names(), n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise ConfigError(name, "a known parameter to vary" + hint, name)
    return PARAMETERS[name]


def _number(text: str, what: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise InputError(f"{what}: {text!r} is not a number") from None


def parse_vary(text: str) -> tuple[str, list[object]]:
    """``NAME=START:STOP:N`` (N evenly spaced values, ends included) or ``NAME=V1,V2,...``;
    each value checked against the parameter's spec."""
    name, sep, spec_text = text.partition("=")
    if not sep or not name or not spec_text:
        raise InputError(f"--vary expects NAME=START:STOP:N or NAME=V1,V2,..., got {text!r}")
    spec = _spec(name.strip())
    if ":" in spec_text:
        parts = spec_text.split(":")
        if len(parts) != 3:
            raise InputError(f"--vary {text!r}: a grid is START:STOP:N")
        start, stop = (_number(p, f"--vary {name}") for p in parts[:2])
        count = _number(parts[2], f"--vary {name}")
        if not (count >= 1 and count == int(count)):
            raise InputError(f"--vary {text!r}: N must be an integer >= 1, got {parts[2]!r}")
        if count > MAX_AXIS_VALUES:
            raise InputError(f"--vary {text!r}: N must be at most {MAX_AXIS_VALUES:,} (a "
                             "grid axis; --sample draws more points)")
        raw: list[object] = [float(v) for v in np.linspace(start, stop, int(count))]
        if spec.kind is int:
            raw = list(dict.fromkeys(int(round(float(str(v)))) for v in raw))
    else:
        raw = [load_yaml(v, f"--vary {name.strip()}") for v in spec_text.split(",")
               if v.strip()]
    values = [spec.check(v) for v in raw]
    return spec.name, values


#: The most values one grid axis may have
MAX_AXIS_VALUES = 1_000_000
#: What a point costs in memory, its result and its share of the sweep file included
#: (measured: about 1.7 kB a point before it runs; a result and its JSON add the rest) [bytes]
POINT_BYTES = 8_000
#: Above this many points the sweep says what it is building before it builds it
ANNOUNCE_POINTS = 10_000


def check_size(n_points: int) -> None:
    """Refuse (InputError) a sweep of ``n_points`` that cannot fit in memory, with the figure,
    before anything is built; announce a large one that fits (building it takes a while)."""
    from ..core.engine import available_memory_bytes

    need = n_points * POINT_BYTES
    free = available_memory_bytes()
    if free is not None and need > free:
        raise InputError(f"a sweep of {n_points:,} points needs about {need / 1e9:,.1f} GB "
                         f"({POINT_BYTES / 1e3:g} kB a point) and {free / 1e9:.1f} GB are "
                         "available; sample fewer points or split the sweep")
    if n_points > ANNOUNCE_POINTS:
        print(f"sweep: building {n_points:,} points (about {need / 1e9:.2g} GB) ...",
              file=sys.stderr, flush=True)


def parse_range(text: str) -> tuple[str, float, float]:
    """``NAME=LOW:HIGH`` of a numeric parameter."""
    name, sep, rest = text.partition("=")
    low_text, colon, high_text = rest.partition(":")
    if not sep or not colon:
        raise InputError(f"--range expects NAME=LOW:HIGH, got {text!r}")
    spec = _spec(name.strip())
    if spec.kind not in (int, float):
        raise ConfigError(spec.name, "a numeric parameter to sample", spec.default)
    low, high = (_number(v, f"--range {name}") for v in (low_text, high_text))
    if not (high > low):
        raise InputError(f"--range {text!r}: HIGH must be above LOW")
    for value in (low, high):
        spec.check(int(value) if spec.kind is int else value)
    return spec.name, low, high


def grid(varied: Sequence[tuple[str, Sequence[object]]]) -> list[dict[str, object]]:
    """Every combination of the varied values (one empty set without any)."""
    names = [name for name, _ in varied]
    return [dict(zip(names, combo)) for combo in itertools.product(*(v for _, v in varied))]


def sample(ranges: Sequence[tuple[str, float, float]], count: int, seed: int,
           method: str = "lhs") -> list[dict[str, object]]:
    """``count`` parameter sets in the ranges: a Latin hypercube (scipy.stats.qmc) or
    uniform random, reproducible from ``seed``."""
    if not (count >= 1):
        raise InputError(f"--sample must be >= 1, got {count}")
    if not ranges:
        raise InputError("--sample needs at least one --range NAME=LOW:HIGH")
    if method == "lhs":
        from scipy.stats import qmc

        unit = qmc.LatinHypercube(d=len(ranges), seed=seed).random(count)
    else:
        unit = np.random.default_rng(seed).random((count, len(ranges)))
    out = []
    for row in unit:
        point: dict[str, object] = {}
        for (name, low, high), u in zip(ranges, row):
            value = low + float(u) * (high - low)
            point[name] = int(round(value)) if PARAMETERS[name].kind is int else value
        out.append(point)
    return out


def points(variants: Sequence[str], cases: Sequence[str],
           sets_for: Callable[[str], Sequence[ParameterSet]], preset: str | None = None
           ) -> list[Point]:
    """The sweep's points: every parameter set (``sets_for(variant)``) for every controller
    variant (:data:`VARIANTS`) and case."""
    out: list[Point] = []
    for variant in variants:
        controller, extra = VARIANTS[variant]
        for case, (coordinates, parameters) in itertools.product(cases, sets_for(variant)):
            point: Point = {"index": len(out), "variant": variant, "controller": controller,
                            "case": case, "coordinates": dict(coordinates),
                            "parameters": {**extra, **parameters}}
            if preset is not None:
                point["preset"] = preset
            out.append(point)
    return out


def as_sets(parameter_sets: Sequence[Mapping[str, object]]) -> list[ParameterSet]:
    """Grid or sample parameter sets as :data:`ParameterSet` (coordinates = parameters)."""
    return [(dict(p), dict(p)) for p in parameter_sets]


def yaml_value(value: object) -> str:
    """A value as ``--set`` reads it back exactly (YAML 1.1 reads ``1e-05`` as text, so
    exponents get a decimal point)."""
    if isinstance(value, float):
        text = repr(value)
        if "e" in text and "." not in text:
            mantissa, _, exponent = text.partition("e")
            text = f"{mantissa}.0e{exponent}"
        return text
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(str(v) for v in value) + "]"
    return str(value)


def replay_command(base_overrides: Mapping[str, object], point: Point) -> str:
    """The ``xyc sim`` command that runs one point on its own."""
    args = ["xyc", "sim", "--controller", point["controller"], "--case", point["case"]]
    for name, value in {**base_overrides, **point["parameters"]}.items():
        if name in ("experiment.controller", "experiment.case"):
            continue
        args += ["--set", f"{name}={yaml_value(value)}"]
    return shlex.join(args)


def run_points(base: Mapping[str, object], points: Sequence[Point]) -> list[Point]:
    """Points: each loaded with every rule of ``xyc sim`` and gated, then those that pass
    run together in the fast engine (:func:`..core.engine.run_batch`) and scored."""
    from ..core.engine import run_batch

    results: list[Point] = []
    runnable: list[tuple[int, Any]] = []
    for point in points:
        result: Point = {**point, "status": "", "reason": "", "stable": None, "metrics": None}
        results.append(result)
        values = {**base, "experiment.controller": point["controller"],
                  "experiment.case": point["case"], **point["parameters"]}
        try:
            config = load_config(None, values)
            experiment.check_objects(config)
        except ConfigError as exc:
            result.update(status="refused", reason=str(exc))
            continue
        try:
            check_stable(config)
        except ConfigError as exc:
            result.update(status="unstable", reason=str(exc), stable=False)
            continue
        runnable.append((len(results) - 1, config))
    outcomes = run_batch([config for _, config in runnable])
    for (index, _), outcome in zip(runnable, outcomes):
        if outcome.trip is not None:
            results[index].update(status="tripped", reason=str(outcome.trip), stable=True)
        else:
            results[index].update(status="ok", stable=True, metrics=outcome.metrics)
    return results


def run_point(base: Mapping[str, object], point: Point) -> Point:
    """One point (:func:`run_points`)."""
    return run_points(base, [point])[0]


def run_chunk(job: tuple[Mapping[str, object], Sequence[Point]]) -> list[Point]:
    """The worker's task: every point of one chunk (a top-level function: picklable)."""
    base, chunk = job
    return run_points(base, chunk)


def point_key(point: Mapping[str, Any]) -> str:
    """What identifies a point across runs of a sweep (for ``--resume``)."""
    return json.dumps([point["controller"], point["case"], point["parameters"]],
                      sort_keys=True, default=str)


#: The most a sweep file may hold [bytes] (about 100,000 points)
SWEEP_LIMIT_BYTES = 64 << 20

_FIGURES = Maybe(Each(Each((float, type(None)))))  # (kind or axis -> statistic -> value)
#: What a point's metrics must hold for the figures (:func:`figures`; other fields allowed)
_METRICS = {"contour_error_um": _FIGURES, "axis_error_um": _FIGURES, "force_n": _FIGURES}
#: What ``--resume`` needs of an ``xyc.sweep/1`` file (other fields are allowed)
SHAPE = {
    "schema": frozenset({SCHEMA}), "complete": bool, "base": Each(object),
    "varied": [str], "points": [{
        "index": int, "variant": frozenset(VARIANTS), "controller": str, "case": str,
        "coordinates": Each(object), "parameters": Each(object),
        "status": frozenset({*FINISHED, ""}), "reason": str, "stable": (bool, type(None)),
        "metrics": (_METRICS, type(None)), "preset": Maybe(str),
        "command": Maybe(str)}],
}


def _plain(value: object) -> object:
    """``value`` as JSON gives it back (tuples are lists)."""
    return json.loads(json.dumps(value, default=str))


def read_previous(path: Path, base: Mapping[str, object] | None = None,
                  varied: Sequence[str] | None = None) -> dict[str, Point]:
    """Finished points of an earlier (maybe interrupted) run of the same sweep, by key: the
    file read within :data:`SWEEP_LIMIT_BYTES`, checked against :data:`SHAPE` (InputError
    naming the first field that is wrong), and refused if its base configuration or varied
    parameters differ from ``base``/``varied`` (naming the first difference)."""
    what = f"sweep file {path}"
    doc = load_json(read_text(path, "sweep file", SWEEP_LIMIT_BYTES), what)
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        raise InputError(f"cannot resume from {path}: not an {SCHEMA} file")
    check_shape(doc, SHAPE, what)
    if base is not None:
        mine, theirs = _plain(dict(base)), doc["base"]
        assert isinstance(mine, dict)
        for name in sorted(set(mine) | set(theirs)):
            if mine.get(name) != theirs.get(name):
                raise InputError(
                    f"cannot resume from {path}: it was made with {name} = "
                    f"{theirs.get(name, '(unset)')!r}, this sweep has "
                    f"{mine.get(name, '(unset)')!r} (another base configuration)")
    if varied is not None and list(varied) != doc["varied"]:
        raise InputError(f"cannot resume from {path}: it varies {doc['varied']}, this sweep "
                         f"{list(varied)}")
    return {point_key(p): p for p in doc["points"] if p["status"] in FINISHED}


def write_json(path: Path, document: Mapping[str, Any]) -> None:
    """Write atomically: a reader (or an interruption) never sees half a file."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(json.dumps(document, indent=1) + "\n", encoding="utf-8")
        os.replace(tmp, path)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None


class Progress:
    """``sweep: 37/256 points (14 %), 2.1 points/s, ETA 1:45`` on stderr."""

    def __init__(self, total: int, already: int) -> None:
        self.total, self.done, self.already = total, already, already
        self.started = time.monotonic()
        self.interactive = sys.stderr.isatty()
        self._next = 0.0

    def __call__(self, finished: int) -> None:
        self.done += finished
        now = time.monotonic()
        if not self.interactive and self.done < self.total and now < self._next:
            return
        self._next = now + 5.0
        rate = (self.done - self.already) / max(now - self.started, 1e-9)
        left = (self.total - self.done) / rate if rate > 0 else math.inf
        eta = f"{int(left // 60)}:{int(left % 60):02d}" if math.isfinite(left) else "?"
        end = "\n" if self.done == self.total or not self.interactive else "\r"
        print(f"sweep: {self.done}/{self.total} points ({100 * self.done // self.total} %), "
              f"{rate:.2f} points/s, ETA {eta}", end=end, file=sys.stderr, flush=True)


class StopAfterChunk:
    """SIGINT during a sweep (in the main thread): the first stops it once the chunk in
    progress is done and saved (KeyboardInterrupt then, from the loop); a second stops it at
    once. A flag, not the default handler's exception, so that a Ctrl-C that comes while
    the interpreter runs a finalizer (where an exception is swallowed) still stops it."""

    def __init__(self) -> None:
        self.hit = False
        self._previous: Any = None

    def __enter__(self) -> StopAfterChunk:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum: int, frame: Any) -> None:
        if self.hit:
            raise KeyboardInterrupt
        self.hit = True

    def __exit__(self, *exc: object) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)

    def check(self) -> None:
        """KeyboardInterrupt if a SIGINT came."""
        if self.hit:
            raise KeyboardInterrupt


def run_sweep(base: Mapping[str, object], base_overrides: Mapping[str, object],
              varied: Sequence[str], all_points: Sequence[Point], executor: Executor,
              out: Path, previous: Mapping[str, Point] | None = None, chunk_size: int = 32,
              progress: Callable[[int], None] | None = None) -> dict[str, Any]:
    """Run the points not finished in ``previous``, writing ``out`` after every chunk."""
    results: list[Point | None] = [None] * len(all_points)
    todo: list[Point] = []
    for point in all_points:
        done = (previous or {}).get(point_key(point))
        if done is not None:
            results[point["index"]] = {**done, "index": point["index"]}
        else:
            todo.append(point)
    document: dict[str, Any] = {
        "schema": SCHEMA, "complete": False, "base": dict(base), "varied": list(varied),
        "controllers": sorted({p["variant"] for p in all_points}),
        "cases": sorted({p["case"] for p in all_points}), "points": []}

    def save(complete: bool) -> None:
        document["complete"] = complete
        document["points"] = [r for r in results if r is not None]
        write_json(out, document)

    chunks = [todo[i:i + chunk_size] for i in range(0, len(todo), chunk_size)]
    save(not chunks)
    try:
        with StopAfterChunk() as stop:
            for index, finished in executor.run(run_chunk,
                                                [(dict(base), c) for c in chunks]):
                for result in finished:
                    result["command"] = replay_command(base_overrides, result)
                    results[result["index"]] = result
                save(False)
                if progress is not None:
                    progress(len(chunks[index]))
                stop.check()
    finally:
        executor.close()
    save(True)
    return document


def summary_rows(document: Mapping[str, Any]) -> Iterable[dict[str, object]]:
    """One flat row per point (the CSV)."""
    for p in document["points"]:
        row: dict[str, object] = {"index": p["index"], "variant": p["variant"],
                                  "controller": p["controller"], "case": p["case"]}
        if "preset" in p:
            row["preset"] = p["preset"]
        row.update({name: p["coordinates"].get(name) for name in document["varied"]})
        row.update(status=p["status"], stable=p["stable"])
        row.update(figures(p.get("metrics")))
        yield row


#: The flat names of a run's figures (CSV columns, ``xyc tune --fit`` targets).
FIGURES = ("eps_est_rms_um", "eps_est_max_um", "eps_true_rms_um", "eps_true_max_um",
           "ex_rms_um", "fx_rms_n", "fx_change_rms_n", "ey_rms_um", "fy_rms_n",
           "fy_change_rms_n")


def figures(metrics: Mapping[str, Any] | None) -> dict[str, float | None]:
    """A metrics object's figures by their flat names (:data:`FIGURES`; None if absent)."""
    m = metrics or {}
    c, a, f = (m.get(k, {}) for k in ("contour_error_um", "axis_error_um", "force_n"))
    out: dict[str, float | None] = {}
    for kind, short in (("estimated", "est"), ("true", "true")):
        for stat in ("rms", "max"):
            out[f"eps_{short}_{stat}_um"] = c.get(kind, {}).get(stat)
    for axis in ("x", "y"):
        out[f"e{axis}_rms_um"] = a.get(axis, {}).get("rms")
        out[f"f{axis}_rms_n"] = f.get(axis, {}).get("rms")
        out[f"f{axis}_change_rms_n"] = f.get(axis, {}).get("change_rms")
    return out


def write_csv(path: Path, document: Mapping[str, Any]) -> None:
    import csv

    rows = list(summary_rows(document))
    try:
        with open(path, "w", newline="", encoding="utf-8") as stream:
            writer = csv.DictWriter(stream, fieldnames=list(rows[0]) if rows else ["index"])
            writer.writeheader()
            writer.writerows(rows)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None
