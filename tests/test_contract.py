"""The contract owns each message both ways: what a publisher writes, every reader reads back
(rclpy messages and plain attribute objects alike); the by-stamp join; the graph table."""

from __future__ import annotations

from types import SimpleNamespace as NS

import pytest
from hypothesis import given
from hypothesis import strategies as st

from xy_interfaces_py import contract, stepping
from xy_interfaces_py.contract import AxisTruth, Reference
from xy_interfaces_py.errors import InputError
from xy_interfaces_py.stepping import StepJoin
from xy_interfaces_py.topology import GRAPH, PLANT, RECORDER

PERIOD = 100_000
finite = st.floats(-1e3, 1e3, allow_nan=False)


@given(st.integers(0, 10**7), finite, finite)
def test_state_round_trip(step: int, x: float, y: float) -> None:
    from xy_interfaces_py.ros import messages

    msg = contract.write_state(messages.joint_state(contract.AXES), step, PERIOD, (x, y))
    assert contract.read_state(msg, PERIOD) == (step, (x, y))
    assert list(msg.name) == ["x", "y"]


@given(st.integers(0, 10**6), st.lists(finite, min_size=10, max_size=10))
def test_truth_command_compensation_round_trip(step: int, v: list[float]) -> None:
    from xy_interfaces_py.ros import messages

    x, y = AxisTruth(*v[:5]), AxisTruth(*v[5:])
    truth = contract.write_truth(messages.joint_state(contract.TRUTH_NAMES), step, PERIOD, x, y)
    assert contract.read_truth(truth, PERIOD) == (step, x, y)
    command = contract.write_command(messages.joint_state(contract.command_names("y", "M3")),
                                     step, PERIOD, v[0], (v[1], v[2], v[3]))
    assert contract.read_command(command, PERIOD) == (step, v[0], (v[1], v[2], v[3]))
    comp = contract.write_compensation(messages.trajectory(contract.COMPENSATION_NAMES, 1),
                                       step, PERIOD, v[0], (v[1], v[2], v[3]),
                                       (v[4], v[5], v[6]))
    assert contract.read_compensation(comp, PERIOD) == (step, v[0], (v[1], v[2], v[3]),
                                                        (v[4], v[5], v[6]))


def test_reference_windows_shrink_and_grow() -> None:
    from xy_interfaces_py.ros import messages

    msg = messages.trajectory(contract.AXES)
    new_point = lambda i: messages.trajectory_point(i, PERIOD)  # noqa: E731
    refs = [Reference(*(float(i * 6 + j) for j in range(6))) for i in range(16)]
    contract.write_reference(msg, 32, PERIOD, refs, new_point)
    assert contract.read_reference(msg, PERIOD) == (32, refs)
    assert msg.points[3].time_from_start.nanosec == 3 * PERIOD
    contract.write_reference(msg, 48, PERIOD, refs[:5], new_point)
    assert contract.read_reference(msg, PERIOD) == (48, refs[:5])
    assert refs[2].axis(1) == (refs[2].y, refs[2].vy, refs[2].ay)


def test_readers_work_on_plain_decoded_objects() -> None:
    """What mcap-ros2-support decodes has attributes, not rclpy types: the same readers."""
    stamp = NS(sec=1, nanosec=200_000)
    state = NS(header=NS(stamp=stamp), position=[1e-3, 2e-3])
    assert contract.read_state(state, PERIOD) == (10_002, (1e-3, 2e-3))
    marker = NS(status=[NS(message="done", values=[NS(key="status", value="complete"),
                                                  NS(key="steps", value="40")])])
    assert contract.read_run_end(marker) == contract.RunEnd("complete", "done", 40)
    with pytest.raises(InputError, match="not on the"):
        contract.read_state(NS(header=NS(stamp=NS(sec=0, nanosec=5)), position=[0, 0]), PERIOD)


def test_stamp_of_serialized_bytes() -> None:
    from rclpy.serialization import serialize_message

    from xy_interfaces_py.ros import messages

    msg = contract.write_clock(messages.clock(), 123_456, PERIOD)
    assert contract.stamp_ns(serialize_message(msg)) == 123_456 * PERIOD
    assert contract.read_clock(msg, PERIOD) == 123_456


def test_step_join_hands_out_steps_in_order_whatever_the_arrival() -> None:
    join = StepJoin(("state", "reference"), ahead={"state": 1})
    assert join.put("reference", 1, "r1") is None and join.put("state", 1, "s1") is None
    assert not join.ready()  # step 0 first
    assert join.put("state", 0, "s0") is None and join.put("reference", 0, "r0") is None
    assert join.pop() == (0, ("s0", "r0")) and join.pop() == (1, ("s1", "r1"))
    assert join.put("state", 0, "late repeat") == stepping.CONSUMED and join.held() == 0
    assert not join.ready()


def test_step_join_refuses_what_the_protocol_cannot_use() -> None:
    """A second value for a step, one too far ahead, one already used: refused, never
    handed out; the first value of the step stays."""
    join = StepJoin(("state", "reference"), ahead={"state": 0})
    assert join.put("state", 0, "s0") is None
    assert join.put("state", 0, "forged") == stepping.DUPLICATE
    assert join.put("state", 5, "ahead") == stepping.AHEAD
    assert join.put("reference", 500, "far ahead is fine here") is None
    assert join.put("reference", 0, "r0") is None
    assert join.pop() == (0, ("s0", "r0"))
    assert join.put("reference", 0, "again") == stepping.CONSUMED


@pytest.mark.parametrize("ahead", [0, 1, 7])
@pytest.mark.parametrize("first", [0, 3])
def test_step_join_bounds_are_exact(ahead: int, first: int) -> None:
    """At its look-ahead bound a value is taken, one past it refused; the step before the
    next one is consumed; as the join advances, the bound moves with it; an input without a
    bound takes any step ahead."""
    join = StepJoin(("a", "b"), first_step=first, ahead={"a": ahead})
    assert join.next_step == first
    assert join.put("a", first + ahead + 1, "one past") == stepping.AHEAD
    assert join.put("a", first + ahead, "at the bound") is None
    assert join.put("a", first - 1, "before") == stepping.CONSUMED
    if ahead:
        assert join.put("a", first, "a") is None
    assert not join.ready()
    assert join.put("b", first + 10**6, "far") is None and join.put("b", first, "b") is None
    assert join.ready() and join.held() == 2 + (ahead > 0) + 1
    assert join.pop() == (first, ("a" if ahead else "at the bound", "b"))
    assert join.next_step == first + 1 and not join.ready()
    assert join.put("a", first + ahead + 2, "one past again") == stepping.AHEAD
    assert join.put("a", first + ahead + 1, "at the new bound") is None
    assert join.put("a", first, "consumed") == stepping.CONSUMED


def test_one_table_of_the_graph() -> None:
    names = [n.name for n in GRAPH]
    assert names[0] == RECORDER and names[-1] == PLANT and len(set(names)) == len(names)
    axis_y = next(n for n in GRAPH if n.name == "axis_y")
    assert axis_y.ros_arguments() == ("-p", "axis:='y'", "-r", "__node:=axis_y")


def test_run_end_and_text_round_trip() -> None:
    from xy_interfaces_py.ros import messages

    for status, level in ((contract.RUN_COMPLETE, b"\x00"), (contract.RUN_ABORTED, b"\x02")):
        marker = messages.run_end(12, PERIOD, status, "why", 40)
        assert contract.read_run_end(marker) == contract.RunEnd(status, "why", 40)
        assert marker.status[0].level == level and contract.header_step(marker, PERIOD) == 12
    assert contract.read_text(messages.text("axis_x")) == "axis_x"
    assert contract.read_tagged(messages.text("axis_x", "r1234")) == ("r1234", "axis_x")
    assert contract.read_tagged(messages.text("untagged")) == (None, "untagged")


def test_the_run_identity_travels_in_every_header() -> None:
    from rclpy.serialization import serialize_message

    from xy_interfaces_py.ros import messages

    state = contract.write_state(messages.joint_state(contract.AXES, "r42"), 7, PERIOD,
                                 (1.0, 2.0))
    assert contract.run_of(state) == "r42"
    assert contract.frame_id_of(serialize_message(state)) == "r42"
    ack = contract.write_ack(messages.ack("r42"), 9, PERIOD)
    assert contract.run_of(ack) == "r42" and contract.read_ack(ack, PERIOD) == 9
    marker = messages.run_end(3, PERIOD, contract.RUN_ABORTED, "why", 10, "r42")
    assert contract.frame_id_of(serialize_message(marker)) == "r42"
    assert contract.frame_id_of(b"\x00\x01\x00\x00") is None


@pytest.mark.parametrize("build, words", [
    (lambda m: contract.write_state(m.joint_state(contract.AXES), 1, PERIOD, (1.0,)),
     "position holds 1 values, not 2"),
    (lambda m: contract.write_command(m.joint_state(("x",)), 1, PERIOD, 1.0, ()),  # type: ignore[arg-type]
     "effort holds 1 values, not 4"),
])
def test_readers_refuse_wrong_field_lengths(build, words: str) -> None:  # type: ignore[no-untyped-def]
    from xy_interfaces_py.errors import MessageError
    from xy_interfaces_py.ros import messages

    msg = build(messages)
    read = contract.read_state if "position" in words else contract.read_command
    with pytest.raises(MessageError, match=words):
        read(msg, PERIOD)


def test_stamps_before_zero_or_off_the_grid_are_refused() -> None:
    from xy_interfaces_py.errors import MessageError

    with pytest.raises(MessageError, match="before step 0"):
        contract.step_of(-1, 0, PERIOD)
    with pytest.raises(MessageError, match="not on the"):
        contract.step_of(0, PERIOD + 1, PERIOD)
