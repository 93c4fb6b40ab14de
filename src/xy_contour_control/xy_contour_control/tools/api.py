"""The Python API: what each ``xyc`` verb does, one call each (the command line calls these).

    >>> import xy_contour_control as xyc
    >>> run = xyc.simulate(controller="M3", case="1", duration=0.5,
    ...                    overrides={"experiment.window_start_s": 0.1})
    >>> run.metrics.eps_true_rms_um          # a figure, typed
    >>> run.metrics["contour_error_um"]      # the xyc.metrics/1 object, as xyc sim --json
    >>> xyc.sweep(vary={"plant.y.mass_kg": "2:6:5"}, controllers=("M2", "M3")).frame()

A configuration is built by :func:`configure` (a params file, the experiment's options,
dotted-name ``overrides``, a preset's point); every other call takes one (``config=``) or
the same keywords. Results are typed objects (:class:`Metrics`, :class:`Run`,
:class:`SweepResult`, :class:`TuneResult`, :class:`Calibration`); tables come as pandas
DataFrames (``frame()``) and a grid sweep also as an xarray Dataset (``dataset()``).
pandas and xarray are imported only when a table is asked for. Errors are the project's
exceptions (:mod:`xy_interfaces_py.errors`), each with the exit code ``xyc`` gives it.
Units are SI inside (trace columns in m, m/s, N: ``Run.units``); the figures are in um and N,
as their names say.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from xy_interfaces_py.config import CASES, CONTROLLERS, PARAMETERS, ExperimentConfig, load_config
from xy_interfaces_py.errors import InputError, XycError

if TYPE_CHECKING:  # (imported when a table is asked for: pandas takes 0.3 s and 55 MB)
    import pandas as pd
    import xarray as xr

    from ..core.trace import Trace
    from .scoring import Scored

Overrides = Mapping[str, object]


# ---------------------------------------------------------------------------------------------
# configurations


def configure(params: str | Path | None = None, *, controller: str | None = None,
              case: str | int | None = None, trajectory: str | None = None,
              duration: float | None = None, overrides: Overrides | None = None,
              preset: str | None = None, at: object = None, gate: bool = True
              ) -> ExperimentConfig:
    """A checked configuration: the defaults, overlaid by the params file ``params``, by the
    experiment's options (``controller`` M1/M2/M3, ``case`` 0/1/2, ``trajectory``,
    ``duration`` [s]), by ``overrides`` (dotted names: ``{"plant.y.mass_kg": 5.0}``) and by the
    point ``at`` of the robustness preset ``preset`` (``xyc sweep --preset``; ``at`` is its
    axis value, e.g. ``preset="y-mass", at=1.2``). ``gate`` False: not refused by the CEAM
    stability gate (to analyse an unstable one)."""
    values: dict[str, object] = dict(overrides or {})
    for value, name in ((controller, "experiment.controller"), (case, "experiment.case"),
                        (trajectory, "experiment.trajectory"),
                        (duration, "experiment.duration_s")):
        if value is not None:
            values[name] = str(value) if name == "experiment.case" else value
    if preset is not None:
        values.update(_preset_values(load_config(params, values), preset, at))
    if not gate:
        return load_config(params, values)
    from ..core.experiment import load_experiment

    return load_experiment(params, values)


def _preset_values(base: ExperimentConfig, name: str, at: object) -> dict[str, object]:
    from .presets import preset as find

    chosen = find(name)
    variant = base.experiment.controller
    sets = chosen.sets(base, variant)
    for coordinates, parameters in sets:
        if at in coordinates.values():
            return dict(parameters)
    shown = ", ".join(str(next(iter(c.values()))) for c, _ in sets)
    raise InputError(f"preset {name}: {at!r} is not one of its points ({chosen.axis}: {shown})")


def _config(config: ExperimentConfig | None, kwargs: Mapping[str, Any],
            gate: bool = True) -> ExperimentConfig:
    """``config``, or :func:`configure` of the keywords (not both)."""
    if config is not None:
        if kwargs:
            raise InputError(f"give either config= or {', '.join(sorted(kwargs))}, not both")
        return config
    return configure(gate=gate, **kwargs)


# ---------------------------------------------------------------------------------------------
# results


def _figure(name: str, doc: str) -> Any:
    def get(self: Metrics) -> float | None:
        return self.figures[name]

    return property(get, doc=doc)


@dataclass(frozen=True)
class Metrics:
    """A run's metrics: ``document`` is the ``xyc.metrics/1`` object (``xyc sim --json``),
    indexable as it (``metrics["contour_error_um"]``); the figures are attributes; ``str``
    is what ``xyc sim`` prints."""

    document: Mapping[str, Any]

    eps_est_rms_um = _figure("eps_est_rms_um", "rms of the estimated contour error (4) [um]")
    eps_est_max_um = _figure("eps_est_max_um", "max |estimated contour error| [um]")
    eps_true_rms_um = _figure("eps_true_rms_um", "rms of the true contour error [um]")
    eps_true_max_um = _figure("eps_true_max_um", "max |true contour error| [um]")
    ex_rms_um = _figure("ex_rms_um", "rms of the X axis error [um]")
    ey_rms_um = _figure("ey_rms_um", "rms of the Y axis error [um]")
    fx_rms_n = _figure("fx_rms_n", "rms of the X force command [N]")
    fy_rms_n = _figure("fy_rms_n", "rms of the Y force command [N]")
    fx_change_rms_n = _figure("fx_change_rms_n", "rms of the X command's change a step [N]")
    fy_change_rms_n = _figure("fy_change_rms_n", "rms of the Y command's change a step [N]")

    def __getitem__(self, key: str) -> Any:
        return self.document[key]

    def __str__(self) -> str:
        from .report import format_metrics

        return format_metrics(dict(self.document))

    @property
    def status(self) -> str:
        return str(self.document.get("status", "complete"))

    @property
    def figures(self) -> dict[str, float | None]:
        """The figures by their flat names (:data:`.sweep.FIGURES`)."""
        from .sweep import figures

        return figures(self.document)

    def flat(self) -> dict[str, object]:
        """Every figure of the document by its dotted path (``contour_error_um.true.rms``):
        a sweep's table columns."""
        return dict(_flat_metrics(self.document))

    def series(self) -> pd.Series:
        """:meth:`flat` as a pandas Series."""
        import pandas as pd

        return pd.Series(self.flat(), dtype=object)


#: The metrics object's parts that are figures (the rest says what was run).
_FIGURE_SECTIONS = ("contour_error_um", "axis_error_um", "force_n", "realtime")


def _flat_metrics(document: Mapping[str, Any] | None) -> Iterator[tuple[str, object]]:
    def walk(value: Any, prefix: str) -> Iterator[tuple[str, object]]:
        if isinstance(value, Mapping):
            for key, item in value.items():
                yield from walk(item, f"{prefix}.{key}")
        elif not isinstance(value, (list, tuple)):
            yield prefix, value

    for section in _FIGURE_SECTIONS:
        if document and section in document:
            yield from walk(document[section], section)


def trace_units(controller: str) -> dict[str, str]:
    """The unit of every trace column (the ``--trace`` CSV's and :meth:`Run.frame`'s); the
    controller state's depend on the controller (M3: the LESO's z1, z2, z3; M1/M2: the
    filtered velocity, the velocity-PI integrator, the velocity reference)."""
    state = ("m", "m/s", "m/s^2") if controller == "M3" else ("m/s", "N", "m/s")
    units = {"t": "s", "theta": "rad", "eps_est": "m", "eps_true": "m"}
    for axis in ("x", "y"):
        units.update({f"ref_{axis}": "m", f"ref_v{axis}": "m/s", f"ref_a{axis}": "m/s^2",
                      f"meas_{axis}": "m", f"true_{axis}": "m", f"vel_{axis}": "m/s",
                      f"cmd_{axis}": "N", f"comp_{axis}_p": "m", f"comp_{axis}_v": "m/s",
                      f"comp_{axis}_a": "m/s^2", f"{axis}_force_n": "N", f"{axis}_load_n": "N",
                      f"{axis}_added_mass_kg": "kg", f"{axis}_friction_n": "N",
                      f"{axis}_disturbance_mps2": "m/s^2"})
        units.update({f"{axis}_state{i}": unit for i, unit in enumerate(state)})
    return units


def trace_frame(trace: Trace) -> pd.DataFrame:
    """A trace as a DataFrame: one row a step (index ``step``), the trace format's columns
    and ``eps_true``, SI units in ``frame.attrs["units"]``."""
    import pandas as pd

    from ..core.trace import TRACE_COLUMNS

    data = {name: trace.data[name] for name in TRACE_COLUMNS}
    data["eps_true"] = trace.true_contour_error()
    frame = pd.DataFrame(data, copy=False)
    frame.index.name = "step"
    frame.attrs["units"] = trace_units(trace.config.experiment.controller)
    return frame


@dataclass
class Run:
    """One run: its configuration, metrics and (where kept) trace; ``bag`` where it was
    recorded (a graph run, a scored bag); ``status`` and ``reason`` as the scorer gives them."""

    config: ExperimentConfig
    metrics: Metrics
    trace: Trace | None = None
    bag: Path | None = None
    status: str = "complete"
    reason: str = ""
    scored: Scored | None = field(default=None, repr=False)

    @property
    def units(self) -> dict[str, str]:
        return trace_units(self.config.experiment.controller)

    def frame(self) -> pd.DataFrame:
        """The trace as a DataFrame (:func:`trace_frame`)."""
        if self.trace is None:
            raise InputError("this run kept no trace: simulate(..., trace=True)")
        return trace_frame(self.trace)

    def write_trace(self, path: str | Path) -> None:
        """The trace as the ``--trace`` CSV."""
        if self.trace is None:
            raise InputError("this run kept no trace: simulate(..., trace=True)")
        self.trace.write(str(path))


# ---------------------------------------------------------------------------------------------
# offline runs


def simulate(config: ExperimentConfig | None = None, *, engine: str = "fast",
             trace: bool = False, progress: Callable[[int, int], None] | None = None,
             **configure_kwargs: Any) -> Run:
    """``xyc sim``: one run offline (``engine`` fast or reference: the same bits). ``trace``
    True keeps every signal (:meth:`Run.frame`); else the fast engine keeps what the metrics
    need. The configuration: ``config``, or :func:`configure`'s keywords."""
    from ..core.simulator import simulate as run

    chosen = _config(config, configure_kwargs)
    done = run(chosen, progress, engine, full=trace)
    return Run(chosen, Metrics(done.metrics()), done if trace or engine == "reference"
               else None)


def table3(config: ExperimentConfig | None = None, *, engine: str = "fast",
           progress: Callable[[str], Callable[[int, int], None] | None] | None = None,
           **configure_kwargs: Any) -> pd.DataFrame:
    """``xyc table3``: M1, M2, M3 x Cases 0, 1, 2 on the clover, beside the paper's Table 3:
    one row a run (``controller``, ``case``, the figures, ``paper_eps_max_um``,
    ``paper_eps_rms_um``); ``frame.attrs["metrics"]`` holds the metrics objects."""
    import pandas as pd

    from .report import PAPER_TABLE3

    runs = table3_runs(config, engine=engine, progress=progress, **configure_kwargs)
    rows = []
    for run in runs:
        exp = run.config.experiment
        paper_max, paper_rms = PAPER_TABLE3[exp.controller][exp.case]
        rows.append({"controller": exp.controller, "case": exp.case, **run.metrics.figures,
                     "paper_eps_max_um": paper_max, "paper_eps_rms_um": paper_rms})
    frame = pd.DataFrame(rows)
    frame.attrs["metrics"] = [dict(run.metrics.document) for run in runs]
    return frame


def table3_runs(config: ExperimentConfig | None = None, *, engine: str = "fast",
                progress: Callable[[str], Callable[[int, int], None] | None] | None = None,
                **configure_kwargs: Any) -> list[Run]:
    """The nine runs of :func:`table3` (cases outer, controllers inner)."""
    base = dict(_config(config, configure_kwargs, gate=False).values)
    runs = []
    from .report import PAPER_CONTROLLERS

    for case in CASES:
        for controller in PAPER_CONTROLLERS:
            chosen = configure(overrides={**base, "experiment.controller": controller,
                                          "experiment.case": case,
                                          "experiment.trajectory": "clover"})
            runs.append(simulate(chosen, engine=engine, progress=progress(
                f"table3 {controller} case {case}") if progress else None))
    return runs


# ---------------------------------------------------------------------------------------------
# sweeps


@dataclass
class SweepResult:
    """A finished (or interrupted) sweep: its ``xyc.sweep/1`` file ``path``, the varied names,
    the number of points and how many ended in each status. ``frame()``: one row a point;
    ``dataset()``: a grid's points on its axes."""

    path: Path
    varied: list[str]
    total: int
    counts: dict[str, int]
    grid: bool
    _frame: pd.DataFrame | None = field(default=None, repr=False)

    def points(self) -> Iterator[dict[str, Any]]:
        """The points of the file, in index order, as ``xyc sweep --json`` holds them."""
        if self._frame is not None and not self.path.exists():
            raise InputError("the sweep's file was temporary: sweep(..., out=PATH) keeps it")
        from .sweep import read_points

        return read_points(self.path)

    def frame(self) -> pd.DataFrame:
        """One row a point: ``index``, ``variant``, ``controller``, ``case`` (``preset``), the
        parameters it sets (by their dotted names), ``status``, ``reason``, ``stable`` and
        every figure of its metrics by its dotted path (``contour_error_um.true.rms``, in the
        units of its section's name; empty where the point did not run)."""
        if self._frame is None:
            self._frame = sweep_frame(self.points())
        return self._frame

    def dataset(self) -> xr.Dataset:
        """A grid sweep as an xarray Dataset: one dimension per varied parameter, plus
        ``variant`` and ``case``; a variable per figure, and ``status``."""
        if not self.grid:
            raise InputError("a Dataset needs a grid sweep (vary=...); frame() holds any "
                             "sweep")
        frame = self.frame()
        keep = [c for c in frame.columns if c not in ("index", "controller", "reason",
                                                      "preset", "stable")]
        return frame[keep].set_index([*self.varied, "variant", "case"]).to_xarray()

    def to_parquet(self, path: str | Path) -> Path:
        """:meth:`frame` as a parquet file (needs pyarrow)."""
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise InputError("to_parquet needs pyarrow, which is not installed "
                             "(pip install pyarrow)") from None
        self.frame().to_parquet(path)
        return Path(path)


def sweep_frame(points: Iterator[Mapping[str, Any]] | Sequence[Mapping[str, Any]]
                ) -> pd.DataFrame:
    """The table of :meth:`SweepResult.frame` from an ``xyc.sweep/1`` file's points."""
    import pandas as pd

    rows = []
    for p in points:
        row: dict[str, object] = {"index": p["index"], "variant": p["variant"],
                                  "controller": p["controller"], "case": p["case"]}
        if "preset" in p:
            row["preset"] = p["preset"]
        row.update(p["coordinates"])
        row.update((k, v) for k, v in p["parameters"].items() if k not in row)
        row.update(status=p["status"], reason=p.get("reason", ""), stable=p.get("stable"))
        row.update(_flat_metrics(p.get("metrics")))
        rows.append(row)
    return pd.DataFrame(rows)


def _executor(workers: int | None, client: Any, scheduler: str | None,
              connect_timeout_s: float) -> Any:
    from .executors import DaskExecutor, executor_for

    if client is not None:
        return DaskExecutor.of(client)
    return executor_for(scheduler, workers, connect_timeout_s)


def _grid_axes(vary: Mapping[str, object]) -> list[tuple[str, list[object]]]:
    """``vary``'s axes: a value ``"START:STOP:N"`` or a sequence of values, checked as
    ``--vary`` checks them."""
    from .sweep import parse_vary, yaml_value

    axes = []
    for name, values in vary.items():
        if isinstance(values, str):
            text = values
        elif isinstance(values, Sequence):
            text = ",".join(yaml_value(v) for v in values)
        else:
            raise InputError(f"vary {name}: expected 'START:STOP:N' or a list of values, got "
                             f"{values!r}")
        axes.append(parse_vary(f"{name}={text}"))
    return axes


def parse_ranges(ranges: Mapping[str, Sequence[float] | str]
                 ) -> list[tuple[str, float, float]]:
    """``{NAME: (LOW, HIGH)}`` or ``{NAME: "LOW:HIGH"}`` checked as ``--range`` is."""
    from .sweep import parse_range, yaml_value

    out = []
    for name, bounds in ranges.items():
        if isinstance(bounds, str):  # (LOW:HIGH, as --range takes it)
            text = bounds
        elif isinstance(bounds, Sequence) and len(bounds) == 2:
            text = ":".join(yaml_value(float(v)) for v in bounds)
        else:
            raise InputError(f"ranges {name}: expected (LOW, HIGH), got {bounds!r}")
        out.append(parse_range(f"{name}={text}"))
    return out


def choices(given: str | Sequence[str] | None, allowed: Sequence[str], what: str
             ) -> list[str] | None:
    if given is None:
        return None
    items = [v.strip() for v in given.split(",")] if isinstance(given, str) else [
        str(v) for v in given]
    bad = [v for v in items if v not in allowed]
    if bad or not items:
        raise InputError(f"{what} expects a list of {', '.join(allowed)}, got {given!r}")
    return items


def _preset_plan(name: str, base: ExperimentConfig, variants: list[str] | None,
                 cases: list[str] | None) -> tuple[list[dict[str, Any]], list[str]]:
    """The points of one preset or of ``all`` (``controllers``/``cases`` narrow them)."""
    from functools import partial

    from . import sweep as sweeps
    from .presets import PRESETS, preset

    if name != "all":
        preset(name)  # an unknown name is refused with the list of presets
    names = list(PRESETS) if name == "all" else [name]
    points: list[dict[str, Any]] = []
    for key in names:
        p = PRESETS[key]
        chosen = [v for v in p.variants if variants is None or v in variants]
        these = sweeps.points(chosen, p.cases if key == "cases" or cases is None else cases,
                              partial(p.sets, base), preset=key)
        for point in these:
            point["index"] = len(points)
            points.append(point)
    if not points:
        raise InputError(f"preset {name} has no point for the controllers "
                         f"{','.join(variants or [])}")
    return points, [PRESETS[k].axis for k in names]


@dataclass
class SweepPlan:
    """What a sweep will run: its base, points and axes (:func:`plan_sweep`)."""

    base: ExperimentConfig
    points: Sequence[dict[str, Any]]
    varied: list[str]
    parameter_sets: int
    grid: bool


def plan_sweep(config: ExperimentConfig | None = None, *,
               vary: Mapping[str, object] | None = None, sample: int | None = None,
               ranges: Mapping[str, Sequence[float] | str] | None = None, method: str = "lhs",
               seed: int = 0, preset: str | None = None,
               controllers: str | Sequence[str] | None = None,
               cases: str | Sequence[str] | None = None, out: str | Path | None = None,
               **configure_kwargs: Any) -> SweepPlan:
    """The points of a sweep, made lazily (a grid or a sample is never held whole)."""
    from . import sweep as sweeps

    chosen = [bool(vary), bool(ranges) or sample is not None, preset is not None]
    if sum(chosen) > 1:
        raise InputError("vary (a grid), ranges with sample (a sample) and preset do not mix: "
                         "choose one")
    if ranges and sample is None:
        raise InputError("ranges need sample=N")
    if sample is not None and not ranges:
        raise InputError("sample=N needs ranges (NAME=LOW:HIGH)")
    # the base must load (its points are gated one by one); controllers and cases are lists
    base = _config(config, configure_kwargs, gate=False)
    variants = choices(controllers, tuple(sweeps.VARIANTS), "controllers")
    case_list = choices(cases, CASES, "cases")
    folder = Path(out).parent if out is not None else Path(tempfile.gettempdir())
    if preset is not None:
        points, varied = _preset_plan(preset, base, variants, case_list)
        n_sets = len({repr(sorted(p["coordinates"].items())) for p in points})
        return SweepPlan(base, points, varied, n_sets, False)
    per_set = len(variants or ["M3"]) * len(case_list or ["0"])
    sets: Any
    if sample is not None:
        parsed = parse_ranges(ranges or {})
        sweeps.check_size(sample * per_set, folder)
        sets = sweeps.SampleSets(parsed, sample, seed, method)
        varied = [name for name, _, _ in parsed]
    else:
        axes = _grid_axes(vary or {})
        sweeps.check_size(math.prod(len(values) for _, values in axes) * per_set, folder)
        sets, varied = sweeps.GridSets(axes), [name for name, _ in axes]
    plan = sweeps.Plan(variants or ["M3"], case_list or ["0"], lambda variant: sets)
    return SweepPlan(base, plan, varied, len(sets), sample is None)


def sweep(config: ExperimentConfig | None = None, *,
          vary: Mapping[str, object] | None = None, sample: int | None = None,
          ranges: Mapping[str, Sequence[float] | str] | None = None, method: str = "lhs",
          seed: int = 0, preset: str | None = None,
          controllers: str | Sequence[str] | None = None,
          cases: str | Sequence[str] | None = None, out: str | Path | None = None,
          resume: bool = False, workers: int | None = None, client: Any = None,
          scheduler: str | None = None, connect_timeout_s: float = 10.0, chunk: int = 32,
          verbose: bool = False, **configure_kwargs: Any) -> SweepResult:
    """``xyc sweep``: many offline runs over a grid (``vary={"plant.y.mass_kg": "2:6:5"}`` or
    lists of values), a sample (``sample=N``, ``ranges={NAME: (LOW, HIGH)}``, ``method`` lhs
    or random, ``seed``) or a robustness ``preset``, for each of ``controllers`` (M1, M2,
    M3, M3-tracking; default M3) and ``cases`` (default 0). Runs on ``workers`` local
    processes (default one per core; 1: in this process), a Dask ``client`` passed in, or
    the Dask ``scheduler`` at an address. Results go to the ``xyc.sweep/1`` file ``out``
    (``resume`` finishes it); without ``out`` to a temporary file, read into the result's
    table and removed. ``verbose``: say what it runs and its progress on stderr."""
    from . import sweep as sweeps

    if out is not None:
        make_parent(out)
        check_writable(out)
        target = Path(out)
        if not resume and target.exists():
            raise InputError(f"{target} exists: resume=True finishes it, or choose another "
                             "file")
    plan = plan_sweep(config, vary=vary, sample=sample, ranges=ranges, method=method,
                      seed=seed, preset=preset, controllers=controllers, cases=cases, out=out,
                      **configure_kwargs)
    with tempfile.TemporaryDirectory(prefix="xyc-sweep-") as scratch:
        path = Path(out) if out is not None else Path(scratch) / "sweep.json"
        defaults = PARAMETERS.defaults()
        base_overrides = {k: v for k, v in plan.base.values.items() if defaults.get(k) != v}
        study = sweeps.Sweep(dict(plan.base.values), base_overrides, plan.varied, plan.points,
                             path, resume)
        executor = _executor(workers, client, scheduler, connect_timeout_s)
        if verbose:
            where = (f"on the Dask cluster at {executor.address}" if hasattr(
                executor, "address") else f"{workers or os.cpu_count()} local worker(s)")
            n_controllers, n_cases = (len(study.header[k]) for k in ("controllers", "cases"))
            print(f"sweep: {len(plan.points)} points ({n_controllers} controller(s) x "
                  f"{n_cases} case(s) x {plan.parameter_sets} parameter set(s)), "
                  f"{study.finished} already done, {where}", file=sys.stderr)
        progress = sweeps.Progress(len(plan.points), study.finished) if verbose else None
        summary = study.run(executor, chunk, progress)
        result = SweepResult(path, plan.varied, summary.total, summary.counts, plan.grid)
        if out is None:  # (the file goes with its folder: the table is read now)
            result.frame()
    return result


# ---------------------------------------------------------------------------------------------
# tuning and calibration


@dataclass
class _Searched:
    """What a search (:func:`tune`, :func:`calibrate`) leaves: the best knob values (by
    label), the parameters they set, the configuration they make, the objective before and
    after, and how the search went."""

    controller: str
    cases: list[str]
    knobs: dict[str, float]
    parameters: dict[str, object]
    config: ExperimentConfig
    objective: float
    start_objective: float
    evaluations: int
    generations: int
    wall_s: float
    stopped_by: str

    def write(self, path: str | Path) -> Path:
        """The configuration as a params file every entry point reads."""
        write_params(path, self.config)
        return Path(path)


@dataclass
class TuneResult(_Searched):
    """``xyc tune``: the search (:class:`_Searched`) and per case the start's and the tuned
    gains' runs (``runs``: ``start`` and ``tuned``, sweep points)."""

    runs: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    settings: dict[str, object] = field(default_factory=dict)

    def frame(self) -> pd.DataFrame:
        """Per case, the start's and the tuned gains' figures (one row a case and run)."""
        return _runs_frame(self.runs)

    def document(self) -> dict[str, Any]:
        """The ``xyc.tune/1`` object (``xyc tune --json``)."""
        return {"schema": "xyc.tune/1", "controller": self.controller, "cases": self.cases,
                **self.settings, "knobs": self.knobs, "parameters": self.parameters,
                "objective_value": self.objective,
                "start_objective_value": self.start_objective,
                "evaluations": self.evaluations, "wall_s": self.wall_s,
                "stopped_by": self.stopped_by, "runs": self.runs}


def _runs_frame(runs: Mapping[str, Sequence[Mapping[str, Any]]]) -> pd.DataFrame:
    import pandas as pd

    rows = []
    for which, points in runs.items():
        for p in points:
            rows.append({"run": which, "case": p["case"], "status": p["status"],
                         **dict(_flat_metrics(p.get("metrics")))})
    return pd.DataFrame(rows)


def _tune_progress(generation: int, best: float, elapsed: float) -> None:
    print(f"tune: generation {generation}, best {best:.4f}, {elapsed:.0f} s",
          file=sys.stderr, flush=True)


def _optimise(objective: Any, base: ExperimentConfig, workers: int | None, client: Any,
              scheduler: str | None, connect_timeout_s: float, seed: int, population: int,
              generations: int, time_budget_s: float, verbose: bool) -> Any:
    from .executors import mapper
    from .tune import tune as evolve

    executor = _executor(workers, client, scheduler, connect_timeout_s)
    try:
        return evolve(objective, base, mapper(executor), seed, population, generations,
                      time_budget_s, _tune_progress if verbose else None)
    finally:
        executor.close()


def tune(config: ExperimentConfig | None = None, *, controller: str = "M3",
         cases: str | Sequence[str] = ("0", "1", "2"), objective: str = "true_rms",
         combine: str = "worst", noise_weight: float = 0.0, time_budget_s: float = 600.0,
         generations: int = 30, population: int = 6, seed: int = 0,
         workers: int | None = None, client: Any = None, scheduler: str | None = None,
         connect_timeout_s: float = 10.0, verbose: bool = False,
         **configure_kwargs: Any) -> TuneResult:
    """``xyc tune``: the gains of ``controller`` that minimise ``objective`` (true_rms,
    est_rms, true_max, est_max) over ``cases`` (``combine`` worst or mean), plus
    ``noise_weight`` um per N of force change rms, by differential evolution within
    ``time_budget_s`` and ``generations``. The start must pass every rule."""
    from .tune import KNOBS, Objective

    if controller not in CONTROLLERS:
        raise InputError(f"controller expects one of {', '.join(CONTROLLERS)}, got "
                         f"{controller!r}")
    if not KNOBS.get(controller):
        raise InputError(f"{controller} has no tuning knobs (its ControllerKind.knobs)")
    base = _config(config, {**configure_kwargs, "controller": controller}
                   if config is None else configure_kwargs)
    case_list = choices(cases, CASES, "cases") or []
    goal = Objective(dict(base.values), controller, tuple(case_list), objective, combine,
                     noise_weight)
    found = _optimise(goal, base, workers, client, scheduler, connect_timeout_s, seed,
                      population, generations, time_budget_s, verbose)
    labels = [k.label for k, _ in KNOBS[controller]]
    from ..core.experiment import load_experiment

    tuned = load_experiment(None, {**base.values, **found.parameters})
    runs = {"start": goal.case_scores({}), "tuned": goal.case_scores(found.parameters)}
    return TuneResult(controller, case_list, dict(zip(labels, found.x)), found.parameters,
                      tuned, found.objective, found.start_objective, found.evaluations,
                      found.generations, found.wall_s, found.stopped_by, runs,
                      {"objective": objective, "combine": combine,
                       "noise_weight": noise_weight})


@dataclass
class Calibration(_Searched):
    """``xyc tune --fit``: the search (:class:`_Searched`; its knobs are the fitted
    parameters), the targets ``fit``, and what the calibrated plant predicts for every
    controller and case beside Table 3 (``predictions``)."""

    fit: dict[str, float] = field(default_factory=dict)
    predictions: list[dict[str, Any]] = field(default_factory=list)

    def frame(self) -> pd.DataFrame:
        """The predictions, one row a controller and case."""
        import pandas as pd

        return pd.DataFrame(self.predictions)

    def document(self) -> dict[str, Any]:
        """The ``xyc.calibration/1`` object (``xyc tune --fit ... --json``)."""
        return {"schema": "xyc.calibration/1", "controller": self.controller,
                "fit": self.fit, "parameters": self.parameters,
                "predictions": self.predictions}


def calibrate(config: ExperimentConfig | None = None, *, fit: Mapping[str, object],
              free: Mapping[str, Sequence[float] | str], controller: str = "M3",
              cases: str | Sequence[str] = ("0", "1", "2"), time_budget_s: float = 600.0,
              generations: int = 30, population: int = 6, seed: int = 0,
              workers: int | None = None, client: Any = None, scheduler: str | None = None,
              connect_timeout_s: float = 10.0, verbose: bool = False,
              **configure_kwargs: Any) -> Calibration:
    """``xyc tune --fit``: the ``free`` plant or disturbance parameters (``{NAME: (LOW,
    HIGH)}``) that make the figures ``fit`` (``{"eps_est_rms_um": 7.45}``, names of
    :data:`.sweep.FIGURES`) of ``controller``'s runs over ``cases`` match; then every
    controller and case run on the calibrated plant."""
    from . import sweep as sweeps
    from .tune import Objective

    targets = fit_targets(fit)
    bounds = tuple(parse_ranges(free))
    if not targets or not bounds:
        raise InputError("a calibration needs both fit={FIGURE: VALUE} and free={NAME: "
                         "(LOW, HIGH)}")
    base = _config(config, {**configure_kwargs, "controller": controller}
                   if config is None else configure_kwargs)
    case_list = choices(cases, CASES, "cases") or []
    goal = Objective(dict(base.values), controller, tuple(case_list), fit=targets,
                     free=bounds)
    found = _optimise(goal, base, workers, client, scheduler, connect_timeout_s, seed,
                      population, generations, time_budget_s, verbose)
    values = {**base.values, **found.parameters}
    from .report import PAPER_CONTROLLERS

    points = sweeps.points(list(PAPER_CONTROLLERS), list(CASES), lambda variant: [({}, {})])
    executor = _executor(workers, client, scheduler, connect_timeout_s)
    results: dict[int, dict[str, Any]] = {}
    try:
        for _, chunk in executor.run(sweeps.run_chunk, [(values, [p]) for p in points]):
            for r in chunk:
                results[r["index"]] = r
    finally:
        executor.close()
    from .report import PAPER_TABLE3

    rows = []
    for p in points:
        r = results[p["index"]]
        paper_max, paper_rms = PAPER_TABLE3[p["controller"]][p["case"]]
        rows.append({"controller": p["controller"], "case": p["case"], "status": r["status"],
                     **sweeps.figures(r.get("metrics")), "paper_eps_max_um": paper_max,
                     "paper_eps_rms_um": paper_rms})
    return Calibration(controller, case_list,
                       dict(zip((name for name, _, _ in bounds), found.x)), found.parameters,
                       load_config(None, values), found.objective, found.start_objective,
                       found.evaluations, found.generations, found.wall_s, found.stopped_by,
                       fit=dict(targets), predictions=rows)


def fit_targets(fit: Mapping[str, object]) -> tuple[tuple[str, float], ...]:
    """``{FIGURE: VALUE}`` checked: a known figure, a finite target above zero."""
    from .sweep import FIGURES

    out = []
    for name, value in fit.items():
        if name not in FIGURES:
            raise InputError(f"fit expects FIGURE=VALUE with FIGURE one of "
                             f"{', '.join(FIGURES)}, got {name!r}")
        try:
            number = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise InputError(f"fit {name}: {value!r} is not a number") from None
        if not (number > 0 and math.isfinite(number)):
            raise InputError(f"fit {name}={value!r}: the target must be a finite number > 0")
        out.append((name, number))
    return tuple(out)


# ---------------------------------------------------------------------------------------------
# the graph, bags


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
                         "choose another bag")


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


def default_bag(config: ExperimentConfig) -> Path:
    """``runs/<date>_<time>_<controller>_case<case>``."""
    stamp = time.strftime("%Y%m%d_%H%M%S")
    exp = config.experiment
    return Path("runs") / f"{stamp}_{exp.controller}_case{exp.case}"


def run_graph(config: ExperimentConfig | None = None, *, bag: str | Path | None = None,
              single_process: bool = False, domain_id: int | None = None,
              graph: Mapping[str, object] | None = None, bounded: bool = False,
              verbose: bool = True, **configure_kwargs: Any) -> Run:
    """``xyc graph``: the experiment as the ROS 2 node graph (one process per node, or every
    node in this process), recorded to the bag ``bag`` (default :func:`default_bag`) and
    scored. ``graph``: the nodes' ``graph.*`` parameters (``graph.timeout_s``,
    ``graph.realtime_rate_hz``, ``graph.live_view_port``...). A run that ends otherwise than
    complete raises :class:`xy_graph.ros.launcher.RunFailed` (the bag holds it up to its
    end: :func:`score` reads it). ``bounded``: this process is the program and ends after
    the run."""
    from xy_graph.core.environment import check_ros_environment, ensure_ros_environment
    from xy_graph.ros.launcher import graph_values, run_multi_process, run_single_process

    from ..ros.bag_writer import check_new_bag

    ensure_ros_environment()
    check_ros_environment(domain=False)
    chosen = _config(config, configure_kwargs)
    values = graph_values(graph)
    _check_port(int(values.get("graph.live_view_port", -1)))  # type: ignore[call-overload]
    target = Path(bag) if bag is not None else default_bag(chosen)
    check_new_bag(target, make_parent=True)
    steps = chosen.experiment.steps
    _check_disk(target.parent, steps)
    if verbose:
        exp = chosen.experiment
        mode = "single process" if single_process else "one process per node"
        print(f"graph: {exp.controller} case {exp.case} {exp.trajectory}, {steps} steps, "
              f"{mode}, bag {target}", file=sys.stderr)
    started = time.perf_counter()
    # the scoring's start-up (numba, its kernels, the path table) done while the nodes run
    # in their own processes (in one process it would take the nodes' interpreter)
    ahead = None if single_process else _ahead(chosen)
    if single_process:
        run_single_process(chosen, target, domain_id, graph=values, bounded=bounded)
    else:
        run_multi_process(chosen, target, domain_id, graph=values, bounded=bounded)
    if ahead is not None:  # (not after a failed run: its exit is not held for the thread)
        ahead.join()
    wall = time.perf_counter() - started
    if verbose:
        print(f"graph: {steps} steps in {wall:.1f} s ({steps / wall:,.0f} steps/s with "
              "start-up)", file=sys.stderr)
    if values.get("graph.realtime_rate_hz"):
        # (a free run's controllers may not finish their last steps: scored as a bag)
        return score(target)
    from .rebuild import trace_from_bag

    trace = trace_from_bag(target)
    return Run(chosen, Metrics(trace.metrics()), trace, target)


def offline_difference(run: Run) -> str | None:
    """Where a graph run's trace first differs from ``xyc sim``'s of its configuration (the
    run-time parameter changes its bag records applied at their steps), or None if every
    sample of every signal is equal."""
    import numpy as np

    from ..core.simulator import simulate as offline
    from ..core.trace import TRACE_COLUMNS
    from .rebuild import read_for_trace, rebuild

    if run.trace is None or run.bag is None:
        raise InputError("an offline comparison needs a graph run's bag and trace")
    changes = rebuild(read_for_trace(run.bag)).changes
    a, b = run.trace.data, offline(run.config, changes=changes).data
    for name in TRACE_COLUMNS:
        if not np.array_equal(a[name], b[name]):
            k = int(np.flatnonzero(a[name] != b[name])[0])
            return f"{name} at step {k}: {a[name][k]!r} != {b[name][k]!r}"
    return None


def score(bag: str | Path, window: tuple[float, float] | None = None) -> Run:
    """``xyc score``: a recorded bag (directory or ``.mcap``) scored from the bag alone:
    its status and reason (``complete``, ``tripped``, ``truncated``...), metrics and trace.
    An unreadable bag raises :class:`~xy_interfaces_py.errors.BagError`."""
    from .scoring import score_bag

    scored = score_bag(bag, window)
    result = scored.result
    return Run(scored.trace.config, Metrics(result), scored.trace, Path(bag),
               result["status"], result["reason"] or "", scored)


def compare(bags: Sequence[str | Path]) -> pd.DataFrame:
    """``xyc compare``: several bags side by side, one row a bag (``bag``, ``controller``,
    ``case``, ``status``, the figures)."""
    import pandas as pd

    rows = []
    for bag in bags:
        run = score(bag)
        exp = run.config.experiment
        rows.append({"bag": str(bag), "controller": exp.controller, "case": exp.case,
                     "status": run.status, **run.metrics.figures})
    return pd.DataFrame(rows)


# ---------------------------------------------------------------------------------------------
# analysis, plots


def ceam(config: ExperimentConfig | None = None, *, controllers: str | Sequence[str] = "all",
         plot: str | Path | None = None, **configure_kwargs: Any) -> dict[str, Any]:
    """``xyc ceam``: for each controller (``all``: M1, M2, M3) the contour error analysis
    model's report: the Routh table and verdict, the disturbance-to-contour-error gains,
    the predictions (:func:`.ceam_report.report`); ``plot``: the Bode and Fig. 3 figures
    written to that folder (their paths under ``"plots"``)."""
    from xy_interfaces_py.controllers import kind

    from . import ceam_report

    names = [n for n in CONTROLLERS if kind(n).has_model] if controllers == "all" else \
        choices(controllers, CONTROLLERS, "controllers") or []
    if config is not None and configure_kwargs:
        raise InputError(f"give either config= or {', '.join(sorted(configure_kwargs))}, "
                         "not both")
    configs = {name: load_config(None, {**config.values, "experiment.controller": name})
               if config is not None else
               configure(gate=False, **{**configure_kwargs, "controller": name})
               for name in names}  # (each loaded as its controller: its own checks only)
    out: dict[str, Any] = {name: ceam_report.report(c) for name, c in configs.items()}
    if plot is not None:
        out["plots"] = [str(p) for p in ceam_report.plot(configs, plot)]
    return out


def plot(runs: Sequence[Run | str | Path], out: str | Path) -> list[Path]:
    """``xyc plot``: the figures of one or several runs (runs with a trace, or bags) as PNG
    files in ``out``; for free-running bags also the command age."""
    from .plots import plot_command_age, plot_runs

    chosen = [score(r) if isinstance(r, (str, Path)) else r for r in runs]
    if any(r.trace is None for r in chosen):
        raise InputError("a run to plot needs its trace: simulate(..., trace=True)")
    folder = Path(out)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create {out}: {exc.strerror or exc}") from None
    paths = plot_runs([r.trace for r in chosen if r.trace is not None], folder)
    free = [(str(r.bag), r.scored.rebuilt.applied, r.config.experiment.period_s)
            for r in chosen if r.scored is not None and r.scored.rebuilt.applied]
    if free:  # real-time runs: the command age over time and its histogram
        paths.append(plot_command_age(free, folder))
    return paths


# ---------------------------------------------------------------------------------------------
# files


def check_writable(path: str | Path | None) -> None:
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


def make_parent(path: str | Path) -> None:
    """A study's folder, like a bag's, is made for it."""
    parent = Path(path).parent
    if not parent.exists():
        try:
            parent.mkdir(parents=True)
        except OSError as exc:
            raise InputError(f"cannot create {parent}: {exc.strerror or exc}") from None


def write_params(path: str | Path, config: ExperimentConfig) -> None:
    """A configuration as a commented params file every entry point reads."""
    from xy_interfaces_py.parameters import dump_params_file

    try:
        Path(path).write_text(dump_params_file(dict(config.values), PARAMETERS),
                              encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None


__all__ = ["Calibration", "Metrics", "Run", "SweepResult", "TuneResult", "XycError",
           "calibrate", "ceam", "compare", "configure", "plot", "run_graph", "score",
           "simulate", "sweep", "table3", "trace_frame", "tune"]
