"""The CDR codec of the per-step messages (``xy_interfaces_py.cdr``) against rclpy's own
serialization: rclpy reads what we write, we read what rclpy writes, the fast decoder of a
reader's usual shape gives what the full decoder gives, and no bytes, however damaged, raise
anything but MessageError."""

from __future__ import annotations

import math
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xy_interfaces_py import cdr, contract
from xy_interfaces_py.errors import MessageError

PERIOD = 100_000
SETTINGS = settings(max_examples=200, deadline=None)

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
arrays = st.lists(floats, max_size=5)
texts = st.text(max_size=12).filter(lambda s: "\0" not in s)
names = st.lists(texts, max_size=5)
stamps = st.tuples(st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1))


def same(a: Any, b: Any) -> bool:
    """Float sequences equal bit for bit (NaN included)."""
    a, b = list(a), list(b)
    return len(a) == len(b) and all(
        x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b))


def joint_state(frame: str, stamp: tuple[int, int], name: list[str], p: list[float],
                v: list[float], e: list[float]) -> cdr.JointState:
    return cdr.JointState(cdr.Header(frame, cdr.Time(*stamp)), name, p, v, e)


def check_joint_state(got: Any, want: cdr.JointState) -> None:
    assert (got.header.stamp.sec, got.header.stamp.nanosec) == (want.header.stamp.sec,
                                                                 want.header.stamp.nanosec)
    assert got.header.frame_id == want.header.frame_id
    assert list(got.name) == list(want.name)
    for field in ("position", "velocity", "effort"):
        assert same(getattr(got, field), getattr(want, field)), field


@SETTINGS
@given(frame=texts, stamp=stamps, name=names, p=arrays, v=arrays, e=arrays)
def test_joint_states_both_ways(frame: str, stamp: tuple[int, int], name: list[str],
                                p: list[float], v: list[float], e: list[float]) -> None:
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    view = joint_state(frame, stamp, name, p, v, e)
    ours = cdr.encode(view)
    check_joint_state(deserialize_message(ours, JointState), view)
    theirs = serialize_message(deserialize_message(ours, JointState))
    check_joint_state(cdr.decode_joint_state(theirs), view)
    check_joint_state(cdr.decode_joint_state(ours), view)
    assert cdr.encode_joint_state(deserialize_message(ours, JointState)) == ours


points = st.lists(st.tuples(arrays, arrays, arrays, arrays, stamps), max_size=4)


@SETTINGS
@given(frame=texts, stamp=stamps, name=names, pts=points)
def test_trajectories_both_ways(frame: str, stamp: tuple[int, int], name: list[str],
                                pts: list[Any]) -> None:
    from rclpy.serialization import deserialize_message, serialize_message
    from trajectory_msgs.msg import JointTrajectory

    view = cdr.JointTrajectory(cdr.Header(frame, cdr.Time(*stamp)), name, [
        cdr.JointTrajectoryPoint(p, v, a, e, cdr.Time(*t)) for p, v, a, e, t in pts])
    ours = cdr.encode(view)
    for got in (deserialize_message(ours, JointTrajectory), cdr.decode_joint_trajectory(ours),
                cdr.decode_joint_trajectory(serialize_message(
                    deserialize_message(ours, JointTrajectory)))):
        assert got.header.frame_id == frame and list(got.joint_names) == name
        assert (got.header.stamp.sec, got.header.stamp.nanosec) == stamp
        assert len(got.points) == len(pts)
        for point, (p, v, a, e, t) in zip(got.points, pts):
            assert same(point.positions, p) and same(point.velocities, v)
            assert same(point.accelerations, a) and same(point.effort, e)
            assert (point.time_from_start.sec, point.time_from_start.nanosec) == t


@SETTINGS
@given(stamp=stamps)
def test_clocks_both_ways(stamp: tuple[int, int]) -> None:
    from rclpy.serialization import deserialize_message, serialize_message
    from rosgraph_msgs.msg import Clock

    ours = cdr.encode(cdr.Clock(cdr.Time(*stamp)))
    got = deserialize_message(ours, Clock)
    assert (got.clock.sec, got.clock.nanosec) == stamp
    back = cdr.decode_clock(serialize_message(got))
    assert (back.clock.sec, back.clock.nanosec) == stamp


USUAL = contract.usual_messages("run-7", PERIOD, "M3")


@SETTINGS
@given(topic=st.sampled_from(sorted(USUAL)), step=st.integers(0, 10**6),
       values=st.lists(floats, min_size=96, max_size=96), other=st.booleans())
def test_the_fast_decoder_equals_the_full_one(topic: str, step: int, values: list[float],
                                              other: bool) -> None:
    """A message of the usual shape with any values, or of another run (another shape: the
    full decoder's turn), decodes to what the full decoder reads; and what the contract's
    reader makes of it is the value written."""
    sample = USUAL[topic]
    full = cdr.decode_joint_state if isinstance(sample, cdr.JointState) else \
        cdr.decode_joint_trajectory
    msg = full(cdr.encode(sample))  # a copy of the sample, then new values
    msg.header.stamp.sec, msg.header.stamp.nanosec = contract.stamp_of(step, PERIOD)
    if other:
        msg.header.frame_id = "another-run"
    it = iter(values)
    if isinstance(msg, cdr.JointState):
        for field in ("position", "velocity", "effort"):
            setattr(msg, field, [next(it) for _ in getattr(msg, field)])
    else:
        for p in msg.points:
            for field in ("positions", "velocities", "accelerations", "effort"):
                setattr(p, field, [next(it) for _ in getattr(p, field)])
    data = cdr.encode(msg)
    expected = cdr.Expected(sample)
    if not other:  # the usual shape never reaches the full decoder
        expected.decode = lambda data: pytest.fail("the fast path fell back")
    fast = expected(data)
    slow = full(data)
    assert cdr.encode(fast) == cdr.encode(slow) == data
    assert type(fast) is type(slow)


@pytest.mark.parametrize("topic", sorted(USUAL))
def test_cut_or_damaged_bytes_raise_message_error_only(topic: str) -> None:
    """Every cut of a message (each lacks a field) is a MessageError for both decoders; with
    any byte set to 0xff, each gives a view or a MessageError."""
    sample = USUAL[topic]
    data = cdr.encode(sample)
    full = cdr.decode_joint_state if isinstance(sample, cdr.JointState) else \
        cdr.decode_joint_trajectory
    for decode in (full, cdr.Expected(sample)):
        for cut in range(len(data)):
            with pytest.raises(MessageError):
                decode(data[:cut])
        for i in range(len(data)):
            try:
                decode(data[:i] + b"\xff" + data[i + 1:])
            except MessageError:
                pass


@SETTINGS
@given(data=st.binary(max_size=120))
def test_random_bytes_never_raise_anything_else(data: bytes) -> None:
    for decode in (cdr.decode_joint_state, cdr.decode_joint_trajectory, cdr.decode_clock,
                   *(cdr.Expected(s) for s in USUAL.values())):
        try:
            decode(data)
        except MessageError:
            pass
