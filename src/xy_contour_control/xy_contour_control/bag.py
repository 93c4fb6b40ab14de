"""Bags: rosbag2-style MCAP written from serialized messages, read back without ROS.

Writing goes through ``rosbags`` (a rosbag2 bag directory: ``metadata.yaml`` + ``<name>.mcap``,
profile ``ros2``, schema encoding ``ros2msg`` with the full message definition, message
encoding ``cdr``, the topics' offered QoS, log time = the message's sim-time stamp). Reading
uses ``mcap`` with the ``mcap-ros2-support`` decoder, so scoring needs no rclpy.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from xy_interfaces_py import contract
from xy_interfaces_py.errors import BagError

CONFIG_KEY = "xy_contour.config"
_INFINITE = (9223372036, 854775807)


def stamp_ns(data: bytes | memoryview) -> int:
    """The header stamp (or a Clock's time) of a CDR-serialized message, in nanoseconds.

    Every recorded message type with a stamp starts with it: the 4-byte encapsulation header,
    then ``int32 sec``, ``uint32 nanosec``.
    """
    if len(data) < 12:
        raise BagError("message too short to carry a stamp")
    kind = bytes(data[0:2])
    fmt = "<iI" if kind in (b"\x00\x01", b"\x00\x03") else ">iI"
    sec, nanosec = struct.unpack_from(fmt, data, 4)
    return sec * 1_000_000_000 + nanosec


def _qos(reliable: bool, transient: bool, depth: int) -> Any:
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    forever = QosTime(*_INFINITE)
    return Qos(QosHistory.KEEP_LAST, depth,
               QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if transient else QosDurability.VOLATILE,
               forever, forever, QosLiveliness.AUTOMATIC, forever, False)


class BagWriter:
    """Write recorded messages to a new rosbag2 bag directory ``path`` (must not exist)."""

    def __init__(self, path: str | Path, qos_depth: Mapping[str, int],
                 config_yaml: str = "") -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"bag {self.path} exists already; choose a new path")
        if not self.path.parent.is_dir():
            raise BagError(f"cannot create bag {self.path}: {self.path.parent} is not a "
                           "directory")
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        if config_yaml:
            self._writer.set_custom_data(CONFIG_KEY, config_yaml)
        try:
            self._writer.open()
        except OSError as exc:
            raise BagError(f"cannot create bag {self.path}: {exc.strerror or exc}") from None
        store = get_typestore(Stores.ROS2_JAZZY)
        self._connections = {
            topic: self._writer.add_connection(
                topic, msgtype, typestore=store,
                offered_qos_profiles=[_qos(True, True, qos_depth.get(topic, 1))])
            for topic, msgtype in contract.RECORDED_TOPICS.items()}
        self.count = 0
        self.closed = False

    def write(self, topic: str, log_time_ns: int, data: bytes | memoryview) -> None:
        self._writer.write(self._connections[topic], log_time_ns, bytes(data))
        self.count += 1

    def set_config(self, config_yaml: str) -> None:
        self._writer.set_custom_data(CONFIG_KEY, config_yaml)

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self._writer.close()


def mcap_file(path: str | Path) -> Path:
    """The ``.mcap`` of a bag directory (from its ``metadata.yaml``), or ``path`` itself."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"no bag at {path}")
    if path.is_file():
        return path
    meta = path / "metadata.yaml"
    if meta.is_file():
        import yaml

        try:
            info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
            files = info.get("relative_file_paths") or []
        except (yaml.YAMLError, KeyError, TypeError):
            raise BagError(f"{meta} is not a rosbag2 metadata file") from None
        if files:
            return path / files[0]
    found = sorted(path.glob("*.mcap"))
    if not found:
        raise BagError(f"{path} holds no .mcap file: not a bag")
    return found[0]


@dataclass
class Recorded:
    """Decoded messages of one bag, per topic, in log-time order."""

    path: Path
    messages: dict[str, list[Any]]
    log_times: dict[str, list[int]]


def iter_decoded(path: str | Path) -> Iterator[tuple[str, int, Any]]:
    """``(topic, log_time_ns, decoded message)`` of every message of a bag."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    file = mcap_file(path)
    with open(file, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            yield channel.topic, message.log_time, decoded


def read_bag(path: str | Path) -> Recorded:
    messages: dict[str, list[Any]] = {}
    times: dict[str, list[int]] = {}
    for topic, log_time, decoded in iter_decoded(path):
        messages.setdefault(topic, []).append(decoded)
        times.setdefault(topic, []).append(log_time)
    return Recorded(Path(path), messages, times)


def config_from_bag(recorded: Recorded) -> Any:
    """The run's configuration, from its ``/xy/config`` message (the resolved params file)."""
    import yaml

    from .config import load_config

    messages = recorded.messages.get(contract.CONFIG)
    if not messages:
        raise BagError(f"{recorded.path}: no {contract.CONFIG} message: the run's "
                       "configuration is unknown")
    try:
        doc = yaml.safe_load(messages[0].data)
        params = doc["/**"]["ros__parameters"]
    except (yaml.YAMLError, KeyError, TypeError):
        raise BagError(f"{recorded.path}: {contract.CONFIG} is not a params file") from None
    from xy_interfaces_py.parameters import flatten

    return load_config(None, flatten(params))


def per_step(recorded: Recorded, topic: str, steps: int, period: int) -> list[Any]:
    """The messages of ``topic`` by step (first message per step wins); raises BagError if
    a step is missing."""
    out: list[Any] = [None] * steps
    for msg in recorded.messages.get(topic, []):
        k = contract.header_step(msg, period)
        if 0 <= k < steps and out[k] is None:
            out[k] = msg
    missing = [k for k, m in enumerate(out) if m is None]
    if missing:
        raise BagError(f"{recorded.path}: {topic} lacks {len(missing)} of {steps} steps "
                       f"(first missing: {missing[0]})")
    return out


def reference_steps(recorded: Recorded, steps: int, period: int) -> list[Any]:
    """The reference point of every step, from the windowed reference messages."""
    out: list[Any] = [None] * steps
    for msg in recorded.messages.get(contract.REFERENCE, []):
        first = contract.header_step(msg, period)
        for i, point in enumerate(msg.points):
            if 0 <= first + i < steps and out[first + i] is None:
                out[first + i] = point
    missing = [k for k, m in enumerate(out) if m is None]
    if missing:
        raise BagError(f"{recorded.path}: {contract.REFERENCE} lacks {len(missing)} of {steps} "
                       f"steps (first missing: {missing[0]})")
    return out


def trace_from_bag(path: str | Path) -> Any:
    """Rebuild the offline simulator's trace from a bag alone."""
    import numpy as np

    from .simulator import Trace, derive_trace

    recorded = read_bag(path)
    config = config_from_bag(recorded)
    n, period = config.steps, contract.period_ns(config.period_s)
    ref = reference_steps(recorded, n, period)
    state = per_step(recorded, contract.STATE, n, period)
    truth = per_step(recorded, contract.TRUTH, n, period)
    comp = per_step(recorded, contract.COMPENSATION, n, period)
    cmd = {a: per_step(recorded, contract.COMMAND[a], n, period) for a in contract.AXES}

    def col(values: Any) -> Any:
        return np.asarray(list(values), dtype=np.float64)

    raw: dict[str, Any] = {}
    for i, axis in enumerate(contract.AXES):
        raw[f"ref_{axis}"] = col(p.positions[i] for p in ref)
        raw[f"ref_v{axis}"] = col(p.velocities[i] for p in ref)
        raw[f"ref_a{axis}"] = col(p.accelerations[i] for p in ref)
        raw[f"meas_{axis}"] = col(m.position[i] for m in state)
        raw[f"true_{axis}"] = col(m.position[i] for m in truth)
        raw[f"vel_{axis}"] = col(m.velocity[i] for m in truth)
        raw[f"{axis}_force_n"] = col(m.effort[i] for m in truth)
        raw[f"{axis}_load_n"] = col(m.effort[2 + i] for m in truth)
        raw[f"{axis}_added_mass_kg"] = col(m.position[2 + i] for m in truth)
        raw[f"cmd_{axis}"] = col(m.effort[0] for m in cmd[axis])
        for j in range(3):
            raw[f"{axis}_state{j}"] = col(m.effort[1 + j] for m in cmd[axis])
        d = config.delay_steps
        for j, name in enumerate(("positions", "velocities", "accelerations")):
            used = [0.0] * n
            for k in range(d, n):
                used[k] = getattr(comp[k - d].points[0], name)[i]
            raw[f"comp_{axis}_{'pva'[j]}"] = col(used)
    raw["eps_est"] = col(m.points[0].positions[2] for m in comp)
    return Trace(config=config, data=derive_trace(config, raw))
