"""The typed configuration: one declaration per parameter, names that are field paths, every
rule checked at load (identically for xyc sim and the nodes), errors under the real names."""

from __future__ import annotations

import math
from dataclasses import fields, replace

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from xy_contour_control.core.experiment import axis_controller, load_experiment
from xy_contour_control.core.ladrc import LadrcAxisController, LadrcGains
from xy_contour_control.tools.cli import main
from xy_interfaces_py.config import (
    GRAPH_PARAMETERS,
    PARAMETERS,
    CouplingGains,
    ExperimentConfig,
    GraphParams,
    Section,
    build,
    load_config,
)
from xy_interfaces_py.errors import ConfigError, reported_as
from xy_interfaces_py.topology import EXPECTED_BY_PLANT

from .conftest import free_domain


def leaf_paths(obj: object, prefix: str = "") -> dict[str, object]:
    """Every parameter field of a configuration by its dotted path."""
    out: dict[str, object] = {}
    for f in fields(obj):  # type: ignore[arg-type]
        value = getattr(obj, f.name)
        if isinstance(value, Section):
            out.update(leaf_paths(value, f"{prefix}{f.name}."))
        elif "xyc.spec" in f.metadata:
            out[prefix + f.name] = value
    return out


def test_every_parameter_name_is_the_path_of_its_field() -> None:
    config = load_config()
    paths = leaf_paths(config)
    assert sorted(paths) == sorted(PARAMETERS.names())
    for name, value in paths.items():
        default = PARAMETERS[name].default
        assert value == (tuple(default) if isinstance(default, list) else default), name


def test_a_value_lands_in_its_field() -> None:
    config = load_config(None, {"plant.y.coulomb_n": 0.5, "control.ladrc.x.xi": 0.8,
                                "experiment.case": 2, "disturbance.events": []})
    assert config.plant.y.coulomb_n == 0.5 and config.control.ladrc.x.xi == 0.8
    assert config.experiment.case == "2" and config.disturbance.events == ()
    assert config.values["plant.y.coulomb_n"] == 0.5


def test_default_construction_is_the_default_experiment() -> None:
    assert ExperimentConfig() == load_config()
    assert ExperimentConfig().plant.y.mass_kg == 4.0 != ExperimentConfig().plant.x.mass_kg


def test_graph_parameters_are_typed_and_the_plant_expects_the_whole_graph() -> None:
    graph = build(GraphParams, GRAPH_PARAMETERS.defaults(), "graph.")
    assert graph.expect == EXPECTED_BY_PLANT and graph.timeout_s == 10.0


@pytest.mark.parametrize("overrides, name", [
    ({"experiment.period_s": 1.0000005e-4}, "experiment.period_s"),
    ({"plant.x.static_n": 1.0}, "plant.x.static_n"),
    ({"plant.y.peak_force_n": 10.0}, "plant.y.peak_force_n"),
    ({"experiment.duration_s": 0.1}, "experiment.window_start_s"),
    ({"control.ladrc.y.omega_o_rad_s": 20000.0}, "control.ladrc.y.omega_o_rad_s"),
    ({"disturbance.events": ["kick"], "disturbance.event.kick.kind": "force_sine",
      "disturbance.event.kick.axis": "y", "disturbance.event.kick.value": 1.0},
     "disturbance.event.kick.frequency_hz"),
])
def test_rules_are_checked_at_load_under_the_dotted_name(overrides: dict[str, object],
                                                         name: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_config(None, overrides)
    assert err.value.parameter == name


def test_the_nanosecond_period_rule_holds_for_xyc_sim(capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    """Refused where the graph would refuse it, with the same words: at load, exit 2."""
    code = main(["sim", "--duration", "0.1", "--set", "experiment.window_start_s=0.01",
                 "--set", "experiment.period_s=1.0000005e-4"])
    err = capsys.readouterr().err
    assert code == 2 and "experiment.period_s" in err and "nanoseconds" in err


def test_a_section_made_in_code_is_checked_too() -> None:
    plant = load_config().plant
    with pytest.raises(ConfigError) as err:
        replace(plant.x, mass_kg=math.nan)
    assert err.value.parameter == "mass_kg"  # its own field; the loader adds the prefix
    assert replace(plant.x, mass_kg=3).mass_kg == 3.0


def test_core_errors_name_their_fields_and_the_factory_the_parameter() -> None:
    with pytest.raises(ConfigError) as err:
        LadrcAxisController("x", LadrcGains(300.0, 1.0, 20000.0, 4.0), 88.0, 1e-4)
    assert err.value.parameter == "omega_o"
    config = load_experiment()
    with pytest.raises(ConfigError) as err:
        with reported_as("control.ladrc.x.", {"omega_o": "control.ladrc.x.omega_o_rad_s"}):
            raise ConfigError("omega_o", "small", 1)
    assert err.value.parameter == "control.ladrc.x.omega_o_rad_s"
    assert isinstance(axis_controller(config, "y"), LadrcAxisController)


def test_unknown_and_mistyped_values_name_the_parameter() -> None:
    with pytest.raises(ConfigError, match="did you mean 'plant.x.mass_kg'"):
        load_config(None, {"plant.x.mas_kg": 3.0})
    with pytest.raises(ConfigError) as err:
        load_config(None, {"plant.x.mass_kg": "abc"})
    assert err.value.parameter == "plant.x.mass_kg"


def test_the_plant_reports_an_axis_field_under_its_axis() -> None:
    """A value the section let through but the core refuses (forced in here past the frozen
    section's own check) is reported under plant.<axis>.<field>, shared ones under plant."""
    from xy_contour_control.core.experiment import plant

    config = load_config()
    object.__setattr__(config.plant.y, "resistance_ohm", -1.0)
    with pytest.raises(ConfigError) as err:
        plant(config)
    assert err.value.parameter == "plant.y.resistance_ohm"
    config = load_config()
    object.__setattr__(config.plant, "bus_voltage_v", 0.0)
    with pytest.raises(ConfigError) as err:
        plant(config)
    assert err.value.parameter == "plant.bus_voltage_v"


def test_numbers_read_as_numbers_in_every_yaml_spelling(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """`1e-6` and `1.0e12` are numbers to ROS 2 (YAML 1.2); PyYAML's YAML 1.1 reads them as
    text. The params file, `--set` and the nodes read them alike."""
    from xy_interfaces_py.config import load_config
    from xy_interfaces_py.parameters import load_yaml

    assert load_yaml("1e-6") == 1e-6 and load_yaml("1.0e12") == 1e12
    assert load_yaml("-2E3") == -2000.0 and load_yaml(".5e1") == 5.0
    assert load_yaml("12") == 12 and load_yaml("r1e5") == "r1e5" and load_yaml("1e5x") == "1e5x"
    path = tmp_path / "p.yaml"
    path.write_text("/**:\n  ros__parameters:\n    control:\n      m3:\n        cx: 3.5e5\n"
                    "    experiment:\n      period_s: 5e-5\n")
    config = load_config(path)
    assert config.values["control.m3.cx"] == 350000.0
    assert config.values["experiment.period_s"] == 5e-5


def test_graph_parameters_are_checked_and_left_to_the_nodes(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import pytest

    from xy_interfaces_py.config import load_config
    from xy_interfaces_py.errors import ConfigError

    config = load_config(None, {"graph.timeout_s": 20.0, "experiment.case": "1"})
    assert "graph.timeout_s" not in config.values and config.experiment.case == "1"
    with pytest.raises(ConfigError, match="graph.timeout_s"):
        load_config(None, {"graph.timeout_s": "soon"})
    with pytest.raises(ConfigError, match="graph.timout_s"):
        load_config(None, {"graph.timout_s": 1.0})


def _specs():  # type: ignore[no-untyped-def]
    from xy_interfaces_py.config import GRAPH_PARAMETERS, PARAMETERS

    return [*PARAMETERS, *GRAPH_PARAMETERS]


_values = st.one_of(st.none(), st.booleans(), st.integers(-10**20, 10**20),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
                    st.lists(st.text(max_size=4), max_size=3))


@settings(max_examples=2000, deadline=None)
@given(index=st.integers(0, 10_000), value=_values)
def test_any_value_for_any_parameter_is_taken_or_refused_in_one_error(index: int,
                                                                      value: object) -> None:
    """Every parameter (the experiment's and the nodes' graph.*), random values of every
    YAML type: through the spec, `--set` (load_config) and a node's command line alike, the
    value is taken with the spec's type or refused as one ConfigError, nothing else."""
    from xy_graph.ros.node import check_ros_arguments
    from xy_interfaces_py.config import load_config
    from xy_interfaces_py.errors import ConfigError, XycError

    specs = _specs()
    spec = specs[index % len(specs)]
    try:
        checked = spec.check(value)
    except ConfigError:
        checked = None
    else:
        assert isinstance(checked, spec.kind) or (spec.kind is float and isinstance(checked,
                                                                                     float))
    try:
        load_config(None, {spec.name: value})
    except XycError:
        pass
    text = yaml.safe_dump(value, default_flow_style=True).split("\n")[0]
    try:
        check_ros_arguments(["node", "--ros-args", "-p", f"{spec.name}:={text}"])
    except XycError:
        pass


def test_node_parameters_travel_in_the_params_file(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """`xyc config --set graph.NAME=V` (what run_experiment.sh writes) reaches the nodes."""
    import rclpy

    from xy_interfaces_py.parameters import read_params_file
    from xy_plant_sim.ros.plant_node import PlantNode

    path = tmp_path / "p.yaml"
    assert main(["config", "--set", "graph.timeout_s=20", "--set",
                 "graph.startup_timeout_s=5e0", "-o", str(path)]) == 0
    values = read_params_file(path)
    assert values["graph.timeout_s"] == 20.0 and values["graph.startup_timeout_s"] == 5.0
    context = rclpy.Context()
    rclpy.init(args=["--ros-args", "--params-file", str(path)], context=context,
               domain_id=free_domain())
    try:
        plant = PlantNode(context=context)
        plant.trigger_configure()
        assert plant.graph.timeout_s == 20.0 and plant.graph.startup_timeout_s == 5.0
        plant.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


@pytest.mark.parametrize("axis", ["x", "y"])
def test_the_observer_bandwidth_bound_is_exact(axis: str) -> None:
    """``omega_o T <= 1``: at 1 exactly (10,000 rad/s at 100 us) the configuration and the
    core controller take it; the next float up, and 1.2, are refused by both, under the
    parameter's name. (With M1 the LESO is not used: any bandwidth is taken.)"""
    name = f"control.ladrc.{axis}.omega_o_rad_s"
    at = 10_000.0
    assert at * 1e-4 == 1.0 and math.nextafter(at, math.inf) * 1e-4 > 1.0
    assert getattr(load_config(None, {name: at}).control.ladrc, axis).omega_o_rad_s == at
    LadrcAxisController(axis, LadrcGains(300.0, 1.0, at, 20.0), 200.0, 1e-4)
    for above in (math.nextafter(at, math.inf), 12_000.0):
        with pytest.raises(ConfigError) as err:
            load_config(None, {name: above})
        assert err.value.parameter == name and err.value.received == above
        with pytest.raises(ConfigError) as core:
            LadrcAxisController(axis, LadrcGains(300.0, 1.0, above, 20.0), 200.0, 1e-4)
        assert core.value.parameter == "omega_o"
        assert load_config(None, {name: above, "experiment.controller": "M1"})


def refused(overrides: dict[str, object]) -> ConfigError:
    with pytest.raises(ConfigError) as err:
        load_config(None, overrides)
    return err.value


def test_the_section_rules_at_their_boundaries() -> None:
    """Each rule between fields, at equality and one step past it: peak >= continuous force,
    static >= coulomb friction, a period of whole nanoseconds, a window that starts before
    the last sample."""
    for axis in ("x", "y"):
        cont = getattr(load_config().plant, axis).continuous_force_n
        assert getattr(load_config(None, {f"plant.{axis}.peak_force_n": cont}).plant,
                       axis).peak_force_n == cont
        err = refused({f"plant.{axis}.peak_force_n": math.nextafter(cont, 0.0)})
        assert err.parameter == f"plant.{axis}.peak_force_n" and ">= continuous" in err.expected
        coulomb = getattr(load_config().plant, axis).coulomb_n
        assert getattr(load_config(None, {f"plant.{axis}.static_n": coulomb}).plant,
                       axis).static_n == coulomb
        err = refused({f"plant.{axis}.static_n": math.nextafter(coulomb, 0.0)})
        assert err.parameter == f"plant.{axis}.static_n"
    assert load_config(None, {"experiment.period_s": 1.5e-6}).experiment.period_ns == 1500
    assert load_config(None, {"experiment.period_s": 1e-6}).experiment.period_ns == 1000
    for bad in (1.0000005e-4, 1.5e-9 + 1e-4):
        assert refused({"experiment.period_s": bad}).parameter == "experiment.period_s"
    # whole to within a thousandth of a nanosecond (the float of a decimal period)
    assert load_config(None, {"experiment.period_s": 100000.0005e-9}).experiment.period_ns \
        == 100000
    assert refused({"experiment.period_s": 100000.0015e-9}).parameter == "experiment.period_s"
    # a run shorter than half a period is one step, and one step has no window to score
    err = refused({"experiment.duration_s": 0.4e-4, "experiment.window_start_s": 0.0})
    assert err.parameter == "experiment.window_start_s" and "0 s" in err.expected
    # the window: 0.3 s at 100 us is 3,000 steps, the last sample at 0.2999 s
    exp = load_config(None, {"experiment.duration_s": 0.3,
                             "experiment.window_start_s": 0.2998}).experiment
    assert exp.steps == 3000 and exp.last_sample_s == 0.2999
    assert exp.window() == (0.2998, 0.2999)
    err = refused({"experiment.duration_s": 0.3, "experiment.window_start_s": 0.2999})
    assert err.parameter == "experiment.window_start_s" and "0.2999 s" in err.expected


@pytest.mark.parametrize("duration, period, steps, last", [
    (0.3, 1e-4, 3000, 0.2999), (0.00016, 1e-4, 2, 0.0001), (0.00024, 1e-4, 2, 0.0001),
    (0.00036, 1e-4, 4, 0.0003), (2.0, 2.5e-4, 8000, 1.99975)])
def test_steps_round_and_the_last_sample(duration: float, period: float, steps: int,
                                         last: float) -> None:
    """``steps = max(1, round(duration / period))``; the last sample is ``(steps - 1) T``."""
    exp = load_config(None, {"experiment.duration_s": duration, "experiment.period_s": period,
                             "experiment.window_start_s": 0.0}).experiment
    assert exp.steps == steps and exp.last_sample_s == last


def event(**fields: object) -> dict[str, object]:
    base: dict[str, object] = {"kind": "force_step", "axis": "x", "value": 1.0}
    base.update(fields)
    return {"disturbance.events": ["e"], **{f"disturbance.event.e.{k}": v
                                            for k, v in base.items()}}


@pytest.mark.parametrize("fields, parameter", [
    ({"axis": "z"}, "axis"), ({"kind": "kick"}, "kind"), ({"value": math.nan}, "value"),
    ({"frequency_hz": math.inf}, "frequency_hz"), ({"phase_rad": "a"}, "phase_rad"),
    ({"start_time_s": -math.inf}, "start_time_s"),
    ({"start_position_m": math.nan}, "start_position_m"),
    ({"duration_s": 0.0}, "duration_s"), ({"duration_s": -1.0}, "duration_s"),
    ({"duration_s": "long"}, "duration_s"),
    ({"kind": "added_mass", "value": -1e-9}, "value"),
    ({"kind": "force_sine", "frequency_hz": 0.0}, "frequency_hz"),
])
def test_an_event_is_refused_naming_its_field(fields: dict[str, object], parameter: str) -> None:
    err = refused(event(**fields))
    assert err.parameter == f"disturbance.event.e.{parameter}", err


def test_an_event_at_its_boundaries_and_its_required_fields() -> None:
    """An added mass of 0, a sine of the smallest frequency, a duration of ``.inf`` (as YAML
    text too), a position trigger: taken. A missing kind, axis or value: refused, named."""
    for spec in ({"kind": "added_mass", "value": 0.0},
                 {"kind": "force_sine", "frequency_hz": 5e-324},
                 {"duration_s": ".inf"}, {"duration_s": "inf"}, {"duration_s": 1e-9},
                 {"start_position_m": 0.0}):
        (ev,) = load_config(None, event(**spec)).disturbance.user_events
        assert ev.name == "e"
        if spec.get("duration_s") in (".inf", "inf"):
            assert ev.duration_s == math.inf
    for missing in ("kind", "axis", "value"):
        values = event()
        del values[f"disturbance.event.e.{missing}"]
        err = refused(values)
        assert err.parameter == f"disturbance.event.e.{missing}" and err.received is None
    err = refused({**event(), "disturbance.event.e.colour": "red"})
    assert err.parameter == "disturbance.event.e.colour"
    err = refused({**event(), "disturbance.event.f.kind": "force_step"})
    assert err.parameter == "disturbance.event.f.kind"


def test_each_controller_couples_with_its_own_gains() -> None:
    config = load_config()
    m1 = load_config(None, {"experiment.controller": "M1"})
    m2 = load_config(None, {"experiment.controller": "M2"})
    assert m1.coupling_gains() == CouplingGains(0.0, 0.0, 0.0)
    assert m2.coupling_gains() == m2.control.m2 and config.coupling_gains() == config.control.m3
    assert (m1.coupling_prefix(), m2.coupling_prefix(), config.coupling_prefix()) == (
        "control.", "control.m2.", "control.m3.")


#: Table 2 of the paper ("Parameters of PMLSMs"), copied from the paper: mover mass [kg],
#: continuous and peak force [N], stator resistance [ohm], inductance [mH], EMF constant
#: [V/(m/s)], rated current [A], pole pitch ("polar distance") [m].
TABLE_2 = {"x": (21, 144, 216, 19.2, 6.47, 52, 1.6, 0.036),
           "y": (4, 22, 88, 12.5, 5.19, 34.6, 1.65, 0.015)}


@pytest.mark.parametrize("axis", ["x", "y"])
def test_the_plant_is_table_2_of_the_paper(axis: str) -> None:
    """Each axis of the default plant is its column of Table 2, and the controllers assume
    its mass; the force constant is the EMF constant times sqrt(3) (the paper gives none:
    X's 144 N / 1.6 A = 90 N/A agrees, Y's 22 N / 1.65 A does not, see config.AXIS_TABLE)."""
    config = load_config()
    plant = config.plant.axis(axis)
    mass, cont, peak, ohm, mh, emf, amps, pitch = TABLE_2[axis]
    assert (plant.mass_kg, plant.continuous_force_n, plant.peak_force_n, plant.resistance_ohm,
            plant.inductance_h, plant.emf_constant_v_s_per_m, plant.rated_current_a,
            plant.pole_pitch_m) == (mass, cont, peak, ohm, pytest.approx(mh * 1e-3, rel=1e-12),
                                    emf, amps, pitch)
    assert config.control.axis(axis).nominal_mass_kg == mass
    # (to the three figures the table gives: 90.07 -> 90, 59.93 -> 59.9)
    assert plant.force_constant_n_per_a == pytest.approx(math.sqrt(3) * emf, abs=0.1)
    assert plant.peak_current_a == plant.peak_force_n / plant.force_constant_n_per_a


def test_the_parameters_keep_their_contract() -> None:
    """Every parameter's type, default, unit, bounds and choices are those agreed with the
    users' params files (``tests/fixtures/parameters.json``): a default or a bound changed by
    accident changes every experiment that relied on it. A change on purpose is written
    there (``tests/tools/parameters_contract.py`` says how)."""
    from .tools.parameters_contract import agreed, contract

    now, then = contract(), agreed()
    assert sorted(now) == sorted(then), (sorted(set(now) - set(then)),
                                         sorted(set(then) - set(now)))
    changed = {name: (then[name], now[name]) for name in now if now[name] != then[name]}
    assert not changed, changed


def _outside(spec: dict[str, object]) -> list[object]:
    """Values just past each bound of an agreed parameter."""
    lo, hi, kind = spec["minimum"], spec["maximum"], spec["type"]
    out: list[object] = []
    if lo is not None:
        assert isinstance(lo, (int, float))
        out.append(lo if spec["exclusive_minimum"] else (
            lo - 1 if kind == "int" else math.nextafter(lo, -math.inf)))
    if hi is not None:
        assert isinstance(hi, (int, float))
        out.append(hi + 1 if kind == "int" else math.nextafter(hi, math.inf))
    return out


def test_every_bound_refuses_the_value_just_past_it() -> None:
    """For every bounded parameter of the agreed contract, the value one step past a bound
    (one ulp, or one for an integer; the bound itself where it is exclusive) is refused at
    load, naming the parameter; the bound itself, where it is inclusive, is taken by the
    parameter's own check."""
    from xy_interfaces_py.config import GRAPH_PARAMETERS, PARAMETERS

    from .tools.parameters_contract import agreed

    specs = {s.name: s for s in [*PARAMETERS, *GRAPH_PARAMETERS]}
    probed = 0
    for name, spec in agreed().items():
        for value in _outside(spec):
            assert refused({name: value}).parameter == name, (name, value)
            probed += 1
        for bound in (spec["minimum"], spec["maximum"]):
            if bound is not None and not (bound == spec["minimum"]
                                          and spec["exclusive_minimum"]):
                assert specs[name].check(bound) == bound, (name, bound)
    assert probed > 80


_numbers = st.floats(0.25, 4.0)
#: A user-defined event whose values its own check converts (integers for floats): a
#: derived configuration builds the event again from the flat values when its section is
#: made again, and must check them as a load does.
_WITH_EVENT = {"disturbance.events": ["kick"], "disturbance.event.kick.kind": "force_step",
               "disturbance.event.kick.axis": "x", "disturbance.event.kick.value": 5,
               "disturbance.event.kick.start_time_s": 1, "disturbance.event.kick.duration_s": 1}


@settings(max_examples=400, deadline=None)
@given(base=st.sampled_from([{}, {"experiment.controller": "M1"},
                             {"experiment.controller": "M2", "experiment.case": "2"},
                             _WITH_EVENT]),
       picks=st.lists(st.tuples(st.integers(0, 10_000), st.one_of(_numbers, _values)),
                      min_size=1, max_size=4))
def test_a_derived_configuration_is_the_loaded_one(base: dict[str, object],
                                                   picks: list[tuple[int, object]]) -> None:
    """``derive`` (a sweep's points) gives what ``load_config`` of the whole values gives:
    the same configuration and values, or the same refusal word for word. Changes of any
    parameter, several sections at once, the defaults scaled (mostly taken) or any value."""
    from xy_interfaces_py.config import EVENT_PREFIX, derive

    names = [*PARAMETERS.names(), f"{EVENT_PREFIX}kick.force_n", "no.such.parameter"]
    start = load_config(None, base)
    changes: dict[str, object] = {}
    for index, value in picks:
        name = names[index % len(names)]
        spec = PARAMETERS[name] if name in PARAMETERS else None
        if isinstance(value, float) and spec is not None and spec.kind is float:
            value = float(spec.default) * value  # type: ignore[arg-type]
        changes[name] = value
    try:
        expected = load_config(None, {**start.values, **changes})
    except ConfigError as exc:
        with pytest.raises(ConfigError) as refused:
            derive(start, changes)
        assert str(refused.value) == str(exc)
        return
    got = derive(start, changes)
    assert got == expected
    assert repr(got) == repr(expected)  # (the same types too: 1.0, not 1; tuples, not lists)
    assert got.values == expected.values and list(got.values) == list(expected.values)
