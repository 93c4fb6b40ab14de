"""Bags: rosbag2-style MCAP written from serialized messages, read back without ROS.

A bag is a rosbag2 directory: ``metadata.yaml`` + ``<name>.mcap``. ``rosbags`` writes the
directory and its ``metadata.yaml`` and supplies the message definitions and type hashes; the
``.mcap`` itself is written by the ``mcap`` library (:class:`McapStorage`): profile ``ros2``,
schema encoding ``ros2msg`` with the full definition text, message encoding ``cdr``, channel
metadata ``offered_qos_profiles`` and ``topic_type_hash`` as rosbag2 writes them, the
``rosbag2`` metadata record, log time = the message's sim-time stamp, LZ4-compressed chunks of
128 KiB with CRCs, so that damage is detected and a file cut short loses little. Reading uses
``mcap`` with the ``mcap-ros2-support`` decoder, so scoring needs no rclpy.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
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


CHUNK_BYTES = 128 * 1024


class McapStorage:
    """rosbags' storage-writer interface over the ``mcap`` library's writer."""

    def __init__(self, path: Path, compression: Any) -> None:
        from importlib.metadata import version

        from mcap.writer import CompressionType, Writer

        self.path = path / f"{path.name}.mcap"
        self._stream = self.path.open("xb")
        self._writer = Writer(self._stream, chunk_size=CHUNK_BYTES,
                              compression=CompressionType.LZ4)
        self._writer.start(profile="ros2", library=f"xy_contour recorder, mcap "
                                                   f"{version('mcap')}")
        self._schemas: dict[str, int] = {}
        self._channels: dict[int, int] = {}
        self._sequence = 0

    def add_msgtype(self, connection: Any) -> None:
        encoding = "ros2msg" if connection.msgdef.format.name == "MSG" else "ros2idl"
        self._schemas[connection.msgtype] = self._writer.register_schema(
            connection.msgtype, encoding, connection.msgdef.data.encode())

    def add_connection(self, connection: Any, offered_qos_profiles: str) -> None:
        self._channels[connection.id] = self._writer.register_channel(
            connection.topic, connection.ext.serialization_format,
            self._schemas[connection.msgtype],
            {"offered_qos_profiles": offered_qos_profiles,
             "topic_type_hash": connection.digest})

    def write(self, connection: Any, timestamp: int, data: bytes | memoryview) -> None:
        self._sequence += 1
        self._writer.add_message(self._channels[connection.id], timestamp, bytes(data),
                                 timestamp, self._sequence)

    def close(self, version: int, metadata: str) -> None:
        self._writer.add_metadata("rosbag2", {"serialized_metadata": metadata})
        self._writer.finish()
        self._stream.close()

    def abort(self) -> None:
        self._stream.close()


class BagWriter:
    """Write recorded messages to a new rosbag2 bag directory ``path`` (must not exist)."""

    def __init__(self, path: str | Path, qos_depth: Mapping[str, int],
                 config_yaml: str = "") -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        class RecorderWriter(Writer):
            STORAGE_PLUGINS = {StoragePlugin.MCAP: McapStorage}  # type: ignore[dict-item]

            def write(self, connection: Any, timestamp: int, data: Any) -> None:
                """rosbags' write without its per-message list search (the connections
                are ours); the counts and times it keeps for metadata.yaml stay right."""
                assert self.storage is not None
                self.storage.write(connection, timestamp, data)
                self.counts[connection.id] += 1
                if timestamp < self.min_timestamp:
                    self.min_timestamp = timestamp
                if timestamp > self.max_timestamp:
                    self.max_timestamp = timestamp

        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"bag {self.path} exists already; choose a new path")
        if not self.path.parent.is_dir():
            raise BagError(f"cannot create bag {self.path}: {self.path.parent} is not a "
                           "directory")
        self._writer = RecorderWriter(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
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
    """Decoded messages of one bag, per topic, in file order, and how reading ended.

    ``ending`` is ``"complete"`` (the file ends with its footer), ``"truncated"`` (it ends
    early: what was read before is kept) or ``"corrupt"`` (a CRC or a record failed; what was
    read before is kept); ``problem`` says what happened, and where.
    """

    path: Path
    messages: dict[str, list[Any]]
    log_times: dict[str, list[int]]
    types: dict[str, str]
    ending: str = "complete"
    problem: str = ""
    size_bytes: int = 0


MCAP_MAGIC = b"\x89MCAP0\r\n"


def read_bag(path: str | Path) -> Recorded:
    """Read every message of a bag (directory or ``.mcap``) record by record, so that a file
    cut short or damaged still yields what precedes the damage. Raises BagError when nothing
    can be read: no such path, not a bag, an empty file, not MCAP."""
    from mcap.exceptions import EndOfFile, McapError
    from mcap.records import Channel, Footer, Message, Schema
    from mcap.stream_reader import CRCValidationError, StreamReader
    from mcap_ros2.decoder import DecoderFactory

    file = mcap_file(path)
    size = file.stat().st_size
    if size == 0:
        raise BagError(f"{file} is empty (0 bytes): not a bag")
    out = Recorded(Path(path), {}, {}, {}, size_bytes=size)
    with open(file, "rb") as stream:
        if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise BagError(f"{file} is not an MCAP file (no MCAP magic at its start)")
        stream.seek(0)
        reader = StreamReader(stream, validate_crcs=True)
        factory = DecoderFactory()
        schemas: dict[int, Any] = {}
        channels: dict[int, Any] = {}
        decoders: dict[int, Any] = {}
        footer = False
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                    out.types[record.topic] = schemas[record.schema_id].name \
                        if record.schema_id in schemas else ""
                elif isinstance(record, Message):
                    channel = channels[record.channel_id]
                    if record.channel_id not in decoders:
                        decoders[record.channel_id] = factory.decoder_for(
                            channel.message_encoding, schemas.get(channel.schema_id))
                    decoder = decoders[record.channel_id]
                    if decoder is None:
                        raise BagError(f"{file}: no decoder for {channel.topic}")
                    out.messages.setdefault(channel.topic, []).append(decoder(record.data))
                    out.log_times.setdefault(channel.topic, []).append(record.log_time)
                elif isinstance(record, Footer):
                    footer = True
        except EndOfFile:
            out.ending, out.problem = "truncated", f"the file ends early ({size} bytes)"
        except CRCValidationError as exc:
            out.ending, out.problem = "corrupt", f"CRC check failed: {exc}"
        except (McapError, KeyError, ValueError, IndexError, UnicodeDecodeError) as exc:
            out.ending, out.problem = "corrupt", f"unreadable record: {exc!r}"
        if out.ending == "complete" and not footer:
            out.ending, out.problem = "truncated", "the file has no footer"
    return out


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
    """The messages of ``topic`` by step (the first per step wins; None where missing)."""
    out: list[Any] = [None] * steps
    for msg in recorded.messages.get(topic, []):
        k = contract.header_step(msg, period)
        if 0 <= k < steps and out[k] is None:
            out[k] = msg
    return out


def reference_steps(recorded: Recorded, steps: int, period: int) -> list[Any]:
    """The reference point of every step, from the windowed reference messages."""
    out: list[Any] = [None] * steps
    for msg in recorded.messages.get(contract.REFERENCE, []):
        first = contract.header_step(msg, period)
        for i, point in enumerate(msg.points):
            if 0 <= first + i < steps and out[first + i] is None:
                out[first + i] = point
    return out


def contiguous(items: list[Any]) -> int:
    """How many leading items are present."""
    for k, item in enumerate(items):
        if item is None:
            return k
    return len(items)


@dataclass
class BagTrace:
    """A trace rebuilt from a bag, with what was missing."""

    trace: Any
    steps_expected: int
    missing_topics: list[str]


#: The topics a trace cannot be scored without.
REQUIRED = (contract.REFERENCE, contract.STATE)


def rebuild(recorded: Recorded) -> BagTrace:
    """The offline simulator's trace from a bag, over the steps every required topic holds
    from step 0 on; columns of topics that are missing are NaN (and named)."""
    import numpy as np

    from .simulator import Trace, derive_trace

    config = config_from_bag(recorded)
    n_all, period = config.steps, contract.period_ns(config.period_s)
    ref = reference_steps(recorded, n_all, period)
    topics = {t: per_step(recorded, t, n_all, period) for t in contract.PER_STEP_TOPICS}
    n = min(contiguous(ref), contiguous(topics[contract.STATE]))
    missing = [t for t in (*contract.PER_STEP_TOPICS, contract.RUN_END, contract.CONFIG)
               if not recorded.messages.get(t)]
    if n == 0:
        absent = [t for t in REQUIRED if not recorded.messages.get(t)]
        raise BagError(f"{recorded.path}: nothing to score: "
                       + (f"no {', '.join(absent)} messages" if absent else
                          "step 0 of the reference or the state is missing"))
    nan = float("nan")

    def col(items: list[Any], pick: Any) -> Any:
        return np.asarray([pick(m) if m is not None else nan for m in items[:n]],
                          dtype=np.float64)

    truth, comp = topics[contract.TRUTH], topics[contract.COMPENSATION]
    raw: dict[str, Any] = {}
    d = config.delay_steps
    for i, axis in enumerate(contract.AXES):
        cmd = topics[contract.COMMAND[axis]]
        raw[f"ref_{axis}"] = col(ref, lambda p, i=i: p.positions[i])
        raw[f"ref_v{axis}"] = col(ref, lambda p, i=i: p.velocities[i])
        raw[f"ref_a{axis}"] = col(ref, lambda p, i=i: p.accelerations[i])
        raw[f"meas_{axis}"] = col(topics[contract.STATE], lambda m, i=i: m.position[i])
        raw[f"true_{axis}"] = col(truth, lambda m, i=i: m.position[i])
        raw[f"vel_{axis}"] = col(truth, lambda m, i=i: m.velocity[i])
        raw[f"{axis}_force_n"] = col(truth, lambda m, i=i: m.effort[i])
        raw[f"{axis}_load_n"] = col(truth, lambda m, i=i: m.effort[2 + i])
        raw[f"{axis}_added_mass_kg"] = col(truth, lambda m, i=i: m.position[2 + i])
        raw[f"cmd_{axis}"] = col(cmd, lambda m: m.effort[0])
        for j in range(3):
            raw[f"{axis}_state{j}"] = col(cmd, lambda m, j=j: m.effort[1 + j])
        used = [None] * d + comp[:max(0, n - d)]
        for j, name in enumerate(("positions", "velocities", "accelerations")):
            values = col(used, lambda m, name=name, i=i: getattr(m.points[0], name)[i])
            values[:min(d, n)] = 0.0
            raw[f"comp_{axis}_{'pva'[j]}"] = values
    raw["eps_est"] = col(comp, lambda m: m.points[0].positions[2])
    return BagTrace(Trace(config=config, data=derive_trace(config, raw)), n_all, missing)


def trace_from_bag(path: str | Path) -> Any:
    """Rebuild the offline simulator's trace from a complete bag (BagError otherwise)."""
    recorded = read_bag(path)
    rebuilt = rebuild(recorded)
    n = len(rebuilt.trace.data["t"])
    if recorded.ending != "complete" or n < rebuilt.steps_expected or rebuilt.missing_topics:
        raise BagError(f"{path}: incomplete bag ({recorded.problem or 'steps missing'}; "
                       f"{n} of {rebuilt.steps_expected} steps; missing topics: "
                       f"{', '.join(rebuilt.missing_topics) or 'none'}): use xyc score")
    return rebuilt.trace
