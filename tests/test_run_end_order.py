"""The recorder's "bag closed" and a run-end marker come on two topics, so a node can hear the
first before the second (a marker lost in a full shared-memory queue is resent at its writer's
next heartbeat). In process, through the node's own subscriptions: a node that hears the bag
closed first waits for the marker and exits with the code of the run's real end (4 for a
trip, 0 for a complete run), its watchdog quiet meanwhile; a marker that never comes ends it
as a fault (4) after ``graph.close_timeout_s``."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from xy_graph.core.phases import Phase
from xy_interfaces_py import contract

from .tools.stops import domain_free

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
    made.peer_lost = False  # (a test may mark it: its DDS entities go with it all the same,
    made.destroy_node()     # this test's process goes on and would leave its shared memory)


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
    node.peer_lost = True  # the launcher's lost-peer signal (as spin_nodes takes it)
    node.on_stop(peer_lost=True)
    assert node.run.over and len(acks.sent) == 1  # the marker went out
    assert node.flush_run_end() and acks.waits == [GRACE_S]  # and no wait for it


def test_a_node_waits_for_the_bag_while_the_recorder_still_records(node: Any,
                                                                  ros_context: Any) -> None:
    """Once the run ended, a node waits for the bag ``graph.close_timeout_s`` (0.2 s here)
    from the recorder's last acknowledgement, not from the run end: a recorder that drains
    a backlog (one that was frozen, or starved of the CPU) keeps its peers, and with them
    the writers that still hold what it has to receive; silent, it is given up on."""
    import rclpy
    from rclpy.serialization import serialize_message

    from xy_interfaces_py.ros import messages

    recorder = rclpy.create_node("recorder_stand_in", context=ros_context)
    recorder.create_publisher(messages.message_type(contract.RECORDER_DONE),
                              contract.RECORDER_DONE, messages.qos_for(contract.RECORDER_DONE))
    try:
        until = time.monotonic() + 2.0
        while not node.count_publishers(contract.RECORDER_DONE) and time.monotonic() < until:
            time.sleep(0.01)
        marker(node, contract.RUN_ABORTED)
        ack = serialize_message(contract.write_ack(messages.ack(RUN), 40, PERIOD))
        other = serialize_message(contract.write_ack(messages.ack("another"), 40, PERIOD))
        for _ in range(6):  # 0.6 s of a recorder that records (0.1 s apart)
            deliver(node, contract.RECORDER_ACK, ack)
            ticks(node, 0.1)
            assert not node.finished
        for _ in range(3):  # another run's recorder is no sign of this one
            deliver(node, contract.RECORDER_ACK, other)
            ticks(node, 0.1)
        assert node.finished and node.run.status == contract.RUN_ABORTED
    finally:
        recorder.destroy_node()


def test_an_aborted_runs_bag_waits_for_every_stepping_nodes_marker(ros_context: Any,
                                                                    tmp_path: Any) -> None:
    """A recorder that was frozen calls an aborted run drained only once every stepping
    node's marker (its own or a follow-up saying where it stood) is in and the steps they
    name: what it missed comes back at its writers' heartbeats, a follow-up too. Once the
    launcher said a process is gone (its marker will never come), the markers in are all;
    and for a recorder that ran all along (a dead peer without a launcher) as before."""
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message

    from xy_contour_control.ros.recorder_node import PUBLISHED, RecorderNode
    from xy_interfaces_py.ros import messages
    from xy_interfaces_py.topology import PLANT

    recorder = RecorderNode(bag_path=str(tmp_path / "bag"), progress=False,
                            context=ros_context,
                            parameter_overrides=[Parameter("graph.run_id", value=RUN)])
    try:
        from rclpy.lifecycle import TransitionCallbackReturn

        assert recorder.trigger_configure() == TransitionCallbackReturn.SUCCESS

        def end(node: str, progress: int) -> None:
            recorder.note_end(serialize_message(messages.run_end(
                progress, recorder.experiment.period_ns, contract.RUN_ABORTED, "why",
                recorder.experiment.steps, RUN, node)))

        end("trajectory_node", 30)  # the one that ended the run steps nothing recorded here
        for topic in recorder.last_step:
            recorder.last_step[topic] = 41
        assert recorder.drained()  # (a recorder that ran all along: the markers in)
        recorder._last_tick_at -= 2.0  # its ticks: it did not run for 2 s
        recorder.on_tick()
        assert recorder.was_frozen
        assert not recorder.drained()
        for name in sorted(set(PUBLISHED) - {PLANT}):
            end(name, 41)  # (at 41: it published step 40 of its topics)
            assert not recorder.drained(), name
        end(PLANT, 41)  # (the plant's state and clock of step 41 too)
        assert recorder.drained()
        recorder.last_step[contract.CLOCK] = 40  # a step a marker names is not in
        assert not recorder.drained()
        recorder.last_step[contract.CLOCK] = 41
        recorder.marked.clear()
        assert not recorder.drained()
        recorder.on_stop(peer_lost=True)  # the launcher: a process of the run is gone
        assert recorder.drained()
    finally:
        recorder.destroy_node()


def test_a_node_leaves_its_participant_to_the_process_end_after_a_lost_peer(
        ros_context: Any) -> None:
    """``destroy_node`` frees the node's entities and its state machine (it holds the node's
    handle, and with it the DDS participant) unless the launcher said a process of the run
    is gone: Fast DDS's deletions after a SIGKILLed peer crashed or hung, and the process's
    end frees them then (``leave``)."""
    from rclpy.parameter import Parameter

    from xy_contour_control.ros.axis_node import AxisNode

    class Machine:
        calls = 0

        def destroy_when_not_in_use(self) -> None:
            self.calls += 1

    for lost, freed in ((False, 1), (True, 0)):
        made = AxisNode(axis="x", context=ros_context,
                        parameter_overrides=[Parameter("graph.run_id", value=RUN)])
        real, made._state_machine = made._state_machine, Machine()
        made.peer_lost = lost
        assert made.may_delete_participant is not lost
        services = len(list(made.services))  # (its lifecycle services)
        assert services
        made.destroy_node()
        assert made._state_machine.calls == freed, lost
        assert len(list(made.services)) == (services if lost else 0), lost
        if lost:
            made.peer_lost = False
            made.destroy_node()  # (this test's process goes on)
        real.destroy_when_not_in_use()


def test_a_process_end_that_hangs_with_the_gil_held_is_bounded(tmp_path: Any,
                                                               domain_id: int) -> None:
    """The participant's deletion hung once keeping the GIL (no Python timer can fire then):
    ``main_for`` bounds the process's end in the C library, and the process ends with the
    code of its run all the same, its threads' stacks in its log. Here a refusal (exit 2)
    and an rclpy shutdown that sleeps in C with the GIL held."""
    import os
    import subprocess
    import sys

    script = tmp_path / "hangs.py"
    script.write_text(
        "import ctypes, rclpy\n"
        "from xy_graph.ros import node\n"
        "from xy_interfaces_py.errors import ConfigError\n"
        "node.DELETE_S = 0.3\n"
        "rclpy.try_shutdown = lambda: ctypes.PyDLL(None).sleep(60)\n"
        "def refused():\n"
        "    raise ConfigError('graph.run_id', 'a name', '!')\n"
        "raise SystemExit(node.main_for(refused, ['hangs']))\n")
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
           "ROS_DOMAIN_ID": str(domain_id)}
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          env=env, timeout=30)  # (the hard deadline: the sleep is 60 s)
    assert done.returncode == 2, done.stderr
    assert "hangs: error:" in done.stderr, done.stderr
    assert "Timeout" in done.stderr and "in <lambda>" in done.stderr, done.stderr
    assert "Traceback" not in done.stderr, done.stderr


def test_an_exit_bound_left_in_time_ends_nothing(tmp_path: Any) -> None:
    """Leaving the bounded block in time disarms it: the process goes on past the bound and
    ends with its own code, no stacks written; a bound that is not positive is refused."""
    import subprocess
    import sys

    from xy_graph.core.exit_bound import ExitBound

    script = tmp_path / "in_time.py"
    script.write_text(
        "import time\n"
        "from xy_graph.core.exit_bound import ExitBound\n"
        "with ExitBound(0.2, 9) as bound:\n"
        "    assert bound.exact\n"
        "time.sleep(0.6)\n"
        "raise SystemExit(3)\n")
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=30)
    assert done.returncode == 3, done.stderr
    assert "Timeout" not in done.stderr, done.stderr
    with pytest.raises(ValueError):
        ExitBound(0.0, 1)


def _launcher_end(tmp_path: Any, domain: int, raised: str | None, closes: str) -> tuple[
        Any, Any]:
    """A launcher's end in a process of its own: ``raised`` on the way out (None: none),
    its close ``closes`` (a statement); the run left a file in ``/dev/shm``. Returns the
    finished process and the file."""
    import os
    import subprocess
    import sys

    left = Path("/dev/shm") / f"fastrtps_xyctest{os.getpid()}_{domain}"
    left.write_bytes(b"")
    body = "    raise " + raised + "\n" if raised else "    pass\n"
    script = tmp_path / "launcher_end.py"
    script.write_text(
        "import ctypes\n"
        "from xy_graph.core import domains\n"
        "from xy_graph.ros import launcher, node\n"
        "node.DELETE_S = 0.3\n"
        f"lease = domains.lease({domain})\n"
        "def close():\n"
        f"    {closes}\n"
        "try:\n" + body +
        "finally:\n"
        f"    launcher.close_bounded(close, True, lease, [{left.name!r}])\n")
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=30)  # (the hard deadline: a hanging close sleeps 60 s)
    return done, left


@pytest.mark.parametrize(("error", "code"), [
    ("launcher.RunFailed('aborted', 'plant', 'peer lost', 4)", 4),
    ("KeyboardInterrupt()", 130),
    (None, 0),
])
def test_a_launcher_whose_participant_deletion_hangs_ends_with_the_runs_code(
        tmp_path: Any, domain_id: int, error: str | None, code: int) -> None:
    """The launcher's own participant is deleted by the same call that hung in a node: as
    the program of its process (``xyc graph``) its close is bounded too and the process ends
    with the code of how the run ended: the error on its way out, 130 for an interruption,
    0 for none. What the run left in ``/dev/shm`` is removed all the same, by the reaper
    that stood by, before the domain is free again."""
    done, left = _launcher_end(tmp_path, domain_id, error, "ctypes.PyDLL(None).sleep(60)")
    try:
        assert done.returncode == code, done.stderr
        assert "Timeout" in done.stderr and "in close" in done.stderr, done.stderr
        assert domain_free(domain_id, within_s=10.0), "the reaper kept the domain"
        assert not left.exists(), "the run's files outlived the launcher's bounded end"
    finally:
        left.unlink(missing_ok=True)


def test_a_launcher_that_closes_in_time_dismisses_its_reaper(tmp_path: Any,
                                                             domain_id: int) -> None:
    """A close in time: the reaper that stood by ends unused before the process does (the
    domain is free as the process exits; the launcher removes the run's files itself)."""
    done, left = _launcher_end(tmp_path, domain_id, None, "pass")
    try:
        assert done.returncode == 0 and "Timeout" not in done.stderr, done.stderr
        assert domain_free(domain_id, within_s=0.0), "the reaper outlived the launcher"
        assert left.exists(), "the reaper ran though the launcher closed in time"
    finally:
        left.unlink(missing_ok=True)


def test_the_launchers_lost_peer_signal_marks_every_node_of_the_process(
        ros_context: Any, tmp_path: Any) -> None:
    """The launcher's lost-peer signal, as ``spin_nodes`` takes it, marks every node (the
    recorder, whose ``on_stop`` is its own, too): none then deletes its entities or its
    participant at its end, where Fast DDS waits on the killed peer (see ``destroy_node``)."""
    from rclpy.parameter import Parameter

    from xy_contour_control.ros.axis_node import AxisNode
    from xy_contour_control.ros.recorder_node import RecorderNode
    from xy_graph.ros.node import PEER_LOST_SIGNAL, spin_nodes

    overrides = [Parameter("graph.run_id", value=RUN),
                 Parameter("graph.close_timeout_s", value=0.2)]
    nodes = [AxisNode(axis="x", context=ros_context, parameter_overrides=overrides),
             RecorderNode(bag_path=str(tmp_path / "bag"), progress=False, context=ros_context,
                          parameter_overrides=overrides)]
    try:
        for made in nodes:
            made.trigger_configure()
            made.trigger_activate()

        class Lost:
            signal = PEER_LOST_SIGNAL

            def __call__(self) -> bool:
                return True

        spin_nodes(nodes, Lost())
        assert [made.peer_lost for made in nodes] == [True, True]
        assert not any(made.may_delete_participant for made in nodes)
    finally:
        for made in nodes:
            made.peer_lost = False  # (this test's process goes on)
            made.destroy_node()
