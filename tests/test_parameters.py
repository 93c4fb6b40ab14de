import math
from pathlib import Path

import pytest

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
