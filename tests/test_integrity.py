"""The message-integrity gate of a node, in process, before and once it steps: a message of
another run is never used (before the first step it ends the run as "the domain is in use",
once stepping as a foreign writer), a message of this run that the protocol cannot use is
rejected and counted (the run goes on up to ``graph.max_rejected``), a good one is taken.
Each through the node's subscription as the graph delivers it (CDR bytes) and through its
typed callback."""

from __future__ import annotations

from typing import Any

import pytest

from xy_graph.core.phases import Phase
from xy_interfaces_py import contract
from xy_interfaces_py.contract import Reference

RUN = "rintegrity"
PERIOD = 100_000


@pytest.fixture
def context(ros_context: Any) -> Any:
    return ros_context


def axis_node(context: Any, max_rejected: int = 3) -> Any:
    from rclpy.parameter import Parameter

    from xy_contour_control.ros.axis_node import AxisNode

    node = AxisNode(axis="x", context=context, parameter_overrides=[
        Parameter("graph.run_id", value=RUN), Parameter("graph.max_rejected",
                                                        value=max_rejected)])
    node.trigger_configure()
    return node


def state(run: str, step: int, x: float = 0.0, y: float = 0.0) -> Any:
    from xy_interfaces_py.ros import messages

    return contract.write_state(messages.joint_state(contract.AXES, run), step, PERIOD, (x, y))


def reference(run: str, step: int, count: int = 4) -> Any:
    from xy_interfaces_py.ros import messages

    return contract.write_reference(
        messages.trajectory(contract.AXES, 0, run), step, PERIOD,
        [Reference(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)] * count,
        lambda i: messages.trajectory_point(i, PERIOD))


def compensation(run: str, step: int) -> Any:
    from xy_interfaces_py.ros import messages

    return contract.write_compensation(messages.trajectory(("x", "y", "eps"), 1, run), step,
                                       PERIOD, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def raw(node: Any, topic: str) -> Any:
    """The callback of the node's subscription of ``topic`` (it takes CDR bytes)."""
    from rclpy.serialization import serialize_message

    (sub,) = [s for s in node.subscriptions if s.topic_name == topic]
    return lambda msg: sub.callback(serialize_message(msg))


def step_once(node: Any, deliver: Any) -> None:
    """Give the axis node every input of step 0 once it announced itself: it computes step 0
    (it is now stepping)."""
    node.run.go(Phase.READY)  # (as after its handshake)
    deliver(contract.REFERENCE, reference(RUN, 0))
    deliver(contract.COMPENSATION, compensation(RUN, 0))
    deliver(contract.STATE, state(RUN, 0))
    assert node.progress == 1 and node.run.stepping and node.run_status is None


def typed(node: Any) -> Any:
    calls = {contract.STATE: node.on_state, contract.REFERENCE: node.on_ref,
             contract.COMPENSATION: node.on_comp}
    return lambda topic, msg: calls[topic](msg)


def as_bytes(node: Any) -> Any:
    return lambda topic, msg: raw(node, topic)(msg)


@pytest.mark.parametrize("path", ["bytes", "typed"])
@pytest.mark.parametrize("topic", [contract.STATE, contract.REFERENCE, contract.COMPENSATION])
def test_another_runs_message_once_stepping_ends_the_run_unused(context: Any, path: str,
                                                                topic: str) -> None:
    node = axis_node(context)
    try:
        deliver = as_bytes(node) if path == "bytes" else typed(node)
        step_once(node, deliver)
        held = node.inputs.held()
        message = {contract.STATE: state, contract.REFERENCE: reference,
                   contract.COMPENSATION: compensation}[topic]("other-run", 1)
        deliver(topic, message)
        assert node.inputs.held() == held  # never put where a step would use it
        assert node.run_status == contract.RUN_ABORTED
        assert f"foreign writer on {topic}: a message of run 'other-run'" in str(
            node.failure), node.failure
        assert node.progress == 1 and node.rejected == {}
    finally:
        node.destroy_node()


@pytest.mark.parametrize("path", ["bytes", "typed"])
def test_another_runs_message_before_stepping_refuses_the_domain(context: Any,
                                                                 path: str) -> None:
    node = axis_node(context)
    try:
        deliver = as_bytes(node) if path == "bytes" else typed(node)
        deliver(contract.STATE, state("other-run", 0))
        assert node.inputs.held() == 0 and node.run_status == contract.RUN_ABORTED
        assert "is in use by another run (a message of run 'other-run' on /xy/state" in str(
            node.failure), node.failure
    finally:
        node.destroy_node()


@pytest.mark.parametrize("path", ["bytes", "typed"])
def test_unusable_messages_of_the_run_are_rejected_and_counted_up_to_the_limit(
        context: Any, path: str) -> None:
    """A step already used, a second state for a step, one too far ahead, one off the grid:
    each rejected with its reason and counted; the third is still within
    ``graph.max_rejected`` = 3, the fifth is past it and ends the run."""
    node = axis_node(context)
    try:
        deliver = as_bytes(node) if path == "bytes" else typed(node)
        step_once(node, deliver)
        deliver(contract.STATE, state(RUN, 1, 1e-6))
        held = node.inputs.held()
        bad = [state(RUN, 0), state(RUN, 1, 2e-6), state(RUN, 2)]
        for count, msg in enumerate(bad, 1):
            deliver(contract.STATE, msg)
            assert node.rejected == {contract.STATE: count} and node.run_status is None
            assert node.inputs.held() == held
        off_grid = state(RUN, 1)
        off_grid.header.stamp.nanosec += 7
        deliver(contract.STATE, off_grid)
        assert node.rejected == {contract.STATE: 4} and node.run_status == contract.RUN_ABORTED
        assert "4 message(s) rejected (limit 3)" in str(node.failure)
        assert "not on the 100000 ns step grid" in str(node.failure), node.failure
        assert node.progress == 1
    finally:
        node.destroy_node()


@pytest.mark.parametrize("path", ["bytes", "typed"])
def test_a_reference_window_stops_at_its_first_refused_value(context: Any, path: str) -> None:
    """A window of references repeated (its steps already held): refused at its first value,
    counted once for the message, the rest of it not looked at; what was held is kept."""
    node = axis_node(context)
    try:
        deliver = as_bytes(node) if path == "bytes" else typed(node)
        step_once(node, deliver)
        deliver(contract.REFERENCE, reference(RUN, 4, count=8))  # (step 0 held 0-3)
        assert node.rejected == {}
        held = node.inputs.held()
        deliver(contract.REFERENCE, reference(RUN, 4, count=8))
        assert node.rejected == {contract.REFERENCE: 1} and node.run_status is None
        assert node.inputs.held() == held
    finally:
        node.destroy_node()


@pytest.mark.parametrize("path", ["bytes", "typed"])
def test_a_step_is_computed_on_whichever_of_its_inputs_comes_last(context: Any,
                                                                   path: str) -> None:
    """Step 0's reference, compensation and state in every order: nothing is computed on the
    first two, step 0 on the last (a reference window that completes a step computes it as
    a state does)."""
    import itertools

    for order in itertools.permutations((contract.REFERENCE, contract.COMPENSATION,
                                         contract.STATE)):
        node = axis_node(context)
        try:
            deliver = as_bytes(node) if path == "bytes" else typed(node)
            node.run.go(Phase.READY)
            made = {contract.REFERENCE: reference(RUN, 0), contract.STATE: state(RUN, 0),
                    contract.COMPENSATION: compensation(RUN, 0)}
            for topic in order[:2]:
                deliver(topic, made[topic])
                assert node.progress == 0, order
            deliver(order[2], made[order[2]])
            assert node.progress == 1 and node.run.stepping, order
        finally:
            node.destroy_node()


@pytest.mark.parametrize("path", ["bytes", "typed"])
def test_nothing_is_taken_before_configure_or_once_the_run_ended(context: Any,
                                                                 path: str) -> None:
    """A message of the run before the node is configured, or after its run ended, is not
    taken: nothing held, nothing rejected, nothing raised."""
    from rclpy.parameter import Parameter

    from xy_contour_control.ros.axis_node import AxisNode

    fresh = AxisNode(axis="x", context=context, parameter_overrides=[
        Parameter("graph.run_id", value=RUN)])
    try:
        assert fresh.run is None
        assert fresh.take(contract.STATE, state(RUN, 0), contract.read_state) is None
    finally:
        fresh.destroy_node()
    node = axis_node(context)
    try:
        deliver = as_bytes(node) if path == "bytes" else typed(node)
        step_once(node, deliver)
        node.run.end("aborted", "a test ends it", 1, 0.0)
        held = node.inputs.held()
        deliver(contract.REFERENCE, reference(RUN, 4))
        deliver(contract.STATE, state(RUN, 1))
        deliver(contract.COMPENSATION, compensation(RUN, 1))
        assert node.inputs.held() == held and node.rejected == {} and node.progress == 1
    finally:
        node.destroy_node()
