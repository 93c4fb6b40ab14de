"""The contour error estimates the coupling can act on (``control.contour_estimate``): the
paper's tangent (4), the osculating circle, the foot point; exact where they should be, the
same bits in both engines and in the graph, and the default unchanged."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from xy_contour_control.core import contour, coupling, experiment
from xy_contour_control.core.coupling import CouplingLaw, contour_estimate
from xy_contour_control.core.simulator import simulate
from xy_contour_control.core.trajectory import Circle, Clover, Line, path_point
from xy_interfaces_py.config import ESTIMATES, CouplingGains, load_config
from xy_interfaces_py.errors import ConfigError

from .conftest import short_config

GAINS = CouplingGains(0.0, 0.0, 0.0)


def test_the_kernels_codes_are_the_parameters_choices() -> None:
    assert [coupling.TANGENT, coupling.CIRCLE, coupling.FOOT_POINT] == [
        float(ESTIMATES.index(e)) for e in ("tangent", "circle", "foot_point")]
    with pytest.raises(ConfigError, match="control.contour_estimate"):
        load_config(None, {"control.contour_estimate": "normal"})
    with pytest.raises(ConfigError, match="contour_estimate"):
        CouplingLaw("M2", GAINS, "normal")


@pytest.mark.parametrize("trajectory", [
    Clover(q_m=0.0195, omega_rad_s=math.pi), Circle(radius_m=0.01, period_s=2.0),
    Line(angle_rad=0.5, speed_mps=0.05)], ids=["clover", "circle", "line"])
def test_the_path_kernel_is_the_trajectory(trajectory: object) -> None:
    t = np.linspace(0.0, 3.7, 53)
    s = trajectory.sample(t)  # type: ignore[attr-defined]
    kind, c0, c1 = trajectory.path_constants()  # type: ignore[attr-defined]
    for k, tk in enumerate(t):
        got = path_point(kind, c0, c1, float(tk))
        want = (s.x[k], s.y[k], s.vx[k], s.vy[k], s.ax[k], s.ay[k])
        assert np.allclose(got, want, rtol=1e-12, atol=1e-15)


def _eps(estimate: str, trajectory: object, t: float, px: float, py: float) -> float:
    s = trajectory.sample(np.array([t]))  # type: ignore[attr-defined]
    law = CouplingLaw("M1", GAINS, estimate, trajectory.path_constants())  # type: ignore[attr-defined]
    return law.step(float(s.x[0]), float(s.y[0]), float(s.vx[0]), float(s.vy[0]), px, py,
                    float(s.ax[0]), float(s.ay[0]), t)[0]


@given(st.floats(0.0, 1.9), st.floats(-3e-4, 3e-4), st.floats(-math.pi, math.pi))
def test_on_a_circle_the_circle_and_the_foot_are_exact_and_the_tangent_is_not(
        t: float, offset: float, lag: float) -> None:
    """A point ``offset`` off the circle (inside negative), at another angle: its distance to
    the circle is ``offset`` whatever the lag along it; the circle estimate gives it to
    rounding, the foot point too (within its Newton steps of a small lag)."""
    r, period = 0.01, 2.0
    circle = Circle(radius_m=r, period_s=period)
    w = 2.0 * math.pi / period
    phase = w * t + lag * 0.02  # (up to about 0.06 rad of lag along the circle)
    px, py = (r + offset) * math.cos(phase) - r, (r + offset) * math.sin(phase)
    exact = offset  # outside the circle (counter-clockwise, centre on the left): eps > 0
    assert _eps("circle", circle, t, px, py) == pytest.approx(exact, abs=1e-15)
    assert _eps("foot_point", circle, t, px, py) == pytest.approx(exact, abs=1e-12)
    tangent = _eps("tangent", circle, t, px, py)
    if abs(lag) > 1.0 and abs(offset) < 1e-5:  # lagging along: the tangent is off
        assert abs(tangent - exact) > 1e-7


def test_on_the_clover_the_foot_point_is_the_true_contour_error_off_the_centre() -> None:
    """Away from the centre crossing (where the scorer may pick the other branch), the foot
    point estimate is the true contour error the scorer computes; the circle comes close;
    the tangent at the leaf tips is off by about a factor of two."""
    clover = Clover(q_m=0.0195, omega_rad_s=math.pi)
    rng = np.random.default_rng(5)
    t = np.linspace(0.3, 3.7, 400)
    t = t[np.abs(np.sin(math.pi * t)) > 0.3]  # (off the centre)
    s = clover.sample(t)
    lag = rng.uniform(0.0, 4e-3, t.size)  # the point lags the reference by up to 4 ms
    back = clover.sample(t - lag)
    normal = np.column_stack([-back.vy, back.vx]) / np.hypot(back.vx, back.vy)[:, None]
    off = rng.uniform(-2e-6, 2e-6, t.size)
    px, py = back.x + off * normal[:, 0], back.y + off * normal[:, 1]
    true = contour.true_contour_error(clover, t, px, py)
    foot = np.array([_eps("foot_point", clover, float(tk), float(x), float(y))
                     for tk, x, y in zip(t, px, py)])
    circle = np.array([_eps("circle", clover, float(tk), float(x), float(y))
                       for tk, x, y in zip(t, px, py)])
    tangent = np.array([_eps("tangent", clover, float(tk), float(x), float(y))
                        for tk, x, y in zip(t, px, py)])
    assert np.max(np.abs(foot - true)) < 1e-12
    assert np.max(np.abs(circle - true)) < 0.2 * np.max(np.abs(tangent - true))
    assert np.max(np.abs(tangent - true)) > 1e-6  # (the first order error it corrects)
    del s


def test_where_the_reference_stands_still_every_estimate_is_the_held_tangents() -> None:
    for estimate in (coupling.TANGENT, coupling.CIRCLE):
        assert contour_estimate(estimate, 1.0, 0.0, 0.0, 0.0, 0.0195, math.pi, 0.0, 0.0, 0.0,
                                0.0, 0.0, 0.0, 0.0, 1e-6, 2e-6) == -2e-6


@pytest.mark.parametrize("estimate", ["circle", "foot_point"])
@pytest.mark.parametrize("controller", ["M2", "M3"])
def test_both_engines_agree_bit_for_bit_with_each_estimate(controller: str,
                                                           estimate: str) -> None:
    config = short_config(0.2, **{"experiment.controller": controller,
                                  "experiment.case": "2", "disturbance.case2_time_s": 0.05,
                                  "experiment.coupling_delay_steps": 1,
                                  "control.contour_estimate": estimate})
    fast = simulate(config, engine="fast").data
    reference = simulate(config, engine="reference").data
    for name in fast:
        assert np.array_equal(fast[name], reference[name], equal_nan=True), name


def test_the_default_is_the_papers_tangent_to_the_last_bit() -> None:
    config = short_config(0.2, **{"experiment.controller": "M3"})
    tangent = short_config(0.2, **{"experiment.controller": "M3",
                                   "control.contour_estimate": "tangent"})
    assert config.control.contour_estimate == "tangent"
    a, b = simulate(config).data, simulate(tangent).data
    assert all(np.array_equal(a[n], b[n]) for n in a)
    # the estimate (4) itself, recomputed from the trace's columns with the tangent law
    law = experiment.coupling_law(config)
    d = simulate(config, engine="reference").data
    again = [law.step(*v)[0] for v in zip(d["ref_x"], d["ref_y"], d["ref_vx"], d["ref_vy"],
                                           d["meas_x"], d["meas_y"])]
    assert np.array_equal(np.asarray(again), d["eps_est"])


def test_a_better_estimate_is_nearer_the_true_error() -> None:
    """The circle and the foot point act on an estimate close to the true contour error; the
    tangent's estimate is about twice it (the clover, M3)."""
    figures = {}
    for estimate in ESTIMATES:
        config = short_config(1.0, **{"experiment.controller": "M3",
                                      "control.contour_estimate": estimate})
        m = simulate(config).metrics()["contour_error_um"]
        figures[estimate] = (m["estimated"]["rms"], m["true"]["rms"])
    est, true = figures["tangent"]
    assert est > 1.5 * true
    for estimate in ("circle", "foot_point"):
        est, true = figures[estimate]
        assert abs(est - true) < 0.1 * true
