"""The node graph reproduces the offline simulator bit for bit (nodes in one process, on one
executor, stepped in lockstep over topics), and its bag is a valid rosbag2 MCAP bag."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from xy_contour_control.core.simulator import simulate
from xy_contour_control.core.trace import TRACE_COLUMNS
from xy_contour_control.tools.bag_reader import read_bag
from xy_contour_control.tools.rebuild import trace_from_bag
from xy_graph.ros.launcher import RunFailed, run_single_process
from xy_interfaces_py import contract

from .conftest import free_domain, short_config


def assert_same_trace(bag: Path, config) -> None:  # type: ignore[no-untyped-def]
    graph = trace_from_bag(bag).data
    offline = simulate(config).data
    for name in TRACE_COLUMNS:
        assert np.array_equal(graph[name], offline[name]), name


@pytest.mark.parametrize("controller", ["M1", "M2", "M3"])
@pytest.mark.parametrize("delay", [0, 1, 3])
def test_single_process_graph_equals_offline(tmp_path: Path, domain_id: int, controller: str,
                                             delay: int) -> None:
    config = short_config(0.04, experiment__controller=controller,
                          experiment__coupling_delay_steps=delay, experiment__case="2",
                          **{"disturbance.case2_time_s": 0.02})
    bag = run_single_process(config, tmp_path / "bag", domain_id, recorder_progress=False)
    assert_same_trace(bag, config)


@pytest.mark.parametrize("estimate", ["circle", "foot_point"])
@pytest.mark.parametrize("controller", ["M1", "M2", "M3"])
def test_the_graph_equals_offline_with_each_contour_estimate(
        tmp_path: Path, domain_id: int, controller: str, estimate: str) -> None:
    """The coupling node runs the estimate at the graph's rate, to the offline bits."""
    config = short_config(0.04, experiment__controller=controller,
                          experiment__coupling_delay_steps=1,
                          **{"control.contour_estimate": estimate})
    bag = run_single_process(config, tmp_path / "bag", domain_id, recorder_progress=False)
    assert_same_trace(bag, config)


def test_graph_equals_offline_on_a_line_with_custom_events(tmp_path: Path,
                                                           domain_id: int) -> None:
    config = short_config(0.03, experiment__trajectory="line", **{
        "disturbance.events": ["kick"], "disturbance.event.kick.kind": "force_sine",
        "disturbance.event.kick.axis": "x", "disturbance.event.kick.value": 5.0,
        "disturbance.event.kick.frequency_hz": 22.0})
    bag = run_single_process(config, tmp_path / "bag", domain_id, recorder_progress=False)
    assert_same_trace(bag, config)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    config = short_config(0.03, experiment__controller="M2")
    bag = tmp_path_factory.mktemp("bag") / "run"
    # (no domain named: a random one could be another worker's; the launcher leases a free one)
    run_single_process(config, bag, recorder_progress=False)
    return bag, config


def test_bag_is_a_rosbag2_directory_an_independent_reader_decodes(recorded) -> None:  # type: ignore
    """rosbags (its own metadata.yaml, MCAP and CDR code) reads and decodes every message."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    bag, config = recorded
    counts: dict[str, int] = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        assert {c.topic for c in reader.connections} == set(contract.RECORDED_TOPICS)
        for connection, timestamp, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
            stamp = getattr(msg, "clock", None) or getattr(getattr(msg, "header", None),
                                                          "stamp", None)
            if stamp is not None:  # log time is the message's sim-time stamp
                assert timestamp == stamp.sec * 1_000_000_000 + stamp.nanosec
    steps = config.experiment.steps  # type: ignore[attr-defined]
    for topic in contract.PER_STEP_TOPICS:
        assert counts[topic] == steps, topic
    assert counts[contract.RUN_END] == 1 and counts[contract.CONFIG] == 1
    assert counts[contract.REFERENCE] == -(-steps // contract.REFERENCE_POINTS)


def test_bag_schemas_are_ros2msg_and_messages_cdr(recorded) -> None:  # type: ignore
    from mcap.reader import make_reader

    from xy_contour_control.tools.bag_reader import mcap_file

    bag, _ = recorded
    with open(mcap_file(bag), "rb") as stream:
        reader = make_reader(stream)
        header = reader.get_header()
        summary = reader.get_summary()
    assert header.profile == "ros2"
    assert summary is not None
    for schema in summary.schemas.values():
        assert schema.encoding == "ros2msg" and schema.data
    joint_state = next(s for s in summary.schemas.values()
                       if s.name == "sensor_msgs/msg/JointState")
    assert b"MSG: std_msgs/Header" in joint_state.data  # the full definition, dependencies too
    for channel in summary.channels.values():
        assert channel.message_encoding == "cdr"
        assert "offered_qos_profiles" in channel.metadata


def test_run_end_marker_says_complete(recorded) -> None:  # type: ignore[no-untyped-def]
    bag, config = recorded
    (marker,) = read_bag(bag).messages[contract.RUN_END]
    values = {kv.key: kv.value for kv in marker.status[0].values}
    assert values == {"status": "complete", "steps": str(config.experiment.steps)}  # type: ignore


def test_the_bag_names_its_configuration(recorded) -> None:  # type: ignore[no-untyped-def]
    bag, config = recorded
    assert trace_from_bag(bag).config.values == config.values  # type: ignore[attr-defined]


@pytest.mark.parametrize("overrides", [
    {"limits.contour_error_m": 2e-7},
    {"limits.min_following_error_m": 1e-5, "limits.following_error_m": 1e-5},
], ids=["contour", "following"])
def test_a_limit_trips_the_graph_at_the_offline_step_with_the_offline_line(
        tmp_path: Path, domain_id: int, overrides: dict[str, float]) -> None:
    """The graph trips where `xyc sim` does: the same step, the same line; the bag scores as
    `tripped` with it, every step before the trip equal to the offline run's."""
    from xy_contour_control.tools.scoring import score_bag
    from xy_interfaces_py.errors import SafetyTrip

    config = short_config(0.05, **overrides)
    with pytest.raises(SafetyTrip) as offline:
        simulate(config)
    step = offline.value.step
    assert step is not None and step > 0
    bag = tmp_path / "bag"
    with pytest.raises(RunFailed) as graph:
        run_single_process(config, bag, domain_id, recorder_progress=False)
    assert graph.value.status == contract.RUN_TRIPPED and graph.value.exit_code == 4
    assert str(offline.value) in str(graph.value)
    scored = score_bag(bag)
    assert scored.result["status"] == contract.RUN_TRIPPED
    assert str(offline.value) in scored.result["reason"]
    assert scored.result["steps_scored"] == step
    rebuilt = scored.trace.data
    longer = simulate(short_config(0.05, **{k: v * 1e6 for k, v in overrides.items()})).data
    for name in TRACE_COLUMNS:
        assert np.array_equal(rebuilt[name], longer[name][:step]), name


def test_the_ramp_safe_action_brings_the_force_to_zero_after_a_trip(tmp_path: Path,
                                                                    domain_id: int) -> None:
    """`limits.safe_action: ramp`: after the trip the plant runs on for `ramp_s` with both
    force commands ramped linearly from their last values to zero (recorded as truth); the
    run is still `tripped` at the offline step, and what precedes it is unchanged."""
    from xy_contour_control.tools.bag_reader import read_bag
    from xy_contour_control.tools.scoring import score_bag
    from xy_interfaces_py.errors import SafetyTrip

    config = short_config(0.05, **{"limits.contour_error_m": 2e-7,
                                   "limits.safe_action": "ramp", "limits.ramp_s": 0.002})
    with pytest.raises(SafetyTrip) as offline:
        simulate(config)
    step = offline.value.step
    assert step is not None
    bag = tmp_path / "bag"
    with pytest.raises(RunFailed, match="run tripped by coupling_node"):
        run_single_process(config, bag, domain_id, recorder_progress=False)
    scored = score_bag(bag)
    assert scored.result["status"] == contract.RUN_TRIPPED
    assert scored.result["steps_scored"] == step
    period = config.experiment.period_ns
    truth = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec: m
             for m in read_bag(bag).messages[contract.TRUTH]}
    ramp = [truth[k * period] for k in range(step, step + 20)]
    assert (step + 20) * period not in truth  # 20 steps of 0.1 ms, no more
    last = truth[(step - 1) * period]
    for axis in range(2):
        f0 = last.effort[axis]
        forces = [m.effort[axis] for m in ramp]
        assert forces == [f0 * (1.0 - (j + 1) / 20) for j in range(20)]
        assert forces[-1] == 0.0


def test_nodes_keep_sim_time_without_a_clock_subscription(tmp_path: Path) -> None:
    """Every node runs with use_sim_time, its clock set from the stamps it reads: an axis
    node's clock reads the stamp of the last state it took, and no node but the recorder
    (and the trajectory node without a recorder) subscribes to /clock."""
    import rclpy
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from xy_contour_control.ros.axis_node import AxisNode
    from xy_contour_control.ros.recorder_node import RecorderNode
    from xy_contour_control.ros.trajectory_node import TrajectoryNode

    context = rclpy.Context()
    rclpy.init(args=[], context=context, domain_id=free_domain())
    common = {"context": context, "parameter_overrides": [Parameter("graph.run_id", value="rt")]}
    axis = AxisNode(axis="x", **common)
    trajectory = TrajectoryNode(**common)
    alone = TrajectoryNode(context=context, node_name="alone", parameter_overrides=[
        Parameter("graph.run_id", value="rt"), Parameter("graph.recorder", value=False)])
    recorder = RecorderNode(bag_path=str(tmp_path / "bag"), progress=False,
                            **common)
    try:
        for node in (axis, trajectory, alone, recorder):
            node.trigger_configure()
        assert axis.get_parameter("use_sim_time").value is True
        msg = JointState()
        msg.header.frame_id = "rt"
        msg.header.stamp.sec, msg.header.stamp.nanosec = 0, 700_000
        msg.position = [0.0, 0.0]
        axis.on_state(msg)
        assert axis.get_clock().now().nanoseconds == 700_000
        clock_readers = {n.get_name() for n in (axis, trajectory, alone, recorder)
                         if any(s.topic_name == contract.CLOCK for s in n.subscriptions)}
        assert clock_readers == {"recorder", "alone"}
    finally:
        for node in (axis, trajectory, alone, recorder):
            node.destroy_node()
        rclpy.try_shutdown(context=context)
