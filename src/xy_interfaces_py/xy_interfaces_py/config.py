"""The typed configuration: every parameter of an experiment, declared once (pure: no rclpy).

Each section of the params file is a frozen dataclass (:class:`ExperimentConfig` holds them
all); each parameter is a field declared with :func:`param`, which carries its default,
description, unit and range (``ExperimentConfig()`` is the default experiment). A
parameter's dotted ROS name *is* the path of its field: ``plant.x.mass_kg`` is
``config.plant.x.mass_kg``. That is the one mapping between names and
fields; :data:`PARAMETERS` (the table the nodes declare and ``xyc config`` prints) and
:func:`build` are both walked from the dataclasses.

Values are checked three times, always by the same specs: when a params file or an override is
read (:meth:`ParameterTable.resolve`), when a section is constructed (so that a section made
in code, e.g. with :func:`dataclasses.replace`, is checked too) and by the section's own rules
(:meth:`Section.check`, naming its own fields; :func:`build` reports them under the dotted
name). Rules that tie sections together (the observer bandwidth against the period) are
:meth:`ExperimentConfig.check`. ``xyc sim`` and every node load a configuration through
:func:`load_config`, so every rule holds identically for both.

Default gains and why (the paper gives tuning rules but no numbers):

* M1: from the tuning rules in ``xy_contour_control.core.tuning`` with a 0.5 ms velocity filter
  (the 0.5 um encoder differentiated at 10 kHz has a 5 mm/s velocity quantum), ``h = 5``
  (``M_r = 1.5``) and ``KT = 0.25``. This gives ``k_p`` = 273 1/s on both axes: the closed
  position loop has a double pole near 545 rad/s.
* M2: ``C_c = 1`` and ``C_x = C_y = 270`` 1/s, about ``k_p``: along the path normal the position
  gain doubles, i.e. ``KT = 0.5``, ``xi = 0.71`` in that direction.
* M3: ``omega_c = 550`` rad/s and ``xi = 1``, the same double pole as M1, so that M1 and M3 are
  compared at equal bandwidth; ``omega_o = 5 omega_c`` (Gao's 3-10 rule); ``m_x = m_y = 0.5``
  and ``C_x = C_y = 0.5 omega_c^2`` = 151250 1/s^2, which together double the normal-direction
  stiffness (``xi = 0.71`` along the normal), the same coupling strength as M2.

Table 2 of the paper gives the plant's defaults (:data:`AXIS_TABLE`), with our choices where
it gives none (friction) or disagrees with itself (the Y force constant).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from contextvars import ContextVar
from dataclasses import dataclass, field, fields, replace
from functools import cached_property
from pathlib import Path
from typing import Any, TypeVar

from .controllers import COUPLING_KERNEL, KINDS, kind
from .errors import ConfigError, reported_as
from .parameters import ParameterTable, ParamSpec, ParamValue, read_params_file
from .topology import EXPECTED_BY_PLANT

CONTROLLERS = tuple(KINDS)
CASES = ("0", "1", "2")
TRAJECTORIES = ("clover", "circle", "line")
LAW_FORMS = ("paper", "tracking")
#: The offline engines: ``fast`` (compiled) and ``reference`` (plain Python over the core
#: objects: the readable definition); both give the same bits.
ENGINES = ("fast", "reference")
CURRENT_MODELS = ("ideal", "electrical")
AXES = ("x", "y")
EVENT_KINDS = ("force_step", "force_ramp", "force_sine", "added_mass")
#: Prefix of user-defined disturbance events: ``disturbance.event.<name>.<field>``.
EVENT_PREFIX = "disturbance.event."
#: The longest cross-axis delay: far below the depth of the graph's reliable topics (4,000
#: messages), so that every compensation in flight is held.
MAX_COUPLING_DELAY_STEPS = 1000
#: The largest ``omega_o T`` accepted: above it the observer's discrete poles
#: ``exp(-omega_o T)`` fall below 0.37 and the observer amplifies encoder quantisation noise
#: into ``z3`` without gaining accuracy; omega_o must stay well below the Nyquist rate.
MAX_OBSERVER_BANDWIDTH_PERIOD = 1.0

_SPEC = "xyc.spec"
_SECTION = "xyc.section"
S = TypeVar("S", bound="Section")


def param(default: ParamValue, description: str, unit: str = "",
          minimum: float | None = None, maximum: float | None = None, *,
          exclusive_minimum: bool = False, choices: tuple[str, ...] | None = None) -> Any:
    """Declare a parameter field (its name is the field's, its dotted name the field's path)."""
    spec = ParamSpec("", default, description, unit, minimum, maximum, exclusive_minimum,
                     choices)
    if isinstance(default, list):
        return field(default_factory=lambda: tuple(default), metadata={_SPEC: spec})
    return field(default=default, metadata={_SPEC: spec})


def section(cls: type[Section], label: str = "", **defaults: ParamValue) -> Any:
    """Declare a nested section; ``label`` prefixes its descriptions, ``defaults`` replace the
    declared defaults of its fields (the X and Y axes share a class, not their values). Its
    default is the section built from those defaults."""

    def default() -> Section:
        specs = parameter_specs(cls, defaults=defaults)
        return build(cls, {spec.name: spec.default for spec in specs})

    return field(default_factory=default, metadata={_SECTION: (cls, label, defaults)})


_FIELD_SPECS: dict[type, tuple[tuple[str, ParamSpec], ...]] = {}


def _field_specs(cls: type) -> tuple[tuple[str, ParamSpec], ...]:
    """``(field name, its spec named as the field)`` of a section class (cached)."""
    if cls not in _FIELD_SPECS:
        _FIELD_SPECS[cls] = tuple((f.name, replace(f.metadata[_SPEC], name=f.name))
                                  for f in fields(cls) if _SPEC in f.metadata)
    return _FIELD_SPECS[cls]


@dataclass(frozen=True)
class Section:
    """Base of every section: checks each parameter field against its spec on construction
    (converting ints to floats and lists to tuples), then the section's own rules."""

    def __post_init__(self) -> None:
        checked = _CHECKED.get()  # (made again by derive: the values are checked ones)
        for name, spec in _field_specs(type(self)):
            value = getattr(self, name) if checked else spec.check(getattr(self, name))
            object.__setattr__(self, name, tuple(value) if isinstance(value, list) else value)
        self.check()

    def check(self) -> None:
        """Rules between this section's fields; raise ConfigError naming the field."""

    @classmethod
    def extra_fields(cls, values: Mapping[str, object], prefix: str) -> dict[str, Any]:
        """Fields that are not declared parameters, built from ``values`` (none by default)."""
        return {}


def parameter_specs(cls: type[Section], prefix: str = "", label: str = "",
                    defaults: Mapping[str, ParamValue] | None = None) -> list[ParamSpec]:
    """The full specs (dotted names, per-instance defaults) of ``cls``'s parameters."""
    out: list[ParamSpec] = []
    for f in fields(cls):
        if _SECTION in f.metadata:
            sub, sub_label, sub_defaults = f.metadata[_SECTION]
            out += parameter_specs(sub, f"{prefix}{f.name}.", sub_label, sub_defaults)
        elif _SPEC in f.metadata:
            spec: ParamSpec = f.metadata[_SPEC]
            default = (defaults or {}).get(f.name, spec.default)
            out.append(replace(spec, name=prefix + f.name, default=default,
                               description=label + spec.description))
    return out


#: Set while :func:`build` makes a section again from one built before (:func:`derive`):
#: every parameter value it is given was checked already (an unchanged one is the value the
#: earlier section holds, a changed one was checked by ``derive``), so the section runs its own
#: rules only. (A context variable: safe for threads. The rules of no section build another.)
_CHECKED: ContextVar[bool] = ContextVar("xyc_config_checked", default=False)
#: Per section class: ``(field name, its subsection class or None)`` (cached).
_PLANS: dict[type, tuple[tuple[str, type | None], ...]] = {}


def _plan(cls: type) -> tuple[tuple[str, type | None], ...]:
    if cls not in _PLANS:
        _PLANS[cls] = tuple((f.name, f.metadata[_SECTION][0] if _SECTION in f.metadata else None)
                            for f in fields(cls) if _SECTION in f.metadata or _SPEC in f.metadata)
    return _PLANS[cls]


def build(cls: type[S], values: Mapping[str, object], prefix: str = "",
          reuse: S | None = None, changed: tuple[str, ...] = ()) -> S:
    """The section ``cls`` from flat ``values`` (dotted names under ``prefix``); an error of the
    section's own checks is reported under the dotted name. With ``reuse`` (the same section
    built before from values that differ only in the names ``changed``), a subsection that
    holds none of them is taken from it as it is (sections are frozen): see :func:`derive`."""
    kwargs: dict[str, Any] = {}
    for name, section in _plan(cls):
        if section is not None:
            sub = f"{prefix}{name}."
            if reuse is not None and not any(n.startswith(sub) for n in changed):
                kwargs[name] = getattr(reuse, name)
            else:
                kwargs[name] = build(section, values, sub,
                                     None if reuse is None else getattr(reuse, name), changed)
        elif reuse is not None and prefix + name not in changed:
            kwargs[name] = getattr(reuse, name)
        else:
            kwargs[name] = values[prefix + name]
    kwargs.update(cls.extra_fields(values, prefix))
    token = _CHECKED.set(reuse is not None)
    try:
        with reported_as(prefix):
            return cls(**kwargs)
    finally:
        _CHECKED.reset(token)


# --- experiment and trajectories ---------------------------------------------------------------

@dataclass(frozen=True)
class ExperimentParams(Section):
    controller: str = param("M3", "; ".join(f"{k.name}: {k.description}"
                                            for k in KINDS.values()), choices=CONTROLLERS)
    case: str = param("0", "disturbance case of the paper (0, 1, 2)", choices=CASES)
    trajectory: str = param("clover", "reference trajectory", choices=TRAJECTORIES)
    duration_s: float = param(4.0, "length of the run (the stamps' seconds are int32)", "s",
                              0.0, 1e9, exclusive_minimum=True)
    period_s: float = param(1e-4, "control period (10 kHz in the paper)", "s", 1e-6, 1e-2)
    window_start_s: float = param(0.2, "metrics window start; the window ends at the last "
                                  "sample", "s", 0.0)
    coupling_delay_steps: int = param(0, "steps between the coupling law's input and its use "
                                      "by the axes (the graph's topics hold 4000 steps: at "
                                      "most 1000)", "", 0, MAX_COUPLING_DELAY_STEPS)
    stability_gate: bool = param(True, "refuse a configuration CEAM finds unstable, or a "
                                 "controller without a CEAM loop model (false: run it anyway)")

    def check(self) -> None:
        ns = round(self.period_s * 1e9)
        if not (ns > 0 and abs(ns - self.period_s * 1e9) < 1e-3):
            raise ConfigError("period_s", "a whole number of nanoseconds (stamps are integer "
                              "ns: step k is stamped k * period)", self.period_s)
        start, end = self.window_start_s, self.last_sample_s
        if not (start < end):
            raise ConfigError("window_start_s", f"a start before the last sample at {end:g} s "
                              "(a short run needs --set experiment.window_start_s=...)", start)

    # computed once (cached_property): the nodes read them in every callback
    @cached_property
    def period_ns(self) -> int:
        """The control period in integer nanoseconds (whole by :meth:`check`)."""
        return int(round(self.period_s * 1e9))

    @cached_property
    def steps(self) -> int:
        """Steps of the run: ``duration / period`` rounded, at least 1."""
        return max(1, int(round(self.duration_s / self.period_s)))

    @property
    def last_sample_s(self) -> float:
        return round((self.steps - 1) * self.period_s, 12)

    def window(self) -> tuple[float, float]:
        """The metrics window ``[window_start_s, last sample]`` [s]."""
        return self.window_start_s, self.last_sample_s


@dataclass(frozen=True)
class CloverParams(Section):
    q_m: float = param(0.0195, "clover size q of eq. (47)", "m", 0.0, exclusive_minimum=True)
    omega_rad_s: float = param(math.pi, "clover angular rate (pi in eq. (47): one clover per "
                               "4 s)", "rad/s", 0.0, exclusive_minimum=True)


@dataclass(frozen=True)
class CircleParams(Section):
    radius_m: float = param(0.01, "circle radius", "m", 0.0, exclusive_minimum=True)
    period_s: float = param(2.0, "time for one circle", "s", 0.0, exclusive_minimum=True)


@dataclass(frozen=True)
class LineParams(Section):
    angle_rad: float = param(math.pi / 6, "line angle to the X axis", "rad", -7.0, 7.0)
    speed_mps: float = param(0.05, "line speed", "m/s", 0.0, exclusive_minimum=True)


@dataclass(frozen=True)
class TrajectoryParams(Section):
    clover: CloverParams = section(CloverParams)
    circle: CircleParams = section(CircleParams)
    line: LineParams = section(LineParams)


# --- plant and disturbances ------------------------------------------------------------------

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


def _positive(default: float, description: str, unit: str) -> Any:
    return param(default, description, unit, 0.0, exclusive_minimum=True)


def _nonnegative(default: float, description: str, unit: str) -> Any:
    return param(default, description, unit, 0.0)


@dataclass(frozen=True)
class PlantAxisParams(Section):
    """Physical parameters of one axis (Table 2 plus friction, all SI)."""

    mass_kg: float = _positive(0.0, "moving mass (mover and its load, Table 2)", "kg")
    continuous_force_n: float = _positive(0.0, "continuous force (Table 2)", "N")
    peak_force_n: float = _positive(0.0, "peak force, the saturation of the force command "
                                    "(Table 2)", "N")
    resistance_ohm: float = _positive(0.0, "stator resistance (Table 2)", "ohm")
    inductance_h: float = _positive(0.0, "inductance (Table 2)", "H")
    emf_constant_v_s_per_m: float = _positive(0.0, "back-EMF constant (Table 2)", "V s/m")
    rated_current_a: float = _positive(0.0, "rated current (Table 2)", "A")
    pole_pitch_m: float = _positive(0.0, "pole pitch (Table 2)", "m")
    force_constant_n_per_a: float = _positive(0.0, "force constant; Y: EMF-based value, see "
                                              "docs", "N/A")
    viscous_n_s_per_m: float = _nonnegative(0.0, "viscous friction coefficient B (assumed)",
                                            "N s/m")
    coulomb_n: float = _nonnegative(0.0, "Coulomb friction force (assumed)", "N")
    static_n: float = _nonnegative(0.0, "static (Stribeck peak) friction; = coulomb_n turns "
                                   "Stribeck off", "N")
    stribeck_velocity_mps: float = _positive(0.0, "Stribeck velocity", "m/s")
    friction_smoothing_mps: float = _positive(0.0, "tanh regularisation velocity of Coulomb "
                                              "friction", "m/s")

    def check(self) -> None:
        if not (self.peak_force_n >= self.continuous_force_n):
            raise ConfigError("peak_force_n", f">= continuous force {self.continuous_force_n} N",
                              self.peak_force_n)
        if not (self.static_n >= self.coulomb_n):
            raise ConfigError("static_n", f">= coulomb_n {self.coulomb_n} N", self.static_n)

    @property
    def peak_current_a(self) -> float:
        return self.peak_force_n / self.force_constant_n_per_a


@dataclass(frozen=True)
class PlantParams(Section):
    substeps: int = param(2, "RK4 sub-steps per control period", "", 1, 1000)
    current_model: str = param("ideal", "ideal: unit current loop (eq. 2); electrical: "
                               "L di/dt = V - R i - Ke v", choices=CURRENT_MODELS)
    bus_voltage_v: float = _positive(24.0, "DC bus voltage (electrical model)", "V")
    current_loop_sigma_s: float = _positive(1.5e-4, "small time constant of the current loop "
                                            "(Siemens optimum tuning)", "s")
    encoder_resolution_m: float = _positive(5e-7, "encoder (grating) resolution", "m")
    x: PlantAxisParams = section(PlantAxisParams, "X: ", **AXIS_TABLE["x"])
    y: PlantAxisParams = section(PlantAxisParams, "Y: ", **AXIS_TABLE["y"])

    @property
    def electrical(self) -> bool:
        return self.current_model == "electrical"

    def axis(self, name: str) -> PlantAxisParams:
        return self.x if name == "x" else self.y


@dataclass(frozen=True)
class DisturbanceEvent:
    """One user-defined load on one axis (``disturbance.event.<name>.<field>``): a
    ``force_step`` [N], ``force_ramp`` [N/s], ``force_sine`` [N] at ``frequency_hz`` and
    ``phase_rad``, or ``added_mass`` [kg]; it starts at ``start_time_s``, or (if not None)
    when its axis first reaches ``start_position_m``, and lasts ``duration_s``."""

    name: str
    axis: str
    kind: str
    value: float
    frequency_hz: float = 0.0
    phase_rad: float = 0.0
    start_time_s: float = 0.0
    start_position_m: float | None = None
    duration_s: float = math.inf

    #: The fields a params file may give (all but the name).
    FIELDS = ("kind", "axis", "value", "frequency_hz", "phase_rad", "start_time_s",
              "start_position_m", "duration_s")

    def __post_init__(self) -> None:
        if self.axis not in AXES:
            raise ConfigError("axis", "x or y", self.axis)
        if self.kind not in EVENT_KINDS:
            raise ConfigError("kind", "one of " + ", ".join(EVENT_KINDS), self.kind)
        for name in ("value", "frequency_hz", "phase_rad", "start_time_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ConfigError(name, "a finite number", value)
        start = self.start_position_m
        if start is not None and not (isinstance(start, (int, float)) and math.isfinite(start)):
            raise ConfigError("start_position_m", "a finite number [m]", start)
        if not (isinstance(self.duration_s, (int, float)) and self.duration_s > 0):
            raise ConfigError("duration_s", "a number > 0 [s] (.inf for ever)", self.duration_s)
        if self.kind == "added_mass" and not (self.value >= 0):
            raise ConfigError("value", "an added mass >= 0 [kg]", self.value)
        if self.kind == "force_sine" and not (self.frequency_hz > 0):
            raise ConfigError("frequency_hz", "a frequency > 0 [Hz]", self.frequency_hz)


def events_from_params(names: tuple[str, ...] | list[str], values: Mapping[str, object]
                       ) -> tuple[DisturbanceEvent, ...]:
    """User-defined events: for each name in ``disturbance.events``, the parameters
    ``disturbance.event.<name>.<field>`` (:attr:`DisturbanceEvent.FIELDS`)."""
    known = {f"{EVENT_PREFIX}{n}.{f}" for n in names for f in DisturbanceEvent.FIELDS}
    for key in values:
        if key.startswith(EVENT_PREFIX) and key not in known:
            raise ConfigError(key, "a field (" + ", ".join(DisturbanceEvent.FIELDS)
                              + ") of an event listed in disturbance.events", values[key])
    events = []
    for name in names:
        where = f"{EVENT_PREFIX}{name}."
        given = {f: values[where + f] for f in DisturbanceEvent.FIELDS if where + f in values}
        for required in ("kind", "axis", "value"):
            if required not in given:
                raise ConfigError(where + required, "a value (required)", None)
        if given.get("duration_s") in (".inf", "inf"):
            given["duration_s"] = math.inf
        with reported_as(where):
            try:
                events.append(DisturbanceEvent(name, **given))  # type: ignore[arg-type]
            except TypeError as exc:
                raise ConfigError("value", "numbers for value and times", str(exc)) from None
    return tuple(events)


@dataclass(frozen=True)
class DisturbanceParams(Section):
    weight_kg: float = _nonnegative(0.5, "mass of one weight of Cases 1 and 2", "kg")
    gravity_mps2: float = _nonnegative(9.80665, "gravity acting on the weights", "m/s^2")
    direction: float = param(-1.0, "direction (+1 or -1 along Y) in which the weights pull", "",
                             -1.0, 1.0)
    case2_time_s: float = _nonnegative(1.0, "when Case 2's weights land", "s")
    events: tuple[str, ...] = param([], "names of user-defined events, each described by "
                                    "disturbance.event.<name>.{kind,axis,value,...}")
    #: the events named in ``events``, built from ``disturbance.event.<name>.*``
    user_events: tuple[DisturbanceEvent, ...] = field(default=())

    @classmethod
    def extra_fields(cls, values: Mapping[str, object], prefix: str) -> dict[str, Any]:
        names = values.get(prefix + "events") or []
        if not isinstance(names, (list, tuple)):
            return {}  # the spec check of `events` refuses it
        return {"user_events": events_from_params(list(map(str, names)), values)}


# --- control ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class ControlAxisParams(Section):
    nominal_mass_kg: float = _positive(0.0, "moving mass the controllers assume (M in the "
                                       "tuning rules, 1/b0 of the LESO)", "kg")


@dataclass(frozen=True)
class CascadeAxisParams(Section):
    position_kt: float = _positive(0.25, "M1/M2 position loop KT (0.25: xi = 1)", "")


@dataclass(frozen=True)
class CascadeParams(Section):
    velocity_filter_s: float = _positive(5e-4, "M1/M2 velocity filter time constant", "s")
    velocity_h: float = param(5.0, "M1/M2 oscillation-index width h = (Mr + 1) / (Mr - 1)",
                              "", 1.0, exclusive_minimum=True)
    x: CascadeAxisParams = section(CascadeAxisParams, "X: ")
    y: CascadeAxisParams = section(CascadeAxisParams, "Y: ")


@dataclass(frozen=True)
class LadrcAxisParams(Section):
    omega_c_rad_s: float = _positive(550.0, "LADRC controller bandwidth omega_c", "rad/s")
    xi: float = _positive(1.0, "LADRC damping xi", "")
    omega_o_rad_s: float = _positive(2750.0, "LESO bandwidth omega_o", "rad/s")


@dataclass(frozen=True)
class LadrcParams(Section):
    form: str = param("paper", "control law: paper (29)/(31), or tracking (adds v*, a* "
                      "feedforward)", choices=LAW_FORMS)
    x: LadrcAxisParams = section(LadrcAxisParams, "X: ")
    y: LadrcAxisParams = section(LadrcAxisParams, "Y: ")


@dataclass(frozen=True)
class CouplingGains(Section):
    """Gains of the coupling law: ``cc`` [-]; ``cx``, ``cy`` the CCC gains (1/s for M2,
    1/s^2 for M3); ``mx``, ``my`` the APC gains [-] (M3 only)."""

    cc: float = _nonnegative(1.0, "contour compensation gain C_c", "")
    cx: float = _nonnegative(0.0, "CCC gain C_x", "")
    cy: float = _nonnegative(0.0, "CCC gain C_y", "")
    mx: float = 0.0
    my: float = 0.0


@dataclass(frozen=True)
class M2Params(CouplingGains):
    cx: float = _nonnegative(270.0, "CCC gain C_x (velocity per contour error)", "1/s")
    cy: float = _nonnegative(270.0, "CCC gain C_y", "1/s")


@dataclass(frozen=True)
class M3Params(CouplingGains):
    mx: float = _nonnegative(0.5, "APC gain m_x (position pre-compensation)", "")
    my: float = _nonnegative(0.5, "APC gain m_y", "")
    cx: float = _nonnegative(151250.0, "CCC gain C_x (acceleration per contour error)",
                             "1/s^2")
    cy: float = _nonnegative(151250.0, "CCC gain C_y", "1/s^2")


#: The contour error estimates the coupling law can act on (``control.contour_estimate``).
ESTIMATES = ("tangent", "circle", "foot_point")


@dataclass(frozen=True)
class ControlParams(Section):
    max_bad_input_steps: int = param(10, "consecutive non-finite inputs held before a safety "
                                     "trip", "", 0, 10000)
    contour_estimate: str = param(
        "tangent", "the contour error estimate the coupling (M2, M3) acts on: tangent (the "
        "paper's (4), first order), circle (to the reference's osculating circle, second "
        "order) or foot_point (to the nearest point of the reference near its time, exact)",
        choices=ESTIMATES)
    cascade: CascadeParams = section(CascadeParams)
    m2: M2Params = section(M2Params, "M2 ")
    ladrc: LadrcParams = section(LadrcParams)
    m3: M3Params = section(M3Params, "M3 ")
    x: ControlAxisParams = section(ControlAxisParams, "X: ",
                                   nominal_mass_kg=AXIS_TABLE["x"]["mass_kg"])
    y: ControlAxisParams = section(ControlAxisParams, "Y: ",
                                   nominal_mass_kg=AXIS_TABLE["y"]["mass_kg"])

    def axis(self, name: str) -> ControlAxisParams:
        return self.x if name == "x" else self.y


#: What the stage does when a limit trips (``limits.safe_action``).
SAFE_ACTIONS = ("stop", "ramp")


@dataclass(frozen=True)
class LimitsParams(Section):
    """Safety limits, after LinuxCNC's: a following-error limit per axis that grows with the
    reference speed, ``max(MIN_FERROR, FERROR |v*| / v_max)``, a limit of the contour error,
    soft travel limits and a longest time at the force limit. Crossing one trips the run
    (``xy_contour_control.core.limits``)."""

    following_error_m: float = _positive(0.005, "following-error limit at max_velocity_mps "
                                         "(LinuxCNC FERROR)", "m")
    min_following_error_m: float = _positive(0.002, "following-error limit at rest "
                                             "(MIN_FERROR)", "m")
    max_velocity_mps: float = _positive(0.1, "the reference speed at which "
                                        "following_error_m applies", "m/s")
    contour_error_m: float = _positive(0.001, "limit of the contour error estimate |eps|",
                                       "m")
    travel_m: float = _positive(1.0, "soft travel limits: each axis within +-travel_m (a "
                                "trajectory that leaves them is refused; set your stage's)",
                                "m")
    saturation_s: float = _positive(0.05, "longest time a force command may stay at the peak "
                                    "force", "s")
    safe_action: str = param("stop", "what the stage does on a trip: stop (the run ends at "
                             "the tripping step, the stage held where it is) or ramp (the "
                             "plant runs on with both force commands ramped from their last "
                             "values to zero over ramp_s, as a drive's quick-stop ramp; "
                             "recorded in the bag)", choices=SAFE_ACTIONS)
    ramp_s: float = _positive(0.01, "duration of the force ramp of safe_action ramp", "s")


# --- the whole experiment ----------------------------------------------------------------------

@dataclass(frozen=True)
class ExperimentConfig(Section):
    """A validated experiment. ``values`` are the flat resolved parameters it was built from
    (what the params file of the run says, ``/xy/config`` carries and the nodes receive)."""

    experiment: ExperimentParams = section(ExperimentParams)
    trajectory: TrajectoryParams = section(TrajectoryParams)
    plant: PlantParams = section(PlantParams)
    disturbance: DisturbanceParams = section(DisturbanceParams)
    control: ControlParams = section(ControlParams)
    limits: LimitsParams = section(LimitsParams)
    values: Mapping[str, object] = field(default_factory=dict, compare=False, repr=False)

    def check(self) -> None:
        period = self.experiment.period_s
        if kind(self.experiment.controller).is_ladrc:
            for axis in AXES:
                omega_o = getattr(self.control.ladrc, axis).omega_o_rad_s
                if not (omega_o * period <= MAX_OBSERVER_BANDWIDTH_PERIOD):
                    raise ConfigError(
                        f"control.ladrc.{axis}.omega_o_rad_s",
                        f"omega_o * period <= {MAX_OBSERVER_BANDWIDTH_PERIOD} (omega_o <= "
                        f"{MAX_OBSERVER_BANDWIDTH_PERIOD / period:.0f} rad/s at period "
                        f"{period} s)", omega_o)

    @classmethod
    def extra_fields(cls, values: Mapping[str, object], prefix: str) -> dict[str, Any]:
        return {"values": dict(values)}

    def coupling_gains(self) -> CouplingGains:
        """The configured controller's coupling gains (none for M1)."""
        chosen = kind(self.experiment.controller)
        if chosen.coupling_gains is None or chosen.coupling == COUPLING_KERNEL:
            return CouplingGains(0.0, 0.0, 0.0)  # (a plug-in's own law: its own constants)
        return getattr(self.control, chosen.coupling_gains)

    def coupling_prefix(self) -> str:
        """The dotted prefix of the configured controller's coupling gains."""
        return kind(self.experiment.controller).coupling_prefix() or "control."


#: Every parameter: the sections' and those of the controller kinds other packages register
#: (:mod:`.controllers`; their values reach their kernels' ``constants`` through ``values``).
PARAMETERS = ParameterTable([*parameter_specs(ExperimentConfig),
                             *(spec for k in KINDS.values() for spec in k.parameters)])

#: The parameters a user may change while a graph runs (``ros2 param set``, a
#: ``set_parameters`` call): each axis' own controller gains and the coupling gains. Each is
#: owned by the one node that uses it (an axis node its axis' gains of its controller, the
#: coupling node the CCC/APC gains of its controller); everything else is read-only once the
#: run started (its core objects are built once).
RUNTIME_WRITABLE = frozenset(
    spec.name for spec in PARAMETERS
    if spec.name.startswith(tuple({*(k.axis_prefix(a) for k in KINDS.values() for a in AXES),
                                   *(p for k in KINDS.values()
                                     if (p := k.coupling_prefix()) is not None)})))


def resolve_values(path: str | Path | None = None,
                   overrides: Mapping[str, object] | None = None) -> dict[str, object]:
    """Defaults, overlaid by the params file ``path`` (if any), overlaid by ``overrides``
    (flat dotted names), every declared value checked against its spec; user-defined events
    (``disturbance.event.*``) pass through to :func:`events_from_params`. Node parameters of
    the graph (``graph.*``, :class:`GraphParams`) are checked too, then left to the nodes: they
    are not part of the experiment."""
    values: dict[str, object] = {}
    if path is not None:
        values.update(read_params_file(path))
    if overrides:
        values.update(overrides)
    graph = {k: v for k, v in values.items() if k.startswith(GRAPH_PREFIX)}
    if graph:
        GRAPH_PARAMETERS.resolve(graph)
    return PARAMETERS.resolve({k: v for k, v in values.items() if k not in graph},
                              dynamic_prefixes=(EVENT_PREFIX,))


def load_config(path: str | Path | None = None,
                overrides: Mapping[str, object] | None = None) -> ExperimentConfig:
    """The typed configuration: :func:`resolve_values`, then every section built and checked.
    (The control core adds the checks that need its objects: see
    ``xy_contour_control.core.experiment.load_experiment``.)"""
    return build(ExperimentConfig, resolve_values(path, overrides))


def derive(config: ExperimentConfig, changes: Mapping[str, object]) -> ExperimentConfig:
    """``load_config(None, {**config.values, **changes})``, the same object, made faster for
    many variants of one configuration (a sweep's points): only the changed values are
    checked and only the sections that hold one are built again, the others shared. A change
    of a user-defined event, or one that is refused, takes the whole load (so that a refusal
    is the one ``load_config`` gives, word for word)."""
    if all(name in PARAMETERS for name in changes):
        try:
            resolved = {name: PARAMETERS[name].check(value) for name, value in changes.items()}
            return build(ExperimentConfig, {**config.values, **resolved}, "", config,
                         tuple(resolved))
        except ConfigError:
            pass
    return load_config(None, {**config.values, **changes})


# --- node-level parameters of the graph ----------------------------------------------------------

@dataclass(frozen=True)
class GraphParams(Section):
    """Parameters of a node of the graph (``graph.*``), not of the experiment."""

    timeout_s: float = param(10.0, "steady time without progress before a trip", "s", 0.0,
                             exclusive_minimum=True)
    startup_timeout_s: float = param(60.0, "steady time from a node's start to the run's "
                                     "first step before it ends the run, naming who is "
                                     "missing", "s", 0.0, exclusive_minimum=True)
    close_timeout_s: float = param(10.0, "steady time a node waits, once the run ended and "
                                   "the recorder went silent, for it to close the bag before "
                                   "it exits (its writers keep what a slow recorder has yet "
                                   "to receive)",
                                   "s", 0.0, exclusive_minimum=True)
    run_id: str = param("", "the run's identity: every message of the run carries it "
                        "(header.frame_id, the text topics' first line); a node uses only "
                        "messages of its own run (the launchers draw one per run)")
    max_rejected: int = param(0, "messages a node may reject (a step already used, a second "
                              "message for a step, a stamp off the grid or too far ahead, "
                              "wrong field lengths) before it ends the run", "", 0, 1000000)
    recorder: bool = param(True, "a recorder is part of the graph")
    expect: tuple[str, ...] = param(list(EXPECTED_BY_PLANT), "nodes the plant waits for "
                                    "before it starts stepping")
    lookahead_steps: int = param(64, "steps the trajectory streams ahead of the plant", "",
                                 1, 1000)
    recorder_window_steps: int = param(1000, "steps the plant may run ahead of the recorder",
                                       "", 10, 3000)
    autostart: bool = param(True, "configure and activate the node as it starts (a node "
                            "started on its own); false: wait in the lifecycle's unconfigured "
                            "state for a lifecycle manager (the launcher) to configure and "
                            "activate it")
    realtime_rate_hz: float = param(0.0, "0: lockstep; else the plant steps on a steady "
                                    "wall-clock timer at this many steps per second and never "
                                    "waits, applying the newest command it holds for each axis "
                                    "(1 / experiment.period_s is true real time)", "1/s", 0.0,
                                    100000.0)
    diagnostics_period_s: float = param(1.0, "wall time between two of a node's reports on "
                                        "/diagnostics (0: none)", "s", 0.0, 3600.0)
    live_view_port: int = param(-1, "the recorder serves the run live to Foxglove on a "
                                "WebSocket at ws://127.0.0.1:PORT (0: a free port, printed; "
                                "-1: no live view)", "", -1, 65535)
    live_view_every_steps: int = param(1, "the live view serves the per-step topics' messages "
                                       "of every N-th step only (the others' every message; "
                                       "the bag gets every message whatever N)", "", 1, 10000)


GRAPH_PREFIX = "graph."
GRAPH_PARAMETERS = ParameterTable(parameter_specs(GraphParams, GRAPH_PREFIX))
