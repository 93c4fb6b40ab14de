"""A headless client of the Foxglove WebSocket protocol (``websockets``), as Foxglove itself
connects to a live view: the server's subprotocol, ``serverInfo``, ``advertise``, a
``subscribe`` to every channel, then binary frames (opcode 1: message data, subscription id,
log time, payload; opcode 2: time).

Runs on a thread of its own (an asyncio loop); ``stop_after`` ends it once it has that many
messages of ``/xy/state`` (a client that leaves mid-run)."""

from __future__ import annotations

import asyncio
import json
import struct
import threading
from dataclasses import dataclass, field

SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")


@dataclass
class Received:
    server_info: dict = field(default_factory=dict)  # type: ignore[type-arg]
    #: channel id -> the channel as advertised
    channels: dict[int, dict] = field(default_factory=dict)  # type: ignore[type-arg]
    #: topic -> [(log time, payload)] in the order received
    messages: dict[str, list[tuple[int, bytes]]] = field(default_factory=dict)
    times: list[int] = field(default_factory=list)
    closed_by_server: bool = False
    error: str = ""


class Client:
    def __init__(self, url: str, stop_after: int | None = None) -> None:
        self.url, self.stop_after = url, stop_after
        self.received = Received()
        self.subscribed = threading.Event()
        self.thread = threading.Thread(target=lambda: asyncio.run(self._run()), daemon=True)
        self.thread.start()

    def count(self, topic: str) -> int:
        return len(self.received.messages.get(topic, ()))

    async def _run(self) -> None:
        import websockets

        got = self.received
        try:
            async with websockets.connect(self.url, subprotocols=list(SUBPROTOCOLS),
                                          max_size=None) as ws:
                by_subscription: dict[int, str] = {}
                while True:
                    try:
                        frame = await asyncio.wait_for(ws.recv(), 120.0)
                    except websockets.ConnectionClosed:
                        got.closed_by_server = True
                        return
                    if isinstance(frame, str):
                        op = json.loads(frame)
                        if op.get("op") == "serverInfo":
                            got.server_info = op
                        elif op.get("op") == "advertise":
                            new = []
                            for channel in op["channels"]:
                                got.channels[channel["id"]] = channel
                                sub = len(by_subscription) + 1
                                by_subscription[sub] = channel["topic"]
                                new.append({"id": sub, "channelId": channel["id"]})
                            await ws.send(json.dumps({"op": "subscribe",
                                                      "subscriptions": new}))
                            self.subscribed.set()
                        continue
                    if frame[0] == 1:
                        sub, log_time = struct.unpack_from("<IQ", frame, 1)
                        got.messages.setdefault(by_subscription[sub], []).append(
                            (log_time, bytes(frame[13:])))
                        if (self.stop_after is not None
                                and self.count("/xy/state") >= self.stop_after):
                            return  # (leaves: the context manager closes the connection)
                    elif frame[0] == 2:
                        got.times.append(struct.unpack_from("<Q", frame, 1)[0])
        except Exception as exc:  # noqa: BLE001 - the test reads it
            got.error = repr(exc)
        finally:
            self.subscribed.set()
