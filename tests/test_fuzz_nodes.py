"""Random messages into every node's callbacks: finite or not, wrong lengths, wrong stamps,
other runs. No message, however malformed, gives a traceback; a message the run cannot use
is rejected and counted (or ends the run as foreign), never used for a step."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from xy_graph.core.phases import Phase
from xy_interfaces_py import contract

from .conftest import free_domain

RUN = "rfuzz"
EXAMPLES = 300
FUZZ = settings(max_examples=EXAMPLES, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
arrays = st.lists(floats, max_size=6)
runs = st.sampled_from([RUN, RUN, "", "other-run", "r" * 300])
stamps = st.tuples(st.integers(-3, 3), st.integers(0, 999_999_999))


@pytest.fixture(scope="module")
def nodes(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    import rclpy
    from rclpy.parameter import Parameter

    from xy_contour_control.ros.axis_node import AxisNode
    from xy_contour_control.ros.coupling_node import CouplingNode
    from xy_contour_control.ros.recorder_node import RecorderNode
    from xy_contour_control.ros.trajectory_node import TrajectoryNode
    from xy_plant_sim.ros.plant_node import PlantNode

    context = rclpy.Context()
    rclpy.init(args=[], context=context, domain_id=free_domain())
    overrides = [Parameter("graph.run_id", value=RUN),
                 Parameter("experiment.duration_s", value=0.3),
                 Parameter("experiment.coupling_delay_steps", value=2)]
    common = {"context": context, "parameter_overrides": overrides}
    made = {"axis": AxisNode(axis="x", **common), "coupling": CouplingNode(**common),
            "plant": PlantNode(**common), "trajectory": TrajectoryNode(**common),
            "recorder": RecorderNode(bag_path=str(tmp_path_factory.mktemp("fuzz") / "bag"),
                                     progress=False, **common)}
    for node in made.values():
        node.trigger_configure()
        node.run.go(Phase.READY)  # (as after its handshake)
    yield made
    for node in made.values():
        node.destroy_node()
    rclpy.try_shutdown(context=context)


def joint_state(run: str, stamp: tuple[int, int], position: list[float],
                effort: list[float]) -> Any:
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.header.frame_id = run
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
    msg.position, msg.effort = position, effort
    return msg


def trajectory(run: str, stamp: tuple[int, int], points: list[tuple[list[float], ...]]) -> Any:
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    msg = JointTrajectory()
    msg.header.frame_id = run
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
    msg.points = [JointTrajectoryPoint(positions=p, velocities=v, accelerations=a)
                  for p, v, a in points]
    return msg


def well_formed(node: Any) -> None:
    """Nothing non-finite ever reached a controller's or the plant's state."""
    for value in (getattr(node, "controller", None), getattr(node, "plant", None)):
        if value is None:
            continue
        state = value.state() if hasattr(value, "state") else [
            a.position_m for a in value.axes]
        assert all(math.isfinite(v) for v in state), state


@FUZZ
@given(run=runs, stamp=stamps, position=arrays, effort=arrays)
def test_joint_states_into_every_reader(nodes: dict[str, Any], run: str,
                                        stamp: tuple[int, int], position: list[float],
                                        effort: list[float]) -> None:
    msg = joint_state(run, stamp, position, effort)
    nodes["axis"].on_state(msg)
    nodes["coupling"].on_state(msg)
    nodes["plant"].on_command("x", msg)
    nodes["plant"].on_command("y", msg)
    for name in ("axis", "plant"):
        well_formed(nodes[name])


points = st.lists(st.tuples(arrays, arrays, arrays), max_size=20)


@FUZZ
@given(run=runs, stamp=stamps, pts=points)
def test_trajectories_into_every_reader(nodes: dict[str, Any], run: str,
                                        stamp: tuple[int, int],
                                        pts: list[tuple[list[float], ...]]) -> None:
    msg = trajectory(run, stamp, pts)
    nodes["axis"].on_ref(msg)
    nodes["axis"].on_comp(msg)
    nodes["coupling"].on_ref(msg)
    well_formed(nodes["axis"])


@FUZZ
@given(stamp=stamps, junk=st.binary(max_size=20))
def test_clocks_into_the_trajectory(nodes: dict[str, Any], stamp: tuple[int, int],
                                    junk: bytes) -> None:
    """``/clock`` has no identity: any stamp either moves the stream on (its own run's
    reference, early) or is rejected (off the grid, before 0); bytes too short to be a clock
    are rejected (its subscription is raw)."""
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = stamp
    node = nodes["trajectory"]
    node._announced = True  # as after its handshake
    node.on_clock(serialize_message(msg))
    node.on_clock(junk)


@FUZZ
@given(data=st.binary(max_size=200), topic=st.sampled_from(sorted(contract.RECORDED_TOPICS)))
def test_raw_bytes_into_the_recorder(nodes: dict[str, Any], data: bytes, topic: str) -> None:
    nodes["recorder"].on_message(topic, data)


@FUZZ
@given(run=runs, stamp=stamps, position=arrays, effort=arrays,
       topic=st.sampled_from([contract.STATE, contract.TRUTH, *contract.COMMAND.values()]))
def test_serialized_states_into_the_recorder(nodes: dict[str, Any], run: str,
                                             stamp: tuple[int, int], position: list[float],
                                             effort: list[float], topic: str) -> None:
    from rclpy.serialization import serialize_message

    nodes["recorder"].on_message(topic, serialize_message(joint_state(run, stamp, position,
                                                                      effort)))


def subscription_callback(node: Any, topic: str) -> Any:
    """What the node's subscription of ``topic`` calls with each message it takes."""
    (sub,) = [s for s in node.subscriptions if s.topic_name == topic]
    return sub.callback


@FUZZ
@given(run=runs, stamp=stamps, position=arrays, effort=arrays, cut=st.integers(0, 120),
       junk=st.binary(max_size=8))
def test_serialized_and_cut_messages_into_the_raw_readers(
        nodes: dict[str, Any], run: str, stamp: tuple[int, int], position: list[float],
        effort: list[float], cut: int, junk: bytes) -> None:
    """The nodes read the per-step topics as bytes (``xy_interfaces_py.cdr``): rclpy's
    serialization of any message, whole, cut short or with junk after it, is taken or
    rejected, never raises."""
    from rclpy.serialization import serialize_message

    state = serialize_message(joint_state(run, stamp, position, effort))
    comp = serialize_message(trajectory(run, stamp, [(position, effort, position)]))
    for data in (state, state[:cut], state + junk):
        subscription_callback(nodes["axis"], contract.STATE)(data)
        subscription_callback(nodes["coupling"], contract.STATE)(data)
        subscription_callback(nodes["plant"], contract.COMMAND["x"])(data)
    for data in (comp, comp[:cut]):
        subscription_callback(nodes["axis"], contract.COMPENSATION)(data)
        subscription_callback(nodes["axis"], contract.REFERENCE)(data)
    for name in ("axis", "plant"):
        well_formed(nodes[name])


def test_the_fuzzed_nodes_counted_what_they_refused(nodes: dict[str, Any]) -> None:
    """Runs after the fuzzing above (file order): every node rejected messages, and each one
    ended the run with a named reason rather than raising."""
    for name in ("axis", "coupling", "plant", "trajectory", "recorder"):
        node = nodes[name]
        assert node.run_status == contract.RUN_ABORTED, name
        assert node.failure and ("rejected" in node.failure or "foreign" in node.failure
                                 or "in use by another run" in node.failure), node.failure
    assert sum(nodes["axis"].rejected.values()) > 0


def test_a_cut_message_of_the_run_is_rejected_with_its_reason() -> None:
    """A message of this run cut short is counted as rejected (within ``max_rejected`` the run
    goes on); one of another run, readable up to its frame id, ends the run as foreign."""
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message

    from xy_contour_control.ros.axis_node import AxisNode

    context = rclpy.Context()
    rclpy.init(args=[], context=context, domain_id=free_domain())
    node = AxisNode(axis="y", context=context, parameter_overrides=[
        Parameter("graph.run_id", value=RUN), Parameter("graph.max_rejected", value=3)])
    node.trigger_configure()
    try:
        take = subscription_callback(node, contract.STATE)
        data = serialize_message(joint_state(RUN, (0, 0), [0.0, 0.0], []))
        take(data[:40])
        assert node.rejected == {contract.STATE: 1} and node.run_status is None
        take(serialize_message(joint_state("other-run", (0, 0), [0.0], []))[:40])
        assert node.run_status == contract.RUN_ABORTED
        assert "other-run" in str(node.failure), node.failure
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
