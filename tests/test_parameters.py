import math
import re
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xy_contour_control.core.experiment import DEFAULT_CONFIG
from xy_contour_control.core.experiment import load_experiment as load_config
from xy_interfaces_py.config import PARAMETERS
from xy_interfaces_py.errors import ConfigError, InputError
from xy_interfaces_py.parameters import (
    ParamSpec,
    dump_params_file,
    flatten,
    read_params_file,
    unflatten,
)

from .conftest import free_domain


def test_packaged_file_is_the_generated_defaults() -> None:
    assert DEFAULT_CONFIG.read_text() == dump_params_file(PARAMETERS.defaults(), PARAMETERS)


def test_packaged_file_reads_back_to_the_defaults() -> None:
    values = read_params_file(DEFAULT_CONFIG)
    assert PARAMETERS.resolve(values) == PARAMETERS.defaults()


def test_flatten_roundtrip() -> None:
    flat = {"a.b.c": 1, "a.b.d": "x", "e": [1.0]}
    assert flatten(unflatten(flat)) == flat


@pytest.mark.parametrize("flat", [{"a": 1, "a.b": 2}, {"a.b": 2, "a.b.c": 3}])
def test_a_name_below_a_value_has_no_tree(flat: dict[str, object]) -> None:
    """``a`` holds a value, so ``a.b`` has nowhere to go: refused with both names."""
    with pytest.raises(ValueError, match=r"parameter a\.b(\.c)? lies below the value of (a|b)"):
        unflatten(flat)


@pytest.mark.parametrize("value", [math.nan, math.inf, -1.0, 0.0, True, "1"])
def test_positive_float_refuses(value: object) -> None:
    spec = ParamSpec("p.mass_kg", 1.0, "mass", "kg", 0.0, exclusive_minimum=True)
    with pytest.raises(ConfigError) as err:
        spec.check(value)
    assert err.value.parameter == "p.mass_kg"
    assert "> 0" in err.value.expected


def test_int_accepted_for_float_and_converted() -> None:
    spec = ParamSpec("p.x", 1.0, "x")
    assert spec.check(3) == 3.0 and isinstance(spec.check(3), float)


def test_unknown_parameter_suggests_the_close_name() -> None:
    with pytest.raises(ConfigError, match="did you mean 'plant.x.mass_kg'"):
        load_config(None, {"plant.x.mas_kg": 3.0})


def test_user_file_overlays_defaults(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text("/**:\n  ros__parameters:\n    experiment:\n      controller: M1\n"
                    "      case: 2\n")
    config = load_config(path)
    assert config.experiment.controller == "M1" and config.experiment.case == "2"
    assert config.plant.x.mass_kg == 21.0


@pytest.mark.parametrize("text, error", [
    ("a: [1, 2", InputError),
    ("- 1\n- 2\n", ConfigError),
    ("node_a:\n  ros__parameters: {}\n", ConfigError),
    ("/**:\n  params: {}\n", ConfigError),
])
def test_bad_params_files(tmp_path: Path, text: str, error: type) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(error):
        read_params_file(path)


def test_missing_file_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="cannot read"):
        read_params_file(tmp_path / "nope.yaml")


def test_every_spec_documented() -> None:
    for spec in PARAMETERS:
        assert spec.description, spec.name


def test_every_parameter_but_the_run_time_gains_is_read_only_on_a_node() -> None:
    """Each declared parameter's descriptor carries the read-only flag unless it is one of
    :data:`RUNTIME_WRITABLE`; rclpy itself refuses a read-only one (its own words, before
    the node's check), and the node's check refuses a writable gain another node owns."""
    import rclpy
    from rclpy.parameter import Parameter

    from xy_contour_control.ros.axis_node import AxisNode
    from xy_graph.ros.parameters import descriptor
    from xy_interfaces_py.config import RUNTIME_WRITABLE

    for spec in PARAMETERS:
        assert descriptor(spec).read_only == (spec.name not in RUNTIME_WRITABLE), spec.name
    assert 0 < len(RUNTIME_WRITABLE) < len(list(PARAMETERS))
    context = rclpy.Context()
    rclpy.init(args=[], context=context, domain_id=free_domain())
    node = AxisNode(axis="x", context=context)
    node.trigger_configure()
    try:
        names = [spec.name for spec in PARAMETERS]
        for name, desc in zip(names, node.describe_parameters(names), strict=True):
            assert desc.read_only == (name not in RUNTIME_WRITABLE), name
        (refused,) = node.set_parameters([Parameter("plant.x.mass_kg", value=21.0)])
        assert not refused.successful
        assert refused.reason == "Trying to set a read-only parameter: plant.x.mass_kg."
        (other,) = node.set_parameters([Parameter("control.ladrc.y.omega_c_rad_s",
                                                  value=500.0)])
        assert not other.successful and "one of the gains axis_x may change" in other.reason
        (taken,) = node.set_parameters([Parameter("control.ladrc.x.omega_c_rad_s",
                                                  value=500.0)])
        assert taken.successful, taken.reason
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def every_spec() -> list[ParamSpec]:
    from xy_interfaces_py.config import GRAPH_PARAMETERS

    return [*PARAMETERS, *GRAPH_PARAMETERS]


@pytest.mark.parametrize("spec", [s for s in every_spec() if s.kind in (int, float)
                                  and (s.minimum is not None or s.maximum is not None)],
                         ids=lambda s: s.name)
def test_every_numeric_bound_holds_on_both_sides(spec: ParamSpec) -> None:
    """At a bound and one step past it (the next float, or the next integer), each way: an
    inclusive bound takes its value, an exclusive one refuses it; NaN, the infinities,
    ``True`` and text are refused; the refusal names the parameter and the range."""
    step_out = ((lambda v, d: v + d) if spec.kind is int else
                (lambda v, d: math.nextafter(v, d * math.inf)))
    as_kind = spec.kind
    if spec.minimum is not None:
        low = as_kind(spec.minimum)
        inside = step_out(low, +1)
        assert spec.check(inside) == inside
        if spec.exclusive_minimum:
            with pytest.raises(ConfigError, match=re.escape(f"> {spec.minimum:g}")):
                spec.check(low)
        else:
            assert spec.check(low) == low
            with pytest.raises(ConfigError, match=re.escape(f">= {spec.minimum:g}")):
                spec.check(step_out(low, -1))
    if spec.maximum is not None:
        high = as_kind(spec.maximum)
        assert spec.check(high) == high
        assert spec.check(step_out(high, -1)) == step_out(high, -1)
        with pytest.raises(ConfigError, match=re.escape(f"<= {spec.maximum:g}")) as err:
            spec.check(step_out(high, +1))
        assert err.value.parameter == spec.name
    for bad in (math.nan, math.inf, -math.inf, True, "1"):
        with pytest.raises(ConfigError):
            spec.check(bad)


@pytest.mark.parametrize("spec", [s for s in every_spec() if s.kind is float],
                         ids=lambda s: s.name)
def test_integers_are_numbers_and_numbers_are_floats(spec: ParamSpec) -> None:
    value = spec.check(spec.default)
    assert type(value) is float
    if float(spec.default).is_integer():
        converted = spec.check(int(spec.default))
        assert type(converted) is float and converted == spec.default


def test_integers_refuse_fractions_and_choices_refuse_strangers() -> None:
    count = ParamSpec("n", 3, "a count", minimum=0, maximum=10)
    assert count.check(4) == 4 and type(count.check(4)) is int
    for bad in (4.0, 4.5, False):
        with pytest.raises(ConfigError, match="an integer >= 0 and <= 10"):
            count.check(bad)
    assert count.expected() == "an integer >= 0 and <= 10"
    above = ParamSpec("x", 1.0, "d", "m", minimum=0.0, exclusive_minimum=True)
    assert above.expected() == "a finite number > 0 [m]"
    choice = ParamSpec("case", "0", "c", choices=("0", "1", "2"))
    assert choice.check(1) == "1" and choice.check("2") == "2"  # YAML reads 1 as an int
    for bad in ("3", 3, True, None, 1.0):
        with pytest.raises(ConfigError, match="one of 0, 1, 2"):
            choice.check(bad)
    text = ParamSpec("name", "", "t")
    assert text.check("abc") == "abc" and text.expected() == "a string"
    with pytest.raises(ConfigError, match="a string"):
        text.check(1.5)
    names = ParamSpec("names", ["a"], "l")
    assert names.check(("b", "c")) == ["b", "c"] and names.expected() == "a list of strings"
    for bad in ("abc", ["a", 1], [None]):
        with pytest.raises(ConfigError, match="a list of strings"):
            names.check(bad)
    flag = ParamSpec("flag", True, "f")
    assert flag.check(False) is False and flag.expected() == "true or false"
    for bad in (1, 0, "true", None):
        with pytest.raises(ConfigError, match="true or false"):
            flag.check(bad)


@settings(max_examples=300, deadline=None)
@given(text=st.text(max_size=300))
def test_the_commented_params_file_keeps_any_text_whole(text: str) -> None:
    """The documented params file (one comment per value) writes a string of any length and
    any characters on its line so that it reads back the same: PyYAML folds long scalars at
    80 columns and ends a lone scalar with ``...``, and neither may cut the value."""
    from xy_interfaces_py.config import GRAPH_PARAMETERS
    from xy_interfaces_py.parameters import load_yaml

    written = dump_params_file({"graph.run_id": text}, GRAPH_PARAMETERS)
    assert load_yaml(written)["/**"]["ros__parameters"]["graph"]["run_id"] == text


def test_a_params_file_that_is_not_yaml_names_its_line(tmp_path: Path) -> None:
    """A YAML error names the line of the params file where it is."""
    bad = tmp_path / "p.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    plant: [\n")
    with pytest.raises(InputError, match=r"is not valid YAML at line 4$"):
        read_params_file(bad)


def test_a_params_file_refused_in_process(tmp_path: Path) -> None:
    """What the node scripts refuse as processes (``test_refusals.py``), read here directly:
    a binary file, ``ros__parameters`` that is not a mapping."""
    binary = tmp_path / "b.yaml"
    binary.write_bytes(bytes(range(256)))
    with pytest.raises(InputError, match="is not UTF-8 text"):
        read_params_file(binary)
    listed = tmp_path / "l.yaml"
    listed.write_text("/**:\n  ros__parameters: [1, 2]\n")
    with pytest.raises(ConfigError) as err:
        read_params_file(listed)
    assert err.value.parameter.endswith("/**.ros__parameters") and "a mapping" in str(err.value)


def test_a_number_is_a_real_number() -> None:
    """``checks.number``: ints and floats as floats; a bool, a string or None refused under
    the parameter's name."""
    from xy_interfaces_py.checks import number

    assert number("a", 3) == 3.0 and isinstance(number("a", 3), float)
    assert number("a", 2.5) == 2.5
    for bad in (True, "1.0", None):
        with pytest.raises(ConfigError) as err:
            number("a.b", bad)
        assert err.value.parameter == "a.b"


def test_a_table_refuses_a_default_its_own_spec_refuses() -> None:
    """A declaration whose default breaks its own bounds (or a name declared twice) is
    refused when the table is made, so that a wrong declaration fails at import."""
    from xy_interfaces_py.parameters import ParameterTable

    with pytest.raises(ConfigError):
        ParameterTable([ParamSpec("a.b", -1.0, "a length", "m", 0.0)])
    with pytest.raises(ValueError, match="declared twice"):
        ParameterTable([ParamSpec("a", 1.0, ""), ParamSpec("a", 2.0, "")])
    assert ParameterTable([ParamSpec("a", 0.0, "", "", 0.0)]).names() == ["a"]
