"""Tuning rules, the cascade and the LADRC/LESO against closed-form answers."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from xy_contour_control.core.cascade import CascadeAxisController, CascadeGains
from xy_contour_control.core.experiment import load_experiment as load_config
from xy_contour_control.core.gains import cascade_gains
from xy_contour_control.core.gains import ladrc_gains as configured_ladrc_gains
from xy_contour_control.core.ladrc import LadrcAxisController, LadrcGains
from xy_contour_control.core.tuning import (
    ladrc_gains,
    leso_gains_continuous,
    leso_gains_discrete,
    leso_transition,
    position_p_gain,
    velocity_loop_time_constant,
    velocity_pi_oscillation_index,
)
from xy_interfaces_py.errors import ConfigError, SafetyTrip

T = 1e-4


def test_oscillation_index_gives_the_designed_resonance_peak() -> None:
    """h = 5 means M_r = (h + 1) / (h - 1) = 1.5 for the type-II velocity loop."""
    m, teq, h = 21.0, 5.5e-4, 5.0
    kvp, kvk = velocity_pi_oscillation_index(m, teq, h)
    assert kvp / kvk == pytest.approx(h * teq)  # T_i = h T_eq
    w = np.logspace(0, 5, 20000)
    s = 1j * w
    loop = (kvp + kvk / s) / (m * s) / (teq * s + 1)
    peak = np.max(np.abs(loop / (1 + loop)))
    assert peak == pytest.approx((h + 1) / (h - 1), rel=0.03)


def test_position_gain_kt_quarter_is_critically_damped() -> None:
    tv = velocity_loop_time_constant(5.5e-4, 5.0)
    kp = position_p_gain(tv, 0.25)
    roots = np.roots([tv, 1.0, kp])  # 1 + kp / (s (Tv s + 1)) = 0
    assert abs(roots[0].imag) < 1e-6 * abs(roots[0])
    assert roots[0].real == pytest.approx(roots[1].real, rel=1e-6)


def test_default_cascade_gains() -> None:
    config = load_config()
    gx, gy = cascade_gains(config, "x"), cascade_gains(config, "y")
    assert gx.kp == pytest.approx(gy.kp) == pytest.approx(0.25 / (2 * 5 * 5.5e-4 / 6))
    assert gx.kvp / gy.kvp == pytest.approx(21.0 / 4.0)


def test_ladrc_and_continuous_leso_gains() -> None:
    assert ladrc_gains(100.0, 0.7) == (1e4, 140.0)
    wo = 1000.0
    b1, b2, b3 = leso_gains_continuous(wo)
    a = np.array([[-b1, 1, 0], [-b2, 0, 1], [-b3, 0, 0]])
    np.testing.assert_allclose(np.poly(a), np.poly([-wo] * 3), rtol=1e-9)


@pytest.mark.parametrize("wo", [200.0, 2750.0, 9000.0])
def test_discrete_leso_poles_are_exp_of_minus_wo_t(wo: float) -> None:
    l1, l2, l3 = leso_gains_discrete(wo, T)
    phi = leso_transition(T)
    gain = np.array([[l1], [l2], [l3]])
    h = np.array([[1.0, 0.0, 0.0]])
    error_matrix = (np.eye(3) - gain @ h) @ phi
    beta = math.exp(-wo * T)
    np.testing.assert_allclose(np.poly(error_matrix), np.poly([beta] * 3), atol=1e-12)


def double_integrator_run(ctrl: LadrcAxisController, steps: int, disturbance: float,
                          mass: float, ref=lambda k: 0.0):  # type: ignore[no-untyped-def]
    """Exact ZOH plant: dv/dt = F / mass + disturbance; returns the last force."""
    p = v = 0.0
    force = 0.0
    for k in range(steps):
        force = ctrl.step(ref(k), 0.0, 0.0, p, 0.0, 0.0, 0.0, T)
        a = force / mass + disturbance
        p += v * T + 0.5 * a * T * T
        v += a * T
    return force, p, v


def test_observer_converges_to_a_constant_disturbance() -> None:
    gains = LadrcGains(omega_c=300.0, xi=1.0, omega_o=1500.0, mass_kg=4.0)
    ctrl = LadrcAxisController("y", gains, 88.0, T)
    force, p, v = double_integrator_run(ctrl, 4000, disturbance=-1.2259, mass=4.0)
    z1, z2, z3 = ctrl.state()
    assert z3 == pytest.approx(-1.2259, rel=1e-6)
    assert force == pytest.approx(1.2259 * 4.0, rel=1e-5)  # cancels it
    assert abs(p) < 1e-9 and z1 == pytest.approx(p, abs=1e-12)


def test_observer_absorbs_a_mass_error() -> None:
    """b0 from a wrong mass: z3 takes up the difference, the loop still settles."""
    gains = LadrcGains(omega_c=300.0, xi=1.0, omega_o=1500.0, mass_kg=4.0)
    ctrl = LadrcAxisController("y", gains, 88.0, T)
    _, p, _ = double_integrator_run(ctrl, 6000, disturbance=0.0, mass=5.0,
                                    ref=lambda k: 1e-3)
    assert p == pytest.approx(1e-3, rel=1e-6)


def test_saturated_command_is_what_the_observer_sees() -> None:
    gains = LadrcGains(omega_c=300.0, xi=1.0, omega_o=1500.0, mass_kg=4.0)
    ctrl = LadrcAxisController("y", gains, 1.0, T)  # 1 N limit: saturates on a 1 mm step
    force, p, v = double_integrator_run(ctrl, 200, disturbance=0.0, mass=4.0,
                                        ref=lambda k: 1e-3)
    assert force == 1.0
    # fed the applied command, the observer knows the true velocity (the estimate is of the
    # last step, one period of acceleration 1 N / 4 kg before the returned v)
    assert ctrl.state()[1] == pytest.approx(v - 0.25 * T, rel=1e-9)


def test_observer_bandwidth_too_large_for_the_period() -> None:
    gains = LadrcGains(omega_c=300.0, xi=1.0, omega_o=20000.0, mass_kg=4.0)
    with pytest.raises(ConfigError, match="omega_o"):
        LadrcAxisController("y", gains, 88.0, T)


def test_non_finite_input_held_then_trips() -> None:
    gains = LadrcGains(omega_c=300.0, xi=1.0, omega_o=1500.0, mass_kg=4.0)
    ctrl = LadrcAxisController("y", gains, 88.0, T, max_bad_steps=3)
    good = ctrl.step(1e-5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, T)
    for _ in range(3):
        out = ctrl.step(1e-5, 0.0, 0.0, math.nan, 0.0, 0.0, 0.0, T)
        assert math.isfinite(out) and all(math.isfinite(z) for z in ctrl.state())
    assert math.isfinite(good)
    with pytest.raises(SafetyTrip, match="non-finite"):
        ctrl.step(1e-5, 0.0, 0.0, math.inf, 0.0, 0.0, 0.0, T)


def cascade(limit: float = 88.0) -> CascadeAxisController:
    config = load_config()
    return CascadeAxisController("y", cascade_gains(config, "y"), limit)


def test_cascade_settles_on_a_step_without_offset_under_load() -> None:
    ctrl = cascade()
    p = v = 0.0
    mass, load = 4.0, -4.9
    for _ in range(20000):
        force = ctrl.step(1e-3, 0.0, 0.0, p, 0.0, 0.0, 0.0, T)
        a = (force + load) / mass
        p += v * T + 0.5 * a * T * T
        v += a * T
    assert p == pytest.approx(1e-3, rel=1e-6)
    assert ctrl.integral_n == pytest.approx(4.9, rel=1e-4)  # the integrator holds the load


def test_cascade_anti_windup() -> None:
    """With the output saturated for a long time the integrator stays bounded."""
    ctrl = cascade(limit=1.0)
    for _ in range(5000):
        force = ctrl.step(1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, T)  # mover blocked at 0
        assert force == 1.0
    assert ctrl.integral_n <= 1.0 + 1e-9


@given(st.lists(st.tuples(*[st.floats(-1.0, 1.0)] * 5), min_size=1, max_size=30))
def test_finite_inputs_give_finite_bounded_outputs(inputs) -> None:  # type: ignore
    config = load_config()
    controllers = [CascadeAxisController("x", cascade_gains(config, "x"), 216.0),
                   LadrcAxisController("x", configured_ladrc_gains(config, "x"), 216.0, T)]
    for ctrl in controllers:
        for ref, vel, acc, meas, comp in inputs:
            out = ctrl.step(ref, vel, acc, meas, comp, comp, comp, T)
            assert math.isfinite(out) and abs(out) <= 216.0
            assert all(math.isfinite(x) for x in ctrl.state())


def test_gains_refused_when_not_positive() -> None:
    with pytest.raises(ConfigError):
        CascadeAxisController("x", CascadeGains(kp=math.nan, kvp=1.0, kvk=1.0, tau_v_s=1e-3),
                              1.0)
    with pytest.raises(ConfigError):
        LadrcAxisController("x", LadrcGains(-1.0, 1.0, 100.0, 1.0), 1.0, T)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_every_gain_is_checked_by_name(bad: float) -> None:
    """Each gain of each controller, and its force limit, refused by name when it is not a
    finite positive number (the others good)."""
    good_cascade = {"kp": 100.0, "kvp": 2000.0, "kvk": 1e5, "tau_v_s": 1e-3}
    for name in good_cascade:
        with pytest.raises(ConfigError, match=name):
            CascadeAxisController("x", CascadeGains(**{**good_cascade, name: bad}), 1.0)
    with pytest.raises(ConfigError, match="force_limit_n"):
        CascadeAxisController("x", CascadeGains(**good_cascade), bad)
    good_ladrc = {"omega_c": 300.0, "xi": 1.0, "omega_o": 1500.0, "mass_kg": 4.0}
    for name in good_ladrc:
        with pytest.raises(ConfigError, match=name):
            LadrcAxisController("x", LadrcGains(**{**good_ladrc, name: bad}), 1.0, T)
    with pytest.raises(ConfigError, match="force_limit_n"):
        LadrcAxisController("x", LadrcGains(**good_ladrc), bad, T)


def test_cascade_law_by_hand() -> None:
    """One period of the cascade, computed by hand: the velocity filter, the position P,
    the velocity PI and the integrator's update."""
    from xy_contour_control.core.cascade import cascade_law

    kp, kvp, kvk, alpha, dt = 100.0, 50.0, 2000.0, 0.25, 1e-3
    # previous reading 1 mm, now 1.2 mm: raw velocity 0.2 m/s, filtered from 0.1 m/s
    force, velocity, integral, v_ref = cascade_law(kp, kvp, kvk, alpha, 1e3, dt, 0.1, 3.0,
                                                   1e-3, 2e-3, 1.2e-3, 0.01)
    assert velocity == pytest.approx(0.25 * 0.1 + 0.75 * 0.2)
    assert v_ref == pytest.approx(100.0 * 0.8e-3 + 0.01)
    error = v_ref - velocity
    assert force == pytest.approx(50.0 * error + 3.0)
    assert integral == pytest.approx(3.0 + 2000.0 * 1e-3 * error)
    # the first step (no previous reading: NaN) has no raw velocity
    _, velocity, _, _ = cascade_law(kp, kvp, kvk, alpha, 1e3, dt, 0.1, 0.0, math.nan, 0.0,
                                    5.0, 0.0)
    assert velocity == pytest.approx(0.025)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_cascade_integrates_conditionally_at_the_force_limit(sign: float) -> None:
    """Saturated: the integrator stops while the error pushes further into the limit, and
    integrates again as soon as the error pulls back out; at the limit exactly (not beyond)
    it integrates as usual. Both limits."""
    from xy_contour_control.core.cascade import cascade_law

    kp, kvp, kvk, dt, limit = 10.0, 100.0, 1000.0, 1e-3, 5.0

    def law(integral: float, v_ref: float) -> tuple[float, float]:
        # velocity 0, reading == reference: the error is the velocity offset v_ref
        force, _, integral, _ = cascade_law(kp, kvp, kvk, 0.0, limit, dt, 0.0, integral,
                                            0.0, 0.0, 0.0, v_ref)
        return force, integral

    # deep into the limit, the error pushing on: the integrator holds
    assert law(sign * 1.0, sign * 1.0) == (sign * limit, sign * 1.0)
    # beyond the limit (the integrator holds it there) but the error pulls back: integrates
    force, integral = law(sign * 10.0, -sign * 0.001)
    assert force == sign * limit and integral == pytest.approx(sign * 10.0 - sign * 1e-3)
    # exactly at the limit: not beyond it, integrates as usual
    force, integral = law(sign * 4.0, sign * 0.01)
    assert force == sign * limit and integral == pytest.approx(sign * (4.0 + 1e-2))
    # inside: integrates
    force, integral = law(0.0, sign * 0.01)
    assert force == pytest.approx(sign * 1.0) and integral == pytest.approx(sign * 1e-2)


def test_cascade_controller_state_filter_and_checks() -> None:
    """A new controller is at rest; its filter pole is exp(-T / tau_v) at any step (1 s
    included); a step of 0 or NaN seconds is refused; 10 bad inputs are held by default,
    the 11th trips; a gains' tuning with a current loop's lag adds it to the velocity
    loop's equivalent lag (eq. T_eq = tau_v + T / 2 + lag)."""
    from xy_interfaces_py.errors import InputError

    gains = CascadeGains(kp=100.0, kvp=50.0, kvk=2000.0, tau_v_s=2e-4)
    ctrl = CascadeAxisController("x", gains, 200.0)
    assert ctrl.state() == (0.0, 0.0, 0.0) and math.isnan(ctrl.previous_p)
    assert ctrl.alpha(1.0) == math.exp(-1.0 / 2e-4)
    assert ctrl.alpha(1e-4) == math.exp(-0.5)
    for bad in (0.0, -1e-4, math.nan, math.inf):
        with pytest.raises(InputError, match="dt"):
            CascadeAxisController("x", gains, 200.0).step(0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                                          0.0, bad)
    # at rest with no error, the first step commands nothing
    assert ctrl.step(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1e-4) == 0.0
    assert ctrl.guard.max_bad_steps == 10 and ctrl.guard.last_good == (0.0,) * 5
    for _ in range(10):
        ctrl.step(math.nan, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1e-4)
    with pytest.raises(SafetyTrip, match="11 consecutive"):
        ctrl.step(math.nan, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1e-4)
    plain = CascadeGains.from_tuning(21.0, 1e-4, 5e-4, 5.0, 0.25, 0.0)
    lagged = CascadeGains.from_tuning(21.0, 1e-4, 5e-4, 5.0, 0.25, 3e-4)
    t_eq = 5e-4 + 0.5e-4 + 3e-4
    assert lagged.kvp == pytest.approx(velocity_pi_oscillation_index(21.0, t_eq, 5.0)[0])
    assert lagged.kp == pytest.approx(position_p_gain(velocity_loop_time_constant(t_eq, 5.0),
                                                      0.25))
    assert lagged.kp < plain.kp and lagged.tau_v_s == 5e-4


@pytest.mark.parametrize("values", [
    (math.nan, 0.0, 0.0, 0.0, 0.0), (0.0, math.inf, 0.0, 0.0, 0.0),
    (0.0, 0.0, -math.inf, 0.0, 0.0), (0.0, 0.0, 0.0, math.nan, 0.0),
    (0.0, 0.0, 0.0, 0.0, math.nan)])
def test_the_cascade_guard_sees_every_input(values: tuple[float, ...]) -> None:
    """A non-finite value in any one input (p*, p, dv, v*, a*) is held, counted, and never
    reaches the state; huge finite values are data."""
    ref_p, meas_p, comp_v, ref_v, ref_a = values
    ctrl = CascadeAxisController("y", CascadeGains(100.0, 50.0, 2000.0, 2e-4), 200.0)
    ctrl.step(1e-3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1e-4)
    before = ctrl.guard.last_good
    ctrl.step(ref_p, ref_v, ref_a, meas_p, 0.0, comp_v, 0.0, 1e-4)
    assert ctrl.guard.bad_steps == 1 and ctrl.guard.last_good == before
    assert all(math.isfinite(v) for v in ctrl.state())
    huge = CascadeAxisController("y", CascadeGains(100.0, 50.0, 2000.0, 2e-4), 200.0)
    huge.step(1e308, 1e308, 1e308, 1e308, 0.0, 1e308, 0.0, 1e-4)  # the sum overflows
    assert huge.guard.bad_steps == 0 and huge.guard.last_good == (1e308,) * 5


@pytest.mark.parametrize("tracking", [False, True], ids=["paper", "tracking"])
def test_ladrc_law_by_hand(tracking: bool) -> None:
    """One period of the LESO and the unified law (31), by hand: correct with the reading,
    the law of the form, saturation at either limit, predict with the applied command."""
    from xy_contour_control.core.ladrc import ladrc_law

    kp, kd, b0, l1, l2, l3, dt = 9e4, 600.0, 0.25, 0.5, 800.0, 2e5, 1e-4
    half = 0.5 * dt * dt
    z1, z2, z3 = 1e-3, 0.02, -0.3
    ref_p, ref_v, ref_a, meas, comp_p, comp_a = 1.2e-3, 0.05, 0.7, 1.1e-3, 1e-5, 0.2
    innovation = meas - z1
    e1, e2, e3 = z1 + l1 * innovation, z2 + l2 * innovation, z3 + l3 * innovation
    if tracking:
        u0 = kp * (ref_p - e1 + comp_p) + kd * (ref_v - e2) + ref_a + comp_a
    else:
        u0 = kp * (ref_p - e1 + comp_p) - kd * e2 + comp_a
    force = (u0 - e3) / b0
    for limit, applied in ((1e6, force), (abs(force) / 2, math.copysign(abs(force) / 2, force))):
        out = ladrc_law(kp, kd, b0, l1, l2, l3, dt, half, limit, tracking, z1, z2, z3, ref_p,
                        ref_v, ref_a, meas, comp_p, comp_a)
        bu = b0 * applied
        assert out == pytest.approx((applied, e1 + dt * e2 + half * (e3 + bu),
                                     e2 + dt * (e3 + bu), e3, e1, e2, e3), rel=1e-12)
    # the other limit
    low = ladrc_law(kp, kd, b0, l1, l2, l3, dt, half, 1.0, tracking, z1, z2, z3, -1.0, 0.0,
                    0.0, meas, 0.0, 0.0)
    high = ladrc_law(kp, kd, b0, l1, l2, l3, dt, half, 1.0, tracking, z1, z2, z3, 1.0, 0.0,
                     0.0, meas, 0.0, 0.0)
    assert (low[0], high[0]) == (-1.0, 1.0)


def test_ladrc_controller_gains_state_and_checks() -> None:
    """A new M3 axis: at rest (zero estimate), the gains of the tuning rules and b0 = 1 / M,
    the step given to it checked, a new step size re-derives the observer, 10 bad inputs
    held by default, 7 held inputs."""
    from xy_interfaces_py.errors import InputError

    gains = LadrcGains(omega_c=300.0, xi=0.9, omega_o=1500.0, mass_kg=4.0, form="tracking")
    ctrl = LadrcAxisController("y", gains, 88.0, T)
    assert ctrl.state() == (0.0, 0.0, 0.0) and (ctrl.z1, ctrl.z2, ctrl.z3) == (0.0, 0.0, 0.0)
    assert (ctrl.kp, ctrl.kd) == ladrc_gains(300.0, 0.9) and ctrl.b0 == 0.25 and ctrl.tracking
    assert (ctrl.l1, ctrl.l2, ctrl.l3) == leso_gains_discrete(1500.0, T)
    assert ctrl.half_t2 == 0.5 * T * T
    assert ctrl.guard.max_bad_steps == 10 and len(ctrl.guard.last_good) == 7
    ctrl.step(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2e-4)
    assert ctrl.period_s == 2e-4 and (ctrl.l1, ctrl.l2, ctrl.l3) == leso_gains_discrete(
        1500.0, 2e-4)
    for bad in (0.0, -T, math.nan):
        with pytest.raises(InputError, match="dt"):
            ctrl.step(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, bad)
    with pytest.raises(ConfigError, match="form"):
        LadrcAxisController("y", LadrcGains(300.0, 0.9, 1500.0, 4.0, form="fast"), 88.0, T)
    for field in ("omega_c", "xi", "omega_o", "mass_kg"):
        values = {"omega_c": 300.0, "xi": 0.9, "omega_o": 1500.0, "mass_kg": 4.0, field: 0.0}
        with pytest.raises(ConfigError, match=field):
            LadrcAxisController("y", LadrcGains(**values), 88.0, T)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="force_limit_n"):
        LadrcAxisController("y", gains, 0.0, T)


@pytest.mark.parametrize("index", range(6))
def test_the_ladrc_guard_sees_every_input_it_uses(index: int) -> None:
    """A non-finite value in p*, v*, a*, p, dp or da is held; dv (M3 does not use it) is not
    looked at."""
    gains = LadrcGains(omega_c=300.0, xi=1.0, omega_o=1500.0, mass_kg=4.0)
    ctrl = LadrcAxisController("y", gains, 88.0, T)
    ctrl.step(1e-5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, T)
    values = [1e-5, 0.0, 0.0, 0.0, 0.0, 0.0]
    values[index] = math.nan
    ref_p, ref_v, ref_a, meas, comp_p, comp_a = values
    ctrl.step(ref_p, ref_v, ref_a, meas, comp_p, 0.0, comp_a, T)
    assert ctrl.guard.bad_steps == 1
    ctrl.step(1e-5, 0.0, 0.0, 0.0, 0.0, math.nan, 0.0, T)  # dv alone: not an input of M3
    assert ctrl.guard.bad_steps == 0


def test_the_input_guard_holds_counts_and_trips_by_its_bounds() -> None:
    """The guard on its own: before any good input it holds zeros; a bad step holds the last
    good inputs, a good one resets the run of bad steps (the total keeps counting); one bad
    step more than ``max_bad_steps`` in a row trips, naming its source; 0 trips at the first
    bad step; a negative or non-integer bound is refused."""
    from xy_contour_control.core.guard import InputGuard

    guard = InputGuard("x axis", 2, max_bad_steps=2)
    assert guard.filter((math.nan, 1.0)) == (0.0, 0.0) and guard.bad_steps == 1
    assert guard.filter((3.0, 4.0)) == (3.0, 4.0) and guard.bad_steps == 0
    assert guard.total_bad_steps == 1
    for _ in range(2):
        assert guard.filter((math.inf, 4.0)) == (3.0, 4.0)
    assert guard.bad_steps == 2 and guard.total_bad_steps == 3
    with pytest.raises(SafetyTrip, match="x axis.*3 consecutive steps \\(limit 2\\)"):
        guard.filter((5.0, -math.inf))
    strict = InputGuard("y axis", 1, max_bad_steps=0)
    assert strict.filter((1.0,)) == (1.0,)
    with pytest.raises(SafetyTrip):
        strict.filter((math.nan,))
    for bad in (-1, 1.5, "3"):
        with pytest.raises(ConfigError, match="max_bad_steps"):
            InputGuard("z", 1, max_bad_steps=bad)  # type: ignore[arg-type]


def _tuning_calls() -> list[tuple[str, object, dict[str, float]]]:
    from xy_contour_control.core import tuning
    from xy_plant_sim.core.pmlsm import siemens_optimum_current_pi

    return [
        ("velocity_pi_oscillation_index", tuning.velocity_pi_oscillation_index,
         {"mass_kg": 21.0, "t_eq_s": 5.5e-4, "h": 5.0}),
        ("position_p_gain", tuning.position_p_gain, {"t_velocity_s": 1e-3, "kt": 0.25}),
        ("ladrc_gains", tuning.ladrc_gains, {"omega_c": 550.0, "xi": 1.0}),
        ("leso_gains_continuous", tuning.leso_gains_continuous, {"omega_o": 2750.0}),
        ("leso_gains_discrete", tuning.leso_gains_discrete,
         {"omega_o": 2750.0, "period_s": 1e-4}),
        ("siemens_optimum_current_pi", siemens_optimum_current_pi,
         {"resistance_ohm": 19.2, "inductance_h": 4e-3, "sigma_s": 1.5e-4}),
    ]


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan])
def test_every_tuning_rule_refuses_a_non_positive_argument_by_name(bad: float) -> None:
    """Each tuning rule checks each of its arguments (a refusal naming it: the rule is also
    a library function), k_L may be 0 but not negative, and the plant's substeps are a
    positive integer."""
    from xy_contour_control.core.tuning import leso_gains_continuous
    from xy_plant_sim.core.pmlsm import PmlsmAxis

    names = {"sigma_s": "current_loop_sigma_s"}
    for _, rule, good in _tuning_calls():
        rule(**good)  # type: ignore[operator]
        for name in good:
            with pytest.raises(ConfigError, match=names.get(name, name)):
                rule(**{**good, name: bad})  # type: ignore[operator]
    assert leso_gains_continuous(100.0, 0.0) == (300.0, 30000.0, 1e6)
    if bad < 0 or bad != bad:
        with pytest.raises(ConfigError, match="k_l"):
            leso_gains_continuous(100.0, bad)
    params = load_config().plant.x
    PmlsmAxis(params, substeps=1)
    for substeps in (0, -2, 1.5, "2"):
        with pytest.raises(ConfigError, match="substeps"):
            PmlsmAxis(params, substeps=substeps)  # type: ignore[arg-type]


def test_the_controller_kinds_are_what_every_layer_asks() -> None:
    """One object per controller (``xy_interfaces_py.controllers``): the configuration's
    choices, the wire's state names, the coupling gains and the run-time writable parameters
    all follow from it."""
    from xy_interfaces_py import contract
    from xy_interfaces_py.config import CONTROLLERS, PARAMETERS, RUNTIME_WRITABLE
    from xy_interfaces_py.controllers import KINDS, kind
    from xy_interfaces_py.errors import ConfigError

    assert CONTROLLERS == tuple(KINDS) == ("M1", "M2", "M3")
    assert PARAMETERS["experiment.controller"].choices == CONTROLLERS
    for name, k in KINDS.items():
        assert contract.STATE_NAMES[name] == k.state
        config = load_config(None, {"experiment.controller": name})
        prefix = k.coupling_prefix()
        assert config.coupling_prefix() == (prefix or "control.")
        if prefix is None:
            assert config.coupling_gains().cc == 0.0
        else:
            assert config.coupling_gains() == getattr(config.control, k.coupling_gains)
        for axis in ("x", "y"):
            assert any(n.startswith(k.axis_prefix(axis)) for n in RUNTIME_WRITABLE)
    assert {n.split(".")[1] for n in RUNTIME_WRITABLE} == {"cascade", "ladrc", "m2", "m3"}
    assert kind("M3").is_ladrc and not kind("M2").is_ladrc
    with pytest.raises(ConfigError, match="experiment.controller"):
        kind("M9")
