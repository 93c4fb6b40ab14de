"""The PMLSM plant against closed-form answers."""

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from xy_contour_control.core.experiment import load_experiment as load_config
from xy_contour_control.core.simulator import simulate
from xy_interfaces_py.config import PlantAxisParams, events_from_params
from xy_interfaces_py.errors import ConfigError, InputError
from xy_plant_sim.core.disturbance import DisturbanceEvent, DisturbanceSchedule, paper_case
from xy_plant_sim.core.plant import XyPlant
from xy_plant_sim.core.pmlsm import PmlsmAxis, axis_step, friction_n, siemens_optimum_current_pi

from .conftest import short_config

T = 1e-4


def axis_params(**changes: float) -> PlantAxisParams:
    return replace(load_config().plant.x, **changes)  # type: ignore[arg-type]


def run(axis: PmlsmAxis, force: float, seconds: float, load: float = 0.0) -> None:
    for _ in range(int(round(seconds / T))):
        axis.step(force, load, 0.0, T)


def test_constant_force_without_friction_is_a_parabola() -> None:
    axis = PmlsmAxis(axis_params(viscous_n_s_per_m=0.0, coulomb_n=0.0, static_n=0.0))
    run(axis, 42.0, 0.05)
    a = 42.0 / 21.0
    assert axis.velocity_mps == pytest.approx(a * 0.05, rel=1e-12)
    assert axis.position_m == pytest.approx(0.5 * a * 0.05 ** 2, rel=1e-12)


def test_step_response_with_viscous_friction() -> None:
    b, m, f = 10.0, 21.0, 50.0
    axis = PmlsmAxis(axis_params(viscous_n_s_per_m=b, coulomb_n=0.0, static_n=0.0))
    t = 0.3
    run(axis, f, t)
    tau = m / b
    v = f / b * (1.0 - math.exp(-t / tau))
    p = f / b * (t - tau * (1.0 - math.exp(-t / tau)))
    assert axis.velocity_mps == pytest.approx(v, rel=1e-9)
    assert axis.position_m == pytest.approx(p, rel=1e-9)


def test_force_saturates_at_peak() -> None:
    axis = PmlsmAxis(axis_params(viscous_n_s_per_m=0.0, coulomb_n=0.0, static_n=0.0))
    run(axis, 1e6, 0.01)
    assert axis.force_n == 216.0
    assert axis.velocity_mps == pytest.approx(216.0 / 21.0 * 0.01, rel=1e-12)


def test_coulomb_friction_holds_a_small_force() -> None:
    axis = PmlsmAxis(axis_params())  # Coulomb 3 N
    run(axis, 2.0, 0.2)
    # the regularised model creeps at about v_sm * atanh(F / Fc); no break-away
    assert abs(axis.velocity_mps) < 1e-4
    run(axis, 6.0, 0.2)
    assert axis.velocity_mps > 1e-3


def test_stribeck_peak_exceeds_coulomb_near_zero_velocity() -> None:
    p = axis_params(static_n=5.0)
    assert friction_n(p, 2e-4) > friction_n(p, 0.05) - p.viscous_n_s_per_m * 0.05 > 2.9
    with pytest.raises(ConfigError, match="static_n"):
        axis_params(static_n=1.0)


def test_encoder_rounds_to_nearest_count() -> None:
    plant = XyPlant.from_config(load_config())
    for position in (0.0, 1.2e-7, 2.6e-7, -7.6e-7, 1.0000003e-2):
        plant.axes[0].position_m = position
        measured, _ = plant.measured()
        counts = measured / 5e-7
        assert counts == pytest.approx(round(counts), abs=1e-6)
        assert abs(measured - position) <= 2.5e-7 + 1e-15


def test_bad_step_size_refused() -> None:
    axis = PmlsmAxis(axis_params())
    for dt in (0.0, -1e-4, math.nan, math.inf):
        with pytest.raises(InputError):
            axis.step(0.0, 0.0, 0.0, dt)


@pytest.mark.parametrize("name, value", [("mass_kg", math.nan), ("mass_kg", -1.0),
                                         ("peak_force_n", 10.0), ("coulomb_n", -0.1)])
def test_bad_axis_parameters_refused(name: str, value: float) -> None:
    with pytest.raises(ConfigError, match=name):
        axis_params(**{name: value})


def test_siemens_optimum_gains() -> None:
    kp, ki = siemens_optimum_current_pi(19.2, 6.47e-3, 1.5e-4)
    assert kp == pytest.approx(6.47e-3 / 3e-4)
    assert ki / kp == pytest.approx(19.2 / 6.47e-3)  # PI zero cancels L/R


def test_electrical_model_tracks_a_current_reference() -> None:
    axis = PmlsmAxis(axis_params(viscous_n_s_per_m=0.0, coulomb_n=0.0, static_n=0.0),
                     electrical=True)
    # 0.5 A, well inside the 24 V bus; a load balancing the force keeps the mover (and its
    # back EMF) near zero, so the PI settles on the reference exactly
    run(axis, 45.0, 0.01, load=-45.0)
    assert abs(axis.velocity_mps) < 1e-3
    assert axis.current_a == pytest.approx(0.5, rel=1e-4)
    assert axis.force_n == pytest.approx(45.0, rel=1e-4)


def test_electrical_model_is_limited_by_the_bus() -> None:
    axis = PmlsmAxis(axis_params(viscous_n_s_per_m=0.0, coulomb_n=0.0, static_n=0.0),
                     electrical=True)
    run(axis, 216.0, 0.002)
    # at most 24 V / 19.2 ohm = 1.25 A at standstill, below the 2.4 A the command asks
    assert axis.current_a <= 24.0 / 19.2 + 1e-9


def test_halving_the_substep_changes_the_metrics_negligibly() -> None:
    """2 -> 4 RK4 sub-steps. The integration error itself is far below a nanometre, but a
    difference that flips one encoder count (0.5 um) is fed back and stays: the traces may
    part by up to a count, so a maximum may move by up to a count; rms values agree to 0.1 %."""
    traces = []
    for substeps in (2, 4):
        config = short_config(1.0, plant__substeps=substeps, experiment__controller="M3",
                              experiment__case="2", **{"disturbance.case2_time_s": 0.5})
        traces.append(simulate(config))
    a, b = (tr.metrics() for tr in traces)
    for group, key in (("contour_error_um", "estimated"), ("contour_error_um", "true"),
                       ("axis_error_um", "x"), ("axis_error_um", "y")):
        ma, mb = a[group][key], b[group][key]  # type: ignore[index]
        assert abs(ma["rms"] - mb["rms"]) < 1e-3 * ma["rms"], (group, key)
        assert abs(ma["max"] - mb["max"]) <= 0.5 + 1e-9, (group, key)
    for axis in ("x", "y"):
        gap = abs(traces[0].data[f"true_{axis}"] - traces[1].data[f"true_{axis}"]).max()
        assert gap < 5e-7


def test_paper_cases_as_data() -> None:
    assert XyPlant.from_config(load_config(None, {"experiment.case": "0"})).events == ()
    c1 = XyPlant.from_config(load_config(None, {"experiment.case": "1"})).events
    assert {(e.kind, e.axis) for e in c1} == {("force_step", "y"), ("added_mass", "y")}
    pull = next(e for e in c1 if e.kind == "force_step")
    assert pull.value == pytest.approx(-0.5 * 9.80665)
    c2 = XyPlant.from_config(load_config(None, {"experiment.case": "2"})).events
    assert all(e.start_time_s == 1.0 for e in c2)
    assert sum(e.value for e in c2 if e.kind == "added_mass") == pytest.approx(1.0)


def test_schedule_time_and_position_triggers() -> None:
    events = [DisturbanceEvent("a", "x", "force_step", 2.0, start_time_s=0.1),
              DisturbanceEvent("b", "y", "force_ramp", 10.0, start_position_m=0.01),
              DisturbanceEvent("c", "y", "added_mass", 0.3, duration_s=0.5),
              DisturbanceEvent("d", "x", "force_sine", 1.0, frequency_hz=5.0)]
    s = DisturbanceSchedule(events)
    assert s.sample(0.0, 0.0, 0.0) == (0.0, 0.0, 0.0, 0.3)
    fx, fy, _, my = s.sample(0.15, 0.0, 0.005)
    assert fx == pytest.approx(2.0 + math.sin(2 * math.pi * 5 * 0.15)) and fy == 0.0
    s.sample(0.2, 0.0, 0.011)  # crosses 0.01 here: the ramp starts at t = 0.2
    _, fy, _, my = s.sample(0.7, 0.0, 0.02)
    assert fy == pytest.approx(10.0 * 0.5) and my == 0.0


def test_a_position_trigger_fires_on_reaching_its_position_and_masses_go_to_their_axis() -> None:
    """A position trigger fires at the sample whose position equals it (not only once the axis
    is past it); an added mass counts on the axis it names."""
    s = DisturbanceSchedule([DisturbanceEvent("b", "y", "force_step", 4.0, start_position_m=0.01),
                             DisturbanceEvent("m", "x", "added_mass", 0.2)])
    assert s.sample(0.0, 0.0, 0.0) == (0.0, 0.0, 0.2, 0.0)
    assert s.sample(0.1, 0.0, 0.01) == (0.0, 4.0, 0.2, 0.0)


def test_a_paper_case_other_than_0_1_2_is_refused() -> None:
    for case in ("3", "", "1 "):
        with pytest.raises(ConfigError, match="0, 1 or 2"):
            paper_case(case, 0.5, 9.80665, -1.0, 1.0)


def test_user_events_from_params() -> None:
    config = load_config(None, {
        "disturbance.events": ["kick"],
        "disturbance.event.kick.kind": "force_sine", "disturbance.event.kick.axis": "y",
        "disturbance.event.kick.value": 3.0, "disturbance.event.kick.frequency_hz": 22.0})
    (event,) = XyPlant.from_config(config).events
    assert event.kind == "force_sine" and event.frequency_hz == 22.0


@pytest.mark.parametrize("params, name", [
    ({"disturbance.event.kick.kind": "force_step"}, "axis"),
    ({"disturbance.event.kick.kind": "shove", "disturbance.event.kick.axis": "y",
      "disturbance.event.kick.value": 1.0}, "kind"),
    ({"disturbance.event.kick.kind": "force_step", "disturbance.event.kick.axis": "z",
      "disturbance.event.kick.value": 1.0}, "axis"),
    ({"disturbance.event.kick.kind": "force_step", "disturbance.event.kick.axis": "y",
      "disturbance.event.kick.value": 1.0, "disturbance.event.kick.colour": 1}, "colour"),
])
def test_bad_user_events(params: dict, name: str) -> None:
    with pytest.raises(ConfigError, match=name):
        events_from_params(["kick"], params)


@given(st.floats(-500, 500), st.floats(-20, 20), st.floats(0, 2))
def test_finite_commands_give_finite_states(force: float, load: float, mass: float) -> None:
    axis = PmlsmAxis(axis_params())
    for _ in range(20):
        axis.step(force, load, mass, T)
    assert math.isfinite(axis.position_m) and math.isfinite(axis.velocity_mps)


@pytest.mark.parametrize("changes", [{}, {"coulomb_n": 2.0, "static_n": 5.0,
                                          "stribeck_velocity_mps": 0.02,
                                          "friction_smoothing_mps": 0.01,
                                          "viscous_n_s_per_m": 7.0}])
def test_inlined_friction_matches_friction_n_bit_for_bit(changes: dict[str, float]) -> None:
    """The hot path of PmlsmAxis.step inlines friction_n; a plain RK4 over friction_n must
    give the very same numbers (with the defaults, and with every friction parameter set
    apart, so that no two of them can stand in for each other)."""
    prm = axis_params(**changes)
    axis = PmlsmAxis(prm, substeps=2)
    p = v = 0.0
    for k in range(300):
        force = 40.0 * math.sin(k * 0.05)
        axis.step(force, -1.0, 0.2, T)
        inv_m, h = 1.0 / (prm.mass_kg + 0.2), T / 2
        for _ in range(2):
            a1 = (force - 1.0 - friction_n(prm, v)) * inv_m
            v2 = v + 0.5 * h * a1
            a2 = (force - 1.0 - friction_n(prm, v2)) * inv_m
            v3 = v + 0.5 * h * a2
            a3 = (force - 1.0 - friction_n(prm, v3)) * inv_m
            v4 = v + h * a3
            a4 = (force - 1.0 - friction_n(prm, v4)) * inv_m
            p += h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
            v += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        assert (axis.position_m, axis.velocity_mps) == (p, v)


@pytest.mark.parametrize("electrical", [False, True])
def test_one_period_matches_an_independent_integrator(electrical: bool) -> None:
    """One control period of each model against scipy's adaptive RK45 on the same ODE,
    written out here: ``M v' = F - B v + load`` with the force held (ideal) or ``L i' = u - R i
    - K_e v`` with ``F = K_f i`` and the voltage of the current PI held over the period
    (``e = F*/K_f - i``, ``I += k_i T e``, ``u = k_p e + I``, inside the bus). The model's RK4
    (two substeps) is within its truncation error, far below what a wrong coefficient
    gives; the reported force is the period's mean (the current's trapezoid)."""
    from scipy.integrate import solve_ivp

    prm = axis_params(coulomb_n=0.0, static_n=0.0, viscous_n_s_per_m=14.0)
    axis = PmlsmAxis(prm, electrical=electrical)
    axis.reset(position_m=0.01, velocity_mps=0.05)
    axis.current_a = 0.3
    axis._current_integral_v = 1.5
    command, load, period = 40.0, -6.0, 1e-4
    if electrical:
        error = command / prm.force_constant_n_per_a - 0.3
        voltage = axis.current_kp * error + 1.5 + axis.current_ki * period * error
        assert abs(voltage) < axis.bus_voltage_v

        def ode(_t: float, x: list[float]) -> list[float]:
            p, v, i = x
            return [v, (prm.force_constant_n_per_a * i - prm.viscous_n_s_per_m * v + load)
                    / prm.mass_kg,
                    (voltage - prm.resistance_ohm * i - prm.emf_constant_v_s_per_m * v)
                    / prm.inductance_h]
        start = [0.01, 0.05, 0.3]
    else:
        def ode(_t: float, x: list[float]) -> list[float]:
            p, v = x
            return [v, (command - prm.viscous_n_s_per_m * v + load) / prm.mass_kg]
        start = [0.01, 0.05]
    exact = solve_ivp(ode, (0.0, period), start, method="RK45", rtol=1e-13, atol=1e-16).y[:, -1]
    axis.step(command, load, 0.0, period)
    # the change over the period, relative: the current's time constant L / R is close to
    # the substep, where RK4 is good to about 1e-6 of the change
    tolerance = 1e-5 if electrical else 1e-10
    moved = [axis.position_m - 0.01, axis.velocity_mps - 0.05]
    expected = [exact[0] - 0.01, exact[1] - 0.05]
    if electrical:
        moved.append(axis.current_a - 0.3)
        expected.append(exact[2] - 0.3)
        assert axis.force_n == pytest.approx(
            prm.force_constant_n_per_a * 0.5 * (0.3 + axis.current_a), rel=1e-12)
    else:
        assert axis.force_n == command
    assert moved == pytest.approx(expected, rel=tolerance)


def test_an_encoder_far_out_reads_the_position_as_it_is() -> None:
    """Beyond 2^52 counts every float is a whole number of counts: the reading is the
    position (to rounding), and a non-finite position reads as it is."""
    from xy_plant_sim.core.plant import quantise

    for position in (1e300, -1e300, 5e10):
        assert quantise(position, 1e-6) == pytest.approx(position, rel=1e-12)
    assert math.isinf(quantise(math.inf, 1e-6)) and math.isnan(quantise(math.nan, 1e-6))


def test_the_traces_friction_and_disturbance_columns_are_the_model_written_out() -> None:
    """The trace's friction and lumped-disturbance columns against the friction law of the
    model (Coulomb with a Stribeck peak, tanh-regularised, plus viscous) and the nominal-mass
    disturbance written out here in numpy, with every friction parameter set apart (and a
    smoothing velocity large enough to matter along the run)."""
    config = short_config(0.3, **{"plant.x.coulomb_n": 2.0, "plant.x.static_n": 5.0,
                                  "plant.x.stribeck_velocity_mps": 0.02,
                                  "plant.x.friction_smoothing_mps": 0.01,
                                  "plant.x.viscous_n_s_per_m": 7.0,
                                  "experiment.case": "1"})
    data = simulate(config).data
    v = data["vel_x"]
    coulomb = 2.0 + (5.0 - 2.0) * np.exp(-(v / 0.02) ** 2)
    expected = 7.0 * v + coulomb * np.tanh(v / 0.01)
    assert np.allclose(data["x_friction_n"], expected, rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(np.tanh(v / 0.01) - np.sign(v))) > 0.1  # the smoothing shows
    for axis in ("x", "y"):
        true_inv = 1.0 / (config.plant.axis(axis).mass_kg + data[f"{axis}_added_mass_kg"])
        nominal_inv = 1.0 / config.control.axis(axis).nominal_mass_kg
        assert np.allclose(data[f"{axis}_disturbance_mps2"],
                           (data[f"{axis}_load_n"] - data[f"{axis}_friction_n"]) * true_inv
                           + data[f"{axis}_force_n"] * (true_inv - nominal_inv),
                           rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("bus", [0.5, 24.0])
def test_the_current_loop_holds_its_integral_at_the_bus_limit(bus: float) -> None:
    """Conditional integration: a period whose voltage the bus clips in the direction of the
    current error leaves the PI's integral where it was (a bus below 1 V too); once the
    error turns, the integral moves again."""
    axis = PmlsmAxis(axis_params(), electrical=True, bus_voltage_v=bus)
    for force in (216.0, -216.0):
        _, _, _, integral, _ = axis_step(axis.constants, 0.0, 0.0, 0.0, 0.0, force, 0.0, 0.0, T)
        assert integral == 0.0, force
    small = 1e-3  # [N] a command whose voltage the bus does not clip
    _, _, _, integral, _ = axis_step(axis.constants, 0.0, 0.0, 0.0, 0.0, small, 0.0, 0.0, T)
    assert integral > 0.0
