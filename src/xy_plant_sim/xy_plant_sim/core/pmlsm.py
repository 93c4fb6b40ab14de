"""One permanent-magnet linear synchronous motor (PMLSM) axis.

Mechanics (paper eqs. (2), (21))::

    M dv/dt = F - B v - F_c(v) + F_load          dp/dt = v

with ``M`` the moving mass [kg] (plus any added load mass), ``F`` the motor force [N], ``B`` the
viscous coefficient [N s/m], ``F_c(v)`` Coulomb friction with an optional Stribeck peak::

    F_c(v) = (Fc + (Fs - Fc) exp(-(v / v_st)^2)) * tanh(v / v_sm)

(regularised by ``tanh`` with the small velocity ``v_sm`` so that the ODE stays smooth for a
fixed-step integrator) and ``F_load`` an external load force [N].

The force comes from one of two current models:

* ``ideal``: the current loop is a unit gain (paper eq. (2)): ``F = clip(F_cmd, +-F_peak)``.
* ``electrical``: ``L di/dt = V - R i - Ke v`` with a drive current PI tuned by the Siemens
  technical optimum, ``V`` limited to the bus voltage, and ``F = Kf i``. This is a single-phase
  (q-axis) equivalent of the three-phase motor, with Table 2's line values.

The parameters are the typed configuration's section :class:`~xy_interfaces_py.config.
PlantAxisParams` (``plant.x``, ``plant.y``), checked when it is built.

Signs: positive force accelerates the mover in the positive axis direction. SI units throughout.
Integration: classical RK4 with ``substeps`` equal sub-steps inside each control period; the
motor force (or drive voltage) and the load are held over the period (zero-order hold).
"""

from __future__ import annotations

import math
from functools import partial

from xy_interfaces_py.checks import positive, time_step
from xy_interfaces_py.config import PlantAxisParams
from xy_interfaces_py.errors import ConfigError


def friction_n(params: PlantAxisParams, velocity_mps: float) -> float:
    """Total friction force opposing motion (viscous + Coulomb/Stribeck) [N]."""
    fc = params.coulomb_n
    if params.static_n > fc:
        ratio = velocity_mps / params.stribeck_velocity_mps
        fc += (params.static_n - fc) * math.exp(-ratio * ratio)
    # written as in the inlined hot path of PmlsmAxis.step, so both round alike
    return params.viscous_n_s_per_m * velocity_mps + fc * math.tanh(
        velocity_mps * (1.0 / params.friction_smoothing_mps))


def siemens_optimum_current_pi(resistance_ohm: float, inductance_h: float,
                               sigma_s: float) -> tuple[float, float]:
    """Current PI gains ``(kp [V/A], ki [V/(A s)])`` by the Siemens technical optimum.

    For the plant ``1 / (R (T_e s + 1))`` with ``T_e = L / R`` and the small lag ``T_sigma``
    (sampling, computation, PWM), the technical optimum (Betragsoptimum, Gross et al. 2001)
    cancels ``T_e`` with the PI zero and sets the loop gain so that the closed loop has damping
    1/sqrt(2)::

        T_i = T_e = L / R,      kp = L / (2 T_sigma),      ki = kp / T_i = R / (2 T_sigma)

    The closed current loop then behaves like ``1 / (2 T_sigma s + 1)``.
    """
    positive("resistance_ohm", resistance_ohm)
    positive("inductance_h", inductance_h)
    positive("current_loop_sigma_s", sigma_s)
    kp = inductance_h / (2.0 * sigma_s)
    return kp, resistance_ohm / (2.0 * sigma_s)


class PmlsmAxis:
    """State and integration of one axis. ``step`` advances one control period."""

    def __init__(self, params: PlantAxisParams, electrical: bool = False,
                 bus_voltage_v: float = 24.0, current_sigma_s: float = 1.5e-4,
                 substeps: int = 2) -> None:
        if not (isinstance(substeps, int) and substeps >= 1):
            raise ConfigError("substeps", "an integer >= 1", substeps)
        self.params = params
        self.electrical = electrical
        self.bus_voltage_v = positive("bus_voltage_v", bus_voltage_v)
        self.substeps = substeps
        self.current_kp, self.current_ki = siemens_optimum_current_pi(
            params.resistance_ohm, params.inductance_h, current_sigma_s)
        self.position_m = 0.0
        self.velocity_mps = 0.0
        self.current_a = 0.0
        self._current_integral_v = 0.0
        self.force_n = 0.0  # motor force applied during the last step

    def reset(self, position_m: float = 0.0, velocity_mps: float = 0.0) -> None:
        self.position_m = float(position_m)
        self.velocity_mps = float(velocity_mps)
        self.current_a = 0.0
        self._current_integral_v = 0.0
        self.force_n = 0.0

    def step(self, force_cmd_n: float, load_force_n: float, added_mass_kg: float,
             dt: float) -> None:
        """Advance the axis by ``dt`` seconds with the command held (zero-order hold)."""
        time_step(dt)
        prm = self.params
        peak = prm.peak_force_n
        if force_cmd_n > peak:
            force_cmd_n = peak
        elif force_cmd_n < -peak:
            force_cmd_n = -peak
        if self.electrical:
            self._step_electrical(force_cmd_n, load_force_n, added_mass_kg, dt)
            return
        self.force_n = force_cmd_n
        inv_m = 1.0 / (prm.mass_kg + added_mass_kg)
        drive = force_cmd_n + load_force_n
        h = dt / self.substeps
        half = 0.5 * h
        sixth = h / 6.0
        p = self.position_m
        v = self.velocity_mps
        if prm.static_n > prm.coulomb_n:
            friction = partial(friction_n, prm)
            for _ in range(self.substeps):
                a1 = (drive - friction(v)) * inv_m
                v2 = v + half * a1
                a2 = (drive - friction(v2)) * inv_m
                v3 = v + half * a2
                a3 = (drive - friction(v3)) * inv_m
                v4 = v + h * a3
                a4 = (drive - friction(v4)) * inv_m
                p += sixth * (v + 2.0 * v2 + 2.0 * v3 + v4)
                v += sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        else:
            # the same RK4 with friction_n inlined (no Stribeck term): the hot path
            tanh = math.tanh
            b = prm.viscous_n_s_per_m
            fc = prm.coulomb_n
            inv_vs = 1.0 / prm.friction_smoothing_mps
            for _ in range(self.substeps):
                a1 = (drive - (b * v + fc * tanh(v * inv_vs))) * inv_m
                v2 = v + half * a1
                a2 = (drive - (b * v2 + fc * tanh(v2 * inv_vs))) * inv_m
                v3 = v + half * a2
                a3 = (drive - (b * v3 + fc * tanh(v3 * inv_vs))) * inv_m
                v4 = v + h * a3
                a4 = (drive - (b * v4 + fc * tanh(v4 * inv_vs))) * inv_m
                p += sixth * (v + 2.0 * v2 + 2.0 * v3 + v4)
                v += sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        self.position_m = p
        self.velocity_mps = v

    def _step_electrical(self, force_cmd_n: float, load_force_n: float, added_mass_kg: float,
                         dt: float) -> None:
        """Drive current PI (once per period, held) and RK4 of ``(p, v, i)``."""
        prm = self.params
        kf = prm.force_constant_n_per_a
        error = force_cmd_n / kf - self.current_a
        vbus = self.bus_voltage_v
        integral = self._current_integral_v + self.current_ki * dt * error
        voltage = self.current_kp * error + integral
        if voltage > vbus or voltage < -vbus:
            voltage = max(-vbus, min(vbus, voltage))
            # conditional integration: do not wind the integrator further into the limit
            if (voltage > 0) == (error > 0):
                integral = self._current_integral_v
        self._current_integral_v = integral
        inv_m = 1.0 / (prm.mass_kg + added_mass_kg)
        inv_l = 1.0 / prm.inductance_h
        r = prm.resistance_ohm
        ke = prm.emf_constant_v_s_per_m
        friction = partial(friction_n, prm)

        def deriv(v: float, i: float) -> tuple[float, float]:
            return ((kf * i + load_force_n - friction(v)) * inv_m,
                    (voltage - r * i - ke * v) * inv_l)

        h = dt / self.substeps
        p, v, i = self.position_m, self.velocity_mps, self.current_a
        for _ in range(self.substeps):
            a1, di1 = deriv(v, i)
            v2, i2 = v + 0.5 * h * a1, i + 0.5 * h * di1
            a2, di2 = deriv(v2, i2)
            v3, i3 = v + 0.5 * h * a2, i + 0.5 * h * di2
            a3, di3 = deriv(v3, i3)
            v4, i4 = v + h * a3, i + h * di3
            a4, di4 = deriv(v4, i4)
            p += h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
            v += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            i += h / 6.0 * (di1 + 2.0 * di2 + 2.0 * di3 + di4)
        self.force_n = kf * 0.5 * (self.current_a + i)
        self.position_m, self.velocity_mps, self.current_a = p, v, i
