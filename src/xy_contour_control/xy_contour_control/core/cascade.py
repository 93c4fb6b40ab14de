"""M1/M2 axis loop: the three-loop P-PI-PI cascade (paper Fig. 1, eqs. (1)-(3)).

Per control period ``T`` with the encoder reading ``p_k``::

    v_k      = alpha v_{k-1} + (1 - alpha) (p_k - p_{k-1}) / T      velocity filter,
                                                                    alpha = exp(-T / tau_v)
    v_ref,k  = k_p (p*_k - p_k) + dv_k                              position P (+ CCC, M2)
    F_k      = sat(k_vp (v_ref,k - v_k) + I_k)                      velocity PI (1)
    I_{k+1}  = I_k + k_vk T (v_ref,k - v_k)   unless F_k is saturated and the error pushes
                                              further into the limit (conditional integration)

``dv_k`` is the CCC compensation of eq. (6) (zero for M1) delivered by the coupling law as a
velocity-reference offset [m/s]. The output is the force command [N]: the current loop (unit
gain or the drive's PI, see :mod:`xy_plant_sim.core.pmlsm`) turns it into force. Deviation from
the paper: our command is force rather than current, which only rescales by the force constant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from xy_interfaces_py.checks import positive, time_step
from xy_interfaces_py.kernels import kernel

from .guard import InputGuard
from .tuning import position_p_gain, velocity_loop_time_constant, velocity_pi_oscillation_index


@dataclass(frozen=True)
class CascadeGains:
    """Gains of one axis: ``kp`` [1/s], ``kvp`` [N s/m], ``kvk`` [N/m], filter ``tau_v_s``."""

    kp: float
    kvp: float
    kvk: float
    tau_v_s: float

    @classmethod
    def from_tuning(cls, mass_kg: float, period_s: float, tau_v_s: float, h: float, kt: float,
                    current_lag_s: float) -> CascadeGains:
        """The paper's tuning rules (:mod:`.tuning`); ``current_lag_s`` is the closed current
        loop's equivalent lag (0 for the ideal current model)."""
        t_eq = tau_v_s + 0.5 * period_s + current_lag_s
        kvp, kvk = velocity_pi_oscillation_index(mass_kg, t_eq, h)
        kp = position_p_gain(velocity_loop_time_constant(t_eq, h), kt)
        return cls(kp=kp, kvp=kvp, kvk=kvk, tau_v_s=tau_v_s)


@kernel
def cascade_law(kp: float, kvp: float, kvk: float, alpha: float, limit: float, dt: float,
                velocity: float, integral: float, previous_p: float, ref_p: float,
                meas_p: float, comp_v: float) -> tuple[float, float, float, float]:
    """One period of the module docstring's equations (a kernel: plain floats in and out, the
    fast engine compiles this very function). State: filtered velocity, integrator and the
    previous reading (NaN before the first). Returns ``(force, velocity, integrator,
    v_ref)``."""
    raw = 0.0 if previous_p != previous_p else (meas_p - previous_p) / dt
    velocity = alpha * velocity + (1.0 - alpha) * raw
    v_ref = kp * (ref_p - meas_p) + comp_v
    error = v_ref - velocity
    force = kvp * error + integral
    if force > limit:
        force = limit
        if error < 0.0:
            integral += kvk * dt * error
    elif force < -limit:
        force = -limit
        if error > 0.0:
            integral += kvk * dt * error
    else:
        integral += kvk * dt * error
    return force, velocity, integral, v_ref


class CascadeAxisController:
    """One axis of M1/M2. ``step`` returns the saturated force command [N]."""

    def __init__(self, axis: str, gains: CascadeGains, force_limit_n: float,
                 max_bad_steps: int = 10) -> None:
        self.axis = axis
        self.gains = gains
        for name in ("kp", "kvp", "kvk", "tau_v_s"):
            positive(name, getattr(gains, name))
        self.force_limit_n = positive("force_limit_n", force_limit_n)
        self.guard = InputGuard(f"{axis} axis controller", 5, max_bad_steps)
        self._alpha_dt = -1.0
        self._alpha = 0.0
        self.reset()

    def reset(self) -> None:
        self.velocity_mps = 0.0
        self.integral_n = 0.0
        self.velocity_ref_mps = 0.0
        self.previous_p = math.nan

    def state(self) -> tuple[float, float, float]:
        """``(filtered velocity [m/s], integrator [N], velocity reference [m/s])``."""
        return self.velocity_mps, self.integral_n, self.velocity_ref_mps

    def take_state(self, other: CascadeAxisController) -> None:
        """Continue from ``other``'s filter, integrator and input-guard state (a run-time
        change of the gains: the integrator keeps its value, bumpless as far as the new
        proportional gains allow)."""
        self.velocity_mps, self.integral_n = other.velocity_mps, other.integral_n
        self.velocity_ref_mps, self.previous_p = other.velocity_ref_mps, other.previous_p
        self.guard = other.guard

    def alpha(self, dt: float) -> float:
        """The velocity filter's pole ``exp(-T / tau_v)`` at the step ``dt``."""
        if dt != self._alpha_dt:
            time_step(dt)
            self._alpha = math.exp(-dt / self.gains.tau_v_s)
            self._alpha_dt = dt
        return self._alpha

    def step(self, ref_p: float, ref_v: float, ref_a: float, meas_p: float,
             comp_p: float, comp_v: float, comp_a: float, dt: float) -> float:
        """One period: reference ``(p*, v*, a*)`` (only ``p*`` is used: the paper's cascade
        has no feedforward), encoder reading ``meas_p`` [m], compensation (only the velocity
        offset ``comp_v`` [m/s] is used), step ``dt`` [s]."""
        alpha = self.alpha(dt)
        values = (ref_p, meas_p, comp_v, ref_v, ref_a)
        check = ref_p + meas_p + comp_v + ref_v + ref_a
        if check - check != 0.0:
            ref_p, meas_p, comp_v, ref_v, ref_a = self.guard.filter(values)
        else:
            self.guard.good(values)
        g = self.gains
        force, self.velocity_mps, self.integral_n, self.velocity_ref_mps = cascade_law(
            g.kp, g.kvp, g.kvk, alpha, self.force_limit_n, dt, self.velocity_mps,
            self.integral_n, self.previous_p, ref_p, meas_p, comp_v)
        self.previous_p = meas_p
        return force
