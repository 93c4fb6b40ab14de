"""Reading a rosbag2 MCAP bag record by record, without rclpy (``mcap`` and
``mcap-ros2-support``), so that a file cut short or damaged still yields what precedes the
damage. Generic: it knows rosbag2's layout, not the project's topics."""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from xy_interfaces_py.errors import BagError, InputError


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


MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass
class Reading:
    """How a read of :func:`records` ended: ``ending`` as :class:`Recorded`'s, ``problem``
    what happened, and where."""

    ending: str = "complete"
    problem: str = ""


def records(file: Path, reading: Reading) -> Iterator[Any]:
    """The records of an MCAP file in file order, chunk CRCs checked, up to its first damage
    (the end of a file cut short, a failed CRC, a record that cannot be parsed or
    decompressed); how it ended goes into ``reading``. BagError for an empty file or one
    that is not MCAP."""
    from mcap.exceptions import EndOfFile, McapError
    from mcap.records import Footer
    from mcap.stream_reader import CRCValidationError, StreamReader

    size = file.stat().st_size
    if size == 0:
        raise BagError(f"{file} is empty (0 bytes): not a bag")
    with open(file, "rb") as stream:
        if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise BagError(f"{file} is not an MCAP file (no MCAP magic at its start)")
        stream.seek(0)
        footer = False
        try:
            for record in StreamReader(stream, validate_crcs=True).records:
                footer = footer or isinstance(record, Footer)
                yield record
        except (EndOfFile, struct.error):  # (a record that runs past the end: struct.error)
            reading.ending, reading.problem = "truncated", f"the file ends early ({size} bytes)"
        except CRCValidationError as exc:
            reading.ending, reading.problem = "corrupt", f"CRC check failed: {exc}"
        except (McapError, KeyError, ValueError, IndexError, UnicodeDecodeError,
                RuntimeError) as exc:  # (RuntimeError: a chunk LZ4 cannot decompress)
            reading.ending, reading.problem = "corrupt", f"unreadable record: {exc!r}"
        if reading.ending == "complete" and not footer:
            reading.ending, reading.problem = "truncated", "the file has no footer"


def read_bag(path: str | Path) -> Recorded:
    """Read every message of a bag (directory or ``.mcap``) record by record, so that a file
    cut short or damaged still yields what precedes the damage. Raises BagError when nothing
    can be read: no such path, not a bag, an empty file, not MCAP."""
    from mcap.records import Channel, Message, Schema
    from mcap_ros2.decoder import DecoderFactory

    file = mcap_file(path)
    out = Recorded(Path(path), {}, {}, {}, size_bytes=file.stat().st_size)
    factory = DecoderFactory()
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    decoders: dict[int, Any] = {}
    reading = Reading()
    try:
        for record in records(file, reading):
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
    except (KeyError, ValueError, IndexError, UnicodeDecodeError, RuntimeError) as exc:
        reading.ending, reading.problem = "corrupt", f"unreadable record: {exc!r}"
    out.ending, out.problem = reading.ending, reading.problem
    return out
