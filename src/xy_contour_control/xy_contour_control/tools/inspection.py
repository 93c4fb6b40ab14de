"""The everyday inspection verbs ros2cli would give (it is not installable from the wheels):
``xyc bag info``, ``xyc bag echo``, ``xyc topic list``, ``xyc topic echo``. Thin layers over
``mcap``/``mcap-ros2-support`` (bags) and rclpy (live graphs)."""

from __future__ import annotations

import csv
import importlib
import math
import re
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, TextIO

import yaml

from xy_graph.core.environment import ensure_ros_environment
from xy_interfaces_py import contract
from xy_interfaces_py.errors import BagError, InputError

from .bag_reader import mcap_file, read_bag


def plain(value: Any) -> Any:
    """A decoded or rclpy message as plain dicts, lists and numbers (field order kept)."""
    if hasattr(value, "get_fields_and_field_types"):  # rclpy message
        return {name: plain(getattr(value, name)) for name in value.get_fields_and_field_types()}
    slots = getattr(type(value), "__slots__", None)
    if slots and not isinstance(value, (str, bytes)):
        return {name: plain(getattr(value, name)) for name in slots}
    if isinstance(value, (list, tuple)) or type(value).__name__ == "array":
        return [plain(v) for v in value]
    if isinstance(value, bytes):
        return list(value)
    return value


def flat(value: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    """Dotted ``field.sub[0]`` names and leaf values of a plain message."""
    if isinstance(value, dict):
        for key, item in value.items():
            yield from flat(item, f"{prefix}.{key}" if prefix else key)
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield from flat(item, f"{prefix}[{i}]")
    else:
        yield prefix, value


def yaml_text(value: Any, indent: int = 0) -> str:
    """A plain message as YAML that parses back to it (``yaml.safe_load``): strings that
    would read as something else are quoted, a multi-line string is a literal block."""
    pad = "  " * indent
    if isinstance(value, dict):
        lines = []
        for name, item in value.items():
            key = _scalar(name)  # (a field named on or no is quoted)
            if isinstance(item, list) and all(not isinstance(v, (dict, list)) for v in item):
                lines.append(f"{pad}{key}: [{', '.join(_scalar(v) for v in item)}]")
            elif isinstance(item, (dict, list)) and item:
                lines.append(f"{pad}{key}:")
                lines.append(yaml_text(item, indent + 1))
            elif isinstance(item, str) and (block := _block(item, pad)) is not None:
                lines.append(f"{pad}{key}: {block}")
            else:
                lines.append(f"{pad}{key}: {_scalar(item)}")
        return "\n".join(lines)
    if isinstance(value, list):
        if all(not isinstance(v, (dict, list)) for v in value):
            return f"{pad}[{', '.join(_scalar(v) for v in value)}]"
        return "\n".join(f"{pad}-\n{yaml_text(v, indent + 1)}" for v in value)
    return pad + _scalar(value)


#: A string that may stand unquoted, also inside a flow list ``[a, b]`` (and then only if it
#: reads back as itself: not ``true``, ``null``, ``1.5``).
_PLAIN = re.compile(r"[A-Za-z_/][A-Za-z0-9_./+-]*")


def _block(text: str, pad: str) -> str | None:
    """A multi-line string as a literal block (``|``, ``|-``) under a key indented by ``pad``,
    if it reads back exactly as ``text`` (checked by reading it), else None."""
    if "\n" not in text.rstrip("\n"):
        return None
    body = "\n".join(f"{pad}  {line}" if line else "" for line in text.splitlines())
    block = f"|{'' if text.endswith(chr(10)) else '-'}\n{body}"
    try:
        same = yaml.safe_load(f"{pad}k: {block}\n") == {"k": text}
    except yaml.YAMLError:
        return None
    return block if same else None


def _scalar(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        text = repr(value)  # (YAML 1.1 reads 1e-05 as a string: it needs the point)
        return text if "." in text or "e" not in text else text.replace("e", ".0e", 1)
    if value is None:
        return "null"
    if isinstance(value, list) and not value:
        return "[]"
    if isinstance(value, str):
        if _PLAIN.fullmatch(value) and yaml.safe_load(value) == value:
            return value
        return _quoted(value)
    return str(value)


def _quoted(text: str) -> str:
    """A YAML double-quoted string: what is not printable escaped by its code point (YAML's
    reader refuses some characters raw and takes others, such as U+0085, for line breaks)."""
    out = []
    for c in text:
        if c in '"\\':
            out.append("\\" + c)
        elif c.isprintable():
            out.append(c)
        else:
            code = ord(c)
            out.append(f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}" if code < 0x10000
                       else f"\\U{code:08x}")
    return '"' + "".join(out) + '"'


def bag_info(path: str | Path, out: TextIO | None = None) -> None:
    out = out or sys.stdout
    """Like ``ros2 bag info``, plus the run's status."""
    from .scoring import score_bag

    file = mcap_file(path)
    recorded = read_bag(path)
    times = [t for topic, ts in recorded.log_times.items() if topic != contract.CONFIG
             for t in ts]
    start, end = (min(times), max(times)) if times else (0, 0)
    count = sum(len(m) for m in recorded.messages.values())
    try:
        status = score_bag(path).result
        state = status["status"] + (f" ({status['reason']})" if status["reason"] else "")
    except BagError as exc:
        state = f"unscorable ({exc})"
    rows = [("Files", str(file)), ("Bag size", f"{recorded.size_bytes / 1e6:.1f} MB"),
            ("Storage id", "mcap"), ("Duration", f"{(end - start) / 1e9:.6f}s (sim time)"),
            ("Start", f"{start / 1e9:.6f} s"), ("End", f"{end / 1e9:.6f} s"),
            ("Messages", str(count)), ("Status", state)]
    for key, value in rows:
        print(f"{key + ':':<18}{value}", file=out)
    print("Topic information:", file=out)
    for topic in sorted(recorded.messages):
        print(f"  Topic: {topic} | Type: {recorded.types.get(topic, '?')} | Count: "
              f"{len(recorded.messages[topic])} | Serialization Format: cdr", file=out)


def bag_echo(path: str | Path, topic: str, limit: int | None, as_csv: bool,
             out: TextIO | None = None) -> None:
    out = out or sys.stdout
    recorded = read_bag(path)
    if topic not in recorded.messages:
        known = ", ".join(sorted(recorded.messages)) or "none"
        if recorded.ending != "complete":  # the damage may have taken it: the bag's fault
            raise BagError(f"topic {topic} is not in what survived of {path} "
                           f"({recorded.problem}; topics: {known})")
        raise InputError(f"topic {topic} is not in {path} (topics: {known})")
    messages = recorded.messages[topic][:limit] if limit is not None else \
        recorded.messages[topic]
    times = recorded.log_times[topic]
    if as_csv:
        rows = [dict([("log_time_ns", t), *flat(plain(m))]) for t, m in zip(times, messages)]
        fields: list[str] = []
        for row in rows:
            fields += [k for k in row if k not in fields]
        writer = csv.DictWriter(out, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
        return
    for t, msg in zip(times, messages):
        print(f"# log time {t / 1e9:.6f} s", file=out)
        print(yaml_text(plain(msg)), file=out)
        print("---", file=out)


def _message_class(type_name: str) -> Any:
    package, _, name = type_name.replace("/msg/", "/").partition("/")
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError):
        raise InputError(f"message type {type_name} is not installed here") from None


def _live_node() -> Any:
    import rclpy

    ensure_ros_environment()
    rclpy.init()
    return rclpy.create_node(f"xyc_cli_{int(time.time() * 1000) % 100000}")


def topic_list(wait_s: float, out: TextIO | None = None) -> None:
    out = out or sys.stdout
    """Topics of the live graph on this ROS_DOMAIN_ID (loopback discovery)."""
    import rclpy

    node = _live_node()
    try:
        end = time.monotonic() + wait_s
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        for name, types in sorted(node.get_topic_names_and_types()):
            print(f"{name} [{', '.join(types)}]", file=out)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def topic_echo(topic: str, once: bool, wait_s: float, out: TextIO | None = None) -> int:
    out = out or sys.stdout
    import rclpy

    from xy_interfaces_py.ros import messages

    stream = out or sys.stdout
    node = _live_node()
    try:
        end = time.monotonic() + wait_s
        types: list[str] = []
        while not types and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
            types = dict(node.get_topic_names_and_types()).get(topic, [])
        if not types:
            raise InputError(f"no publisher of {topic} found within {wait_s:g} s on "
                             "this ROS_DOMAIN_ID")
        received: list[Any] = []

        def show(msg: Any) -> None:
            received.append(msg)
            print(yaml_text(plain(msg)), file=stream)
            print("---", file=stream, flush=True)

        node.create_subscription(_message_class(types[0]), topic, show, messages.qos_for(topic))
        while not (once and received):
            rclpy.spin_once(node, timeout_sec=0.1)
        return 0
    except KeyboardInterrupt:
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
