"""Controllers of your own beside M1, M2 and M3: PD, a PD law with acceleration feedforward
on each axis and M2's velocity CCC as its coupling; PDC, the same axes with a coupling law of
its own (:func:`blended_ccc`, a kernel as the axis law is). Install this folder (``pip install -e
examples/controller_plugin``) and ``xyc``, the nodes and the Python API know ``PD``:

    .venv/bin/pip install --no-build-isolation -e examples/controller_plugin
    .venv/bin/xyc sim --controller PD --set experiment.stability_gate=false
    .venv/bin/xyc graph --controller PD --set experiment.stability_gate=false --compare-offline
    .venv/bin/xyc tune --controller PD --set experiment.stability_gate=false -o pd.yaml

What a kind needs (``xy_interfaces_py.controllers.ControllerKind``): its name, its law as a
kernel (plain floats and two arrays, so that the reference engine and the nodes run it as
Python and the fast engine compiles the very same function), its constants from the run's
parameters, its state size and which three state values the trace shows, its parameters
(``control.<axis_gains>.<x|y>.*`` are the gains an axis node may change while it runs), its
coupling law and gains section, and its tuning knobs. It brings no CEAM loop model, so the
stability gate refuses it unless a run turns the gate off (``experiment.stability_gate``).
Only ``xy_interfaces_py`` is imported here: the package is loaded while the configuration
itself is being declared.
"""

from __future__ import annotations

from collections.abc import Mapping

from xy_interfaces_py.controllers import COUPLING_KERNEL, KERNEL, VELOCITY_CCC, ControllerKind
from xy_interfaces_py.kernels import kernel
from xy_interfaces_py.parameters import ParamSpec


@kernel
def pd_law(c, st, dt, ref_p, ref_v, ref_a, meas_p, comp_p, comp_v, comp_a):  # type: ignore[no-untyped-def]
    """``F = m (a* + k_d (v* + dv - v) + k_p (p* + dp - p))``, ``v`` the encoder's difference
    through a first-order filter. ``c = (k_p, k_d, m, alpha)``; ``st = (previous reading,
    filtered velocity, position error, started)``."""
    kp, kd, mass, alpha = c[0], c[1], c[2], c[3]
    if st[3] == 0.0:  # (the first step: no previous reading)
        st[0] = meas_p
        st[3] = 1.0
    raw = (meas_p - st[0]) / dt
    st[1] = st[1] + alpha * (raw - st[1])
    st[0] = meas_p
    error = ref_p + comp_p - meas_p
    st[2] = error
    return mass * (ref_a + comp_a + kd * (ref_v + comp_v - st[1]) + kp * error)


def constants(values: Mapping[str, object], axis: str) -> tuple[float, ...]:
    """``(k_p, k_d, m, alpha)`` from the run's parameters: ``k_p = omega_n^2``, ``k_d = 2
    zeta omega_n``, the controller's nominal mass, the filter's ``alpha = T / (tau + T)``."""
    omega = float(values[f"control.pd.{axis}.omega_n_rad_s"])  # type: ignore[arg-type]
    zeta = float(values[f"control.pd.{axis}.zeta"])  # type: ignore[arg-type]
    mass = float(values[f"control.{axis}.nominal_mass_kg"])  # type: ignore[arg-type]
    dt = float(values["experiment.period_s"])  # type: ignore[arg-type]
    tau = float(values["control.pd.velocity_filter_s"])  # type: ignore[arg-type]
    return omega * omega, 2.0 * zeta * omega, mass, dt / (tau + dt)


def _both(name: str, default: float, description: str, unit: str) -> tuple[ParamSpec, ...]:
    return tuple(ParamSpec(f"control.pd.{axis}.{name}", default, f"PD {axis.upper()}: "
                           f"{description}", unit, 0.0, None, exclusive_minimum=True)
                 for axis in ("x", "y"))


KIND = ControllerKind(
    name="PD", description="PD + acceleration feedforward per axis, M2's velocity CCC",
    law=KERNEL, axis_gains="pd", coupling=VELOCITY_CCC, coupling_gains="m2",
    state=("previous_reading", "velocity_filtered", "position_error"),
    kernel=pd_law, constants=constants, state_size=4, state_out=(0, 1, 2),
    parameters=(*_both("omega_n_rad_s", 500.0, "natural frequency omega_n", "rad/s"),
                *_both("zeta", 1.0, "damping zeta", ""),
                ParamSpec("control.pd.velocity_filter_s", 2e-4, "PD velocity filter time "
                          "constant", "s", 0.0, None, exclusive_minimum=True)),
    knobs=(("omega_n [rad/s]", 100.0, 1500.0, ("control.pd.x.omega_n_rad_s",
                                                "control.pd.y.omega_n_rad_s")),
           ("zeta", 0.3, 2.0, ("control.pd.x.zeta", "control.pd.y.zeta"))),
)


@kernel
def blended_ccc(c, eps, cos_theta, sin_theta, ref_vx, ref_vy, ref_ax, ref_ay):  # type: ignore[no-untyped-def]
    """A coupling law of one's own: velocity and acceleration cross-coupling together along
    the path normal ``n = (-sin theta, cos theta)``: ``dv_i = C_v n_i eps``, ``da_i = C_a
    n_i eps``. ``c = (C_v, C_a)``."""
    nx, ny = -sin_theta * eps, cos_theta * eps
    return 0.0, c[0] * nx, c[1] * nx, 0.0, c[0] * ny, c[1] * ny


def blended_constants(values: Mapping[str, object]) -> tuple[float, ...]:
    return (float(values["control.pdc.cv"]),  # type: ignore[arg-type]
            float(values["control.pdc.ca"]))  # type: ignore[arg-type]


#: The same PD axes with the blended coupling law above.
KIND_OWN_COUPLING = ControllerKind(
    name="PDC", description="PD per axis, blended velocity and acceleration CCC",
    law=KERNEL, axis_gains="pd", coupling=COUPLING_KERNEL, coupling_gains="pdc",
    state=KIND.state, kernel=pd_law, constants=constants, state_size=4,
    state_out=(0, 1, 2),
    parameters=(ParamSpec("control.pdc.cv", 150.0, "PDC velocity CCC gain C_v", "1/s",
                          0.0, None),
                ParamSpec("control.pdc.ca", 40000.0, "PDC acceleration CCC gain C_a",
                          "1/s^2", 0.0, None)),
    coupling_kernel=blended_ccc, coupling_constants=blended_constants,
    knobs=(("C_v [1/s]", 0.0, 1000.0, ("control.pdc.cv",)),
           ("C_a [1/s^2]", 0.0, 4.0e5, ("control.pdc.ca",))),
)
