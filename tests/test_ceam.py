"""CEAM: Routh verdicts against numpy.roots, the closed form against a direct state-space
computation, and the analysis against the time-domain simulation."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xy_contour_control.core import ceam, routh
from xy_contour_control.core.experiment import load_experiment as load_config
from xy_contour_control.core.gains import ladrc_gains as configured_ladrc_gains
from xy_contour_control.core.simulator import simulate
from xy_contour_control.core.tuning import ladrc_gains
from xy_contour_control.tools.cli import main
from xy_interfaces_py.errors import ConfigError


def rhp(poly: np.ndarray) -> int:
    return int(np.sum(np.roots(poly).real > 0))


@pytest.mark.parametrize("roots, verdict, changes", [
    ([-1, -2, -3], "stable", 0),
    ([1, -2, -3], "unstable", 1),
    ([1 + 1j, 1 - 1j, -5], "unstable", 2),
    ([-1, 2j, -2j], "marginal", 0),
    ([3j, -3j, 1j, -1j], "marginal", 0),
    ([-1e3, -1e4, -500 + 1e3j, -500 - 1e3j, -2e5], "stable", 0),
])
def test_routh_on_polynomials_with_known_roots(roots, verdict, changes) -> None:  # type: ignore
    table = routh.routh(np.real(np.poly(roots)))
    assert table.verdict == verdict and table.sign_changes == changes


def test_routh_zero_in_the_first_column() -> None:
    poly = [1.0, 1.0, 2.0, 2.0, 3.0]  # the textbook case: a zero at s^2, two RHP roots
    table = routh.routh(poly)
    assert any("epsilon" in n for n in table.notes)
    assert table.verdict == "unstable" and table.sign_changes == rhp(np.array(poly)) == 2


def test_routh_table_entries() -> None:
    rows = routh.routh([1.0, 6.0, 11.0, 6.0]).rows  # (s+1)(s+2)(s+3)
    np.testing.assert_allclose([r[0] for r in rows], [1.0, 6.0, 10.0, 6.0])


@settings(max_examples=60)
@given(st.lists(st.tuples(st.floats(0.1, 1e3), st.floats(0, 1e3), st.booleans(),
                          st.booleans()), min_size=1, max_size=4))
def test_routh_agrees_with_numpy_roots(spec) -> None:  # type: ignore[no-untyped-def]
    roots: list[complex] = []
    for re, im, unstable, pair in spec:
        re = re if unstable else -re
        roots += [complex(re, im), complex(re, -im)] if pair and im > 0 else [complex(re, 0)]
    poly = np.real(np.poly(roots))
    table = routh.routh(poly)
    assert table.sign_changes == sum(r.real > 0 for r in roots)
    assert table.stable == all(r.real < 0 for r in roots)


@pytest.mark.parametrize("controller", ["M1", "M2"])
@pytest.mark.parametrize("theta", [0.0, 0.5, 1.2, math.pi / 2])
def test_closed_form_equals_state_space(controller: str, theta: float) -> None:
    config = load_config(None, {"experiment.controller": controller,
                                "control.cascade.y.position_kt": 0.15})
    f = np.array([0.3, 1.0, 5.0, 22.0, 100.0, 600.0])
    closed = ceam.ceam_m12(config, theta, f)
    ss = ceam.coupled_system(config, theta)
    for name, value in closed.items():
        np.testing.assert_allclose(value, ss.response("eps", name, f), rtol=1e-9, atol=1e-18)


def test_ideal_observer_polynomial_from_the_time_domain_equations() -> None:
    """(38)-(39) re-derived: equal to det(sI - A) of the ideal-observer ACPDC written out."""
    config = load_config(None, {"experiment.controller": "M3",
                                "control.ladrc.y.omega_c_rad_s": 400.0,
                                "control.ladrc.y.omega_o_rad_s": 2000.0})
    theta = 0.7
    n = {"x": -math.sin(theta), "y": math.cos(theta)}
    g = config.coupling_gains()
    a = np.zeros((4, 4))  # states y_x, v_x, y_y, v_y; eps = -(n_x y_x + n_y y_y) for r = 0
    for i, (axis, m_i, c_i) in enumerate((("x", g.mx, g.cx), ("y", g.my, g.cy))):
        lg = configured_ladrc_gains(config, axis)
        kp, kd = ladrc_gains(lg.omega_c, lg.xi)
        q = g.cc * (m_i * kp + c_i)
        a[2 * i, 2 * i + 1] = 1.0
        a[2 * i + 1, 2 * i] = -kp
        a[2 * i + 1, 2 * i + 1] = -kd
        for j, other in enumerate(("x", "y")):
            a[2 * i + 1, 2 * j] += -q * n[axis] * n[other]
    np.testing.assert_allclose(ceam.ceam_m3_ideal(config, theta), np.poly(a), rtol=1e-9)


LINE = {"experiment.trajectory": "line", "trajectory.line.angle_rad": 0.6,
        "trajectory.line.speed_mps": 0.05}
MISMATCH = {"M1": {"control.cascade.y.position_kt": 0.125},
            "M2": {"control.cascade.y.position_kt": 0.125},
            "M3": {"control.ladrc.y.omega_c_rad_s": 300.0,
                   "control.ladrc.y.omega_o_rad_s": 1500.0}}


@pytest.mark.parametrize("controller", ["M1", "M2", "M3"])
def test_line_steady_state_matches_the_simulation(controller: str) -> None:
    config = load_config(None, {"experiment.controller": controller, **LINE,
                                "experiment.duration_s": 1.0, **MISMATCH[controller]})
    predicted = ceam.line_steady_state(config, 0.6, 0.05)
    trace = simulate(config)
    measured = trace.data["eps_est"][trace.data["t"] > 0.6].mean()
    assert abs(predicted) > 5e-6  # the mismatch leaves an error worth predicting
    assert measured == pytest.approx(predicted, rel=0.02)


@pytest.mark.parametrize("controller", ["M1", "M2", "M3"])
@pytest.mark.parametrize("freq_hz", [1.0, 5.0, 22.0])
def test_sinusoidal_disturbance_response_matches_the_simulation(controller: str,
                                                                 freq_hz: float) -> None:
    """A force sine on Y while moving along a line: amplitude within 5 %, phase within 3 deg.
    (Measured: M1/M2 within 0.3 %; M3 about 3 % low, since the simulated observer is the
    discrete one, whose gains differ from the continuous (28) by O(omega_o T) = 0.28.)"""
    base = load_config(None, {"experiment.controller": controller})
    gain = ceam.disturbance_gain(base, 0.6, "y", freq_hz)[0]
    amplitude = min(40.0, 10e-6 / abs(gain))
    start = 0.3
    config = load_config(None, {
        "experiment.controller": controller, **LINE,
        "experiment.duration_s": start + max(1.0, 6.0 / freq_hz) + 0.2,
        "disturbance.events": ["shake"], "disturbance.event.shake.kind": "force_sine",
        "disturbance.event.shake.axis": "y", "disturbance.event.shake.value": amplitude,
        "disturbance.event.shake.frequency_hz": freq_hz,
        "disturbance.event.shake.start_time_s": start})
    trace = simulate(config)
    t = trace.data["t"]
    keep = t > start + max(0.2, 2.0 / freq_hz)
    tt, eps = t[keep] - start, trace.data["eps_est"][keep]
    basis = np.column_stack([np.sin(2 * np.pi * freq_hz * tt), np.cos(2 * np.pi * freq_hz * tt),
                             np.ones_like(tt)])
    s_coef, c_coef, _ = np.linalg.lstsq(basis, eps, rcond=None)[0]
    measured = complex(s_coef, c_coef)  # a sin + b cos = Im((a + j b) exp(j w t))
    predicted = gain * amplitude
    assert abs(measured) == pytest.approx(abs(predicted), rel=0.05)
    assert abs(math.degrees(np.angle(measured / predicted))) < 3.0


def test_the_gate_refuses_an_unstable_parameter_set(capsys) -> None:  # type: ignore
    unstable = {"experiment.controller": "M2", "control.m2.cx": 20000.0,
                "control.m2.cy": 20000.0}
    with pytest.raises(ConfigError, match=r"Routh table unstable .* s\^\d+"):
        load_config(None, unstable)
    code = main(["sim", "--controller", "M2", "--set", "control.m2.cx=20000",
                 "--set", "control.m2.cy=20000", "--duration", "0.1",
                 "--set", "experiment.window_start_s=0.01"])
    err = capsys.readouterr().err
    assert code == 2 and "Routh" in err and len(err.strip().splitlines()) == 1
    # the analysis itself still runs on it and says so
    assert main(["ceam", "--controller", "M2", "--set", "control.m2.cx=20000",
                 "--set", "control.m2.cy=20000"]) == 0
    assert "verdict: unstable" in capsys.readouterr().out


@pytest.mark.slow
def test_ceam_command_json_and_plots(tmp_path: Path, capsys) -> None:  # type: ignore
    out = tmp_path / "ceam.json"
    assert main(["ceam", "--json", str(out), "--plot", str(tmp_path / "plots")]) == 0
    data = json.loads(out.read_text())
    assert data["schema"] == "xyc.ceam/1"
    for name in ("M1", "M2", "M3"):
        r = data["controllers"][name]
        assert r["stable"] is True and r["routh"]["verdict"] == "stable"
        assert set(r["disturbance_to_contour_error"]["y"]) == {"1", "5", "22", "100"}
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == [
        "ceam_bode.png", "ceam_fig3.png"]
    text = capsys.readouterr().out
    assert "Routh table, order 10" in text and "ideal observer (38)-(39)" in text
