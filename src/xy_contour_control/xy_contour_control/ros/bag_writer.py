"""The recorder's bag writer: rosbag2-style MCAP from serialized messages (no rclpy import).

A bag is a rosbag2 directory: ``metadata.yaml`` + ``<name>.mcap``. ``rosbags`` writes the
directory and its ``metadata.yaml`` and supplies the message definitions and type hashes; the
``.mcap`` itself is written by the ``mcap`` library (:class:`McapStorage`): profile ``ros2``,
schema encoding ``ros2msg`` with the full definition text, message encoding ``cdr``, channel
metadata ``offered_qos_profiles`` and ``topic_type_hash`` as rosbag2 writes them, the
``rosbag2`` metadata record, log time = the message's sim-time stamp, LZ4-compressed chunks
of 64 KiB (:data:`CHUNK_BYTES`) with CRCs, so that damage is detected and a file cut short
loses little. Reading is ``xy_contour_control.tools.bag_reader``'s.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from xy_interfaces_py import contract
from xy_interfaces_py.errors import BagError

#: The key of the run's params file in the bag's ``metadata.yaml`` custom data.
CONFIG_KEY = "xy_contour.config"
#: The key of the run's identity (``graph.run_id``) in the custom data.
RUN_ID_KEY = "xy_contour.run_id"
_INFINITE = (9223372036, 854775807)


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


CHUNK_BYTES = 64 * 1024


class WriteThrough:
    """A file the MCAP writer writes straight into (no buffer in this process): a record
    the writer finished (a chunk, its indexes) is in the file when ``write`` returns, so a
    SIGKILLed recorder loses at most the chunk it was filling. (A raw file object would
    not do: the writer wraps one in a BufferedWriter it never flushes.)"""

    def __init__(self, path: Path) -> None:
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._offset = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data)
        while view:
            done = os.write(self._fd, view)
            view = view[done:]
            self._offset += done
        return len(data)

    def tell(self) -> int:
        return self._offset

    def flush(self) -> None:
        """Nothing held: every write is in the file already."""

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


#: The one ``mcap`` version whose private writer state :func:`_lean_add_message` updates
#: (pinned in ``setup.py`` and ``requirements.txt``); with any other the library's own
#: ``add_message`` writes.
LEAN_FOR_MCAP = "1.6.0"


def lean_writes() -> bool:
    """Whether the installed ``mcap`` is the one :func:`_lean_add_message` was written for."""
    from importlib.metadata import version

    return version("mcap") == LEAN_FOR_MCAP


def mcap_writer(stream: Any, lean: bool = True) -> Any:
    """The ``mcap`` library's Writer on ``stream`` (LZ4 chunks of :data:`CHUNK_BYTES`);
    ``lean``: with :func:`_lean_add_message` as its ``add_message`` when the installed
    ``mcap`` is :data:`LEAN_FOR_MCAP` (the library's own otherwise)."""
    from mcap.writer import CompressionType, Writer

    writer = Writer(stream, chunk_size=CHUNK_BYTES, compression=CompressionType.LZ4)
    if lean and lean_writes():
        writer.add_message = _lean_add_message.__get__(writer)  # type: ignore[method-assign]
    return writer


_MESSAGE_RECORD = struct.Struct("<BQHIQQ")  # opcode, length, channel, sequence, log, publish


def _lean_add_message(self: Any, channel_id: int, log_time: int, data: bytes,
                      publish_time: int, sequence: int = 0) -> None:
    """``mcap.writer.Writer.add_message`` of a chunked writer, the same bytes in the file
    with a quarter of the Python: the Message record in one ``struct`` call straight into the
    chunk's buffer, no record object (mcap 1.6.0's writer and chunk builder, whose private
    state it updates as they do; ``tests/test_bags.py`` checks that the file equals the
    library's own, byte for byte). 7 messages a step reach the recorder."""
    stats = self._Writer__statistics
    if stats.message_count == 0 or log_time < stats.message_start_time:
        stats.message_start_time = log_time
    if log_time > stats.message_end_time:
        stats.message_end_time = log_time
    stats.channel_message_counts[channel_id] += 1
    stats.message_count += 1
    chunk = self._Writer__chunk_builder
    if chunk.num_messages == 0 or log_time < chunk.message_start_time:
        chunk.message_start_time = log_time
    if log_time > chunk.message_end_time:
        chunk.message_end_time = log_time
    index = chunk.message_indices.get(channel_id)
    if index is None:
        from mcap.records import MessageIndex

        index = chunk.message_indices[channel_id] = MessageIndex(channel_id=channel_id,
                                                                 records=[])
    buffer = chunk.record_writer._buffer
    index.records.append((log_time, buffer.tell()))
    chunk.num_messages += 1
    buffer.write(_MESSAGE_RECORD.pack(5, 22 + len(data), channel_id, sequence, log_time,
                                      publish_time))
    buffer.write(data)
    self._Writer__maybe_finalize_chunk()


class McapStorage:
    """rosbags' storage-writer interface over the ``mcap`` library's writer."""

    def __init__(self, path: Path, compression: Any) -> None:
        from importlib.metadata import version

        self.path = path / f"{path.name}.mcap"
        self._stream = WriteThrough(self.path)
        self._writer = mcap_writer(self._stream)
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
                 config_yaml: str = "", run_id: str = "") -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        class RecorderWriter(Writer):
            STORAGE_PLUGINS = {StoragePlugin.MCAP: McapStorage}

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

        from rosbags.rosbag2 import WriterError

        self.path = Path(path)
        check_new_bag(self.path)
        try:
            self._writer = RecorderWriter(self.path, version=9,
                                          storage_plugin=StoragePlugin.MCAP)
            if config_yaml:
                self._writer.set_custom_data(CONFIG_KEY, config_yaml)
            self._writer.set_custom_data(RUN_ID_KEY, run_id)
            self._writer.open()
        except OSError as exc:
            raise BagError(f"cannot create bag {self.path}: {exc.strerror or exc}") from None
        except WriterError as exc:
            raise BagError(f"cannot create bag {self.path}: {exc}") from None
        store = get_typestore(Stores.ROS2_JAZZY)
        self._connections = {
            topic: self._writer.add_connection(
                topic, msgtype, typestore=store,
                offered_qos_profiles=[_qos(True, topic != contract.DIAGNOSTICS,
                                           qos_depth.get(topic, 1))])
            for topic, msgtype in contract.RECORDED_TOPICS.items()}
        self.count = 0
        self.closed = False

    def write(self, topic: str, log_time_ns: int, data: bytes | memoryview) -> None:
        """Write one message; BagError if the file cannot take it (a full disk): the file
        then holds every chunk written before (``xyc bag recover`` reads it)."""
        try:
            self._writer.write(self._connections[topic], log_time_ns, bytes(data))
        except OSError as exc:
            raise BagError(f"cannot write to bag {self.path}: {exc.strerror or exc}") from None
        self.count += 1

    @staticmethod
    def topic_schemas() -> dict[str, tuple[str, str, str]]:
        """Each recorded topic's message type, schema encoding and schema text, as a bag's
        channels have them (rosbags' definition of the type with its dependencies, as
        rosbags' writer makes it for :meth:`__init__`'s connections)."""
        from rosbags.typesys import Stores, get_typestore

        store = get_typestore(Stores.ROS2_JAZZY)
        out = {}
        for topic, msgtype in contract.RECORDED_TOPICS.items():
            text, _ = store.generate_msgdef(msgtype, ros_version=2)
            out[topic] = (msgtype, "ros2idl" if text.startswith("=" * 80 + "\nIDL: ")
                          else "ros2msg", text)
        return out

    def size_bytes(self) -> int:
        """The size of the bag's MCAP file so far [bytes] (0 if it cannot be read)."""
        try:
            return sum(f.stat().st_size for f in self.path.glob("*.mcap"))
        except OSError:
            return 0

    def set_config(self, config_yaml: str) -> None:
        self._writer.set_custom_data(CONFIG_KEY, config_yaml)

    def close(self) -> None:
        """Finish the file (summary, footer) and write ``metadata.yaml``; BagError if the
        disk cannot take them (the ``.mcap`` then stays as far as it got: unindexed, and
        ``xyc bag recover`` makes a complete bag of it)."""
        if self.closed:
            return
        self.closed = True
        try:
            self._writer.close()
        except OSError as exc:
            self.abandon()
            raise BagError(f"cannot close bag {self.path}: {exc.strerror or exc}") from None

    def abandon(self) -> None:
        """Close the file as it is (after a failed write): no summary, no metadata."""
        self.closed = True
        storage = getattr(self._writer, "storage", None)
        if storage is not None:
            storage.abort()


def check_new_bag(path: Path, make_parent: bool = False) -> None:
    """BagError (one line) unless a bag folder can be made at ``path``: nothing may be there
    (a dangling symlink included), and its parent must be a folder this process can write
    into (``make_parent``: made if missing, and a folder made and removed in it to be
    sure)."""
    if make_parent and not os.path.lexists(path.parent):
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BagError(f"cannot create bag {path}: {exc.strerror or exc}") from None
    if os.path.lexists(path):
        if path.is_symlink() and not path.exists():
            raise BagError(f"bag {path} exists already (a symlink to {os.readlink(path)}, "
                           "which does not exist); choose a new path")
        raise BagError(f"bag {path} exists already; choose a new path")
    parent = path.parent
    if not parent.is_dir():
        what = "does not exist" if not os.path.lexists(parent) else "is not a directory"
        raise BagError(f"cannot create bag {path}: {parent} {what}")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise BagError(f"cannot create bag {path}: {parent} is not writable")
    if make_parent:  # a real try (root passes every access check; /proc refuses anyway)
        import tempfile

        try:
            os.rmdir(tempfile.mkdtemp(prefix=".xyc_probe_", dir=parent))
        except OSError as exc:
            raise BagError(f"cannot create bag {path}: {exc.strerror or exc}") from None
