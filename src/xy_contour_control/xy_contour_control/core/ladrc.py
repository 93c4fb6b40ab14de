"""M3 axis loop: second-order LADRC with a linear extended state observer and the ACPDC
unified control law (paper Section III-A).

Model (22) with the force command ``u`` [N] instead of the q-axis current::

    dp/dt = v,    dv/dt = b0 u + a_L(t),    b0 = 1 / M_nominal

where the total disturbance ``a_L`` [m/s^2] holds friction, load, viscous drag and model error.

Observer. The paper's LESO (23) is continuous. We discretise the extended model
``x = (p, v, a_L)`` exactly by zero-order hold (``Phi``, ``Gamma`` below) and run the
*current-form* observer, whose three error poles sit at ``exp(-omega_o T)``, the exact image of
(27)'s triple pole (gains in :func:`.tuning.leso_gains_discrete`)::

    correct:  z_k  = zbar_k + L (p_k - zbar_1,k)
    predict:  zbar_{k+1} = Phi z_k + Gamma u_k,       Phi = [[1, T, T^2/2], [0, 1, T], [0, 0, 1]]
                                                       Gamma = b0 [T^2/2, T, 0]

``u_k`` fed to the prediction is the *applied* (saturated) command. Deviation from (28): we use
``k_L = 0``. (22) already puts the viscous term ``-k_L v`` inside ``a_L``, and the observer (23)
has no ``k_L`` term, so (25)-(26) do not follow from (23); with (23) as written, (27) needs
``beta = (3 w_o, 3 w_o^2, w_o^3)``. The continuous gains of (28) are still available in
:func:`.tuning.leso_gains_continuous` for the analysis.

Control law. The paper's (29) with the unified ACPDC law (31)::

    u = (K_pL (p* - z1 + dp) - K_dL z2 + da - z3) / b0                      form "paper"
    u = (K_pL (p* - z1 + dp) + K_dL (v* - z2) + a* + da - z3) / b0          form "tracking"

with ``K_pL = omega_c^2``, ``K_dL = 2 xi omega_c``, ``dp = m_i C_c n_i eps`` (APC, [m]) and
``da = C_i C_c n_i eps`` (CCC, [m/s^2]) from the coupling law (``n_i`` the normal component, see
:mod:`.contour`). The "tracking" form adds reference velocity and acceleration feedforward; it is
our extension, not the paper's.
"""

from __future__ import annotations

from dataclasses import dataclass

from xy_interfaces_py.checks import positive, time_step
from xy_interfaces_py.config import LAW_FORMS, MAX_OBSERVER_BANDWIDTH_PERIOD
from xy_interfaces_py.errors import ConfigError
from xy_interfaces_py.kernels import kernel

from .guard import InputGuard
from .tuning import ladrc_gains, leso_gains_discrete


@dataclass(frozen=True)
class LadrcGains:
    """``omega_c`` [rad/s], ``xi`` [-], ``omega_o`` [rad/s], nominal mass [kg], law form."""

    omega_c: float
    xi: float
    omega_o: float
    mass_kg: float
    form: str = "paper"


@kernel
def ladrc_law(kp: float, kd: float, b0: float, l1: float, l2: float, l3: float, dt: float,
              half_t2: float, limit: float, tracking: bool, z1: float, z2: float, z3: float,
              ref_p: float, ref_v: float, ref_a: float, meas_p: float, comp_p: float,
              comp_a: float) -> tuple[float, float, float, float, float, float, float]:
    """One period of the module docstring's observer and law (a kernel: plain floats in and
    out, the fast engine compiles this very function). ``(z1, z2, z3)`` is the predicted
    observer state; returns ``(force, next predicted z1, z2, z3, corrected z1, z2, z3)``."""
    # correct with p_k
    innovation = meas_p - z1
    e1 = z1 + l1 * innovation
    e2 = z2 + l2 * innovation
    e3 = z3 + l3 * innovation
    # unified law (31)
    if tracking:
        u0 = kp * (ref_p - e1 + comp_p) + kd * (ref_v - e2) + ref_a + comp_a
    else:
        u0 = kp * (ref_p - e1 + comp_p) - kd * e2 + comp_a
    force = (u0 - e3) / b0
    if force > limit:
        force = limit
    elif force < -limit:
        force = -limit
    # predict with the applied command
    bu = b0 * force
    return (force, e1 + dt * e2 + half_t2 * (e3 + bu), e2 + dt * (e3 + bu), e3, e1, e2, e3)


class LadrcAxisController:
    """One axis of M3. ``step`` returns the saturated force command [N]."""

    def __init__(self, axis: str, gains: LadrcGains, force_limit_n: float, period_s: float,
                 max_bad_steps: int = 10) -> None:
        self.axis = axis
        self.gains = gains
        positive("omega_c", gains.omega_c)
        positive("xi", gains.xi)
        positive("omega_o", gains.omega_o)
        positive("mass_kg", gains.mass_kg)
        if gains.form not in LAW_FORMS:
            raise ConfigError("form", "paper or tracking", gains.form)
        self.force_limit_n = positive("force_limit_n", force_limit_n)
        self.kp, self.kd = ladrc_gains(gains.omega_c, gains.xi)
        self.b0 = 1.0 / gains.mass_kg
        self.tracking = gains.form == "tracking"
        self.guard = InputGuard(f"{axis} axis controller", 7, max_bad_steps)
        self._set_period(positive("period_s", period_s))
        self.reset()

    def _set_period(self, dt: float) -> None:
        if not (self.gains.omega_o * dt <= MAX_OBSERVER_BANDWIDTH_PERIOD):
            raise ConfigError("omega_o",
                              f"omega_o * period <= {MAX_OBSERVER_BANDWIDTH_PERIOD} (omega_o <= "
                              f"{MAX_OBSERVER_BANDWIDTH_PERIOD / dt:.0f} rad/s at period {dt} s)",
                              self.gains.omega_o)
        self.period_s = dt
        self.l1, self.l2, self.l3 = leso_gains_discrete(self.gains.omega_o, dt)
        self.half_t2 = 0.5 * dt * dt

    def reset(self) -> None:
        #: predicted observer state zbar (p [m], v [m/s], a_L [m/s^2]) for the next step
        self.z1 = self.z2 = self.z3 = 0.0
        #: corrected estimate of the last step (what the law used)
        self.estimate = (0.0, 0.0, 0.0)

    def state(self) -> tuple[float, float, float]:
        """The corrected observer estimate ``(z1 [m], z2 [m/s], z3 [m/s^2])`` of the last step."""
        return self.estimate

    def take_state(self, other: LadrcAxisController) -> None:
        """Continue from ``other``'s observer and input-guard state (a run-time change of
        the gains: the observer keeps its estimate, only the gains change)."""
        self.z1, self.z2, self.z3, self.estimate = other.z1, other.z2, other.z3, other.estimate
        self.guard = other.guard

    def step(self, ref_p: float, ref_v: float, ref_a: float, meas_p: float,
             comp_p: float, comp_v: float, comp_a: float, dt: float) -> float:
        """One period: reference ``(p*, v*, a*)``, encoder reading [m], compensation
        (position offset ``comp_p`` [m] and acceleration ``comp_a`` [m/s^2]; ``comp_v`` is not
        used by M3), step ``dt`` [s]."""
        if dt != self.period_s:
            time_step(dt)
            self._set_period(dt)
        values = (ref_p, ref_v, ref_a, meas_p, comp_p, comp_v, comp_a)
        check = ref_p + ref_v + ref_a + meas_p + comp_p + comp_a
        if check - check != 0.0:
            ref_p, ref_v, ref_a, meas_p, comp_p, comp_v, comp_a = self.guard.filter(values)
        else:
            self.guard.good(values)
        force, self.z1, self.z2, self.z3, e1, e2, e3 = ladrc_law(
            self.kp, self.kd, self.b0, self.l1, self.l2, self.l3, self.period_s, self.half_t2,
            self.force_limit_n, self.tracking, self.z1, self.z2, self.z3, ref_p, ref_v, ref_a,
            meas_p, comp_p, comp_a)
        self.estimate = (e1, e2, e3)
        return force
