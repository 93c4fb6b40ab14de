"""CEAM: Routh verdicts against numpy.roots, the closed form against a direct state-space
computation, and the analysis against the time-domain simulation."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xy_contour_control.core import ceam, routh
from xy_contour_control.core.ceam import coupled_system
from xy_contour_control.core.experiment import load_experiment as load_config
from xy_contour_control.core.gains import cascade_gains as configured_cascade_gains
from xy_contour_control.core.gains import ladrc_gains as configured_ladrc_gains
from xy_contour_control.core.simulator import simulate
from xy_contour_control.core.stability import stability
from xy_contour_control.core.tuning import ladrc_gains
from xy_contour_control.tools.cli import main
from xy_interfaces_py.config import ExperimentConfig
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


def test_routh_of_leading_zeros_and_a_negative_leading_coefficient() -> None:
    """Leading zero coefficients are no part of the polynomial, a negative leading one is the
    same polynomial's sign, and the zero polynomial has no table."""
    plain = routh.routh([1.0, 6.0, 11.0, 6.0])  # (s+1)(s+2)(s+3)
    for same in ([0.0, 0.0, 1.0, 6.0, 11.0, 6.0], [-1.0, -6.0, -11.0, -6.0]):
        table = routh.routh(same)
        assert (table.verdict, table.sign_changes) == ("stable", 0)
        assert np.allclose(np.array(table.rows), np.array(plain.rows), rtol=1e-12)
    flipped = routh.routh([-1.0, 6.0, 11.0, 6.0])  # one root in the right half plane
    assert (flipped.verdict, flipped.sign_changes) == ("unstable", 1)
    with pytest.raises(ValueError, match="zero polynomial"):
        routh.routh([0.0, 0.0, 0.0])


def test_routh_zero_in_the_first_column() -> None:
    poly = [1.0, 1.0, 2.0, 2.0, 3.0]  # the textbook case: a zero at s^2, two RHP roots
    table = routh.routh(poly)
    assert any("epsilon" in n for n in table.notes)
    assert table.verdict == "unstable" and table.sign_changes == rhp(np.array(poly)) == 2


def test_routh_table_entries() -> None:
    rows = routh.routh([1.0, 6.0, 11.0, 6.0]).rows  # (s+1)(s+2)(s+3)
    np.testing.assert_allclose([r[0] for r in rows], [1.0, 6.0, 10.0, 6.0])


@pytest.mark.parametrize("poly, row, expected, changes", [
    # (s - 1)(s + 1)(s + 2): the s^1 row vanishes; aux 2 s^2 - 2, its derivative 4 s
    ([1.0, 2.0, -1.0, -2.0], 2, [4.0, 0.0], 1),
    # (s^2 - 1)(s^2 - 4): the s^3 row is zero from the start; aux s^4 - 5 s^2 + 4 -> 4 s^3 - 10 s
    ([1.0, 0.0, -5.0, 0.0, 4.0], 1, [4.0, -10.0, 0.0], 2),
])
def test_routh_rows_of_zeros_by_hand(poly: list[float], row: int, expected: list[float],
                                     changes: int) -> None:
    """A row of zeros is replaced by the derivative of the auxiliary polynomial above it
    (by hand; a positive factor is free, so compared up to one) and the verdict is never
    better than marginal; the sign changes count the RHP roots."""
    table = routh.routh(poly)
    got = np.asarray(table.rows[row][:len(expected)])
    factor = got[0] / expected[0]
    assert factor > 0
    np.testing.assert_allclose(got, factor * np.asarray(expected), atol=1e-12 * abs(factor))
    assert table.sign_changes == changes == rhp(np.array(poly)) and table.verdict == "unstable"
    assert any("auxiliary polynomial" in note for note in table.notes)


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


M3_APART = {"experiment.controller": "M3",  # every pair a formula combines set apart
            "plant.x.mass_kg": 23.0, "control.x.nominal_mass_kg": 19.0,
            "plant.y.mass_kg": 4.5, "control.y.nominal_mass_kg": 3.5,
            "plant.x.viscous_n_s_per_m": 12.0, "plant.y.viscous_n_s_per_m": 3.0,
            "control.ladrc.x.omega_c_rad_s": 520.0, "control.ladrc.x.xi": 0.9,
            "control.ladrc.x.omega_o_rad_s": 2600.0,
            "control.ladrc.y.omega_c_rad_s": 430.0, "control.ladrc.y.xi": 1.2,
            "control.ladrc.y.omega_o_rad_s": 2100.0,
            "control.m3.cc": 0.8, "control.m3.cx": 1.2e5, "control.m3.cy": 1.6e5,
            "control.m3.mx": 0.3, "control.m3.my": 0.7}


def assert_state_space(ss: ceam.StateSpace, n: int, derivative: Any) -> None:
    """``ss`` equals the linear system ``derivative(x, w) -> (dx/dt, z)``, column by column."""
    m = len(ceam.INPUTS)
    columns = [derivative(np.eye(n)[k], np.zeros(m)) for k in range(n)]
    inputs = [derivative(np.zeros(n), np.eye(m)[k]) for k in range(m)]
    np.testing.assert_allclose(ss.A, np.column_stack([c[0] for c in columns]), rtol=1e-12)
    np.testing.assert_allclose(ss.B, np.column_stack([c[0] for c in inputs]), rtol=1e-12,
                               atol=1e-9)
    np.testing.assert_allclose(ss.C, np.column_stack([c[1] for c in columns]), atol=1e-15)
    np.testing.assert_allclose(ss.D, np.column_stack([c[1] for c in inputs]), atol=1e-15)


def _m3_derivative(values: dict[str, object], theta: float, x: np.ndarray,
                   w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ACPDC loop written out from the paper's equations, state by state, with none of
    the module's code: plant (1)-(2) with viscous friction, LESO (23) with the bandwidth gains
    (28), law (29)/(31) (+ the tracking form's feedforward), APC/CCC along the normal on a line.
    States ``[p, v, z1, z2, z3]`` per axis (X then Y); ``w`` = ``ceam.INPUTS``. Returns
    ``(dx/dt, [eps, e_x, e_y])``."""
    r = {"x": w[0:3], "y": w[3:6]}
    load = {"x": w[6], "y": w[7]}
    normal = {"x": -math.sin(theta), "y": math.cos(theta)}
    state = {"x": x[0:5], "y": x[5:10]}
    eps = sum(normal[a] * (r[a][0] - state[a][0]) for a in ("x", "y"))
    tracking = values.get("control.ladrc.form") == "tracking"
    out = []
    for a in ("x", "y"):
        p, v, z1, z2, z3 = state[a]
        m, b = float(values[f"plant.{a}.mass_kg"]), float(values[f"plant.{a}.viscous_n_s_per_m"])
        b0 = 1.0 / float(values[f"control.{a}.nominal_mass_kg"])
        wc, xi = float(values[f"control.ladrc.{a}.omega_c_rad_s"]), \
            float(values[f"control.ladrc.{a}.xi"])
        wo = float(values[f"control.ladrc.{a}.omega_o_rad_s"])
        cc = float(values["control.m3.cc"])
        dp = cc * float(values[f"control.m3.m{a}"]) * normal[a] * eps   # APC: position
        da = cc * float(values[f"control.m3.c{a}"]) * normal[a] * eps   # CCC: acceleration
        u0 = wc ** 2 * (r[a][0] + dp - z1) - 2.0 * xi * wc * z2 + da
        if tracking:
            u0 += 2.0 * xi * wc * r[a][1] + r[a][2]
        force = (u0 - z3) / b0
        error = p - z1
        out += [v, (force - b * v + load[a]) / m,
                z2 + 3.0 * wo * error, z3 + b0 * force + 3.0 * wo ** 2 * error, wo ** 3 * error]
    outputs = [eps, r["x"][0] - state["x"][0], r["y"][0] - state["y"][0]]
    return np.array(out), np.array(outputs)


@pytest.mark.parametrize("form", ["paper", "tracking"])
@pytest.mark.parametrize("theta", [0.0, 0.7, 2.3])
def test_m3_state_space_is_the_loop_written_out(form: str, theta: float) -> None:
    """The state space the CEAM analyses for M3 (the gate, the frequency responses) is the
    loop of the paper's equations, written out independently above: A, B, C, D equal, with
    the plant's and the controller's masses, both axes' gains and the coupling gains apart."""
    values = {**M3_APART, "control.ladrc.form": form}
    ss = ceam.coupled_system(load_config(None, values), theta)
    assert_state_space(ss, 10, lambda x, w: _m3_derivative(values, theta, x, w))


def _cascade_derivative(config: ExperimentConfig, theta: float, x: np.ndarray,
                        w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The P-PI-PI cascade of M1/M2 written out (the module docstring's loop: P position
    loop plus the CCC velocity offset, PI velocity loop on the filtered velocity, ideal
    current loop (2), viscous friction), with none of the module's code. States
    ``[p, v, v_f, I]`` per axis; no feedforward, so ``rv`` and ``ra`` enter nowhere."""
    r = {"x": w[0], "y": w[3]}
    load = {"x": w[6], "y": w[7]}
    normal = {"x": -math.sin(theta), "y": math.cos(theta)}
    state = {"x": x[0:4], "y": x[4:8]}
    eps = sum(normal[a] * (r[a] - state[a][0]) for a in ("x", "y"))
    coupling = config.coupling_gains()
    ccc = {"x": coupling.cc * coupling.cx, "y": coupling.cc * coupling.cy} \
        if config.experiment.controller == "M2" else {"x": 0.0, "y": 0.0}
    out = []
    for a in ("x", "y"):
        p, v, vf, integral = state[a]
        g = configured_cascade_gains(config, a)
        plant = config.plant.axis(a)
        v_ref = g.kp * (r[a] - p) + ccc[a] * normal[a] * eps
        force = g.kvp * (v_ref - vf) + integral
        out += [v, (force - plant.viscous_n_s_per_m * v + load[a]) / plant.mass_kg,
                (v - vf) / g.tau_v_s, g.kvk * (v_ref - vf)]
    return np.array(out), np.array([eps, r["x"] - state["x"][0], r["y"] - state["y"][0]])


@pytest.mark.parametrize("controller", ["M1", "M2"])
def test_cascade_state_space_is_the_loop_written_out(controller: str) -> None:
    """As for M3: the cascade's state space (every input, the feedforward ones included)
    equals the loop written out, masses and the two axes' gains apart."""
    config = load_config(None, {"experiment.controller": controller,
                                "plant.x.mass_kg": 23.0, "control.x.nominal_mass_kg": 19.0,
                                "plant.y.viscous_n_s_per_m": 3.0,
                                "control.cascade.y.position_kt": 0.15,
                                "control.m2.cc": 0.8, "control.m2.cx": 300.0,
                                "control.m2.cy": 200.0})
    theta = 0.7
    ss = ceam.coupled_system(config, theta)
    assert_state_space(ss, 8, lambda x, w: _cascade_derivative(config, theta, x, w))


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


def test_the_closed_form_of_the_cascade_refuses_m3() -> None:
    with pytest.raises(ValueError, match="cascade"):
        ceam.ceam_m12(load_config(None, {"experiment.controller": "M3"}), 0.5, np.array([1.0]))


def test_the_stability_gate_judges_the_least_stable_path_angle_up_to_a_right_angle() -> None:
    """The gate's table is that of the angle in [0, pi/2] whose roots reach farthest right,
    recomputed here from ``coupled_system`` over the same 19 angles; for M3 with Y's loop
    the slower one it is the Y axis' path, pi/2."""
    config = load_config(None, {"experiment.controller": "M3",
                                "control.ladrc.y.omega_c_rad_s": 300.0})
    margins = [float(np.max(np.roots(coupled_system(config, th).characteristic()).real))
               for th in np.linspace(0.0, math.pi / 2, 19)]
    table, angle = stability(config)
    assert angle == pytest.approx(math.pi / 2) and int(np.argmax(margins)) == 18
    expected = routh.routh(coupled_system(config, math.pi / 2).characteristic())
    assert table.rows == expected.rows and table.verdict == "stable"


@pytest.mark.parametrize("controller", ["M1", "M2", "M3"])
def test_the_line_polynomials_are_the_coupled_systems(controller: str) -> None:
    """line_polynomials forms every angle's characteristic polynomial from the axis loops
    (the determinant lemma); each is coupled_system's ``det(s I - A)``; many configurations
    at once give each one's polynomials exactly."""
    from xy_contour_control.core.ceam import line_polynomials, many_line_polynomials

    configs = [load_config(None, {"experiment.controller": controller, "plant.y.mass_kg": y,
                                  "control.m2.cx": 900.0, "control.m3.mx": mx})
               for y, mx in ((6.5, 0.8), (2.0, 0.0), (14.0, 2.5))]
    thetas = np.linspace(0.0, math.pi / 2, 7)
    together = many_line_polynomials(configs, thetas)
    for config, rows in zip(configs, together):
        assert np.array_equal(rows, line_polynomials(config, thetas))
        for theta, got in zip(thetas, rows):
            expected = coupled_system(config, float(theta)).characteristic()
            assert np.allclose(got, expected, rtol=1e-11, atol=0.0), theta


@pytest.mark.parametrize("controller", ["M1", "M3"])
def test_the_axis_loops_of_many_configurations_are_each_ones(controller: str) -> None:
    """The loops of configurations built together (a sweep's screen) are each configuration's
    own, to the last bit: masses, friction, gains and the LADRC form differ from one to the
    next."""
    from xy_contour_control.core.ceam import _axis, _axis_loops

    rng = np.random.default_rng(5)
    configs = [load_config(None, {
        "experiment.controller": controller, "control.ladrc.form": form,
        "plant.x.mass_kg": float(rng.uniform(5.0, 40.0)),
        "plant.y.viscous_n_s_per_m": float(rng.uniform(0.0, 20.0)),
        "control.ladrc.y.omega_o_rad_s": float(rng.uniform(500.0, 5000.0)),
        "control.cascade.x.position_kt": float(rng.uniform(0.1, 0.5))})
        for form in ("paper", "tracking", "paper")]
    for axis in ("x", "y"):
        a, b, c = _axis_loops(configs, axis)
        assert a.shape[0] == b.shape[0] == len(configs)
        for k, config in enumerate(configs):
            one = _axis(config, axis)
            assert np.array_equal(a[k], one[0]) and np.array_equal(b[k], one[1])
            assert np.array_equal(c, one[2])
        assert not np.array_equal(a[0], a[1])


def test_the_routh_screen_of_polynomials_against_their_roots() -> None:
    """clearly_stable_rows on polynomials made from known roots (degrees 1-10, moduli over
    six decades, one root in ten in the right half plane): it passes exactly those whose
    every root lies left of ``-margin`` times the roots' geometric-mean modulus, rows of every
    degree at once; a polynomial with a coefficient of either sign missing, or not finite,
    is never passed."""
    from xy_contour_control.core.routh import clearly_stable_rows

    rng = np.random.default_rng(3)
    counts = {"passed": 0, "not": 0}
    for n in range(1, 11):
        rows, truths = [], []
        for _ in range(120):
            roots: list[complex] = []
            while len(roots) < n:
                side = 1.0 if rng.random() < 0.9 else -1.0
                re = -side * 10 ** rng.uniform(-2, 4)
                if n - len(roots) >= 2 and rng.random() < 0.5:
                    im = 10 ** rng.uniform(-2, 4)
                    roots += [complex(re, im), complex(re, -im)]
                else:
                    roots.append(complex(re, 0.0))
            r = np.array(roots)
            rows.append(np.real(np.poly(r)))
            truths.append(bool((r.real < -1e-3 * np.abs(np.prod(r)) ** (1 / n)).all()))
        got = clearly_stable_rows(np.array(rows), 1e-3)
        assert got.tolist() == truths, n
        counts["passed"] += int(got.sum())
        counts["not"] += int((~got).sum())
    assert min(counts.values()) >= 200, counts
    odd = np.array([[1.0, 3.0, 0.0, 1.0], [1.0, -3.0, 3.0, 1.0], [1.0, 3.0, np.nan, 1.0],
                    [0.0, 1.0, 2.0, 1.0]])
    assert not clearly_stable_rows(odd, 1e-3).any()


def test_the_gate_screen_never_passes_what_routh_refuses() -> None:
    """On random parameter sets of the three controllers (masses, gains, coupling), stable
    and unstable: every set the screen passes, Routh finds stable, and the gate's verdict is
    Routh's (the screen passes most of the stable sets); the sets screened together (a
    sweep's chunk, the controllers mixed) get the verdicts they get one by one."""
    from xy_contour_control.core.stability import check_stable, clearly_stable, screen
    from xy_interfaces_py.config import load_config as load_unchecked

    rng = np.random.default_rng(7)
    verdicts = {"screened": 0, "stable": 0, "unstable": 0}
    configs, singles = [], []
    for k in range(120):
        controller = ("M1", "M2", "M3")[k % 3]
        values: dict[str, object] = {
            "experiment.controller": controller,
            "plant.x.mass_kg": float(rng.uniform(2.0, 60.0)),
            "plant.y.mass_kg": float(rng.uniform(1.0, 20.0)),
            "plant.x.viscous_n_s_per_m": float(rng.uniform(0.0, 40.0)),
            "control.cascade.x.position_kt": float(rng.uniform(0.05, 0.6)),
            "control.m2.cc": float(rng.uniform(0.0, 3.0)),
            "control.m2.cx": float(10 ** rng.uniform(1.0, 4.6)),
            "control.m2.cy": float(10 ** rng.uniform(1.0, 4.6)),
            "control.ladrc.x.omega_c_rad_s": float(rng.uniform(100.0, 900.0)),
            "control.ladrc.x.omega_o_rad_s": float(rng.uniform(1000.0, 5000.0)),
            "control.m3.cc": float(rng.uniform(0.0, 3.0)),
            "control.m3.cx": float(10 ** rng.uniform(3.0, 6.5)),
            "control.m3.mx": float(rng.uniform(-2.0, 3.0)),
            "control.x.nominal_mass_kg": float(rng.uniform(5.0, 60.0)),
        }
        try:
            config = load_unchecked(None, values)  # (the gate not run at load)
        except ConfigError:
            continue
        routh_stable = stability(config)[0].stable
        verdicts["stable" if routh_stable else "unstable"] += 1
        configs.append(config)
        singles.append(clearly_stable(config))
        if singles[-1]:
            verdicts["screened"] += 1
            assert routh_stable, values
        try:
            check_stable(config)
            gate = True
        except ConfigError:
            gate = False
        assert gate == routh_stable, values
    assert verdicts["unstable"] >= 10 and verdicts["stable"] >= 10, verdicts
    assert verdicts["screened"] >= 0.8 * verdicts["stable"], verdicts
    assert screen(configs) == singles
