"""The sign of the cross-coupling term, proved at many path angles.

The paper's signs disagree between (6), (8)-(12) and (31)-(33); ours come from geometry (see
``xy_contour_control.contour``). On a straight line, axes with different dynamics leave a
steady contour error. With the coupling the error must shrink; with the sign flipped it must
grow.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import xy_contour_control.core.experiment as experiment
import xy_contour_control.core.simulator as simulator
from xy_contour_control.core.coupling import CouplingGains, CouplingLaw

from .conftest import short_config

MISMATCH = {
    # M2: the Y position loop has half the gain of X, so it lags twice as far behind
    "M2": {"control.cascade.y.position_kt": 0.125},
    # M3: the Y LADRC has a lower bandwidth than X
    "M3": {"control.ladrc.y.omega_c_rad_s": 250.0, "control.ladrc.y.omega_o_rad_s": 1250.0},
}
ZERO_GAINS = {"M2": {"control.m2.cx": 0.0, "control.m2.cy": 0.0},
              "M3": {"control.m3.cx": 0.0, "control.m3.cy": 0.0, "control.m3.mx": 0.0,
                     "control.m3.my": 0.0}}


class FlippedCoupling(CouplingLaw):
    """Every compensation with its sign flipped (both engines read the factors)."""

    def factors(self):  # type: ignore[no-untyped-def]
        return tuple(-f for f in super().factors())


def line_rms(controller: str, angle: float, coupled: str) -> float:
    params = {"experiment.controller": controller, "experiment.trajectory": "line",
              "trajectory.line.angle_rad": angle, "trajectory.line.speed_mps": 0.05,
              # a flipped coupling lets the error grow without bound: no limit may stop it
              **{f"limits.{name}": 1e6 for name in (
                  "contour_error_m", "following_error_m", "min_following_error_m",
                  "travel_m", "saturation_s")},
              **MISMATCH[controller]}
    if coupled == "off":
        params.update(ZERO_GAINS[controller])
    config = short_config(0.3, **params)
    with pytest.MonkeyPatch.context() as patch:
        if coupled == "flipped":
            patch.setattr(experiment, "CouplingLaw", FlippedCoupling)
        trace = simulator.simulate(config)
    eps = trace.data["eps_est"][trace.data["t"] >= 0.1]
    return float(np.sqrt(np.mean(eps * eps)))


angles = st.floats(math.radians(10), math.radians(80)).flatmap(
    lambda a: st.sampled_from([a, a + math.pi / 2, a + math.pi, a - math.pi / 2]))


@pytest.mark.parametrize("controller", ["M2", "M3"])
@settings(max_examples=6)
@given(angle=angles)
def test_coupling_reduces_and_flipped_sign_increases_the_contour_error(
        controller: str, angle: float) -> None:  # type: ignore[no-untyped-def]
    off = line_rms(controller, angle, "off")
    on = line_rms(controller, angle, "on")
    flipped = line_rms(controller, angle, "flipped")
    assert off > 1e-7, "the mismatch must leave a contour error to correct"
    assert on < 0.8 * off
    assert flipped > 1.1 * off


@given(st.floats(-math.pi, math.pi), st.floats(-1e-4, 1e-4), st.floats(-1e-4, 1e-4))
def test_compensation_acts_along_the_normal_against_the_error(theta: float, ex: float,
                                                              ey: float) -> None:
    law = CouplingLaw("M3", CouplingGains(cc=1.0, cx=2.0, cy=2.0, mx=0.5, my=0.5))
    speed = 0.05
    eps, cx, cy = law.step(ex, ey, speed * math.cos(theta), speed * math.sin(theta), 0.0, 0.0)
    nx, ny = -math.sin(theta), math.cos(theta)
    assert eps == pytest.approx(nx * ex + ny * ey, abs=1e-15)
    for channel in (0, 2):
        vec = np.array([cx[channel], cy[channel]])
        tangent = np.array([math.cos(theta), math.sin(theta)])
        assert abs(vec @ tangent) <= 1e-12 * (1 + np.linalg.norm(vec))
        # the correction moves the point along +n when eps > 0: it reduces eps
        assert vec @ np.array([nx, ny]) * eps >= 0.0


def test_direction_is_held_when_the_reference_stops() -> None:
    law = CouplingLaw("M2", CouplingGains(cc=1.0, cx=1.0, cy=1.0))
    law.step(0.0, 0.0, 0.0, 0.1, 0.0, 0.0)  # heading +Y
    eps, _, _ = law.step(0.0, 0.0, 0.0, 0.0, 1e-6, 0.0)  # stopped, point to the right
    assert eps == pytest.approx(1e-6)


@pytest.mark.parametrize("controller", ["M1", "M2", "M3"])
def test_each_channel_of_each_law_by_hand(controller: str) -> None:
    """The compensation of each law with every gain apart, by hand: M1 none; M2 a velocity
    offset ``C_c C_i n_i eps``; M3 a position ``C_c m_i n_i eps`` and an acceleration
    ``C_c C_i n_i eps`` (and no velocity)."""
    gains = CouplingGains(cc=0.8, cx=300.0, cy=200.0, mx=0.3, my=0.7)
    law = CouplingLaw(controller, gains)
    theta = 0.6
    speed = 0.05
    eps, cx, cy = law.step(2e-6, -1e-6, speed * math.cos(theta), speed * math.sin(theta),
                           0.0, 0.0)
    nx, ny = -math.sin(theta), math.cos(theta)
    assert eps == pytest.approx(nx * 2e-6 - ny * 1e-6, rel=1e-12)
    expected = {"M1": ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
                "M2": ((0.0, 0.8 * 300.0 * nx * eps, 0.0), (0.0, 0.8 * 200.0 * ny * eps, 0.0)),
                "M3": ((0.8 * 0.3 * nx * eps, 0.0, 0.8 * 300.0 * nx * eps),
                       (0.8 * 0.7 * ny * eps, 0.0, 0.8 * 200.0 * ny * eps))}[controller]
    assert cx == pytest.approx(expected[0], rel=1e-12, abs=0.0)
    assert cy == pytest.approx(expected[1], rel=1e-12, abs=0.0)
