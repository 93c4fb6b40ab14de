"""The safety limits against an independent oracle: a few lines of numpy in this file.

The engines and the graph call one limit kernel (``core/limits.py``), so their agreement
says nothing about whether it is right. Here each limit's rule, as the README states it, is
applied in numpy to the trace of the same run with every limit open (limits only watch:
up to its trip a limited run is that run, step for step), and both engines must trip at
the step the rule gives, with its values. Every two-sided limit is tried on both sides,
and the two following-error parameters are set apart both ways round (each one binding).
The scenarios are hand-built: a straight line at constant speed (a constant lag, its sign
set by the direction of travel) and a force step (a push off the path, a push past the
travel limit, a push the controller saturates against).
"""

from __future__ import annotations

import math
import sys
from typing import Any

import numpy as np
import pytest

from xy_contour_control.core import limits
from xy_contour_control.core.experiment import load_experiment
from xy_contour_control.core.simulator import simulate
from xy_interfaces_py.config import ExperimentConfig
from xy_interfaces_py.errors import SafetyTrip

OPEN = {"limits.following_error_m": sys.float_info.max,
        "limits.min_following_error_m": sys.float_info.max,
        "limits.contour_error_m": sys.float_info.max, "limits.travel_m": sys.float_info.max,
        "limits.saturation_s": 1e6}
ENGINES = ("reference", "fast")


def line(angle_rad: float, speed_mps: float = 0.02, push: tuple[str, float, float] | None = None,
         controller: str = "M3") -> dict[str, object]:
    """0.3 s along a line through the origin; ``push = (axis, force [N], from [s])``."""
    over: dict[str, object] = {
        "experiment.duration_s": 0.3, "experiment.window_start_s": 0.05,
        "experiment.controller": controller, "experiment.trajectory": "line",
        "trajectory.line.angle_rad": angle_rad, "trajectory.line.speed_mps": speed_mps}
    if push is not None:
        axis, force, start = push
        over.update({"disturbance.events": ["push"],
                     "disturbance.event.push.kind": "force_step",
                     "disturbance.event.push.axis": axis,
                     "disturbance.event.push.value": force,
                     "disturbance.event.push.start_time_s": start})
    return over


def open_trace(scenario: dict[str, object]) -> tuple[ExperimentConfig, dict[str, Any]]:
    config = load_experiment(None, {**scenario, **OPEN})
    return config, simulate(config, engine="reference").data


def oracle(config: ExperimentConfig, d: dict[str, Any]) -> tuple[int, int, str, float,
                                                                  float] | None:
    """The first limit the README's rules cross in the trace ``d``, in the order of a step
    (the contour limit, then X's following error, travel, saturation, then Y's):
    ``(step, code, axis, value, limit)``, or None."""
    lim = config.limits
    period = config.experiment.period_s
    found = []
    eps = d["eps_est"]
    over = np.flatnonzero(np.abs(eps) > lim.contour_error_m)
    if len(over):
        found.append((int(over[0]), 0, limits.CONTOUR, "", eps[over[0]], lim.contour_error_m))
    steps = round(lim.saturation_s / period)
    for order, axis in enumerate("xy"):
        peak = getattr(config.plant, axis).peak_force_n
        error = d[f"ref_{axis}"] - d[f"meas_{axis}"]
        allowed = np.maximum(lim.min_following_error_m,
                             lim.following_error_m * np.abs(d[f"ref_v{axis}"])
                             / lim.max_velocity_mps)
        checks = [(limits.FOLLOWING, np.abs(error) > allowed, error, allowed),
                  (limits.TRAVEL, np.abs(d[f"meas_{axis}"]) > lim.travel_m, d[f"meas_{axis}"],
                   np.full(len(error), lim.travel_m))]
        at_peak = np.abs(d[f"cmd_{axis}"]) >= peak
        run = np.zeros(len(at_peak))  # consecutive steps at the peak, this one included
        for k in range(len(at_peak)):
            run[k] = (run[k - 1] + 1 if k else 1) if at_peak[k] else 0
        checks.append((limits.SATURATION, run > steps, run, np.full(len(run), steps)))
        for code, crossed, value, bound in checks:
            where = np.flatnonzero(crossed)
            if len(where):
                k = int(where[0])
                found.append((k, 1 + 3 * order + code, code, axis, value[k], bound[k]))
    if not found:
        return None
    k, _, code, axis, value, bound = min(found)
    return k, code, axis, float(value), float(bound)


def assert_trips_as_the_oracle_says(scenario: dict[str, object], settings: dict[str, object],
                                    engine: str) -> tuple[int, int, str, float, float]:
    config, data = open_trace(scenario)
    limited = load_experiment(None, {**scenario, **OPEN, **settings})
    expected = oracle(limited, data)
    assert expected is not None, "the scenario must cross the limit"
    k, code, axis, value, bound = expected
    with pytest.raises(SafetyTrip) as trip:
        simulate(limited, engine=engine)
    assert trip.value.step == k, (str(trip.value), expected)
    assert trip.value.reason == limits.reason(code, axis, value, bound,
                                              config.experiment.period_s), expected
    return expected


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("angle", [0.0, math.pi], ids=["lag-positive", "lag-negative"])
@pytest.mark.parametrize("binding", ["velocity-term", "minimum"])
def test_following_error_trips_where_the_rule_says(engine: str, angle: float,
                                                   binding: str) -> None:
    """A line at 20 mm/s lags about 73 um behind (ahead of the stage along -X: negative).
    ``FERROR |v*| / v_max`` = 0.2 FERROR here: with MIN = 10 um and FERROR = 300 um the
    velocity term binds (60 um), with MIN = 50 um and FERROR = 100 um the minimum does; the
    two swapped would give a limit that never trips."""
    settings = ({"limits.min_following_error_m": 10e-6, "limits.following_error_m": 300e-6}
                if binding == "velocity-term" else
                {"limits.min_following_error_m": 50e-6, "limits.following_error_m": 100e-6})
    scenario = line(angle)
    k, code, axis, value, bound = assert_trips_as_the_oracle_says(scenario, settings, engine)
    assert (code, axis) == (limits.FOLLOWING, "x")
    assert math.copysign(1.0, value) == (1.0 if angle == 0.0 else -1.0)
    assert bound == pytest.approx(60e-6 if binding == "velocity-term" else 50e-6)
    swapped = {"limits.min_following_error_m": settings["limits.following_error_m"],
               "limits.following_error_m": settings["limits.min_following_error_m"]}
    assert oracle(load_experiment(None, {**scenario, **OPEN, **swapped}),
                  open_trace(scenario)[1]) is None  # the test tells the two apart


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("force", [50.0, -50.0], ids=["pushed-left", "pushed-right"])
def test_contour_error_trips_on_either_side_of_the_path(engine: str, force: float) -> None:
    """A line along X, a 50 N push on Y at 0.1 s: the stage leaves the path to the left
    (+Y: eps < 0) or to the right (eps > 0) by up to about 9 um; the limit is 5 um."""
    scenario = line(0.0, push=("y", force, 0.1))
    k, code, axis, value, bound = assert_trips_as_the_oracle_says(
        scenario, {"limits.contour_error_m": 5e-6}, engine)
    assert code == limits.CONTOUR and k > 1000 and bound == 5e-6
    assert math.copysign(1.0, value) == -math.copysign(1.0, force)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("angle, axis, force", [
    (0.0, "x", 300.0), (math.pi, "x", -300.0), (-math.pi / 2, "y", -300.0)],
    ids=["x-positive", "x-negative", "y-negative"])
def test_travel_trips_past_either_soft_limit(engine: str, angle: float, axis: str,
                                             force: float) -> None:
    """A line at 50 mm/s (14.995 mm of reach in 0.3 s) and a 300 N push along it at 0.25 s
    drive the stage past the end of the path; the soft limit lies half way between the
    path's reach and the stage's furthest point."""
    scenario = line(angle, speed_mps=0.05, push=(axis, force, 0.25))
    config, data = open_trace(scenario)
    reach = float(np.abs(data[f"ref_{axis}"]).max())
    furthest = float(np.abs(data[f"meas_{axis}"]).max())
    assert furthest > reach + 1e-3
    k, code, tripped, value, bound = assert_trips_as_the_oracle_says(
        scenario, {"limits.travel_m": 0.5 * (reach + furthest)}, engine)
    assert (code, tripped) == (limits.TRAVEL, axis)
    assert math.copysign(1.0, value) == math.copysign(1.0, force)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("force", [5000.0, -5000.0], ids=["against-push", "against-pull"])
def test_saturation_trips_after_its_time_at_either_peak(engine: str, force: float) -> None:
    """M1 against a 5 kN push on X from 0.1 s: the command sits at the opposite peak
    (216 N) from step 1002 on; 2 ms = 20 steps are allowed, the 21st trips."""
    scenario = line(0.0, push=("x", force, 0.1), controller="M1")
    config, data = open_trace(scenario)
    at_peak = np.flatnonzero(np.abs(data["cmd_x"]) >= config.plant.x.peak_force_n)
    assert np.all(np.sign(data["cmd_x"][at_peak]) == -np.sign(force))
    k, code, axis, value, bound = assert_trips_as_the_oracle_says(
        scenario, {"limits.saturation_s": 2e-3}, engine)
    assert (code, axis, k, value, bound) == (limits.SATURATION, "x", at_peak[0] + 20, 21.0,
                                             20.0)


def test_each_rule_at_its_bound_and_one_ulp_past_it() -> None:
    """The limit kernels themselves at their bounds, both signs: a value at the bound is
    within, the next float past it trips with the value and the bound; the following error's
    bound is ``max(MIN_FERROR, FERROR |v| / vmax)`` on either side of the speed where the two
    meet; saturation counts a force at the peak (either sign) and trips on the step after
    ``max_saturated`` of them in a row; a non-finite reading is the guard's, not a limit's."""
    up, down = math.inf, -math.inf
    axis = limits.axis_limit
    wide = dict(min_ferror=2e-3, ferror=5e-3, vmax=0.1, travel=1.0, max_saturated=3.0)

    def check(ref_p: float, ref_v: float, meas_p: float, force: float = 0.0,
              saturated: float = 0.0) -> tuple[int, float, float, float]:
        return axis(ref_p, ref_v, meas_p, force, 100.0, saturated, wide["min_ferror"],
                    wide["ferror"], wide["vmax"], wide["travel"], wide["max_saturated"])

    for sign in (1.0, -1.0):
        # at rest and slow: MIN_FERROR binds (2 mm); at 0.08 m/s: FERROR * 0.8 = 4 mm
        for speed, bound in ((0.0, 2e-3), (0.03, 2e-3), (0.08, 5e-3 * 0.08 / 0.1)):
            assert check(0.0, sign * speed, sign * bound)[0] == 0
            past = math.nextafter(sign * bound, sign * up)
            code, _, value, allowed = check(0.0, sign * speed, past)
            assert (code, allowed) == (limits.FOLLOWING, bound) and value == -past
        assert check(sign * 1.0, 0.0, sign * 1.0)[0] == 0
        past = math.nextafter(sign * 1.0, sign * up)
        code, _, value, bound = check(past, 0.0, past)
        assert (code, value, bound) == (limits.TRAVEL, past, 1.0)
        saturated = 0.0
        for step in range(3):
            code, saturated, _, _ = check(0.0, 0.0, 0.0, sign * 100.0, saturated)
            assert code == 0 and saturated == step + 1
        assert check(0.0, 0.0, 0.0, sign * 100.0, saturated) == (
            limits.SATURATION, 4.0, 4.0, 3.0)
        below = math.nextafter(sign * 100.0, 0.0)
        assert check(0.0, 0.0, 0.0, below, saturated)[:2] == (0, 0.0)
        assert limits.contour_beyond(sign * 1e-3, 1e-3) is False
        assert limits.contour_beyond(math.nextafter(sign * 1e-3, sign * up), 1e-3) is True
    for bad in (math.nan, up, down):
        assert check(0.0, 0.0, bad)[0] == 0
        assert limits.contour_beyond(bad, 1e-3) is False
    assert len({limits.FOLLOWING, limits.TRAVEL, limits.SATURATION, limits.CONTOUR, 0}) == 5
