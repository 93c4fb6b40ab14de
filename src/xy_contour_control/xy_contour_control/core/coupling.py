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

__all__ = ["ZERO", "Compensation", "CouplingGains", "CouplingLaw"]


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

    def step(self, ref_x: float, ref_y: float, ref_vx: float, ref_vy: float,
             meas_x: float, meas_y: float) -> tuple[float, Compensation, Compensation]:
        speed = math.hypot(ref_vx, ref_vy)
        if speed > 0.0:
            self._cos = ref_vx / speed
            self._sin = ref_vy / speed
        sin_theta, cos_theta = self._sin, self._cos
        eps = -sin_theta * (ref_x - meas_x) + cos_theta * (ref_y - meas_y)
        nx = -sin_theta * eps
        ny = cos_theta * eps
        kp, kv, ka = self._kp, self._kv, self._ka
        return (eps, (kp[0] * nx, kv[0] * nx, ka[0] * nx), (kp[1] * ny, kv[1] * ny, ka[1] * ny))
