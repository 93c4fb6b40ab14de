"""The coupling law: contour error estimate and the per-axis compensation.

Given the reference point and velocity and the measured position, it computes the tangent
direction ``(cos theta, sin theta) = v* / |v*|`` (held from the last step where ``|v*|`` was 0),
``eps`` by (4)-(5) (or, with ``control.contour_estimate``, to the osculating circle or to the
curve itself: :func:`contour_estimate`; a deviation from the paper, off by default) and each
axis' compensation along the path normal ``n = (-sin theta, cos theta)`` (sign derived in
:mod:`.contour`):

* M1 (independent axes): no compensation.
* M2 (CCC, eq. 6): velocity-reference offset ``dv_i = C_c C_i n_i eps`` [m/s], ``C_i`` in 1/s;
  the paper's (6) with the direction ``n_i`` made explicit.
* M3 (ACPDC, eq. 31): position pre-compensation ``dp_i = m_i C_c n_i eps`` [m] (APC) and
  acceleration feed ``da_i = C_i C_c n_i eps`` [m/s^2] (CCC), ``C_i`` in 1/s^2.

A compensation is the triple ``(dp [m], dv [m/s], da [m/s^2])`` (the contract's
:data:`~xy_interfaces_py.contract.Compensation`); the gains are the configuration's
:class:`~xy_interfaces_py.config.CouplingGains` (``control.m2.*`` or ``control.m3.*``).
"""

from __future__ import annotations

import math

import numpy as np

from xy_interfaces_py.checks import nonnegative
from xy_interfaces_py.config import CONTROLLERS, ESTIMATES, CouplingGains
from xy_interfaces_py.contract import ZERO, Compensation
from xy_interfaces_py.controllers import APC_CCC, COUPLING_KERNEL, VELOCITY_CCC, kind
from xy_interfaces_py.errors import ConfigError
from xy_interfaces_py.kernels import kernel

from .trajectory import PATH_LINE, path_point

__all__ = ["ZERO", "Compensation", "CouplingGains", "CouplingLaw"]


#: The estimates as the kernel knows them (``control.contour_estimate``, :data:`ESTIMATES`).
TANGENT, CIRCLE, FOOT_POINT = 0.0, 1.0, 2.0
#: Newton steps of the foot point search (a fixed count: the same work every step).
FOOT_ITERATIONS = 4


@kernel
def contour_estimate(estimate: float, cos_theta: float, sin_theta: float, speed: float,
                     path_kind: float, path_c0: float, path_c1: float, t: float,
                     ref_x: float, ref_y: float, ref_vx: float, ref_vy: float, ref_ax: float,
                     ref_ay: float, meas_x: float, meas_y: float) -> float:
    """The contour error estimate ``eps`` [m] of the measured point (a kernel), signed as (4)
    (positive on the side of ``-n``, ``n = (-sin theta, cos theta)``):

    * ``TANGENT``: the paper's (4)-(5), the distance to the reference's tangent line (first
      order: wrong by the curvature term ``kappa e_t^2 / 2`` where the point lags along the
      path by ``e_t``; at the clover's leaf tips by about a factor of two);
    * ``CIRCLE``: the distance to the reference's osculating circle (curvature
      ``kappa = (vx ay - vy ax) / |v|^3``), in the form that needs no radius and is the
      tangent estimate where ``kappa = 0``: with ``e_t``, ``e_n`` the point's offsets along
      the tangent and ``n``, ``eps = (kappa (e_t^2 + e_n^2) - 2 e_n) /
      (sqrt((kappa e_t)^2 + (1 - kappa e_n)^2) + 1)`` (exact for a circle);
    * ``FOOT_POINT``: the distance to the curve itself (:func:`.trajectory.path_point`), from
      the foot ``tau`` that makes ``r(tau) - p`` normal to the curve, found by
      :data:`FOOT_ITERATIONS` Newton steps from the reference's time ``t`` (the branch of the
      curve the reference is on: not the scorer's global nearest point, which at the clover's
      centre may lie on the other branch); signed by the curve's normal at the foot.

    Where ``|v*| = 0`` (or the foot's speed is 0) the estimate is the tangent one with the
    held tangent."""
    eps = -sin_theta * (ref_x - meas_x) + cos_theta * (ref_y - meas_y)
    if estimate == CIRCLE and speed > 0.0:
        kappa = (ref_vx * ref_ay - ref_vy * ref_ax) / (speed * speed * speed)
        et = cos_theta * (meas_x - ref_x) + sin_theta * (meas_y - ref_y)
        en = -eps
        ket = kappa * et
        rest = 1.0 - kappa * en
        return (kappa * (et * et + en * en) - 2.0 * en) / (math.sqrt(ket * ket + rest * rest)
                                                           + 1.0)
    if estimate == FOOT_POINT:
        tau = t
        for _ in range(FOOT_ITERATIONS):
            x, y, vx, vy, ax, ay = path_point(path_kind, path_c0, path_c1, tau)
            dx, dy = x - meas_x, y - meas_y
            slope = vx * vx + vy * vy + dx * ax + dy * ay
            if not slope > 0.0:
                break
            tau -= (dx * vx + dy * vy) / slope
        x, y, vx, vy, _, _ = path_point(path_kind, path_c0, path_c1, tau)
        norm = math.sqrt(vx * vx + vy * vy)
        if norm > 0.0:
            return (-vy * (x - meas_x) + vx * (y - meas_y)) / norm
    return eps


@kernel
def coupling_law(cos_theta: float, sin_theta: float, kpx: float, kvx: float, kax: float,
                 kpy: float, kvy: float, kay: float, estimate: float, path_kind: float,
                 path_c0: float, path_c1: float, t: float, ref_x: float, ref_y: float,
                 ref_vx: float, ref_vy: float, ref_ax: float, ref_ay: float, meas_x: float,
                 meas_y: float
                 ) -> tuple[float, float, float, float, float, float, float, float, float]:
    """One period (a kernel: plain floats, compiled as it is by the fast engine): the tangent
    (held where ``|v*| = 0``), the estimate ``eps`` (:func:`contour_estimate`; (4)-(5) by
    default) and the compensations ``k n_i eps`` along the reference's normal (the paper's
    direction, whatever the estimate). Returns ``(eps, cos theta, sin theta, dp_x, dv_x,
    da_x, dp_y, dv_y, da_y)``.

    ``|v*|`` is ``sqrt(vx^2 + vy^2)``, not ``math.hypot``: IEEE 754 rounds a square root
    exactly, so every language and compiler gets the same bits, while CPython's ``hypot`` is
    its own algorithm (it differs from C's in about 0.1 % of cases, and between versions)."""
    speed = math.sqrt(ref_vx * ref_vx + ref_vy * ref_vy)
    if speed > 0.0:
        cos_theta = ref_vx / speed
        sin_theta = ref_vy / speed
    eps = contour_estimate(estimate, cos_theta, sin_theta, speed, path_kind, path_c0,
                           path_c1, t, ref_x, ref_y, ref_vx, ref_vy, ref_ax, ref_ay, meas_x,
                           meas_y)
    nx = -sin_theta * eps
    ny = cos_theta * eps
    return (eps, cos_theta, sin_theta, kpx * nx, kvx * nx, kax * nx, kpy * ny, kvy * ny,
            kay * ny)


class CouplingLaw:
    """``step`` returns ``(eps [m], compensation_x, compensation_y)``. ``estimate``: one of
    :data:`~xy_interfaces_py.config.ESTIMATES`; ``path``: the reference curve's
    ``Trajectory.path_constants`` (the foot point estimate searches along it)."""

    def __init__(self, controller: str, gains: CouplingGains, estimate: str = "tangent",
                 path: tuple[float, float, float] = (PATH_LINE, 0.0, 0.0),
                 constants: tuple[float, ...] = ()) -> None:
        if controller not in CONTROLLERS:
            raise ConfigError("controller", "M1, M2 or M3", controller)
        if estimate not in ESTIMATES:
            raise ConfigError("contour_estimate", " or ".join(ESTIMATES), estimate)
        for name in ("cc", "cx", "cy", "mx", "my"):
            nonnegative(name, getattr(gains, name))
        self.controller = controller
        self.gains = gains
        self.estimate = estimate
        self.path = path
        g = gains
        law = kind(controller).coupling
        # per-axis factors multiplying n_i * eps, for each compensation channel
        if law == VELOCITY_CCC:
            self._kv = (g.cc * g.cx, g.cc * g.cy)
            self._kp = self._ka = (0.0, 0.0)
        elif law == APC_CCC:
            self._kp = (g.cc * g.mx, g.cc * g.my)
            self._ka = (g.cc * g.cx, g.cc * g.cy)
            self._kv = (0.0, 0.0)
        else:
            self._kp = self._kv = self._ka = (0.0, 0.0)
        self._cos = 1.0
        self._sin = 0.0
        self._factors = self.factors()
        self._estimate = (float(ESTIMATES.index(estimate)), *path)
        #: a plug-in's own coupling law and its constants (``ControllerKind.coupling_kernel``)
        chosen = kind(controller)
        self.custom = chosen.coupling_kernel if law == COUPLING_KERNEL else None
        self.constants = np.asarray(constants, dtype=np.float64)

    def factors(self) -> tuple[float, float, float, float, float, float]:
        """``(kp_x, kv_x, ka_x, kp_y, kv_y, ka_y)``: what multiplies ``n_i eps`` per channel."""
        kp, kv, ka = self._kp, self._kv, self._ka
        return kp[0], kv[0], ka[0], kp[1], kv[1], ka[1]

    def estimate_constants(self) -> tuple[float, float, float, float]:
        """``(estimate, path kind, c0, c1)`` as :func:`coupling_law` takes them."""
        return self._estimate

    def step(self, ref_x: float, ref_y: float, ref_vx: float, ref_vy: float,
             meas_x: float, meas_y: float, ref_ax: float = 0.0, ref_ay: float = 0.0,
             t: float = 0.0) -> tuple[float, Compensation, Compensation]:
        """One period at time ``t`` [s] (the reference's accelerations and time matter to the
        circle and foot point estimates only)."""
        eps, self._cos, self._sin, px, vx, ax, py, vy, ay = coupling_law(
            self._cos, self._sin, *self._factors, *self._estimate, t, ref_x, ref_y, ref_vx,
            ref_vy, ref_ax, ref_ay, meas_x, meas_y)
        if self.custom is not None:
            px, vx, ax, py, vy, ay = (float(v) for v in self.custom(
                self.constants, eps, self._cos, self._sin, ref_vx, ref_vy, ref_ax, ref_ay))
        return eps, (px, vx, ax), (py, vy, ay)
