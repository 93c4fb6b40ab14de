"""``xyc tune``: gains that minimise a contour-error objective over the paper's cases.

The optimiser is scipy's differential evolution: derivative-free (the objective is a whole
simulated run, with encoder quantisation and saturation, so it is neither smooth nor cheap to
differentiate), global over box bounds, seeded and reproducible, and it evaluates a whole
generation at once, which the executor spreads over worker processes or a Dask cluster. The
starting population contains the base configuration's gains, so the result is never worse
than them.

Objective per case: the chosen contour-error figure [um] plus ``noise_weight`` times the mean
of the two axes' force-change rms [N]; over the cases, the worst (default) or the mean. A
point the CEAM gate refuses, or whose force command reaches the force limit after the metrics
window starts, scores :data:`INFEASIBLE`.

Tuned, per controller (both axes alike, so that the comparison stays about structure):

* M3: ``omega_c`` (both axes), ``omega_o / omega_c``, the APC gain ``m`` (``m_x = m_y``), the
  CCC gain ``C`` (``C_x = C_y``) and ``C_c``;
* M2: the position loops' ``KT``, the CCC gain ``C`` and ``C_c``;
* M1: ``KT`` and the velocity loop's ``h``.

Calibration (``--fit FIGURE=VALUE`` with ``--free NAME=LOW:HIGH``) uses the same search on
plant or disturbance parameters instead, to make one controller's figures match given values
(the paper's Table 3, say): the sum of squared relative misses is minimised.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from xy_interfaces_py.checks import number
from xy_interfaces_py.config import ExperimentConfig
from xy_interfaces_py.controllers import KINDS
from xy_interfaces_py.errors import InputError

from .sweep import figures, run_points

INFEASIBLE = 1e6
OBJECTIVES = {"true_rms": ("true", "rms"), "est_rms": ("estimated", "rms"),
              "true_max": ("true", "max"), "est_max": ("estimated", "max")}


@dataclass(frozen=True)
class Knob:
    """One tuned quantity: its label, bounds, and how it sets the parameters."""

    label: str
    low: float
    high: float
    apply: Callable[[float, dict[str, object]], None]


def _both(name: str) -> Callable[[float, dict[str, object]], None]:
    def apply(value: float, params: dict[str, object]) -> None:
        for axis in ("x", "y"):
            params[name.format(axis=axis)] = value
    return apply


def _set(*names: str) -> Callable[[float, dict[str, object]], None]:
    def apply(value: float, params: dict[str, object]) -> None:
        for name in names:
            params[name] = value
    return apply


def _observer_ratio(value: float, params: dict[str, object]) -> None:
    for axis in ("x", "y"):  # after omega_c: omega_o = ratio * omega_c
        name = f"control.ladrc.{axis}.omega_c_rad_s"
        params[f"control.ladrc.{axis}.omega_o_rad_s"] = value * number(name, params[name])


#: The knobs per controller, in the order they are applied, with where each starts.
KNOBS: dict[str, list[tuple[Knob, Callable[[ExperimentConfig], float]]]] = {
    "M3": [
        (Knob("omega_c [rad/s]", 200.0, 1500.0, _both("control.ladrc.{axis}.omega_c_rad_s")),
         lambda c: c.control.ladrc.x.omega_c_rad_s),
        (Knob("omega_o / omega_c", 3.0, 10.0, _observer_ratio),
         lambda c: c.control.ladrc.x.omega_o_rad_s / c.control.ladrc.x.omega_c_rad_s),
        (Knob("m (APC)", 0.0, 1.0, _set("control.m3.mx", "control.m3.my")),
         lambda c: c.control.m3.mx),
        (Knob("C (CCC) [1/s^2]", 0.0, 1.0e6, _set("control.m3.cx", "control.m3.cy")),
         lambda c: c.control.m3.cx),
        (Knob("C_c", 0.0, 2.0, _set("control.m3.cc")), lambda c: c.control.m3.cc),
    ],
    "M2": [
        (Knob("KT", 0.1, 0.5, _both("control.cascade.{axis}.position_kt")),
         lambda c: c.control.cascade.x.position_kt),
        (Knob("C (CCC) [1/s]", 0.0, 2000.0, _set("control.m2.cx", "control.m2.cy")),
         lambda c: c.control.m2.cx),
        (Knob("C_c", 0.0, 2.0, _set("control.m2.cc")), lambda c: c.control.m2.cc),
    ],
    "M1": [
        (Knob("KT", 0.1, 0.5, _both("control.cascade.{axis}.position_kt")),
         lambda c: c.control.cascade.x.position_kt),
        (Knob("h", 2.0, 20.0, _set("control.cascade.velocity_h")),
         lambda c: c.control.cascade.velocity_h),
    ],
}


def _first(names: Sequence[str]) -> Callable[[ExperimentConfig], float]:
    return lambda c: number(names[0], c.values[names[0]])


# a plug-in kind's knobs: each sets its parameters, and starts where the first of them is
KNOBS.update({name: [(Knob(label, low, high, _set(*names)), _first(names))
                     for label, low, high, names in k.knobs]
              for name, k in KINDS.items() if name not in KNOBS})


def decode(controller: str, x: Sequence[float]) -> dict[str, object]:
    """The parameters a vector of knob values sets."""
    params: dict[str, object] = {}
    for (knob, _), value in zip(KNOBS[controller], x):
        knob.apply(float(value), params)
    return params


def start_vector(controller: str, base: ExperimentConfig) -> list[float]:
    """The base configuration's knob values, clipped into the bounds."""
    return [min(max(current(base), knob.low), knob.high)
            for knob, current in KNOBS[controller]]


@dataclass(frozen=True)
class Objective:
    """The figure to minimise for one knob vector (picklable: it runs in the workers).

    With ``fit`` (``(figure name, target)`` pairs, :data:`.sweep.FIGURES`) it is a
    calibration: the knobs are the ``free`` parameters ``(name, low, high)`` and the figure
    is the sum over cases and targets of the squared relative misses."""

    base: Mapping[str, object]
    controller: str
    cases: tuple[str, ...]
    objective: str = "true_rms"
    combine: str = "worst"
    noise_weight: float = 0.0
    fit: tuple[tuple[str, float], ...] = ()
    free: tuple[tuple[str, float, float], ...] = ()

    def bounds(self) -> list[tuple[float, float]]:
        if self.fit:
            return [(low, high) for _, low, high in self.free]
        return [(k.low, k.high) for k, _ in KNOBS[self.controller]]

    def decode(self, x: Sequence[float]) -> dict[str, object]:
        if self.fit:
            from xy_interfaces_py.config import PARAMETERS

            return {name: (int(round(v)) if PARAMETERS[name].kind is int else float(v))
                    for (name, _, _), v in zip(self.free, x)}
        return decode(self.controller, x)

    def start(self, base: ExperimentConfig) -> list[float]:
        if self.fit:
            return [min(max(number(name, base.values[name]), low), high)
                    for name, low, high in self.free]
        return start_vector(self.controller, base)

    def case_scores(self, params: Mapping[str, object]) -> list[dict[str, Any]]:
        return run_points(self.base, [
            {"index": 0, "variant": self.controller, "controller": self.controller,
             "case": case, "coordinates": {}, "parameters": dict(params)}
            for case in self.cases])

    def score(self, results: Sequence[Mapping[str, Any]]) -> float:
        kind, stat = OBJECTIVES[self.objective]
        values = []
        for r in results:
            m = r.get("metrics")
            if r["status"] != "ok" or m is None:
                return INFEASIBLE
            if self.fit:
                got = figures(m)
                values.append(sum(((float(got[name] or 0.0) - target) / target) ** 2
                                  for name, target in self.fit))
                continue
            limits = [number(f"plant.{a}.peak_force_n", self.base[f"plant.{a}.peak_force_n"])
                      for a in ("x", "y")]
            forces = m["force_n"]
            if any(forces[a]["max"] is None or forces[a]["max"] >= limit
                   for a, limit in zip(("x", "y"), limits)):
                return INFEASIBLE
            noise = 0.5 * (forces["x"]["change_rms"] + forces["y"]["change_rms"])
            values.append(m["contour_error_um"][kind][stat] + self.noise_weight * noise)
        if self.fit:
            return float(sum(values))
        return max(values) if self.combine == "worst" else float(np.mean(values))

    def __call__(self, x: Sequence[float]) -> float:
        return self.score(self.case_scores(self.decode(x)))


@dataclass
class Tuned:
    """The result: the best knob values, their parameters, objective and history."""

    x: list[float]
    parameters: dict[str, object]
    objective: float
    start_objective: float
    evaluations: int
    generations: int
    wall_s: float
    stopped_by: str


def tune(objective: Objective, base: ExperimentConfig, workers: Callable[..., list[Any]],
         seed: int = 0, population: int = 6, generations: int = 30,
         time_budget_s: float = math.inf,
         progress: Callable[[int, float, float], None] | None = None) -> Tuned:
    """Differential evolution over the controller's knobs (see the module docstring)."""
    from scipy.optimize import differential_evolution

    bounds = objective.bounds()
    x0 = objective.start(base)
    start = objective(x0)
    started = time.monotonic()
    generation = [0]
    stopped_by = ["generations"]

    def callback(intermediate_result: Any) -> bool:
        generation[0] += 1
        elapsed = time.monotonic() - started
        if progress is not None:
            progress(generation[0], float(intermediate_result.fun), elapsed)
        if elapsed > time_budget_s:
            stopped_by[0] = "time budget"
            return True
        return False

    result = differential_evolution(objective, bounds, x0=x0, seed=seed, popsize=population,
                                    maxiter=generations, polish=False, updating="deferred",
                                    workers=workers, callback=callback, init="latinhypercube",
                                    tol=0.0)
    best_x = [float(v) for v in result.x]
    best = float(result.fun)
    if not (best <= start):  # the population holds x0; keep the start if nothing beat it
        best_x, best = x0, start
    if best >= INFEASIBLE:
        raise InputError("no feasible gains found: every candidate was unstable or saturated")
    return Tuned(best_x, objective.decode(best_x), best, start, int(result.nfev),
                 generation[0], time.monotonic() - started, stopped_by[0])
