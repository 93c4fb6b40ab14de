"""The per-step messages as CDR bytes, without rclpy's message objects (no rclpy import).

rclpy turns every message it takes into nested Python objects (a JointState builds a Header,
two Times and the lists, each through generated ``__init__`` and property setters, 16 us a
state message here) and walks them again to publish (7 us). The lockstep nodes exchange six
such messages a step; measured with ``benchmarks/bench_floor.py``, message objects instead of
bytes cost a third of the lockstep's rate (709 instead of 1,114 steps/s across processes,
1,649 instead of 2,721 in one process). So the nodes
publish bytes (rclpy's ``publish`` of ``bytes``) and subscribe raw, and this module encodes
and decodes the three message types of the per-step topics:

- ``sensor_msgs/msg/JointState``, ``trajectory_msgs/msg/JointTrajectory`` and
  ``rosgraph_msgs/msg/Clock`` in plain CDR (XCDR1) as ROS 2 writes them: the encapsulation
  header (``00 01`` little-endian, ``00 00`` big-endian; decoding takes either), then the
  fields in order, each primitive aligned to its size counted from the end of that header, a
  string as a uint32 length (with the NUL), the characters and the NUL, a sequence as a
  uint32 count and its elements (doubles aligned to 8 only when there is one: what Fast CDR
  writes). Padding is written as zeros (rclpy leaves whatever was in its buffer there and
  adds up to 12 bytes after the message; decoding ignores both).
- The message *views* (:class:`JointState`, :class:`JointTrajectory`, ...) carry the field
  names of the ROS messages, so the readers and writers of :mod:`xy_interfaces_py.contract`
  work on them and on rclpy's objects alike: one description of the field layout.

Decoding a malformed message (cut short, a count beyond its bytes, an unknown encapsulation)
raises :class:`~xy_interfaces_py.errors.MessageError`, never ``struct.error``. The equality of
both encodings with rclpy's is tested in ``tests/test_cdr.py`` (rclpy decodes ours, we decode
rclpy's, over generated messages).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

from .errors import MessageError

LITTLE = b"\x00\x01\x00\x00"
_ORDER = {b"\x00\x01": "<", b"\x00\x03": "<", b"\x00\x00": ">", b"\x00\x02": ">"}


class Time:
    __slots__ = ("sec", "nanosec")

    def __init__(self, sec: int = 0, nanosec: int = 0) -> None:
        self.sec, self.nanosec = sec, nanosec


class Header:
    __slots__ = ("stamp", "frame_id")

    def __init__(self, frame_id: str = "", stamp: Time | None = None) -> None:
        self.stamp = stamp if stamp is not None else Time()
        self.frame_id = frame_id


class Clock:
    """``rosgraph_msgs/msg/Clock``."""

    __slots__ = ("clock",)

    def __init__(self, clock: Time | None = None) -> None:
        self.clock = clock if clock is not None else Time()


class JointState:
    """``sensor_msgs/msg/JointState``."""

    __slots__ = ("header", "name", "position", "velocity", "effort")

    def __init__(self, header: Header | None = None, name: Sequence[str] = (),
                 position: Sequence[float] = (), velocity: Sequence[float] = (),
                 effort: Sequence[float] = ()) -> None:
        self.header = header if header is not None else Header()
        self.name, self.position, self.velocity, self.effort = name, position, velocity, effort


class JointTrajectoryPoint:
    """``trajectory_msgs/msg/JointTrajectoryPoint`` (``time_from_start`` a :class:`Time`:
    a Duration has the same two fields)."""

    __slots__ = ("positions", "velocities", "accelerations", "effort", "time_from_start")

    def __init__(self, positions: Sequence[float] = (), velocities: Sequence[float] = (),
                 accelerations: Sequence[float] = (), effort: Sequence[float] = (),
                 time_from_start: Time | None = None) -> None:
        self.positions, self.velocities = positions, velocities
        self.accelerations, self.effort = accelerations, effort
        self.time_from_start = time_from_start if time_from_start is not None else Time()


class JointTrajectory:
    """``trajectory_msgs/msg/JointTrajectory``."""

    __slots__ = ("header", "joint_names", "points")

    def __init__(self, header: Header | None = None, joint_names: Sequence[str] = (),
                 points: list[JointTrajectoryPoint] | None = None) -> None:
        self.header = header if header is not None else Header()
        self.joint_names = joint_names
        self.points = points if points is not None else []


# --- encoding ------------------------------------------------------------------------------------

class _Layout:
    """A struct format for one shape of message, built field by field with CDR alignment;
    it notes where the stamp and the doubles are (offsets from the message's start) for
    :class:`Expected`."""

    def __init__(self) -> None:
        self.parts = ["<4s"]
        self.at = 0  # offset from the end of the encapsulation header
        #: (offset, size, struct code, slot) of every field that changes between messages
        self.variables: list[tuple[int, int, str, Any]] = []
        #: (offset, size) of the padding (a writer may leave anything there)
        self.pads: list[tuple[int, int]] = []

    def _align(self, size: int) -> None:
        pad = -self.at % size
        if pad:
            self.parts.append(f"{pad}x")
            self.pads.append((self.at + 4, pad))
            self.at += pad

    def u32(self, code: str = "I") -> None:
        self._align(4)
        self.parts.append(code)
        self.at += 4

    def stamp(self) -> None:
        self._align(4)
        self.variables.append((self.at + 4, 8, "iI", "stamp"))
        self.parts.append("iI")
        self.at += 8

    def string(self, length: int) -> None:
        """A string of ``length`` bytes (without its NUL): the length field, then the bytes
        and the NUL (``s`` pads with NULs)."""
        self.u32()
        self.parts.append(f"{length + 1}s")
        self.at += length + 1

    def doubles(self, count: int, slot: Any) -> None:
        self.u32()
        if count:
            self._align(8)
            self.variables.append((self.at + 4, 8 * count, f"{count}d", slot))
            self.parts.append(f"{count}d")
            self.at += 8 * count

    def done(self) -> struct.Struct:
        return struct.Struct("".join(self.parts))


def _strings(out: list[Any], layout: _Layout | None, texts: Sequence[str]) -> None:
    out.append(len(texts))
    if layout is not None:
        layout.u32()
    for text in texts:
        data = text.encode("utf-8")
        out.append(len(data) + 1)
        out.append(data)
        if layout is not None:
            layout.string(len(data))


def _frame(out: list[Any], layout: _Layout | None, frame_id: str) -> None:
    frame = frame_id.encode("utf-8")
    out += (len(frame) + 1, frame)
    if layout is not None:
        layout.string(len(frame))


def _doubles(out: list[Any], layout: _Layout | None, values: Sequence[float],
             slot: Any) -> None:
    out.append(len(values))
    out += values
    if layout is not None:
        layout.doubles(len(values), slot)


# Each message type in three parts: the key of its shape, the fields fixed by that shape
# (frame id and names, after the stamp) and the rest (the sequences).

def _key_joint_state(msg: Any) -> tuple[Any, ...]:
    return (msg.header.frame_id, tuple(msg.name), len(msg.position), len(msg.velocity),
            len(msg.effort))


def _fixed(names: str) -> Any:
    """The fixed part of a message whose names are the field ``names``: frame id, names."""
    def fixed(msg: Any, layout: _Layout | None) -> list[Any]:
        out: list[Any] = []
        _frame(out, layout, msg.header.frame_id)
        _strings(out, layout, getattr(msg, names))
        return out
    return fixed


def _rest_joint_state(msg: Any, layout: _Layout | None) -> list[Any]:
    out: list[Any] = []
    _doubles(out, layout, msg.position, 0)
    _doubles(out, layout, msg.velocity, 1)
    _doubles(out, layout, msg.effort, 2)
    return out


def _key_joint_trajectory(msg: Any) -> tuple[Any, ...]:
    return (msg.header.frame_id, tuple(msg.joint_names),
            *[n for p in msg.points for n in (len(p.positions), len(p.velocities),
                                              len(p.accelerations), len(p.effort))])


def _rest_joint_trajectory(msg: Any, layout: _Layout | None) -> list[Any]:
    points = msg.points
    out: list[Any] = [len(points)]
    if layout is not None:
        layout.u32()
    for i, p in enumerate(points):
        _doubles(out, layout, p.positions, (i, 0))
        _doubles(out, layout, p.velocities, (i, 1))
        _doubles(out, layout, p.accelerations, (i, 2))
        _doubles(out, layout, p.effort, (i, 3))
        t = p.time_from_start
        out += (t.sec, t.nanosec)
        if layout is not None:
            layout.u32("i")
            layout.u32()
    return out


def _nothing(msg: Any, layout: _Layout | None) -> list[Any]:
    return []


def _plan(parts: Any, msg: Any) -> tuple[_Layout, list[Any]]:
    """The layout of ``msg``'s shape and the values that pack it."""
    fixed, rest, stamp_of = parts
    layout = _Layout()
    layout.stamp()
    stamp = stamp_of(msg)
    values = [LITTLE, stamp.sec, stamp.nanosec, *fixed(msg, layout), *rest(msg, layout)]
    return layout, values


def _encoder(parts: Any, key_of: Any) -> Any:
    fixed, rest, stamp_of = parts
    shapes: dict[tuple[Any, ...], tuple[struct.Struct, list[Any]]] = {}

    def encode(msg: Any) -> bytes:
        key = key_of(msg)
        known = shapes.get(key)
        if known is None:
            layout, values = _plan(parts, msg)
            shapes[key] = (layout.done(), fixed(msg, None))
            return shapes[key][0].pack(*values)
        shape, constant = known
        stamp = stamp_of(msg)
        return shape.pack(LITTLE, stamp.sec, stamp.nanosec, *constant, *rest(msg, None))
    return encode


_PARTS: dict[type, Any] = {
    JointState: (_fixed("name"), _rest_joint_state, lambda msg: msg.header.stamp),
    JointTrajectory: (_fixed("joint_names"), _rest_joint_trajectory,
                      lambda msg: msg.header.stamp),
    Clock: (_nothing, _nothing, lambda msg: msg.clock),
}


#: Each encoder keeps one struct per shape of message (frame id, names and sequence lengths:
#: the layout); a node's messages have one or two shapes.
encode_joint_state = _encoder(_PARTS[JointState], _key_joint_state)
encode_joint_state.__doc__ = "The CDR bytes of a JointState (a view or an rclpy message)."
encode_joint_trajectory = _encoder(_PARTS[JointTrajectory], _key_joint_trajectory)
encode_joint_trajectory.__doc__ = ("The CDR bytes of a JointTrajectory (a view or an rclpy "
                                   "message).")
encode_clock = _encoder(_PARTS[Clock], lambda msg: ())


# --- decoding ------------------------------------------------------------------------------------

class _Reader:
    """Reads CDR fields in order off ``data``; MessageError when the bytes run out."""

    __slots__ = ("data", "at", "order", "size")

    def __init__(self, data: bytes | memoryview) -> None:
        if len(data) < 4:
            raise MessageError("message too short to hold a CDR header")
        order = _ORDER.get(bytes(data[0:2]))
        if order is None:
            raise MessageError(f"unknown CDR encapsulation {bytes(data[0:2]).hex()}")
        self.data, self.at, self.order, self.size = data, 4, order, len(data)

    def _take(self, code: str, size: int, count: int = 1) -> tuple[Any, ...]:
        at = self.at + (-(self.at - 4) % size)
        end = at + size * count
        if end > self.size:
            raise MessageError(f"message cut short: {self.size} bytes, a field ends at {end}")
        self.at = end
        return struct.unpack_from(f"{self.order}{count}{code}", self.data, at)

    def u32(self) -> int:
        value: int = self._take("I", 4)[0]
        return value

    def time(self) -> Time:
        at = self.at + (-(self.at - 4) % 4)
        if at + 8 > self.size:
            raise MessageError(f"message cut short: {self.size} bytes, a stamp ends at "
                               f"{at + 8}")
        self.at = at + 8
        return Time(*struct.unpack_from(self.order + "iI", self.data, at))

    def string(self) -> str:
        length = self.u32()
        end = self.at + length
        if length == 0 or end > self.size:
            raise MessageError(f"a string of {length} bytes does not fit in the message")
        text = bytes(self.data[self.at:end - 1]).decode("utf-8", "replace")
        self.at = end
        return text

    def count(self, element: int) -> int:
        n = self.u32()
        if n * element > self.size - self.at:
            raise MessageError(f"a sequence of {n} elements does not fit in the message")
        return n

    def strings(self) -> list[str]:
        return [self.string() for _ in range(self.count(5))]

    def doubles(self) -> tuple[float, ...]:
        n = self.count(8)
        return self._take("d", 8, n) if n else ()

    def header(self) -> Header:
        stamp = self.time()
        return Header(self.string(), stamp)


def decode_joint_state(data: bytes | memoryview) -> JointState:
    r = _Reader(data)
    header = r.header()
    return JointState(header, r.strings(), r.doubles(), r.doubles(), r.doubles())


def decode_joint_trajectory(data: bytes | memoryview) -> JointTrajectory:
    r = _Reader(data)
    header = r.header()
    names = r.strings()
    points = [JointTrajectoryPoint(r.doubles(), r.doubles(), r.doubles(), r.doubles(),
                                   r.time())
              for _ in range(r.count(24))]
    return JointTrajectory(header, names, points)


def decode_clock(data: bytes | memoryview) -> Clock:
    return Clock(_Reader(data).time())


#: View class -> (ROS type name, encode, decode) of the types this module handles.
_TYPES: dict[type, tuple[str, Any, Any]] = {
    JointState: ("sensor_msgs/msg/JointState", encode_joint_state, decode_joint_state),
    JointTrajectory: ("trajectory_msgs/msg/JointTrajectory", encode_joint_trajectory,
                      decode_joint_trajectory),
    Clock: ("rosgraph_msgs/msg/Clock", encode_clock, decode_clock),
}
#: ROS type name -> (encode, decode).
CODECS = {name: (enc, dec) for name, enc, dec in _TYPES.values()}


def encode(msg: Any) -> bytes:
    """The CDR bytes of a view (:class:`JointState`, :class:`JointTrajectory`,
    :class:`Clock`)."""
    data: bytes = _TYPES[type(msg)][1](msg)
    return data


class Expected:
    """Decoding of a topic's messages for a reader that knows their usual shape: ``sample``
    (a view of that shape: frame id, names, sequence lengths, ``time_from_start``). A message
    of that shape is read with one ``struct`` call and a comparison of its constant bytes
    (2 us here instead of the full decoder's 9); any other (another run's, a malformed one)
    goes through the full decoder, so the result is always that of ``decode``."""

    def __init__(self, sample: Any) -> None:
        kind = type(sample)
        self.decode = _TYPES[kind][2]
        layout, values = _plan(_PARTS[kind], sample)
        template = layout.done().pack(*values)
        parts = ["<"]
        self.constants: list[tuple[int, bytes]] = []
        self.slots: list[tuple[Any, int, int]] = []
        at, index = 0, 0
        for offset, size, code, slot in layout.variables:
            if offset > at:
                parts.append(f"{offset - at}s")
                self.constants.append((index, template[at:offset]))
                index += 1
            parts.append(code)
            count = 2 if code == "iI" else int(code[:-1])
            self.slots.append((slot, index, index + count))
            index += count
            at = offset + size
        if len(template) > at:
            parts.append(f"{len(template) - at}s")
            self.constants.append((index, template[at:]))
        self.struct = struct.Struct("".join(parts))
        self.size = len(template)
        self.kind = kind
        self.frame_id = sample.header.frame_id
        self.names: tuple[str, ...] = ()
        self.times: list[Time] = []
        if kind is JointState:
            self.names = tuple(sample.name)
        elif kind is JointTrajectory:
            self.names = tuple(sample.joint_names)
            self.times = [p.time_from_start for p in sample.points]

    def __call__(self, data: bytes | memoryview) -> Any:
        if len(data) < self.size:
            return self.decode(data)
        values = self.struct.unpack_from(data)
        for index, constant in self.constants:
            if values[index] != constant:
                return self.decode(data)
        fields: dict[Any, Any] = {slot: values[a:b] for slot, a, b in self.slots}
        sec, nanosec = fields["stamp"]
        header = Header(self.frame_id, Time(sec, nanosec))
        if self.kind is JointState:
            return JointState(header, self.names, fields.get(0, ()), fields.get(1, ()),
                              fields.get(2, ()))
        if self.kind is JointTrajectory:
            return JointTrajectory(header, self.names, [
                JointTrajectoryPoint(fields.get((i, 0), ()), fields.get((i, 1), ()),
                                     fields.get((i, 2), ()), fields.get((i, 3), ()), t)
                for i, t in enumerate(self.times)])
        return Clock(header.stamp)



class Fixed:
    """The byte layout of one shape of message (``sample``, a view as for :class:`Expected`)
    for reading many messages at once with numpy (a bag's): a message of at least
    :attr:`size` bytes is of that shape when its bytes at :attr:`compare` equal
    :attr:`template`'s (the encapsulation, frame id, names, sequence lengths and
    ``time_from_start``; not the stamp, the doubles or the padding), and then its stamp is
    at bytes 4-11 and its doubles at :attr:`fields`. Any other goes through the full
    decoder."""

    def __init__(self, sample: Any) -> None:
        import numpy as np

        kind = type(sample)
        layout, values = _plan(_PARTS[kind], sample)
        template = layout.done().pack(*values)
        self.size = len(template)
        self.template = np.frombuffer(template, dtype=np.uint8)
        keep = np.ones(self.size, dtype=bool)
        for offset, size, _, _ in layout.variables:
            keep[offset:offset + size] = False
        for offset, size in layout.pads:
            keep[offset:offset + size] = False
        self.compare = np.flatnonzero(keep)
        #: slot (as :class:`Expected`'s: 0-2 a JointState's sequences, ``(point, 0-3)`` a
        #: JointTrajectory's) -> (offset, count of doubles)
        self.fields: dict[Any, tuple[int, int]] = {
            slot: (offset, size // 8) for offset, size, _, slot in layout.variables
            if slot != "stamp"}


# --- views the nodes fill and publish ------------------------------------------------------------

def joint_state(names: Sequence[str], run_id: str = "") -> JointState:
    """A JointState view of the run ``run_id`` with fixed names (state, truth, commands)."""
    return JointState(Header(run_id), tuple(names))


def trajectory(names: Sequence[str], points: int = 0, run_id: str = "") -> JointTrajectory:
    """A JointTrajectory view of the run ``run_id`` with ``points`` empty points."""
    return JointTrajectory(Header(run_id), tuple(names),
                           [JointTrajectoryPoint() for _ in range(points)])


def trajectory_point(index: int, period_ns: int) -> JointTrajectoryPoint:
    """Point ``index`` of a windowed reference: ``time_from_start = index * period_ns``."""
    return JointTrajectoryPoint(time_from_start=Time(*divmod(index * period_ns,
                                                               1_000_000_000)))
