"""The coupling law: contour error estimate and the per-axis compensation.

Given the reference point and velocity and the measured position, it computes the tangent
direction ``(cos theta, sin theta) = v* / |v*|`` (held from the last step where ``|v*|`` was 0),
``eps`` by (4)-(5) and each axis' compensation along the path normal
``n = (-sin theta, cos theta)`` (sign derived in :mod:`.contour`):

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

from xy_interfaces_py.checks import nonnegative
from xy_interfaces_py.config import CONTROLLERS, CouplingGains
from xy_interfaces_py.contract import ZERO, Compensation
from xy_interfaces_py.errors import ConfigError
from xy_interfaces_py.kernels import kernel

__all__ = ["ZERO", "Compensation", "CouplingGains", "CouplingLaw"]


@kernel
def coupling_law(cos_theta: float, sin_theta: float, kpx: float, kvx: float, kax: float,
                 kpy: float, kvy: float, kay: float, ref_x: float, ref_y: float, ref_vx: float,
                 ref_vy: float, meas_x: float, meas_y: float
                 ) -> tuple[float, float, float, float, float, float, float, float, float]:
    """One period (a kernel: plain floats, compiled as it is by the fast engine): the tangent
    (held where ``|v*| = 0``), eq. (4)-(5)'s ``eps`` and the compensations ``k n_i eps``.
    Returns ``(eps, cos theta, sin theta, dp_x, dv_x, da_x, dp_y, dv_y, da_y)``.

    ``|v*|`` is ``sqrt(vx^2 + vy^2)``, not ``math.hypot``: IEEE 754 rounds a square root
    exactly, so every language and compiler gets the same bits, while CPython's ``hypot`` is
    its own algorithm (it differs from C's in about 0.1 % of cases, and between versions)."""
    speed = math.sqrt(ref_vx * ref_vx + ref_vy * ref_vy)
    if speed > 0.0:
        cos_theta = ref_vx / speed
        sin_theta = ref_vy / speed
    eps = -sin_theta * (ref_x - meas_x) + cos_theta * (ref_y - meas_y)
    nx = -sin_theta * eps
    ny = cos_theta * eps
    return (eps, cos_theta, sin_theta, kpx * nx, kvx * nx, kax * nx, kpy * ny, kvy * ny,
            kay * ny)


class CouplingLaw:
    """``step`` returns ``(eps [m], compensation_x, compensation_y)``."""

    def __init__(self, controller: str, gains: CouplingGains) -> None:
        if controller not in CONTROLLERS:
            raise ConfigError("controller", "M1, M2 or M3", controller)
        for name in ("cc", "cx", "cy", "mx", "my"):
            nonnegative(name, getattr(gains, name))
        self.controller = controller
        self.gains = gains
        g = gains
        # per-axis factors multiplying n_i * eps, for each compensation channel
        if controller == "M2":
            self._kv = (g.cc * g.cx, g.cc * g.cy)
            self._kp = self._ka = (0.0, 0.0)
        elif controller == "M3":
            self._kp = (g.cc * g.mx, g.cc * g.my)
            self._ka = (g.cc * g.cx, g.cc * g.cy)
            self._kv = (0.0, 0.0)
        else:
            self._kp = self._kv = self._ka = (0.0, 0.0)
        self._cos = 1.0
        self._sin = 0.0
        self._factors = self.factors()

    def factors(self) -> tuple[float, float, float, float, float, float]:
        """``(kp_x, kv_x, ka_x, kp_y, kv_y, ka_y)``: what multiplies ``n_i eps`` per channel."""
        kp, kv, ka = self._kp, self._kv, self._ka
        return kp[0], kv[0], ka[0], kp[1], kv[1], ka[1]

    def step(self, ref_x: float, ref_y: float, ref_vx: float, ref_vy: float,
             meas_x: float, meas_y: float) -> tuple[float, Compensation, Compensation]:
        eps, self._cos, self._sin, px, vx, ax, py, vy, ay = coupling_law(
            self._cos, self._sin, *self._factors, ref_x, ref_y, ref_vx, ref_vy, meas_x, meas_y)
        return eps, (px, vx, ax), (py, vy, ay)
