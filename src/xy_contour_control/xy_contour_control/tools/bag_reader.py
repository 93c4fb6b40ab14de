"""Reading a rosbag2 MCAP bag record by record, without rclpy (``mcap`` and
``mcap-ros2-support``), so that a file cut short or damaged still yields what precedes the
damage. Generic: it knows rosbag2's layout, not the project's topics."""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from mcap.exceptions import EndOfFile as EndOfFileError
from numpy.typing import NDArray

from xy_interfaces_py.errors import BagError, InputError
from xy_interfaces_py.kernels import compiled, kernel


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

        from xy_interfaces_py.reading import load_yaml, read_text

        try:
            info = load_yaml(read_text(meta, "bag metadata file"), str(meta))[
                "rosbag2_bagfile_information"]
            files = info.get("relative_file_paths") or []
        except InputError as exc:
            raise BagError(str(exc)) from None
        except (yaml.YAMLError, KeyError, TypeError, AttributeError, UnicodeDecodeError,
                OSError):
            raise BagError(f"{meta} is not a rosbag2 metadata file") from None
        if files:
            name = files[0] if isinstance(files, list) else files
            if not isinstance(name, str) or not (path / name).is_file():
                raise BagError(f"{meta} names {name!r} as the bag's file, which is not a file "
                               f"in {path}")
            return path / name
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
    #: Topics read in bulk (``read_bag``'s ``columns``): not in :attr:`messages`.
    columns: dict[str, Any] = field(default_factory=dict)

    def count(self, topic: str) -> int:
        """How many messages of ``topic`` the bag holds (up to its first damage)."""
        bulk = self.columns.get(topic)
        return len(self.messages.get(topic, ())) + (bulk.count if bulk is not None else 0)


MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass
class Reading:
    """How a read of :func:`records` ended: ``ending`` as :class:`Recorded`'s, ``problem``
    what happened, and where."""

    ending: str = "complete"
    problem: str = ""


@dataclass
class Block:
    """The message records of one chunk (or one message outside chunks), in file order:
    per message its channel id, log time, and where its data lies in :attr:`data` (the
    decompressed chunk)."""

    data: bytes
    channel: NDArray[np.int64]
    log_time: NDArray[np.int64]
    offset: NDArray[np.int64]
    length: NDArray[np.int64]

    def __len__(self) -> int:
        return len(self.channel)

    def message(self, i: int) -> bytes:
        """The data of message ``i``."""
        start = int(self.offset[i])
        return self.data[start:start + int(self.length[i])]


_MESSAGE, _SCHEMA, _CHANNEL = 0x05, 0x03, 0x04


def _block(data: bytes, messages: list[tuple[int, int, int, int]]) -> Block:
    table = np.asarray(messages, dtype=np.int64).reshape(-1, 4)
    return Block(data, table[:, 0], table[:, 1], table[:, 2], table[:, 3])


@kernel
def chunk_records(data: Any, out: Any) -> int:
    """Walk the records of a decompressed chunk (``data``, ``uint8``): per record, into a
    row of ``out`` (``int64``, at least ``len(data) // 9 + 1`` rows): its opcode, where its
    body starts, its length, and for a Message its channel id and log time. Returns how many
    records there are, or -1 if they do not parse (a record running past the end, a length
    of 4 GiB or more, a Message shorter than its header). Runs compiled
    (:func:`~xy_interfaces_py.kernels.compiled`) or as Python."""
    at = 0
    n = 0
    size = len(data)
    while at < size:
        if at + 9 > size:
            return -1
        if data[at + 5] != 0 or data[at + 6] != 0 or data[at + 7] != 0 or data[at + 8] != 0:
            return -1
        length = (int(data[at + 1]) | (int(data[at + 2]) << 8) | (int(data[at + 3]) << 16)
                  | (int(data[at + 4]) << 24))
        body = at + 9
        if length > size - body:
            return -1
        opcode = int(data[at])
        out[n, 0] = opcode
        out[n, 1] = body
        out[n, 2] = length
        if opcode == 5:
            if length < 22:
                return -1
            out[n, 3] = int(data[body]) | (int(data[body + 1]) << 8)
            top = int(data[body + 13])  # (the top byte signed: an int64 either way)
            log_time = (top - 256 if top >= 128 else top) << 56
            for i in range(7):
                log_time |= int(data[body + 6 + i]) << (8 * i)
            out[n, 4] = log_time
        n += 1
        at = body + length
    return n


def _chunk(chunk: Any, fast: bool) -> Iterator[Any]:
    """The records of a chunk: its schemas and channels as mcap records, its messages as
    :class:`Block` runs between them. The uncompressed CRC is checked as mcap checks it; a
    chunk whose records do not parse is handed to mcap's reader, whose error ends the read
    as it always has."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, Schema
    from mcap.stream_reader import CRCValidationError, breakup_chunk, get_chunk_data_stream

    if chunk.compression == "lz4":
        import lz4.frame

        data: bytes = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "":
        data = chunk.data
    else:
        stream, length = get_chunk_data_stream(chunk, validate_crc=True)
        data = stream.read(length)
    if chunk.uncompressed_crc != 0:
        crc = zlib.crc32(data)
        if crc != chunk.uncompressed_crc:
            raise CRCValidationError(expected=chunk.uncompressed_crc, actual=crc, record=chunk)
    table = np.empty((len(data) // 9 + 1, 5), dtype=np.int64)
    # compiled for the scorer (which loads numba for the metrics anyway); interpreted for the
    # other readers, which then need no numba (its import and a kernel: about 140 MB)
    walk = compiled(chunk_records) if fast else chunk_records
    n = walk(np.frombuffer(data, dtype=np.uint8), table)
    if n < 0:  # (what mcap makes of it: its exception, or its records where it reads them)
        yield from _as_blocks(breakup_chunk(chunk, validate_crc=True))
        return
    table = table[:n]
    opcode = table[:, 0]
    out: list[Any] = []
    try:
        start = 0
        for i in np.flatnonzero((opcode == _SCHEMA) | (opcode == _CHANNEL)).tolist():
            out.append(_messages(data, table[start:i]))
            body, length = int(table[i, 1]), int(table[i, 2])
            record = ReadDataStream(BytesIO(data[body:body + length]))
            out.append((Schema if opcode[i] == _SCHEMA else Channel).read(record))
            start = i + 1
        out.append(_messages(data, table[start:]))
    except (struct.error, EndOfFileError, UnicodeDecodeError):
        out = list(_as_blocks(breakup_chunk(chunk, validate_crc=True)))
    yield from (record for record in out if not isinstance(record, Block) or len(record))


def _as_blocks(found: list[Any]) -> Iterator[Any]:
    """mcap's records, each Message as a :class:`Block` of one."""
    from mcap.records import Message

    for record in found:
        yield (_block(record.data, [(record.channel_id, record.log_time, 0, len(record.data))])
               if isinstance(record, Message) else record)


def _messages(data: bytes, table: NDArray[np.int64]) -> Block:
    """The Block of the Message records among ``table``'s rows (:func:`chunk_records`)."""
    table = table[table[:, 0] == _MESSAGE]
    return Block(data, table[:, 3], table[:, 4], table[:, 1] + 22, table[:, 2] - 22)


def records(file: Path, reading: Reading) -> Iterator[Any]:
    """The records of an MCAP file in file order, chunk CRCs checked, up to its first damage
    (the end of a file cut short, a failed CRC, a record that cannot be parsed or
    decompressed); how it ended goes into ``reading``. BagError for an empty file or one
    that is not MCAP."""
    from mcap.records import Message

    for record in scan(file, reading):
        if isinstance(record, Block):
            for i in range(len(record)):
                yield Message(channel_id=int(record.channel[i]),
                              log_time=int(record.log_time[i]), data=record.message(i),
                              publish_time=int(record.log_time[i]), sequence=0)
        else:
            yield record


def _stream_reader(stream: Any) -> Any:
    """mcap's StreamReader (CRCs checked, chunks whole). A bag holds a MessageIndex record per
    channel after every chunk, one entry per message, which the library parses two fields a
    call (half the reading time of a bag); no reader here uses them, so with the mcap
    version pinned (:data:`~xy_contour_control.ros.bag_writer.LEAN_FOR_MCAP`) they are read
    as the library reads them, the same bytes through the same stream (CRC and end of file
    alike), in one call, their entries not kept."""
    from mcap.opcode import Opcode
    from mcap.records import MessageIndex
    from mcap.stream_reader import StreamReader

    from ..ros.bag_writer import lean_writes

    class Reader(StreamReader):
        def _read_record(self, opcode: int, length: int) -> Any:
            if opcode != Opcode.MESSAGE_INDEX:
                return super()._read_record(opcode, length)
            data = self._stream
            channel_id = data.read2()
            records_length = data.read4()
            whole = -(-records_length // 16) * 16  # (the library reads 16 bytes at a time)
            if whole and len(data.read(whole)) < whole:
                raise struct.error("a message index runs past the end of the file")
            return MessageIndex(channel_id, [])

    kind = Reader if lean_writes() else StreamReader
    return kind(stream, validate_crcs=True, emit_chunks=True)


def scan(file: Path, reading: Reading, fast: bool = False) -> Iterator[Any]:
    """The records of an MCAP file in file order as :func:`records` gives them, but the
    messages of a chunk as :class:`Block` runs (numpy columns over the decompressed chunk,
    no object per message): the fast path of every reader."""
    from mcap.exceptions import EndOfFile, McapError
    from mcap.records import Chunk, Footer
    from mcap.stream_reader import CRCValidationError

    size = file.stat().st_size
    if size == 0:
        raise BagError(f"{file} is empty (0 bytes): not a bag")
    with open(file, "rb") as stream:
        if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise BagError(f"{file} is not an MCAP file (no MCAP magic at its start)")
        stream.seek(0)
        footer = False
        try:
            for record in _stream_reader(stream).records:
                footer = footer or isinstance(record, Footer)
                if isinstance(record, Chunk):
                    yield from _chunk(record, fast)
                else:
                    yield from _as_blocks([record])
        except (EndOfFile, struct.error):  # (a record that runs past the end: struct.error)
            reading.ending, reading.problem = "truncated", f"the file ends early ({size} bytes)"
        except CRCValidationError as exc:
            reading.ending, reading.problem = "corrupt", f"CRC check failed: {exc}"
        except (McapError, KeyError, ValueError, IndexError, UnicodeDecodeError,
                RuntimeError) as exc:  # (RuntimeError: a chunk LZ4 cannot decompress)
            reading.ending, reading.problem = "corrupt", f"unreadable record: {exc!r}"
        except (OverflowError, MemoryError):  # (a damaged length asks for an impossible read:
            # a bit flipped in a chunk's data length, seen in the bit-flip test)
            reading.ending, reading.problem = "corrupt", \
                "unreadable record: a length beyond anything the file holds"
        if reading.ending == "complete" and not footer:
            reading.ending, reading.problem = "truncated", "the file has no footer"


class Columns(Protocol):
    """What :func:`read_bag` hands a topic's messages to instead of decoding each: it takes
    the messages of a shape it reads in bulk from a :class:`Block` and is given the others
    decoded, all with their index in the file's order."""

    count: int

    def matches(self, block: Block, rows: NDArray[np.int64], channel: int,
                type_name: str) -> NDArray[np.bool_]:
        """Which messages ``rows`` of ``block`` (all of ``channel``) it takes in bulk."""

    def take(self, block: Block, rows: NDArray[np.int64], index: NDArray[np.int64]) -> None:
        """Take messages ``rows`` of ``block`` (of one channel; ``index``: file order)."""

    def add(self, index: int, message: Any) -> None:
        """Take one decoded message (``index``: file order)."""


#: What mcap-ros2-support's decoder raises for a message its schema does not describe (a
#: field running past the message's end is a ``struct.error``).
UNDECODABLE = (KeyError, ValueError, IndexError, UnicodeDecodeError, RuntimeError, struct.error)


def read_bag(path: str | Path, columns: Callable[[str], Columns | None] | None = None
             ) -> Recorded:
    """Read every message of a bag (directory or ``.mcap``) record by record, so that a file
    cut short or damaged still yields what precedes the damage. Raises BagError when nothing
    can be read: no such path, not a bag, an empty file, not MCAP.

    ``columns`` (topic -> a :class:`Columns`, or None) takes a topic's messages in bulk
    instead: they are in :attr:`Recorded.columns`, not in :attr:`Recorded.messages` (and
    their log times are not kept). Whatever the bulk reader takes, the verdict is the one of
    decoding every message: a message it does not take is decoded in file order, and the
    first that cannot be ends the read there for every topic."""
    from mcap.records import Channel, Schema
    from mcap_ros2.decoder import DecoderFactory

    file = mcap_file(path)
    out = Recorded(Path(path), {}, {}, {}, size_bytes=file.stat().st_size)
    factory = DecoderFactory()
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    decoders: dict[int, Any] = {}
    bulk: dict[int, Columns | None] = {}
    reading = Reading()
    index = 0

    def decoder_of(channel_id: int) -> Any:
        if channel_id not in decoders:
            channel = channels[channel_id]
            decoders[channel_id] = factory.decoder_for(channel.message_encoding,
                                                       schemas.get(channel.schema_id))
            if decoders[channel_id] is None:
                raise BagError(f"{file}: no decoder for {channel.topic}")
        return decoders[channel_id]

    try:
        for record in scan(file, reading, fast=columns is not None):
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
                out.types[record.topic] = schemas[record.schema_id].name \
                    if record.schema_id in schemas else ""
                collector = columns(record.topic) if columns is not None else None
                if collector is not None:
                    collector = out.columns.setdefault(record.topic, collector)
                bulk[record.id] = collector
            elif isinstance(record, Block):
                index = _read_block(record, index, out, channels, bulk, decoder_of)
    except UNDECODABLE as exc:
        reading.ending, reading.problem = "corrupt", f"unreadable record: {exc!r}"
    out.ending, out.problem = reading.ending, reading.problem
    return out


def _read_block(block: Block, index: int, out: Recorded, channels: dict[int, Any],
                bulk: dict[int, Columns | None], decoder_of: Callable[[int], Any]) -> int:
    """Read one :class:`Block` into ``out`` (its first message has file index ``index``);
    the next file index. A message that cannot be decoded raises after everything before
    it in the block was taken."""
    taken: list[tuple[Columns, NDArray[np.int64]]] = []
    one_by_one = np.zeros(len(block), dtype=bool)
    for channel_id in np.unique(block.channel).tolist():
        rows = np.flatnonzero(block.channel == channel_id)
        collector = bulk.get(channel_id)
        if collector is None:
            one_by_one[rows] = True
            continue
        fast = collector.matches(block, rows, channel_id,
                                 out.types.get(channels[channel_id].topic, ""))
        one_by_one[rows[~fast]] = True
        taken.append((collector, rows[fast]))
    failure: Exception | None = None
    end = len(block)
    decoded: list[tuple[int, Any]] = []
    for i in np.flatnonzero(one_by_one).tolist():
        try:
            decoded.append((i, decoder_of(int(block.channel[i]))(block.message(i))))
        except UNDECODABLE as exc:
            failure, end = exc, i
            break
    for collector, rows in taken:
        rows = rows[rows < end]
        collector.take(block, rows, index + rows)
        collector.count += len(rows)
    for i, message in decoded:
        channel_id = int(block.channel[i])
        collector = bulk.get(channel_id)
        if collector is not None:
            collector.add(index + i, message)
            collector.count += 1
        else:
            topic = channels[channel_id].topic
            out.messages.setdefault(topic, []).append(message)
            out.log_times.setdefault(topic, []).append(int(block.log_time[i]))
    if failure is not None:
        raise failure
    return index + len(block)
