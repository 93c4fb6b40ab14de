"""Bags written again record by record by mcap's own writer, for tests that need a bag in
another layout or with some messages changed."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from xy_contour_control.tools.bag_reader import mcap_file

#: ``edit(topic, log_time, data)``: new bytes, None to drop the message, or a list of messages
#: to write in its place (in that order, at its log time; an item ``(topic, bytes)`` goes on
#: that topic's channel instead).
Edit = Callable[[str, int, bytes], Any]


def rewrite(source: Path, target: Path, edit: Edit | None = None, *,
            chunk_size: int = 64 * 1024, compression: str = "none",
            chunked: bool = True) -> Path:
    """Copy the records of the bag ``source`` (a folder or its ``.mcap``) into the MCAP file
    ``target`` (with chunk CRCs), in the layout asked (``compression`` none, lz4 or zstd),
    each message passed through ``edit``."""
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    from mcap.writer import CompressionType, Writer

    kinds = {"lz4": CompressionType.LZ4, "zstd": CompressionType.ZSTD,
             "none": CompressionType.NONE}
    schemas: dict[int, int] = {}
    channels: dict[int, tuple[int, str]] = {}
    by_topic: dict[str, int] = {}
    with open(mcap_file(source), "rb") as src, open(target, "wb") as dst:
        writer = Writer(dst, chunk_size=chunk_size, compression=kinds[compression],
                        use_chunking=chunked)
        writer.start(profile="ros2", library="xyc-tests")
        for record in StreamReader(src).records:
            if isinstance(record, Schema):
                schemas[record.id] = writer.register_schema(record.name, record.encoding,
                                                            record.data)
            elif isinstance(record, Channel):
                channels[record.id] = (writer.register_channel(
                    record.topic, record.message_encoding, schemas[record.schema_id],
                    record.metadata), record.topic)
                by_topic[record.topic] = channels[record.id][0]
            elif isinstance(record, Message):
                channel, topic = channels[record.channel_id]
                data = record.data if edit is None else edit(topic, record.log_time,
                                                             record.data)
                for item in ([] if data is None else data if isinstance(data, list)
                             else [data]):
                    on, payload = ((by_topic[item[0]], item[1]) if isinstance(item, tuple)
                                   else (channel, item))
                    writer.add_message(on, record.log_time, payload, record.publish_time)
        writer.finish()
    return target
