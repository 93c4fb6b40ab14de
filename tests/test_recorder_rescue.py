"""A recorder that was stopped for more than ``STALL_S`` (SIGSTOP, or starved of the CPU)
subscribes to every recorded topic again through a second DDS participant
(``recorder_node.Rescue``): over Fast DDS's shared memory a writer can be left sending into a
port its frozen listener will never read again, and the new participant's port is opened
afresh. In process: the second participant gets what a writer holds (the topics are
transient-local), and the bag takes each message once, whichever participant brought it."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from xy_interfaces_py import contract

RUN = "rrescue"


def state(step: int, period_ns: int) -> Any:
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.header.frame_id = RUN
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(step * period_ns, 10**9)
    msg.name, msg.position = ["x", "y"], [0.0, float(step)]
    return msg


def test_a_stopped_recorder_takes_what_it_missed_through_a_second_participant(
        ros_context: Any, tmp_path: Path) -> None:
    import rclpy
    from mcap.reader import make_reader
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter
    from rclpy.serialization import deserialize_message, serialize_message

    from xy_contour_control.ros.recorder_node import RecorderNode
    from xy_interfaces_py.ros import messages

    recorder = RecorderNode(bag_path=str(tmp_path / "bag"), progress=False,
                            context=ros_context,
                            parameter_overrides=[Parameter("graph.run_id", value=RUN)])
    plant = rclpy.create_node("plant_stand_in", context=ros_context)
    try:
        assert recorder.trigger_configure() == TransitionCallbackReturn.SUCCESS
        period = recorder.experiment.period_ns
        states = [serialize_message(state(k, period)) for k in range(8)]
        config = serialize_message(messages.text(f"{RUN}\nexperiment: {{}}", RUN))
        for data in states[:3]:  # what its first participant brought before the stop
            recorder.on_message(contract.STATE, data)
        recorder.on_message(contract.CONFIG, config)
        pub = plant.create_publisher(messages.message_type(contract.STATE), contract.STATE,
                                     messages.qos_for(contract.STATE))
        for k in range(6):  # the writer holds steps 0-5 (transient local)
            pub.publish(state(k, period))
        config_pub = plant.create_publisher(messages.message_type(contract.CONFIG),
                                            contract.CONFIG, messages.qos_for(contract.CONFIG))
        config_pub.publish(messages.text(f"{RUN}\nexperiment: {{}}", RUN))
        end = messages.run_end(3, period, contract.RUN_ABORTED, "why", 8, RUN, "coupling_node")
        recorder.on_message(contract.RUN_END, serialize_message(end))
        end_pub = plant.create_publisher(messages.message_type(contract.RUN_END),
                                         contract.RUN_END, messages.qos_for(contract.RUN_END))
        end_pub.publish(end)
        assert recorder.rescue is None
        recorder._last_tick_at -= 2.0  # its ticks: it did not run for 2 s
        recorder.on_tick()
        assert recorder.rescue is not None and recorder.was_frozen
        deadline = time.monotonic() + 30.0  # (discovery in one process: well under 1 s)
        received = recorder.rescue.received
        while (received[contract.STATE] < 6 or not received[contract.CONFIG]
               or not received[contract.RUN_END]) and time.monotonic() < deadline:
            recorder.on_tick()  # (it takes the second participant's messages at its ticks)
            time.sleep(0.02)
        recorder.on_tick()
        assert recorder.last_step[contract.STATE] == 5 and not recorder.rescue.inbox
        recorder.on_message(contract.STATE, states[4])  # the first participant's late copy
        recorder.on_message(contract.STATE, states[6])  # and the next step, from either
        recorder.on_message(contract.CONFIG, config)
        recorder.close()
        with open(tmp_path / "bag" / "bag.mcap", "rb") as f:
            got = [(channel.topic, message.log_time, message.data)
                   for _, channel, message in make_reader(f).iter_messages(
                       topics=[contract.STATE, contract.CONFIG, contract.RUN_END])]
        assert [t for topic, t, _ in got if topic == contract.STATE] == [
            k * period for k in range(7)]
        assert [deserialize_message(data, messages.message_type(contract.STATE)).position[1]
                for topic, _, data in got if topic == contract.STATE] == list(range(7))
        assert [topic for topic, _, _ in got].count(contract.CONFIG) == 1
        assert [topic for topic, _, _ in got].count(contract.RUN_END) == 1
    finally:
        plant.destroy_node()
        recorder.destroy_node()


def test_the_time_before_activation_is_no_stop(ros_context: Any, tmp_path: Path) -> None:
    """A recorder's ticks count from its activation: configured, then activated seconds
    later (a lifecycle manager's pace), it was not stopped and makes no second participant;
    stopped once active, it does."""
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter

    from xy_contour_control.ros.recorder_node import RecorderNode

    recorder = RecorderNode(bag_path=str(tmp_path / "bag"), progress=False,
                            context=ros_context,
                            parameter_overrides=[Parameter("graph.run_id", value=RUN)])
    try:
        assert recorder.trigger_configure() == TransitionCallbackReturn.SUCCESS
        recorder._last_tick_at -= 2.0  # configured 2 s before its activation
        assert recorder.trigger_activate() == TransitionCallbackReturn.SUCCESS
        recorder.on_tick()
        assert not recorder.was_frozen and recorder.rescue is None
        recorder._last_tick_at -= 2.0  # active, and then 2 s without a tick
        recorder.on_tick()
        assert recorder.was_frozen and recorder.rescue is not None
    finally:
        recorder.destroy_node()
