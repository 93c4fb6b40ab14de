"""Metrics of known signals; the offline simulator's determinism, trace and delay."""

import json
import math

import numpy as np
import pytest

from xy_contour_control.core.metrics import force_figures_n, max_rms_um, score, score_rows
from xy_contour_control.core.simulator import simulate
from xy_contour_control.core.trace import TRACE_COLUMNS
from xy_interfaces_py.errors import InputError

from .conftest import short_config


def test_metrics_of_a_sine() -> None:
    t = np.arange(0, 1, 1e-4)
    sig = 3e-6 * np.sin(2 * np.pi * 5 * t)
    m = max_rms_um(sig)
    assert m["max"] == pytest.approx(3.0, rel=1e-6)
    assert m["rms"] == pytest.approx(3.0 / math.sqrt(2), rel=1e-6)


def test_window_selects_samples() -> None:
    t = np.arange(0, 1, 0.1)
    sig = np.where(t < 0.5, 1.0, 2e-6)
    out = score(t, {"eps_est": sig, "eps_true": sig, "ex": sig, "ey": sig}, 0.5, 0.9)
    assert out["contour_error_um"]["estimated"] == {"max": 2.0, "rms": 2.0}  # type: ignore
    with pytest.raises(InputError, match="holds no sample"):
        score(t, {"eps_est": sig, "eps_true": sig, "ex": sig, "ey": sig}, 2.0, 3.0)


@pytest.mark.parametrize("controller", ["M1", "M2", "M3"])
def test_runs_are_deterministic(controller: str) -> None:
    config = short_config(0.3, experiment__controller=controller, experiment__case="1")
    a, b = simulate(config), simulate(config)
    for name in TRACE_COLUMNS:
        assert np.array_equal(a.data[name], b.data[name]), name


def test_trace_is_finite_and_complete() -> None:
    trace = simulate(short_config(0.3, experiment__case="2",
                                  **{"disturbance.case2_time_s": 0.1}))
    assert trace.steps == 3000
    for name in TRACE_COLUMNS:
        assert trace.data[name].shape == (3000,) and np.all(np.isfinite(trace.data[name]))
    # the load lands at 0.1 s
    assert trace.data["y_load_n"][999] == 0.0 and trace.data["y_load_n"][1000] != 0.0


def test_observer_estimates_the_applied_disturbance() -> None:
    """z3 of M3 follows the disturbance acceleration actually applied (Case 1, Y)."""
    trace = simulate(short_config(0.5, experiment__case="1"))
    late = trace.data["t"] > 0.2
    z3 = trace.data["y_state2"][late]
    actual = trace.data["y_disturbance_mps2"][late]
    assert z3.mean() == pytest.approx(actual.mean(), rel=0.01)
    # z3 carries encoder quantisation noise; averaged over 5 ms it follows within 5 %
    box = np.ones(50) / 50
    smooth_gap = np.convolve(z3, box, "valid") - np.convolve(actual, box, "valid")
    assert np.sqrt(np.mean(smooth_gap ** 2)) < 0.05 * np.sqrt(np.mean(actual ** 2))


def test_delay_one_step_shifts_the_compensation() -> None:
    d0 = simulate(short_config(0.2, experiment__coupling_delay_steps=0))
    d1 = simulate(short_config(0.2, experiment__coupling_delay_steps=1))
    assert d1.data["comp_x_p"][0] == 0.0
    assert not np.array_equal(d0.data["meas_x"], d1.data["meas_x"])
    m0, m1 = (d.metrics()["contour_error_um"]["estimated"]["rms"] for d in (d0, d1))
    assert m1 == pytest.approx(m0, rel=0.2)  # one period of delay is a small change


def test_trace_csv_reads_back_bit_for_bit(tmp_path) -> None:  # type: ignore[no-untyped-def]
    trace = simulate(short_config(0.05))
    path = tmp_path / "trace.csv"
    trace.write(str(path))
    header = path.read_text().splitlines()[0].split(",")
    assert header == list(TRACE_COLUMNS) + ["eps_true"]
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    for index, name in enumerate(TRACE_COLUMNS):
        assert np.array_equal(table[:, index], trace.data[name]), name


def test_metrics_schema() -> None:
    m = simulate(short_config(0.3)).metrics()
    assert m["schema"] == "xyc.metrics/1" and m["status"] == "complete"
    assert set(m) == {"schema", "controller", "case", "trajectory", "steps", "period_s",
                      "window_s", "contour_error_um", "axis_error_um", "force_n", "status"}
    assert set(m["force_n"]) == {"x", "y"}  # type: ignore[arg-type]
    json.dumps(m)


def test_central_claim_on_a_short_clover() -> None:
    """eps_rms (estimate) of M3 < M2 < M1 on the first second of the clover, Case 0."""
    rms = {c: simulate(short_config(1.0, experiment__controller=c)).metrics()
           ["contour_error_um"]["estimated"]["rms"] for c in ("M1", "M2", "M3")}  # type: ignore
    assert rms["M3"] < rms["M2"] < rms["M1"]


def test_force_figures_of_known_signals() -> None:
    assert force_figures_n(np.full(100, -3.0)) == {"rms": 3.0, "change_rms": 0.0, "max": 3.0}
    alternating = np.where(np.arange(1000) % 2 == 0, 40.0, -40.0)
    assert force_figures_n(alternating) == {"rms": 40.0, "change_rms": 80.0, "max": 40.0}
    ramp = np.arange(5.0)  # 0..4 N: change 1 N every period
    figures = force_figures_n(ramp)
    assert figures["change_rms"] == 1.0 and figures["rms"] == pytest.approx(math.sqrt(6.0))
    assert force_figures_n(np.array([1.0, math.nan])) == {"rms": None, "change_rms": None,
                                                          "max": None}


def test_the_force_figures_see_the_observer_noise_of_m3() -> None:
    """The default M3 (omega_o = 2750 rad/s on a 0.5 um encoder) moves its X command by more
    from one period to the next than M1 does; with the observer at half the bandwidth the
    change shrinks. A tuner reads it here."""
    def change(**overrides: object) -> float:
        m = simulate(short_config(0.4, **overrides)).metrics()
        return float(m["force_n"]["x"]["change_rms"])  # type: ignore[index]

    m3 = change()
    assert m3 > change(experiment__controller="M1")
    assert change(**{"control.ladrc.x.omega_o_rad_s": 1375.0}) < 0.8 * m3


@pytest.mark.parametrize("delay", [1, 3, 25])
def test_the_axes_use_the_compensation_of_d_steps_before(delay: int) -> None:
    """Step k uses the compensation computed at step k - d (zero before step d): for M3 the
    position pre-compensation is m_x C_c n_x eps with n_x = -sin(theta)."""
    trace = simulate(short_config(0.1, experiment__coupling_delay_steps=delay))
    d = trace.data
    g = trace.config.control.m3
    assert not d["comp_x_p"][:delay].any() and not d["comp_y_a"][:delay].any()
    expected_x = g.cc * g.mx * -np.sin(d["theta"][:-delay]) * d["eps_est"][:-delay]
    expected_y = g.cc * g.cy * np.cos(d["theta"][:-delay]) * d["eps_est"][:-delay]
    np.testing.assert_allclose(d["comp_x_p"][delay:], expected_x, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(d["comp_y_a"][delay:], expected_y, rtol=1e-12, atol=1e-12)


def test_the_axis_errors_are_the_reference_minus_the_reading() -> None:
    """The axis errors of a run's metrics, recomputed here from the trace's own columns:
    ``e = r - y`` per axis (max and rms over the window, micrometres)."""
    trace = simulate(short_config(0.3, experiment__controller="M1"))
    d = trace.data
    window = (0.1, 0.3)
    keep = (d["t"] >= 0.1 - 1e-12) & (d["t"] <= 0.3 + 1e-12)
    got = trace.metrics(window)["axis_error_um"]
    for axis in ("x", "y"):
        e = (d[f"ref_{axis}"] - d[f"meas_{axis}"])[keep]
        assert got[axis]["max"] == pytest.approx(1e6 * np.max(np.abs(e)), rel=1e-12)
        assert got[axis]["rms"] == pytest.approx(1e6 * np.sqrt(np.mean(e * e)), rel=1e-12)


def test_force_figures_of_nothing_are_none() -> None:
    assert force_figures_n(np.array([])) == {"rms": None, "change_rms": None, "max": None}
    assert force_figures_n(np.array([3.0]))["change_rms"] is None


@pytest.mark.parametrize("steps", [1, 2, 7, 129, 1000, 40_001])
def test_many_runs_score_at_once_as_each_alone(steps: int) -> None:
    """``score_rows`` (a sweep's chunk scored at once) gives every run the very numbers
    ``score`` gives it alone, to the last bit: random signals of many scales, a window that
    cuts both ends, a force command that is not finite in one run."""
    rng = np.random.default_rng(steps)
    runs = 5
    t = np.arange(steps) * 1e-4
    signals = {name: rng.standard_normal((runs, steps)) * 10.0 ** rng.integers(-9, 3, (runs, 1))
               for name in ("eps_est", "eps_true", "ex", "ey", "cmd_x", "cmd_y")}
    signals["cmd_y"][3, steps // 2] = math.nan
    t0, t1 = t[steps // 5], t[-1 - steps // 7]
    together = score_rows(t, signals, t0, t1)
    alone = [score(t, {name: v[k] for name, v in signals.items()}, t0, t1) for k in range(runs)]
    assert together == alone
    assert together[3]["force_n"]["y"]["rms"] is None  # type: ignore[index]
