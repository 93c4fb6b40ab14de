"""The live view: the recorder serves what it records to Foxglove, as it records it.

A Foxglove WebSocket server (foxglove-sdk, on 127.0.0.1 only) with one channel per recorded
topic: its ``ros2msg`` schema (the bag's own text) and ``cdr`` encoding, every message the
bag gets with the same bytes, logged at the same log time (the message's sim-time stamp),
and the time capability, so that Foxglove's timeline follows sim time (the newest ``/clock``
stamp, broadcast at the recorder's ticks). A client that comes or goes changes nothing in
the bag: the server only reads the bytes the recorder has written. Open it in Foxglove with
"Open connection" -> "Foxglove WebSocket" -> ``ws://127.0.0.1:PORT``, and the layout this
project ships (:func:`xy_contour_control.tools.layout.layout_path`).

Why foxglove-sdk: it is Foxglove's own implementation of its WebSocket protocol (a Rust
server on threads of its own: logging a message without a subscriber costs about a
microsecond in the recorder's thread).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from xy_interfaces_py.errors import InputError

#: Where the server listens (never anything but loopback).
HOST = "127.0.0.1"


class LiveView:
    """A Foxglove WebSocket server on :data:`HOST`:``port`` (0: a free one, :attr:`port`)
    with a channel per topic of ``schemas`` (topic -> message type, schema encoding, schema
    text). InputError (exit 3) if the port cannot be had."""

    def __init__(self, port: int, schemas: Mapping[str, tuple[str, str, str]]) -> None:
        try:
            import foxglove
            from foxglove import Channel, Context, Schema
            from foxglove.websocket import Capability
        except ImportError:
            raise InputError("the live view needs foxglove-sdk (pip install "
                             "foxglove-sdk==0.30.3, as requirements.txt has it)") from None
        self._context = Context()
        try:
            self.server = foxglove.start_server(name="xy-contour", host=HOST, port=port,
                                                capabilities=[Capability.Time],
                                                context=self._context)
        except RuntimeError as exc:
            why = str(exc).removeprefix("FoxgloveError: ")
            raise InputError(f"live view: cannot serve on {HOST}:{port}: {why}") from None
        self.port = int(self.server.port)
        self._channels: dict[str, Any] = {
            topic: Channel(topic, schema=Schema(name=msgtype, encoding=encoding,
                                                data=text.encode()),
                           message_encoding="cdr", context=self._context)
            for topic, (msgtype, encoding, text) in schemas.items()}
        #: topic -> the channel's own log (bytes, log time, sink: None for every client),
        #: for the recorder to call per message without a layer between (about 0.15 us)
        self.loggers = {topic: channel.base.log for topic, channel in self._channels.items()}
        self._time = -1
        self.closed = False

    @property
    def url(self) -> str:
        return f"ws://{HOST}:{self.port}"

    def time(self, stamp_ns: int) -> None:
        """Move the clients' timeline to ``stamp_ns`` (sim time), if it moved."""
        if stamp_ns > self._time and not self.closed:
            self._time = stamp_ns
            self.server.broadcast_time(stamp_ns)

    def close(self) -> None:
        """Stop the server (its clients see the connection close)."""
        if not self.closed:
            self.closed = True
            self.server.stop()
