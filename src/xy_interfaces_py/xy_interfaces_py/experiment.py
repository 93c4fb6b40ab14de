"""Every parameter of an experiment, declared once (pure: no rclpy).

The offline simulator and every node read these from the same ROS 2 params file. Each
:class:`~xy_interfaces_py.parameters.ParamSpec` carries its description, unit, range and default;
the packaged ``experiment.yaml`` of ``xy_contour_control`` is generated from this table.

Default gains and why (the paper gives tuning rules but no numbers):

* M1: from the tuning rules in ``xy_contour_control.tuning`` with a 0.5 ms velocity filter (the
  0.5 um encoder differentiated at 10 kHz has a 5 mm/s velocity quantum), ``h = 5``
  (``M_r = 1.5``) and ``KT = 0.25``. This gives ``k_p`` = 273 1/s on both axes: the closed
  position loop has a double pole near 545 rad/s.
* M2: ``C_c = 1`` and ``C_x = C_y = 270`` 1/s, about ``k_p``: along the path normal the position
  gain doubles, i.e. ``KT = 0.5``, ``xi = 0.71`` in that direction.
* M3: ``omega_c = 550`` rad/s and ``xi = 1``, the same double pole as M1, so that M1 and M3 are
  compared at equal bandwidth; ``omega_o = 5 omega_c`` (Gao's 3-10 rule); ``m_x = m_y = 0.5``
  and ``C_x = C_y = 0.5 omega_c^2`` = 151250 1/s^2, which together double the normal-direction
  stiffness (``xi = 0.71`` along the normal), the same coupling strength as M2.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from .parameters import ParameterTable, ParamSpec, ParamValue, read_params_file

CONTROLLERS = ("M1", "M2", "M3")
CASES = ("0", "1", "2")
TRAJECTORIES = ("clover", "circle", "line")
LAW_FORMS = ("paper", "tracking")
AXES = ("x", "y")
#: Prefix of user-defined disturbance events (validated by ``xy_plant_sim.disturbance``).
EVENT_PREFIX = "disturbance.event."
#: The fields of one such event: ``disturbance.event.<name>.<field>``.
EVENT_FIELDS = ("kind", "axis", "value", "frequency_hz", "phase_rad", "start_time_s",
                "start_position_m", "duration_s")

#: Table 2 of the paper, and the values we chose where the paper gives none.
#: force_constant: X 144 N / 1.6 A = 90 N/A, which also equals sqrt(3) * 52 V/(m/s) (EMF
#: constant). For Y the two disagree: 22 N / 1.65 A = 13.3 N/A but sqrt(3) * 34.6 = 59.9 N/A.
#: We take the EMF value 59.9 N/A: with 13.3 N/A the 88 N peak force would need 6.6 A, i.e.
#: 83 V across 12.5 ohm, far above the 24 V bus. Only the electrical model uses it.
#: Friction: the paper gives none. Coulomb force about 1.5 % of the moving weight plus cable
#: drag, viscous coefficient of a few N s/m, as is typical of linear guides; Stribeck is off
#: (static_n == coulomb_n) by default.
AXIS_TABLE: dict[str, dict[str, float]] = {
    "x": dict(mass_kg=21.0, continuous_force_n=144.0, peak_force_n=216.0, resistance_ohm=19.2,
              inductance_h=6.47e-3, emf_constant_v_s_per_m=52.0, rated_current_a=1.6,
              pole_pitch_m=0.036, force_constant_n_per_a=90.0, viscous_n_s_per_m=10.0,
              coulomb_n=3.0, static_n=3.0, stribeck_velocity_mps=1e-3,
              friction_smoothing_mps=1e-4),
    "y": dict(mass_kg=4.0, continuous_force_n=22.0, peak_force_n=88.0, resistance_ohm=12.5,
              inductance_h=5.19e-3, emf_constant_v_s_per_m=34.6, rated_current_a=1.65,
              pole_pitch_m=0.015, force_constant_n_per_a=59.9, viscous_n_s_per_m=4.0,
              coulomb_n=1.0, static_n=1.0, stribeck_velocity_mps=1e-3,
              friction_smoothing_mps=1e-4),
}

_AXIS_DOC: dict[str, tuple[str, str]] = {
    "mass_kg": ("moving mass (mover and its load, Table 2)", "kg"),
    "continuous_force_n": ("continuous force (Table 2)", "N"),
    "peak_force_n": ("peak force, the saturation of the force command (Table 2)", "N"),
    "resistance_ohm": ("stator resistance (Table 2)", "ohm"),
    "inductance_h": ("inductance (Table 2)", "H"),
    "emf_constant_v_s_per_m": ("back-EMF constant (Table 2)", "V s/m"),
    "rated_current_a": ("rated current (Table 2)", "A"),
    "pole_pitch_m": ("pole pitch (Table 2)", "m"),
    "force_constant_n_per_a": ("force constant; Y: EMF-based value, see docs", "N/A"),
    "viscous_n_s_per_m": ("viscous friction coefficient B (assumed)", "N s/m"),
    "coulomb_n": ("Coulomb friction force (assumed)", "N"),
    "static_n": ("static (Stribeck peak) friction; = coulomb_n turns Stribeck off", "N"),
    "stribeck_velocity_mps": ("Stribeck velocity", "m/s"),
    "friction_smoothing_mps": ("tanh regularisation velocity of Coulomb friction", "m/s"),
}

_NONNEGATIVE = ("viscous_n_s_per_m", "coulomb_n", "static_n")


def _plant_parameters() -> list[ParamSpec]:
    """The declared parameters of the plant and the disturbance scenarios."""
    specs = [
        ParamSpec("plant.substeps", 2, "RK4 sub-steps per control period", "", 1, 1000,
                  read_only=True),
        ParamSpec("plant.current_model", "ideal",
                  "ideal: unit current loop (eq. 2); electrical: L di/dt = V - R i - Ke v",
                  choices=("ideal", "electrical"), read_only=True),
        ParamSpec("plant.bus_voltage_v", 24.0, "DC bus voltage (electrical model)", "V", 0.0,
                  exclusive_minimum=True),
        ParamSpec("plant.current_loop_sigma_s", 1.5e-4,
                  "small time constant of the current loop (Siemens optimum tuning)", "s", 0.0,
                  exclusive_minimum=True),
        ParamSpec("plant.encoder_resolution_m", 5e-7, "encoder (grating) resolution", "m",
                  0.0, exclusive_minimum=True),
    ]
    for axis, table in AXIS_TABLE.items():
        for name, default in table.items():
            description, unit = _AXIS_DOC[name]
            specs.append(ParamSpec(f"plant.{axis}.{name}", default, f"{axis.upper()}: "
                                   + description, unit, 0.0,
                                   exclusive_minimum=name not in _NONNEGATIVE))
    specs += [
        ParamSpec("disturbance.weight_kg", 0.5, "mass of one weight of Cases 1 and 2", "kg",
                  0.0),
        ParamSpec("disturbance.gravity_mps2", 9.80665, "gravity acting on the weights",
                  "m/s^2", 0.0),
        ParamSpec("disturbance.direction", -1.0,
                  "direction (+1 or -1 along Y) in which the weights pull", "", -1.0, 1.0),
        ParamSpec("disturbance.case2_time_s", 1.0, "when Case 2's weights land", "s", 0.0),
        ParamSpec("disturbance.events", [],
                  "names of user-defined events, each described by "
                  "disturbance.event.<name>.{kind,axis,value,...}"),
    ]
    return specs


def _experiment_parameters() -> list[ParamSpec]:
    return [
        ParamSpec("experiment.controller", "M3", "M1 (P-PI-PI), M2 (M1 + CCC) or M3 (ACPDC)",
                  choices=CONTROLLERS, read_only=True),
        ParamSpec("experiment.case", "0", "disturbance case of the paper (0, 1, 2)",
                  choices=CASES, read_only=True),
        ParamSpec("experiment.trajectory", "clover", "reference trajectory",
                  choices=TRAJECTORIES, read_only=True),
        ParamSpec("experiment.duration_s", 4.0, "length of the run", "s", 0.0,
                  exclusive_minimum=True, read_only=True),
        ParamSpec("experiment.period_s", 1e-4, "control period (10 kHz in the paper)", "s",
                  1e-6, 1e-2, read_only=True),
        ParamSpec("experiment.window_start_s", 0.2,
                  "metrics window start; the window ends at the last sample", "s", 0.0,
                  read_only=True),
        ParamSpec("experiment.coupling_delay_steps", 0,
                  "steps between the coupling law's input and its use by the axes (0 or 1)",
                  "", 0, 1, read_only=True),
        ParamSpec("trajectory.clover.q_m", 0.0195, "clover size q of eq. (47)", "m", 0.0,
                  exclusive_minimum=True),
        ParamSpec("trajectory.clover.omega_rad_s", 3.141592653589793,
                  "clover angular rate (pi in eq. (47): one clover per 4 s)", "rad/s", 0.0,
                  exclusive_minimum=True),
        ParamSpec("trajectory.circle.radius_m", 0.01, "circle radius", "m", 0.0,
                  exclusive_minimum=True),
        ParamSpec("trajectory.circle.period_s", 2.0, "time for one circle", "s", 0.0,
                  exclusive_minimum=True),
        ParamSpec("trajectory.line.angle_rad", 0.5235987755982988,
                  "line angle to the X axis", "rad", -7.0, 7.0),
        ParamSpec("trajectory.line.speed_mps", 0.05, "line speed", "m/s", 0.0,
                  exclusive_minimum=True),
    ]


def _control_parameters() -> list[ParamSpec]:
    specs = [
        ParamSpec("control.max_bad_input_steps", 10,
                  "consecutive non-finite inputs held before a safety trip", "", 0, 10000),
        ParamSpec("control.cascade.velocity_filter_s", 5e-4,
                  "M1/M2 velocity filter time constant", "s", 0.0, exclusive_minimum=True),
        ParamSpec("control.cascade.velocity_h", 5.0,
                  "M1/M2 oscillation-index width h = (Mr + 1) / (Mr - 1)", "", 1.0,
                  exclusive_minimum=True),
        ParamSpec("control.m2.cc", 1.0, "M2 contour compensation gain C_c", "", 0.0),
        ParamSpec("control.m2.cx", 270.0, "M2 CCC gain C_x (velocity per contour error)",
                  "1/s", 0.0),
        ParamSpec("control.m2.cy", 270.0, "M2 CCC gain C_y", "1/s", 0.0),
        ParamSpec("control.ladrc.form", "paper",
                  "control law: paper (29)/(31), or tracking (adds v*, a* feedforward)",
                  choices=LAW_FORMS),
        ParamSpec("control.m3.cc", 1.0, "M3 contour compensation gain C_c", "", 0.0),
        ParamSpec("control.m3.mx", 0.5, "M3 APC gain m_x (position pre-compensation)", "",
                  0.0),
        ParamSpec("control.m3.my", 0.5, "M3 APC gain m_y", "", 0.0),
        ParamSpec("control.m3.cx", 151250.0, "M3 CCC gain C_x (acceleration per contour "
                  "error)", "1/s^2", 0.0),
        ParamSpec("control.m3.cy", 151250.0, "M3 CCC gain C_y", "1/s^2", 0.0),
    ]
    for axis in AXES:
        specs += [
            ParamSpec(f"control.{axis}.nominal_mass_kg", AXIS_TABLE[axis]["mass_kg"],
                      f"{axis.upper()}: moving mass the controllers assume (M in the tuning "
                      "rules, 1/b0 of the LESO)", "kg", 0.0, exclusive_minimum=True),
            ParamSpec(f"control.cascade.{axis}.position_kt", 0.25,
                      f"{axis.upper()}: M1/M2 position loop KT (0.25: xi = 1)", "", 0.0,
                      exclusive_minimum=True),
            ParamSpec(f"control.ladrc.{axis}.omega_c_rad_s", 550.0,
                      f"{axis.upper()}: LADRC controller bandwidth omega_c", "rad/s", 0.0,
                      exclusive_minimum=True),
            ParamSpec(f"control.ladrc.{axis}.xi", 1.0, f"{axis.upper()}: LADRC damping xi",
                      "", 0.0, exclusive_minimum=True),
            ParamSpec(f"control.ladrc.{axis}.omega_o_rad_s", 2750.0,
                      f"{axis.upper()}: LESO bandwidth omega_o", "rad/s", 0.0,
                      exclusive_minimum=True),
        ]
    return specs


PARAMETERS = ParameterTable(_experiment_parameters() + _plant_parameters()
                            + _control_parameters())


def load_values(path: str | Path | None = None,
                overrides: Mapping[str, object] | None = None) -> dict[str, ParamValue]:
    """Defaults, overlaid by the params file ``path`` (if any), overlaid by ``overrides``
    (flat dotted names), every value checked against its spec. User-defined disturbance
    events pass through for ``xy_plant_sim.disturbance`` to check."""
    values: dict[str, object] = {}
    if path is not None:
        values.update(read_params_file(path))
    if overrides:
        values.update(overrides)
    return PARAMETERS.resolve(values, dynamic_prefixes=(EVENT_PREFIX,))


