"""``xyc sweep``: many offline runs over a grid or a sample of parameters.

A sweep is a base configuration (the params file, ``--set`` and the experiment options), the
controllers and cases to run, and the parameter sets: a grid (``--vary NAME=START:STOP:N`` or
``--vary NAME=V1,V2,...``, all combinations) or a sample (``--sample N`` of ``--range
NAME=LOW:HIGH``, Latin hypercube or uniform random, seeded). Every point is loaded with every
rule ``xyc sim`` applies; a point the CEAM gate finds unstable is recorded as ``unstable`` with
the Routh entry, not run and not dropped; a point whose values break a rule is ``refused``; a
run that trips a safety limit is ``tripped``.

Results (``xyc.sweep/1`` JSON) stream: every finished chunk is appended to a parts file beside
it (``OUT.parts``, a JSON line a point) and the file is gathered from it at the end or at an
interruption (Ctrl-C leaves a valid partial file; a killed sweep leaves its parts file);
``--resume`` finishes either without redoing finished points. The plan of points is made a
point at a time, and an executor is handed the next chunk only when a worker is free, so
memory is bounded by the chunks in flight, not by the number of points. The results
hold the base configuration, the varied names (the axes) and per point its coordinates on
them, the parameters it sets, its controller (and variant: ``M3-tracking`` is M3 in the
tracking form), case,
status, stability verdict, the ``xyc.metrics/1`` object (force figures included) and the
``xyc sim`` command that replays it. Metrics only, no traces: memory stays bounded.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import re
import shlex
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from xy_interfaces_py.config import (
    CONTROLLERS,
    PARAMETERS,
    ExperimentConfig,
    derive,
    load_config,
)
from xy_interfaces_py.errors import ConfigError, InputError
from xy_interfaces_py.reading import Each, Maybe, check_shape, load_json, load_yaml, read_text

from ..core.stability import check_stable, screen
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
    **{name: (name, {}) for name in CONTROLLERS},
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
#: What a point costs in memory while its sweep runs: a flag, the draw of a sample, and on a
#: resume a digest and an offset (results are on disk, not in memory) [bytes]
POINT_BYTES = 128
#: What a point costs on disk: its line of the parts file and of the gathered file, and the
#: gathered file's new copy while it is written (measured: about 1.06 kB a line) [bytes]
POINT_DISK_BYTES = 3_300
#: Above this many points the sweep says what it is building before it builds it
ANNOUNCE_POINTS = 10_000


def check_size(n_points: int, folder: Path | None = None) -> None:
    """Refuse (InputError) a sweep of ``n_points`` whose results cannot fit on the disk of
    ``folder`` or whose run cannot fit in memory, with the figure, before anything is built;
    announce a large one that fits."""
    import shutil

    from ..core.engine import available_memory_bytes

    need, disk = n_points * POINT_BYTES, n_points * POINT_DISK_BYTES
    free = available_memory_bytes()
    if free is not None and need > free:
        raise InputError(f"a sweep of {n_points:,} points needs about {need / 1e9:,.1f} GB "
                         f"of memory ({POINT_BYTES} bytes a point) and {free / 1e9:.1f} GB "
                         "are available; sample fewer points or split the sweep")
    try:
        room = shutil.disk_usage(folder).free if folder is not None else None
    except OSError:
        room = None
    if room is not None and disk > room:
        raise InputError(f"a sweep of {n_points:,} points needs about {disk / 1e9:,.1f} GB "
                         f"of disk for its results ({POINT_DISK_BYTES / 1e3:g} kB a point) "
                         f"and {room / 1e9:.1f} GB are free in {folder}; sample fewer "
                         "points or split the sweep")
    if n_points > ANNOUNCE_POINTS:
        print(f"sweep: {n_points:,} points (results about {disk / 1e9:.2g} GB on disk while "
              "it runs) ...", file=sys.stderr, flush=True)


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
    return [parameters for _, parameters in SampleSets(ranges, count, seed, method)]


class SampleSets(Sequence[ParameterSet]):
    """The sets of :func:`sample` as :data:`ParameterSet` s, each made when it is asked for
    (the draw is held as one array: 16 bytes a point for two ranges)."""

    def __init__(self, ranges: Sequence[tuple[str, float, float]], count: int, seed: int,
                 method: str = "lhs") -> None:
        if not (count >= 1):
            raise InputError(f"--sample must be >= 1, got {count}")
        if not ranges:
            raise InputError("--sample needs at least one --range NAME=LOW:HIGH")
        if method == "lhs":
            from scipy.stats import qmc

            self.unit = qmc.LatinHypercube(d=len(ranges), seed=seed).random(count)
        else:
            self.unit = np.random.default_rng(seed).random((count, len(ranges)))
        self.ranges = list(ranges)
        self.integer = [PARAMETERS[name].kind is int for name, _, _ in ranges]

    def __len__(self) -> int:
        return len(self.unit)

    def __getitem__(self, i: Any) -> Any:
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        point: dict[str, object] = {}
        for (name, low, high), integer, u in zip(self.ranges, self.integer, self.unit[i]):
            value = low + float(u) * (high - low)
            point[name] = int(round(value)) if integer else value
        return point, dict(point)


class GridSets(Sequence[ParameterSet]):
    """Every combination of the varied values as :data:`ParameterSet` s, each made when it is
    asked for (the last axis varies fastest, as in :func:`grid`): a grid of a million points
    holds its axes, not its sets."""

    def __init__(self, varied: Sequence[tuple[str, Sequence[object]]]) -> None:
        self.names = [name for name, _ in varied]
        self.values = [list(values) for _, values in varied]
        self._len = math.prod(len(v) for v in self.values)

    def __len__(self) -> int:
        return self._len

    def __getitem__(self, i: Any) -> Any:
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(self._len))]
        if not -self._len <= i < self._len:
            raise IndexError(i)
        i %= self._len
        combo: list[object] = []
        for values in reversed(self.values):
            i, at = divmod(i, len(values))
            combo.append(values[at])
        point = dict(zip(self.names, reversed(combo)))
        return point, dict(point)


class Plan(Sequence[Point]):
    """The sweep's points, each made when it is asked for: every parameter set
    (``sets_for(variant)``, a sequence) for every controller variant (:data:`VARIANTS`) and
    case, in that order."""

    def __init__(self, variants: Sequence[str], cases: Sequence[str],
                 sets_for: Callable[[str], Sequence[ParameterSet]],
                 preset: str | None = None) -> None:
        self.cases, self.preset = list(cases), preset
        self.blocks = [(variant, sets_for(variant)) for variant in variants]
        self.starts = list(itertools.accumulate(
            (len(self.cases) * len(sets) for _, sets in self.blocks), initial=0))

    def __len__(self) -> int:
        return self.starts[-1]

    def __getitem__(self, i: Any) -> Any:
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        if not 0 <= i < len(self):
            raise IndexError(i)
        block = next(b for b in range(len(self.blocks)) if i < self.starts[b + 1])
        variant, sets = self.blocks[block]
        case, at = divmod(i - self.starts[block], len(sets))
        controller, extra = VARIANTS[variant]
        coordinates, parameters = sets[at]
        point: Point = {"index": i, "variant": variant, "controller": controller,
                        "case": self.cases[case], "coordinates": dict(coordinates),
                        "parameters": {**extra, **parameters}}
        if self.preset is not None:
            point["preset"] = self.preset
        return point

    def __iter__(self) -> Iterator[Point]:
        return (self[i] for i in range(len(self)))


def points(variants: Sequence[str], cases: Sequence[str],
           sets_for: Callable[[str], Sequence[ParameterSet]], preset: str | None = None
           ) -> list[Point]:
    """The sweep's points as a list (:class:`Plan`)."""
    return list(Plan(variants, cases, sets_for, preset))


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
    run together in the fast engine (:func:`..core.engine.run_batch`) and scored. (Each
    point's core objects are built once: their checks, ``check_objects``'s, are those of
    the engine's :func:`..core.engine.pack`.)"""
    from ..core.engine import pack, run_batch

    results: list[Point] = []
    loaded: list[tuple[int, Any, Any]] = []
    starts = _starts_of(base)
    for point in points:
        result: Point = {**point, "status": "", "reason": "", "stable": None, "metrics": None}
        results.append(result)
        try:
            config = _configured(base, point, starts)
            loaded.append((len(results) - 1, config, pack(config, checked=True)))
        except ConfigError as exc:
            result.update(status="refused", reason=str(exc))
    runnable: list[tuple[int, Any, Any]] = []
    clear = screen([config for _, config, _ in loaded])  # (the gate's screen, all at once)
    for (index, config, packed), passed in zip(loaded, clear):
        try:
            check_stable(config, passed)
        except ConfigError as exc:
            results[index].update(status="unstable", reason=str(exc), stable=False)
            continue
        runnable.append((index, config, packed))
    outcomes = run_batch([config for _, config, _ in runnable],
                         packs=[packed for _, _, packed in runnable])
    for (index, _, _), outcome in zip(runnable, outcomes):
        if outcome.trip is not None:
            results[index].update(status="tripped", reason=str(outcome.trip), stable=True)
        else:
            results[index].update(status="ok", stable=True, metrics=outcome.metrics)
    return results


#: The configurations of the last base a process ran points of, per controller and case
#: (a worker's chunks share them: ``(key of the base, {(controller, case): config})``).
_STARTS: list[tuple[str, dict[tuple[str, str], ExperimentConfig | None]]] = []


def _starts_of(base: Mapping[str, object]) -> dict[tuple[str, str], ExperimentConfig | None]:
    key = repr(sorted(base.items()))
    if not _STARTS or _STARTS[0][0] != key:
        _STARTS[:] = [(key, {})]
    return _STARTS[0][1]


def _configured(base: Mapping[str, object], point: Point,
                starts: dict[tuple[str, str], ExperimentConfig | None]) -> ExperimentConfig:
    """The point's configuration: ``load_config`` of the base values, the point's controller
    and case and its parameters, derived (:func:`derive`) from the configuration of the base
    with that controller and case (loaded once per pair, in ``starts``)."""
    pair = (point["controller"], point["case"])
    which = {"experiment.controller": pair[0], "experiment.case": pair[1]}
    if pair not in starts:
        try:
            starts[pair] = load_config(None, {**base, **which})
        except ConfigError:
            starts[pair] = None
    start = starts[pair]
    if start is None:  # (the whole load: its refusal)
        return load_config(None, {**base, **which, **point["parameters"]})
    return derive(start, point["parameters"])


def run_point(base: Mapping[str, object], point: Point) -> Point:
    """One point (:func:`run_points`)."""
    return run_points(base, [point])[0]


def run_chunk(job: tuple[Mapping[str, object], Sequence[Point]]) -> list[Point]:
    """The worker's task: every point of one chunk (a top-level function: picklable)."""
    base, chunk = job
    return run_points(base, chunk)


def run_chunk_lines(job: tuple[Mapping[str, object], Mapping[str, object], Sequence[Point]]
                    ) -> list[tuple[str, str]]:
    """The worker's task of a sweep: every point of one chunk (the base values, the base's
    overrides and the points), each finished point as its status and its line of the parts
    file (:func:`_line`, with its replay command): what the sweep's process writes, made
    where the points ran."""
    base, base_overrides, chunk = job
    done = []
    for result in run_points(base, chunk):
        result["command"] = replay_command(base_overrides, result)
        done.append((result["status"], _line(result)))
    return done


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
#: What a point of a sweep file (or a parts file's line) must hold
POINT_SHAPE = {
    "index": int, "variant": frozenset(VARIANTS), "controller": str, "case": str,
    "coordinates": Each(object), "parameters": Each(object),
    "status": frozenset({*FINISHED, ""}), "reason": str, "stable": (bool, type(None)),
    "metrics": (_METRICS, type(None)), "preset": Maybe(str), "command": Maybe(str)}
SHAPE = {
    "schema": frozenset({SCHEMA}), "complete": bool, "base": Each(object),
    "varied": [str], "points": [POINT_SHAPE],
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
    _same_sweep(path, doc, base, varied)
    return {point_key(p): p for p in doc["points"] if p["status"] in FINISHED}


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


def parts_path(out: Path) -> Path:
    """Where a sweep appends its finished points as they finish: beside its JSON."""
    return out.with_name(out.name + ".parts")


PARTS_SCHEMA = "xyc.sweep-parts/1"
_INDEX = re.compile(rb'\{"index": (\d+),')
#: The line that opens the points of a gathered ``xyc.sweep/1`` file (one point a line after)
_POINTS_OPEN = ' "points": [\n'


def _line(point: Mapping[str, Any]) -> str:
    """A point as one line of JSON, its index first (what :func:`gather` sorts by)."""
    return json.dumps({"index": point["index"],
                       **{k: v for k, v in point.items() if k != "index"}},
                      default=str) + "\n"


def _digest(point: Mapping[str, Any]) -> int:
    return int.from_bytes(hashlib.blake2b(point_key(point).encode(), digest_size=8).digest(),
                          "little")


def _parts_lines(path: Path) -> Iterator[tuple[int, bytes]]:
    """``(offset, line)`` of every whole line of a parts file after its header (a line cut
    short by a kill is not whole: passed over)."""
    with open(path, "rb") as stream:
        stream.readline()
        while True:
            at = stream.tell()
            line = stream.readline()
            if not line.endswith(b"\n"):
                return
            yield at, line


def _check_header(path: Path, header: Any, base: Mapping[str, object] | None,
                  varied: Sequence[str] | None) -> None:
    if not isinstance(header, dict) or header.get("schema") != PARTS_SCHEMA:
        raise InputError(f"cannot resume from {path}: not an {PARTS_SCHEMA} file")
    check_shape(header, {"schema": str, "base": Each(object), "varied": [str]}, str(path))
    _same_sweep(path, header, base, varied)


def _same_sweep(path: Path, doc: Mapping[str, Any], base: Mapping[str, object] | None,
                varied: Sequence[str] | None) -> None:
    """InputError if ``doc`` (a sweep file or a parts header) was made with another base
    configuration or other varied parameters, naming the first difference."""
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


class Sweep:
    """One run of a sweep over ``plan`` (a sequence of points: :class:`Plan`), results to
    ``out``. Each finished chunk is appended to :func:`parts_path` ``(out)`` (one JSON line a
    point) and nothing of it is kept in memory; at the end (or at an interruption) the
    points are gathered in index order into the ``xyc.sweep/1`` file ``out``, written
    atomically, and the parts file is removed once the sweep is complete. A sweep killed
    before it could gather leaves its parts file: ``resume`` reads it (and ``out``, an
    earlier gathered file) and runs only the points not finished in either. Memory: the
    chunks in flight, and with ``resume`` a digest and an offset per finished point."""

    def __init__(self, base: Mapping[str, object], base_overrides: Mapping[str, object],
                 varied: Sequence[str], plan: Sequence[Point], out: Path,
                 resume: bool = False) -> None:
        self.base, self.base_overrides = dict(base), dict(base_overrides)
        self.varied, self.plan, self.out = list(varied), plan, out
        self.parts = parts_path(out)
        self.counts = dict.fromkeys(FINISHED, 0)
        if isinstance(plan, Plan):
            variants = [variant for variant, _ in plan.blocks]
            cases = plan.cases
        else:
            variants = [p["variant"] for p in plan]
            cases = [p["case"] for p in plan]
        self.header: dict[str, Any] = {
            "schema": SCHEMA, "complete": False, "base": self.base, "varied": self.varied,
            "controllers": sorted(set(variants)), "cases": sorted(set(cases))}
        self.done = np.zeros(len(plan), dtype=bool)
        self._start(resume)

    @property
    def finished(self) -> int:
        """How many points of the plan were finished before this run."""
        return int(np.count_nonzero(self.done))

    def _start(self, resume: bool) -> None:
        """A new parts file holding the plan's points that earlier runs finished."""
        in_doc: dict[str, Point] = {}
        in_parts: dict[int, int] = {}
        if resume and self.out.exists():
            in_doc = read_previous(self.out, self.base, self.varied)
        if resume and self.parts.exists():
            with open(self.parts, "rb") as stream:
                first = stream.readline()
            _check_header(self.parts, load_json(first.decode("utf-8", "replace"),
                                                str(self.parts)), self.base, self.varied)
            for at, line in _parts_lines(self.parts):
                point = load_json(line.decode("utf-8", "replace"), str(self.parts))
                check_shape(point, POINT_SHAPE, str(self.parts))
                if point["status"] in FINISHED:
                    in_parts.setdefault(_digest(point), at)
        tmp = self.parts.with_name(self.parts.name + ".tmp")
        try:
            with open(tmp, "w", encoding="utf-8") as stream, \
                    open(self.parts if in_parts else os.devnull, "rb") as old:
                header = {k: v for k, v in self.header.items() if k != "complete"}
                stream.write(json.dumps({**header, "schema": PARTS_SCHEMA}) + "\n")
                if in_doc or in_parts:
                    for point in self.plan:
                        earlier = in_doc.get(point_key(point))
                        if earlier is None and in_parts:
                            where = in_parts.get(_digest(point))
                            if where is not None:
                                old.seek(where)
                                earlier = json.loads(old.readline())
                        if earlier is not None:
                            self.done[point["index"]] = True
                            self.counts[earlier["status"]] += 1
                            stream.write(_line({**earlier, "index": point["index"]}))
            os.replace(tmp, self.parts)
        except OSError as exc:
            raise InputError(f"cannot write {self.parts}: {exc.strerror or exc}") from None

    def _chunks(self, chunk_size: int
                ) -> Iterator[tuple[dict[str, object], dict[str, object], list[Point]]]:
        todo = np.flatnonzero(~self.done)
        for i in range(0, len(todo), chunk_size):
            yield self.base, self.base_overrides, [self.plan[int(k)]
                                                   for k in todo[i:i + chunk_size]]

    def run(self, executor: Executor, chunk_size: int = 32,
            progress: Callable[[int], None] | None = None) -> Summary:
        """Run the points not finished before; the summary of the whole sweep."""
        self.gather(complete=False)
        complete = False
        try:
            with open(self.parts, "a", encoding="utf-8") as stream, \
                    StopAfterChunk() as stop:
                for _, finished in executor.run(run_chunk_lines, self._chunks(chunk_size)):
                    for status, _ in finished:
                        self.counts[status] += 1
                    stream.write("".join(line for _, line in finished))
                    stream.flush()
                    if progress is not None:
                        progress(len(finished))
                    stop.check()
            complete = True
        except OSError as exc:
            raise InputError(f"cannot write {self.parts}: {exc.strerror or exc}") from None
        finally:
            executor.close()
            self.gather(complete)
        self.parts.unlink(missing_ok=True)
        return Summary(self.out, len(self.plan), dict(self.counts))

    def gather(self, complete: bool) -> None:
        """Write ``out`` from the parts file: its header, then every point in index order,
        one a line; atomically (a reader or an interruption never sees half a file)."""
        index: list[int] = []
        offset: list[int] = []
        for at, line in _parts_lines(self.parts):
            found = _INDEX.match(line)
            index.append(int(found.group(1)) if found else int(json.loads(line)["index"]))
            offset.append(at)
        order = np.argsort(np.asarray(index, dtype=np.int64), kind="stable")
        head = json.dumps({**self.header, "complete": complete}, indent=1)
        tmp = self.out.with_name(self.out.name + ".tmp")
        try:
            with open(tmp, "w", encoding="utf-8") as stream, open(self.parts, "rb") as parts:
                stream.write(head[:-2] + ",\n" + _POINTS_OPEN)
                for n, k in enumerate(order.tolist()):
                    parts.seek(offset[k])
                    text = parts.readline().decode("utf-8").rstrip("\n")
                    stream.write(text + (",\n" if n + 1 < len(order) else "\n"))
                stream.write(" ]\n}\n")
            os.replace(tmp, self.out)
        except OSError as exc:
            raise InputError(f"cannot write {self.out}: {exc.strerror or exc}") from None


@dataclass
class Summary:
    """What a sweep's run left: its file, its points and how many ended in each status."""

    path: Path
    total: int
    counts: dict[str, int]

    def points(self) -> Iterator[Point]:
        """The points of the sweep's file, in index order (:func:`read_points`)."""
        return read_points(self.path)


def read_points(path: Path) -> Iterator[Point]:
    """The points of an ``xyc.sweep/1`` file one at a time: read a line at a time from a
    file a sweep gathered (one point a line), else from the whole document."""
    with open(path, encoding="utf-8") as stream:
        for line in stream:
            if line == _POINTS_OPEN:
                for item in stream:
                    if item.startswith(" ]"):
                        return
                    yield json.loads(item.rstrip().rstrip(","))
                return
    doc = load_json(read_text(path, "sweep file", SWEEP_LIMIT_BYTES), f"sweep file {path}")
    yield from doc["points"]


def run_sweep(base: Mapping[str, object], base_overrides: Mapping[str, object],
              varied: Sequence[str], all_points: Sequence[Point], executor: Executor,
              out: Path, resume: bool = False, chunk_size: int = 32,
              progress: Callable[[int], None] | None = None) -> Summary:
    """Run a sweep (:class:`Sweep`): the points not finished before when ``resume``."""
    return Sweep(base, base_overrides, varied, all_points, out, resume).run(
        executor, chunk_size, progress)


def summary_rows(varied: Sequence[str], points: Iterable[Mapping[str, Any]]
                 ) -> Iterator[dict[str, object]]:
    """One flat row per point (the CSV)."""
    for p in points:
        row: dict[str, object] = {"index": p["index"], "variant": p["variant"],
                                  "controller": p["controller"], "case": p["case"]}
        if "preset" in p:
            row["preset"] = p["preset"]
        row.update({name: p["coordinates"].get(name) for name in varied})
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


def plotted(point: Mapping[str, Any]) -> Point:
    """What :func:`~.plots.plot_sweep` reads of a point (its place, status and the figures
    drawn), so that a large sweep's points are held small while its figures are drawn."""
    slim: Point = {k: point[k] for k in ("index", "variant", "controller", "case",
                                         "coordinates", "status", "preset") if k in point}
    metrics = point.get("metrics")
    slim["metrics"] = None if metrics is None else {
        k: metrics[k] for k in ("contour_error_um", "force_n") if k in metrics}
    return slim


def write_csv(path: Path, varied: Sequence[str], points: Iterable[Mapping[str, Any]]) -> None:
    """The points' rows (:func:`summary_rows`) as CSV, a row at a time."""
    import csv

    rows = summary_rows(varied, points)
    try:
        with open(path, "w", newline="", encoding="utf-8") as stream:
            first = next(rows, None)
            writer = csv.DictWriter(stream, fieldnames=list(first) if first else ["index"])
            writer.writeheader()
            if first is not None:
                writer.writerow(first)
                writer.writerows(rows)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None
