"""The recorder's "bag closed" and a run-end marker come on two topics, so a node can hear the
first before the second (a marker lost in a full shared-memory queue is resent at its writer's
next heartbeat). In process, through the node's own subscriptions: a node that hears the bag
closed first waits for the marker and exits with the code of the run's real end (4 for a
trip, 0 for a complete run), its watchdog quiet meanwhile; a marker that never comes ends it
as a fault (4) after ``graph.close_timeout_s``."""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import pytest

from xy_graph.core.phases import Phase
from xy_interfaces_py import contract

RUN = "rorder"
PERIOD = 100_000


@pytest.fixture
def node(ros_context: Any) -> Iterator[Any]:
    from rclpy.parameter import Parameter

    from xy_contour_control.ros.axis_node import AxisNode

    context = ros_context
    made = AxisNode(axis="x", context=context, parameter_overrides=[
        Parameter("graph.run_id", value=RUN), Parameter("graph.timeout_s", value=0.01),
        Parameter("graph.close_timeout_s", value=0.2)])
    made.trigger_configure()
    made.trigger_activate()
    made.run.go(Phase.READY)  # (as after its handshake and the first step)
    made.run.go(Phase.STEPPING)
    made.progress = 40
    yield made
    made.destroy_node()


def deliver(node: Any, topic: str, msg: Any) -> None:
    """``msg`` through the node's subscription of ``topic`` (as the executor would)."""
    (sub,) = [s for s in node.subscriptions if s.topic_name == topic]
    sub.callback(msg)


def bag_closed(node: Any) -> None:
    from xy_interfaces_py.ros import messages

    deliver(node, contract.RECORDER_DONE, messages.text("/tmp/bag", RUN))


def marker(node: Any, status: str) -> None:
    from xy_interfaces_py.ros import messages

    deliver(node, contract.RUN_END, messages.run_end(
        40, PERIOD, status, f"the run ended {status}", 100, RUN, "coupling_node"))


def ticks(node: Any, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        node._tick()  # (the node's 20 ms timer, called here: no executor)
        time.sleep(0.01)


@pytest.mark.parametrize("status, code", [(contract.RUN_TRIPPED, 4),
                                          (contract.RUN_COMPLETE, 0)])
def test_the_bag_closed_before_the_marker_came(node: Any, status: str, code: int) -> None:
    from xy_graph.ros.node import run_exit_code

    bag_closed(node)
    ticks(node, 0.05)  # longer than graph.timeout_s: the watchdog stays quiet
    assert not node.finished and not node.run.over
    marker(node, status)
    assert node.finished and node.run.status == status
    assert run_exit_code([node], None) == code


def test_a_marker_that_never_comes_is_a_fault(node: Any) -> None:
    from xy_graph.ros.node import run_exit_code

    bag_closed(node)
    ticks(node, 0.1)
    assert not node.finished  # (within graph.close_timeout_s it waits)
    ticks(node, 0.2)
    assert node.finished and node.run.status == contract.RUN_ABORTED
    assert "the run's end never reached this node" in node.run.ending.reason
    assert run_exit_code([node], None) == 4


def test_the_marker_then_the_bag_closed_finishes_at_once(node: Any) -> None:
    from xy_graph.ros.node import run_exit_code

    marker(node, contract.RUN_TRIPPED)
    assert not node.finished  # (waits for the bag to close)
    bag_closed(node)
    assert node.finished and run_exit_code([node], None) == 4


class _Acks:
    """A stand-in for the run-end publisher: records the markers and the acknowledgement
    waits asked of it."""

    def __init__(self) -> None:
        self.waits: list[float] = []
        self.sent: list[Any] = []

    def publish(self, msg: Any) -> None:
        self.sent.append(msg)

    def wait_for_all_acked(self, timeout: Any) -> bool:
        self.waits.append(timeout.nanoseconds / 1e9)
        return True


def test_the_exit_waits_for_acknowledged_markers_unless_a_peer_is_lost(node: Any) -> None:
    """Before exiting a node waits (GRACE_S at most) until every reader acknowledged its
    run-end markers; not when the launcher said a process of the run is gone: that reader
    never acknowledges, and the wait would only delay the exit."""
    from xy_graph.ros.node import GRACE_S

    acks = _Acks()
    node.run_end_pub = acks
    assert node.flush_run_end() and acks.waits == [GRACE_S]
    node.on_stop(peer_lost=True)  # (the launcher's lost-peer signal)
    assert node.run.over and len(acks.sent) == 1  # the marker went out
    assert node.flush_run_end() and acks.waits == [GRACE_S]  # and no wait for it
