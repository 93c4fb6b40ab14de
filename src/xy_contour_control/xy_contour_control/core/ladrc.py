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
        self._half_t2 = 0.5 * dt * dt

    def reset(self) -> None:
        #: predicted observer state zbar (p [m], v [m/s], a_L [m/s^2]) for the next step
        self.z1 = self.z2 = self.z3 = 0.0
        #: corrected estimate of the last step (what the law used)
        self.estimate = (0.0, 0.0, 0.0)

    def state(self) -> tuple[float, float, float]:
        """The corrected observer estimate ``(z1 [m], z2 [m/s], z3 [m/s^2])`` of the last step."""
        return self.estimate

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
        # correct with p_k
        innovation = meas_p - self.z1
        z1 = self.z1 + self.l1 * innovation
        z2 = self.z2 + self.l2 * innovation
        z3 = self.z3 + self.l3 * innovation
        self.estimate = (z1, z2, z3)
        # unified law (31)
        if self.tracking:
            u0 = self.kp * (ref_p - z1 + comp_p) + self.kd * (ref_v - z2) + ref_a + comp_a
        else:
            u0 = self.kp * (ref_p - z1 + comp_p) - self.kd * z2 + comp_a
        force = (u0 - z3) / self.b0
        limit = self.force_limit_n
        if force > limit:
            force = limit
        elif force < -limit:
            force = -limit
        # predict with the applied command
        dt = self.period_s
        bu = self.b0 * force
        self.z1 = z1 + dt * z2 + self._half_t2 * (z3 + bu)
        self.z2 = z2 + dt * (z3 + bu)
        self.z3 = z3
        return force
