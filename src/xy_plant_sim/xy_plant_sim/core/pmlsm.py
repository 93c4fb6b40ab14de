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
from collections.abc import Sequence

from xy_interfaces_py.checks import positive, time_step
from xy_interfaces_py.config import PlantAxisParams
from xy_interfaces_py.errors import ConfigError
from xy_interfaces_py.kernels import kernel


@kernel
def friction(velocity_mps: float, viscous: float, coulomb: float, static: float,
             stribeck_velocity: float, inv_smoothing: float) -> float:
    """Total friction force opposing motion [N]: ``B v + F_c(v)`` of the module docstring, with
    ``inv_smoothing = 1 / v_sm``. A kernel: plain floats in and out, no objects, so that the
    fast engine compiles this very function (:mod:`xy_contour_control.core.engine`)."""
    if static > coulomb:
        ratio = velocity_mps / stribeck_velocity
        coulomb = coulomb + (static - coulomb) * math.exp(-ratio * ratio)
    return viscous * velocity_mps + coulomb * math.tanh(velocity_mps * inv_smoothing)


@kernel
def friction_samples(velocities: Sequence[float], out: list[float] | object, viscous: float,
                     coulomb: float, static: float, stribeck_velocity: float,
                     inv_smoothing: float) -> None:
    """:func:`friction` of every velocity, into ``out`` (a kernel)."""
    for k in range(len(velocities)):
        out[k] = friction(velocities[k], viscous, coulomb, static,  # type: ignore[index]
                          stribeck_velocity, inv_smoothing)


def friction_n(params: PlantAxisParams, velocity_mps: float) -> float:
    """Total friction force opposing motion (viscous + Coulomb/Stribeck) [N]."""
    return friction(velocity_mps, params.viscous_n_s_per_m, params.coulomb_n, params.static_n,
                    params.stribeck_velocity_mps, 1.0 / params.friction_smoothing_mps)


#: Layout of an axis' constants (:meth:`PmlsmAxis.constants`), what :func:`axis_step` reads.
AXIS_CONSTANTS = ("mass_kg", "peak_force_n", "viscous", "coulomb", "static", "stribeck_velocity",
                  "inv_smoothing", "electrical", "substeps", "force_constant", "current_kp",
                  "current_ki", "bus_voltage", "inv_inductance", "resistance", "emf_constant")
# Where each constant sits (numba folds these module globals into the compiled code).
A_MASS = AXIS_CONSTANTS.index("mass_kg")
A_PEAK = AXIS_CONSTANTS.index("peak_force_n")
A_VISCOUS = AXIS_CONSTANTS.index("viscous")
A_COULOMB = AXIS_CONSTANTS.index("coulomb")
A_STATIC = AXIS_CONSTANTS.index("static")
A_STRIBECK = AXIS_CONSTANTS.index("stribeck_velocity")
A_INV_SMOOTHING = AXIS_CONSTANTS.index("inv_smoothing")
A_ELECTRICAL = AXIS_CONSTANTS.index("electrical")
A_SUBSTEPS = AXIS_CONSTANTS.index("substeps")
A_FORCE_CONSTANT = AXIS_CONSTANTS.index("force_constant")
A_CURRENT_KP = AXIS_CONSTANTS.index("current_kp")
A_CURRENT_KI = AXIS_CONSTANTS.index("current_ki")
A_BUS_VOLTAGE = AXIS_CONSTANTS.index("bus_voltage")
A_INV_INDUCTANCE = AXIS_CONSTANTS.index("inv_inductance")
A_RESISTANCE = AXIS_CONSTANTS.index("resistance")
A_EMF_CONSTANT = AXIS_CONSTANTS.index("emf_constant")


@kernel
def axis_step(c: tuple[float, ...], p: float, v: float, i: float, integral: float,
              force_cmd: float, load: float, added_mass: float, dt: float
              ) -> tuple[float, float, float, float, float]:
    """One control period of an axis (a kernel, see :func:`friction`): constants ``c``
    (:data:`AXIS_CONSTANTS`), state ``(p, v, i, current-PI integral)``, the force command, the
    load force and added mass held over ``dt``. Returns the new state and the motor force
    applied (for the electrical model, the mean of the period's end points)."""
    peak = c[A_PEAK]
    if force_cmd > peak:
        force_cmd = peak
    elif force_cmd < -peak:
        force_cmd = -peak
    b, fc, fs = c[A_VISCOUS], c[A_COULOMB], c[A_STATIC]
    vst, inv_vs = c[A_STRIBECK], c[A_INV_SMOOTHING]
    inv_m = 1.0 / (c[A_MASS] + added_mass)
    substeps = int(c[A_SUBSTEPS])
    h = dt / substeps
    if c[A_ELECTRICAL] == 0.0:
        # ideal current loop: F = clip(F_cmd), RK4 of (p, v) with F held
        drive = force_cmd + load
        half = 0.5 * h
        sixth = h / 6.0
        for _ in range(substeps):
            a1 = (drive - friction(v, b, fc, fs, vst, inv_vs)) * inv_m
            v2 = v + half * a1
            a2 = (drive - friction(v2, b, fc, fs, vst, inv_vs)) * inv_m
            v3 = v + half * a2
            a3 = (drive - friction(v3, b, fc, fs, vst, inv_vs)) * inv_m
            v4 = v + h * a3
            a4 = (drive - friction(v4, b, fc, fs, vst, inv_vs)) * inv_m
            p += sixth * (v + 2.0 * v2 + 2.0 * v3 + v4)
            v += sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        return p, v, i, integral, force_cmd
    # electrical: drive current PI (once per period, held) and RK4 of (p, v, i)
    kf, vbus, inv_l = c[A_FORCE_CONSTANT], c[A_BUS_VOLTAGE], c[A_INV_INDUCTANCE]
    r, ke = c[A_RESISTANCE], c[A_EMF_CONSTANT]
    error = force_cmd / kf - i
    new_integral = integral + c[A_CURRENT_KI] * dt * error
    voltage = c[A_CURRENT_KP] * error + new_integral
    if voltage > vbus or voltage < -vbus:
        voltage = max(-vbus, min(vbus, voltage))
        # conditional integration: do not wind the integrator further into the limit
        if (voltage > 0) == (error > 0):
            new_integral = integral
    i0 = i
    for _ in range(substeps):
        a1 = (kf * i + load - friction(v, b, fc, fs, vst, inv_vs)) * inv_m
        di1 = (voltage - r * i - ke * v) * inv_l
        v2, i2 = v + 0.5 * h * a1, i + 0.5 * h * di1
        a2 = (kf * i2 + load - friction(v2, b, fc, fs, vst, inv_vs)) * inv_m
        di2 = (voltage - r * i2 - ke * v2) * inv_l
        v3, i3 = v + 0.5 * h * a2, i + 0.5 * h * di2
        a3 = (kf * i3 + load - friction(v3, b, fc, fs, vst, inv_vs)) * inv_m
        di3 = (voltage - r * i3 - ke * v3) * inv_l
        v4, i4 = v + h * a3, i + h * di3
        a4 = (kf * i4 + load - friction(v4, b, fc, fs, vst, inv_vs)) * inv_m
        di4 = (voltage - r * i4 - ke * v4) * inv_l
        p += h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
        v += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        i += h / 6.0 * (di1 + 2.0 * di2 + 2.0 * di3 + di4)
    return p, v, i, new_integral, kf * 0.5 * (i0 + i)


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
        self.constants = (
            params.mass_kg, params.peak_force_n, params.viscous_n_s_per_m, params.coulomb_n,
            params.static_n, params.stribeck_velocity_mps, 1.0 / params.friction_smoothing_mps,
            1.0 if electrical else 0.0, float(substeps), params.force_constant_n_per_a,
            self.current_kp, self.current_ki, self.bus_voltage_v, 1.0 / params.inductance_h,
            params.resistance_ohm, params.emf_constant_v_s_per_m)
        self.reset()

    def reset(self, position_m: float = 0.0, velocity_mps: float = 0.0) -> None:
        self.position_m = float(position_m)
        self.velocity_mps = float(velocity_mps)
        self.current_a = 0.0
        self._current_integral_v = 0.0
        self.force_n = 0.0  # motor force applied during the last step

    def step(self, force_cmd_n: float, load_force_n: float, added_mass_kg: float,
             dt: float) -> None:
        """Advance the axis by ``dt`` seconds with the command held (zero-order hold)."""
        time_step(dt)
        (self.position_m, self.velocity_mps, self.current_a, self._current_integral_v,
         self.force_n) = axis_step(self.constants, self.position_m, self.velocity_mps,
                                   self.current_a, self._current_integral_v, force_cmd_n,
                                   load_force_n, added_mass_kg, dt)
