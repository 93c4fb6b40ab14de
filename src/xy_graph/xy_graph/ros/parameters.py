"""The experiment's parameters as ROS parameters (imports rclpy).

Every parameter of :data:`xy_interfaces_py.config.PARAMETERS` is declared with a descriptor
(description, unit, range; read-only, as a node builds its core objects once, except the
gains of :data:`~xy_interfaces_py.config.RUNTIME_WRITABLE`), and checked
exactly as the offline simulator checks it: through the same specs and the same typed
configuration. A parameter nobody declares is
refused, and so is a value rclpy itself refuses (range, type): as one ConfigError.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from xy_interfaces_py.config import EVENT_PREFIX, PARAMETERS, RUNTIME_WRITABLE, DisturbanceEvent
from xy_interfaces_py.errors import ConfigError
from xy_interfaces_py.parameters import ParamSpec

from .rclpy_adapter import parameter_overrides

_INF = float("inf")


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """A ROS parameter descriptor from a spec (types are checked by the spec, so dynamic)."""
    unit = f" [{spec.unit}]" if spec.unit else ""
    desc = ParameterDescriptor(name=spec.name, description=spec.description + unit,
                               additional_constraints=spec.expected(),
                               read_only=spec.name not in RUNTIME_WRITABLE,
                               dynamic_typing=True)
    if spec.kind is float and (spec.minimum is not None or spec.maximum is not None):
        low = -_INF if spec.minimum is None else float(spec.minimum)
        high = _INF if spec.maximum is None else float(spec.maximum)
        desc.floating_point_range = [FloatingPointRange(from_value=low, to_value=high, step=0.0)]
    elif spec.kind is int and spec.minimum is not None:
        high = 2 ** 62 if spec.maximum is None else int(spec.maximum)
        desc.integer_range = [IntegerRange(from_value=int(spec.minimum), to_value=high, step=1)]
    return desc


def declare(node: Node, spec: ParamSpec) -> Any:
    """Declare one parameter and return its value (None if unset and without default);
    rclpy's own refusals (range, type) become a ConfigError."""
    try:
        if spec.default == []:  # an empty list has no type of its own: say it
            desc = descriptor(spec)
            desc.dynamic_typing = False
            param = node.declare_parameter(spec.name, Parameter.Type.STRING_ARRAY, desc)
        else:
            param = node.declare_parameter(spec.name, spec.default, descriptor(spec))
    except (ParameterException, TypeError, ValueError):
        overrides = parameter_overrides(node)
        given = overrides[spec.name].value if spec.name in overrides else None
        raise ConfigError(spec.name, spec.expected(), given) from None
    return param.value


def declare_experiment(node: Node) -> dict[str, object]:
    """Declare every experiment parameter (and the fields of each user-defined event); the
    raw values, for :func:`xy_interfaces_py.config.load_config` to check."""
    raw: dict[str, object] = {}
    for spec in PARAMETERS:
        value = declare(node, spec)
        if value is not None:
            raw[spec.name] = value
    names = raw.get("disturbance.events") or []
    for name in names if isinstance(names, list) else []:
        for field in DisturbanceEvent.FIELDS:
            full = f"{EVENT_PREFIX}{name}.{field}"
            value = node.declare_parameter(
                full, None, ParameterDescriptor(name=full, dynamic_typing=True,
                                                read_only=True)).value
            if value is not None:
                raw[full] = value
    return raw


def declare_local(node: Node, specs: Iterable[ParamSpec]) -> dict[str, object]:
    """Declare node-level parameters; their checked values (the default where unset)."""
    out: dict[str, object] = {}
    for spec in specs:
        value = declare(node, spec)
        out[spec.name] = spec.default if value is None else spec.check(value)
    return out


def refuse_undeclared(node: Node) -> None:
    """A ConfigError for the first override that no declaration took."""
    for name, param in parameter_overrides(node).items():
        if name != "use_sim_time" and not node.has_parameter(name):
            raise ConfigError(name, "a parameter of the experiment or of this node",
                              param.value)


def current_values(node: Node, names: Iterable[str]) -> dict[str, object]:
    """The values the declared parameters ``names`` hold now (unset ones left out): what a
    node configures with (a writable gain set before ``configure`` counts)."""
    out: dict[str, object] = {}
    for name in names:
        value = node.get_parameter(name).value
        if value is not None:
            out[name] = value
    return out
