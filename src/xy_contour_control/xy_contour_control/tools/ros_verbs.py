"""``xyc param``, ``xyc node list`` and ``xyc topic hz``: what ``ros2 param``, ``ros2 node
list`` and ``ros2 topic hz`` do (ros2cli is not installable from the wheels), on rclpy's
parameter client and graph introspection, on this ``ROS_DOMAIN_ID`` (``xyc graph`` prints the
one it leased).

Every wait is bounded (``--timeout``); a node, parameter or topic that is not there, a value
of the wrong type and a change the node refuses are one line each:

=========================================  ====
no such node / parameter / topic, a wrong  3
type, no answer within the timeout
the node refused the change (its reason:   2
the CEAM gate, a read-only parameter)
=========================================  ====
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any, TextIO

from xy_graph.core.environment import ensure_ros_environment
from xy_interfaces_py.errors import ConfigError, InputError
from xy_interfaces_py.parameters import load_yaml

#: rcl_interfaces' ParameterType values -> (the name ros2 param prints, the attribute)
_TYPES = {1: ("Boolean", "bool_value"), 2: ("Integer", "integer_value"),
          3: ("Double", "double_value"), 4: ("String", "string_value"),
          5: ("Byte array", "byte_array_value"), 6: ("Boolean array", "bool_array_value"),
          7: ("Integer array", "integer_array_value"),
          8: ("Double array", "double_array_value"), 9: ("String array", "string_array_value")}


@contextmanager
def live_node() -> Iterator[Any]:
    """A short-lived node of this tool on this domain (loopback discovery)."""
    import rclpy

    ensure_ros_environment()
    context = rclpy.Context()
    rclpy.init(args=[], context=context)
    node = rclpy.create_node(f"xyc_cli_{int(time.time() * 1000) % 100000}", context=context,
                             start_parameter_services=False, enable_rosout=False)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _spin(node: Any, seconds: float) -> None:
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=min(0.05, max(end - time.monotonic(), 0.0)))
    executor.remove_node(node)


def _wait(node: Any, future: Any, timeout_s: float, what: str) -> Any:
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    executor.spin_until_future_complete(future, timeout_sec=timeout_s)
    executor.remove_node(node)
    if not future.done() or future.result() is None:
        raise InputError(f"{what}: no answer within {timeout_s:g} s")
    return future.result()


def node_names(node: Any, wait_s: float) -> list[str]:
    """The fully qualified names of the nodes seen within ``wait_s`` (this tool's aside),
    earlier once every node of the project's graph is seen (a newcomer learns the others'
    names over seconds here: discovery, then each participant's graph topic)."""
    from xy_interfaces_py.topology import GRAPH

    own = node.get_fully_qualified_name()
    graph = {f"/{n.name}" for n in GRAPH}
    end = time.monotonic() + wait_s
    while True:
        names = {f"{ns.rstrip('/')}/{name}"
                 for name, ns in node.get_node_names_and_namespaces()} - {own}
        if graph <= names or time.monotonic() >= end:
            return sorted(names)
        _spin(node, min(0.1, max(end - time.monotonic(), 0.0)))


def node_list(wait_s: float, out: TextIO | None = None) -> int:
    """``xyc node list``: one node a line."""
    with live_node() as node:
        for name in node_names(node, wait_s):
            print(name, file=out or sys.stdout)
    return 0


def _qualified(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def _client(node: Any, target: str, timeout_s: float) -> Any:
    """A parameter client of ``target`` whose services answer (InputError: no such node)."""
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(node, target)
    if not client.wait_for_services(timeout_sec=timeout_s):
        seen = node_names(node, 0.0)
        raise InputError(f"no node {target} with parameter services on this ROS_DOMAIN_ID "
                         f"within {timeout_s:g} s (nodes: {', '.join(seen) or 'none'})")
    return client


def _value(msg: Any) -> Any:
    """A ParameterValue message as Python (None: not set)."""
    if msg.type not in _TYPES:
        return None
    value = getattr(msg, _TYPES[msg.type][1])
    return list(value) if msg.type >= 5 else value


def _names(node: Any, client: Any, target: str, timeout_s: float) -> list[str]:
    """Every parameter the node has declared."""
    return list(_wait(node, client.list_parameters([], 0), timeout_s,
                      f"{target} list_parameters").result.names)


def _get(node: Any, client: Any, target: str, names: Sequence[str], timeout_s: float
         ) -> dict[str, Any]:
    """The named parameters' ParameterValue messages (InputError for one not declared)."""
    listed = set(_names(node, client, target, timeout_s))
    missing = [n for n in names if n not in listed]
    if missing:
        raise InputError(f"node {target} has no parameter {missing[0]} (xyc param list "
                         f"{target} lists them)")
    got = _wait(node, client.get_parameters(list(names)), timeout_s,
                f"{target} get_parameters").values
    if len(got) == len(names):
        return dict(zip(names, got))
    # (rclpy answers nothing for the whole call when one value cannot be given: an empty
    # list, which ROS 2 cannot type; then one at a time, and those left out)
    values = {}
    for name in names:
        one = _wait(node, client.get_parameters([name]), timeout_s,
                    f"{target} get_parameters").values
        if one:
            values[name] = one[0]
    return values


def _one(node: Any, client: Any, target: str, name: str, timeout_s: float) -> Any:
    """One parameter's ParameterValue (InputError: not declared, or no value given)."""
    value = _get(node, client, target, [name], timeout_s).get(name)
    if value is None:
        raise InputError(f"node {target} gives no value for {name} (an empty list: ROS 2 "
                         "has no type for it; a params file sets it)")
    return value


def param_list(target: str, timeout_s: float, out: TextIO | None = None) -> int:
    """``xyc param list NODE``: the node's parameters, one a line, sorted."""
    target = _qualified(target)
    with live_node() as node:
        client = _client(node, target, timeout_s)
        names = _names(node, client, target, timeout_s)
    for name in sorted(names):
        print(f"  {name}", file=out or sys.stdout)
    return 0


def param_get(target: str, name: str, timeout_s: float, out: TextIO | None = None) -> int:
    """``xyc param get NODE NAME``: ``Double value is: 500.0``, as ros2 param prints it."""
    target = _qualified(target)
    with live_node() as node:
        client = _client(node, target, timeout_s)
        value = _one(node, client, target, name, timeout_s)
    kind = _TYPES.get(value.type, ("Not set", ""))[0]
    print(f"{kind} value{'s are' if value.type >= 5 else ' is'}: {_value(value)}",
          file=out or sys.stdout)
    return 0


def _typed(name: str, text: str, current: Any) -> Any:
    """``text`` (YAML) as a value of the parameter's type (an integer for a double is
    taken as the double; anything else of another type is refused)."""
    value = load_yaml(text, f"the value of {name}") if text.strip() else ""
    kind = current.type
    if kind == 3 and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    expected = {1: bool, 2: int, 3: float, 4: str}.get(kind)
    if expected is not None and (type(value) is not expected):
        raise InputError(f"{name} is a {_TYPES[kind][0].lower()} parameter; {text!r} is a "
                         f"{type(value).__name__}")
    if kind >= 5 and not isinstance(value, list):
        raise InputError(f"{name} is a {_TYPES[kind][0].lower()} parameter; {text!r} is not a "
                         "list")
    return value


def param_set(target: str, name: str, text: str, timeout_s: float,
              out: TextIO | None = None) -> int:
    """``xyc param set NODE NAME VALUE``: through the node's own checks (its read-only
    parameters, the gains it owns, the CEAM gate of the whole configuration); a refusal is
    ConfigError (exit 2) with the node's reason."""
    from rclpy.parameter import Parameter

    target = _qualified(target)
    with live_node() as node:
        client = _client(node, target, timeout_s)
        current = _one(node, client, target, name, timeout_s)
        value = _typed(name, text, current)
        answer = _wait(node, client.set_parameters([Parameter(name, value=value)]), timeout_s,
                       f"{target} set_parameters")
    result = answer.results[0]
    if not result.successful:
        raise ConfigError(name, f"a value {target} accepts ({result.reason or 'refused'})",
                          value)
    print("Set parameter successful", file=out or sys.stdout)
    return 0


def param_dump(target: str, timeout_s: float, output: str | None,
               out: TextIO | None = None) -> int:
    """``xyc param dump NODE``: the experiment's parameters as the node holds them now
    (run-time changes included) as a params file every node accepts (the node's own and
    ``graph.*`` parameters are left out: they are the node's, not the experiment's)."""
    from xy_interfaces_py.config import PARAMETERS
    from xy_interfaces_py.parameters import dump_params_file

    target = _qualified(target)
    with live_node() as node:
        client = _client(node, target, timeout_s)
        names = _names(node, client, target, timeout_s)
        ours = sorted(n for n in names if n in PARAMETERS)
        values = _get(node, client, target, ours, timeout_s)
    flat = {n: _value(v) for n, v in values.items()}
    # (a parameter the node gives no value for is an empty list: its default, left out)
    text = dump_params_file({n: flat[n] for n in ours if n in flat}, PARAMETERS)
    if output:
        from pathlib import Path

        Path(output).write_text(text)
        print(f"wrote {output}", file=sys.stderr)
    else:
        (out or sys.stdout).write(text)
    return 0


def topic_hz(topic: str, window_s: float, count: int, timeout_s: float,
             out: TextIO | None = None) -> int:
    """``xyc topic hz TOPIC``: the rate of a topic over each ``window_s`` of wall time
    (``count`` windows), as ``ros2 topic hz`` prints it (average rate, min, max, std dev of
    the gaps, window)."""
    import statistics

    stream = out or sys.stdout
    with live_node() as node:
        end = time.monotonic() + timeout_s
        types: list[str] = []
        while not types and time.monotonic() < end:
            _spin(node, 0.05)
            types = dict(node.get_topic_names_and_types()).get(topic, [])
        if not types:
            raise InputError(f"no publisher of {topic} found within {timeout_s:g} s on this "
                             "ROS_DOMAIN_ID")
        from rclpy.qos import qos_profile_sensor_data

        from .inspection import _message_class

        arrivals: list[float] = []
        # best effort and volatile, as ros2 topic hz: it matches every writer, and a
        # transient-local writer's history does not arrive as one burst
        qos = qos_profile_sensor_data
        node.create_subscription(_message_class(types[0]), topic,
                                 lambda _: arrivals.append(time.monotonic()), qos, raw=True)
        for _ in range(count):
            start = len(arrivals)
            _spin(node, window_s)
            got = arrivals[max(start - 1, 0):]
            if len(got) < 2:
                print(f"no new messages in {window_s:g} s", file=stream, flush=True)
                continue
            gaps = [b - a for a, b in zip(got, got[1:])]
            print(f"average rate: {len(gaps) / sum(gaps):.3f}\n\tmin: {min(gaps):.6f}s max: "
                  f"{max(gaps):.6f}s std dev: {statistics.pstdev(gaps):.5f}s window: "
                  f"{len(gaps)}", file=stream, flush=True)
    return 0
