"""A lifecycle request or its answer lost on the wire (DDS can drop either while a service's
two ends have not matched each other both ways): the launcher asks the node for its state
once no answer came within ``ANSWER_S``, and goes on at once instead of waiting out
``graph.startup_timeout_s`` (seen once in a benchmark: "coupling_node did not configure
within 60 s" with the node alive and answering its shutdown). In process: a node of the
test's own offers ``/<name>/change_state`` and ``/<name>/get_state`` by hand and drops what
the test tells it to; the launcher's own manager talks to it."""

from __future__ import annotations

import re
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest

from xy_interfaces_py.topology import GRAPH

pytestmark = pytest.mark.slow

NAME = GRAPH[1].name  # (a node of the graph: the manager has clients for those only)
DEADLINE_S = 20.0  # (the hard deadline of each call: a hang fails the test)


class FakeNode:
    """A lifecycle of three states served by hand: ``unconfigured -> inactive -> active``;
    ``lose``: which requests (1, 2, ...) it drops unanswered, untaken (``request``) or
    taken (``answer``); ``refuse``: it refuses every configure."""

    def __init__(self, domain: int, lose: tuple[int, ...] = (), what: str = "answer",
                 refuse: bool = False) -> None:
        import rclpy
        from lifecycle_msgs.srv import ChangeState, GetState
        from rclpy.executors import SingleThreadedExecutor

        self.context = rclpy.Context()
        rclpy.init(args=[], context=self.context, domain_id=domain)
        self.node = rclpy.create_node(NAME, context=self.context,
                                      start_parameter_services=False)
        self.state, self.requests, self.lose, self.what = "unconfigured", 0, lose, what
        self.refuse = refuse
        self.change = self.node.create_service(ChangeState, f"/{NAME}/change_state",
                                               self._change)
        self.node.create_service(GetState, f"/{NAME}/get_state", self._get)
        sent = self.change.send_response

        def send(response: Any, header: Any) -> None:
            if self.requests in self.lose:
                return  # (lost on the wire, or never had)
            sent(response, header)

        self.change.send_response = send  # type: ignore[method-assign]
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _change(self, request: Any, response: Any) -> Any:
        self.requests += 1
        if self.requests in self.lose and self.what == "request":
            return None  # (never had it: no transition, and no answer either)
        moves = {("configure", "unconfigured"): "inactive", ("activate", "inactive"): "active"}
        target = moves.get((request.transition.label, self.state))
        response.success = target is not None and not (
            self.refuse and request.transition.label == "configure")
        if response.success:
            self.state = target
        return response

    def _get(self, request: Any, response: Any) -> Any:
        response.current_state.label = self.state
        return response

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.thread.join(5.0)


class OneProcess:
    """What ``change_all`` asks of the run's processes: the fake node is alive."""

    def alive(self) -> list[str]:
        return [NAME]

    def failed(self) -> None:
        return None


@pytest.fixture
def manager(domain_id: int) -> Iterator[Any]:
    from xy_graph.ros.launcher import _Manager

    made = _Manager(domain_id, "answers")
    yield made
    made.close()


def change(manager: Any, label: str, deadline_s: float = DEADLINE_S) -> tuple[bool, float]:
    started = time.monotonic()
    result = manager.change_all(label, OneProcess(), started + deadline_s, [NAME])
    return result[NAME], time.monotonic() - started


@pytest.mark.parametrize("what", ["answer", "request"])
def test_a_lost_lifecycle_answer_or_request_is_caught_by_the_nodes_state(
        manager: Any, domain_id: int, what: str) -> None:
    from xy_graph.ros.launcher import ANSWER_S

    fake = FakeNode(domain_id, lose=(1,), what=what)
    try:
        ok, took = change(manager, "configure")
        assert ok and fake.state == "inactive", (what, fake.state)
        # an answer lost: the state shows the transition taken, nothing asked twice; a
        # request lost: the state shows it never came, and it is asked again once
        assert fake.requests == (1 if what == "answer" else 2)
        assert ANSWER_S <= took < DEADLINE_S / 2, took
        ok, _ = change(manager, "activate")  # (the next one as usual)
        assert ok and fake.state == "active" and fake.requests == (2 if what == "answer"
                                                                   else 3)
    finally:
        fake.close()


def test_a_refusal_is_a_refusal_whether_or_not_its_answer_came(manager: Any,
                                                               domain_id: int) -> None:
    fake = FakeNode(domain_id, refuse=True)
    try:
        ok, took = change(manager, "configure")
        assert not ok and fake.state == "unconfigured" and fake.requests == 1
        fake.lose = (2,)  # (the refusal's answer lost: it looks like a request lost, so
        ok, took = change(manager, "configure")  # it is asked again, refused again, and the
        # state judges the second answer: refused)
        assert not ok and fake.state == "unconfigured" and fake.requests == 3
        assert took < DEADLINE_S / 2, took
    finally:
        fake.close()


def test_a_node_that_never_takes_its_request_is_named_with_where_it_was(
        manager: Any, domain_id: int) -> None:
    """Every request lost: asked again at each of its states until the deadline, then
    False, with what the line naming it says."""
    fake = FakeNode(domain_id, lose=tuple(range(1, 100)), what="request")
    try:
        ok, took = change(manager, "configure", deadline_s=5.0)
        assert not ok and fake.state == "unconfigured" and fake.requests >= 2
        assert 5.0 <= took < DEADLINE_S, took
        # (a request sent last may reach the node only after the call returned)
        found = re.fullmatch(r"(\d+) request\(s\) unanswered, its state 'unconfigured'",
                             manager.waiting[NAME])
        assert found and 2 <= fake.requests <= int(found.group(1)), manager.waiting
    finally:
        fake.close()
