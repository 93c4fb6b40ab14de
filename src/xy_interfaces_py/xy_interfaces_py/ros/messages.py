"""Message classes, QoS profiles and reused message objects for the contract (imports rclpy).

The field layout of every message is :mod:`xy_interfaces_py.contract`'s (``write_*`` and
``read_*``); this module only creates the rclpy objects those functions fill. Publishing
copies a message, so one object per topic is filled again every step, which is cheaper than
building nested messages each time.

Every topic is reliable with enough depth that nothing is dropped in lockstep: the plant never
runs more than ``graph.recorder_window_steps`` ahead of the recorder and the trajectory never
more than its look-ahead ahead of the plant, both far below the depth. Transient-local
durability lets a reader that matches a writer late still get what it missed (DDS discovery is
asynchronous).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Header, String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from .. import contract

#: Depth of every per-step topic, in messages.
STREAM_DEPTH = 4000

STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STREAM_DEPTH,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: ``/diagnostics``: volatile, as the ROS tools publish it (a transient-local reader would
#: refuse their writers; a reader that comes late needs no old health report)
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)

MESSAGE_TYPES: dict[str, Any] = {
    contract.CLOCK_TYPE: Clock,
    contract.JOINT_STATE: JointState,
    contract.JOINT_TRAJECTORY: JointTrajectory,
    contract.DIAGNOSTIC_ARRAY: DiagnosticArray,
    contract.STRING: String,
    contract.HEADER: Header,
}
_TOPIC_TYPES = {**contract.RECORDED_TOPICS, **contract.CONTROL_TOPICS}


def message_type(topic: str) -> Any:
    """The rclpy message class of a topic of the contract."""
    return MESSAGE_TYPES[_TOPIC_TYPES[topic]]


def qos_for(topic: str) -> QoSProfile:
    if topic == contract.DIAGNOSTICS:
        return DIAGNOSTICS_QOS
    return LATCHED_QOS if topic in contract.LATCHED_TOPICS else STREAM_QOS


def clock() -> Clock:
    return Clock()


def joint_state(names: Sequence[str], run_id: str = "") -> JointState:
    """A JointState of the run ``run_id`` with fixed names (state, truth and command
    messages)."""
    msg = JointState()
    msg.header.frame_id = run_id
    msg.name = list(names)
    return msg


def trajectory(names: Sequence[str], points: int = 0, run_id: str = "") -> JointTrajectory:
    """A JointTrajectory of the run ``run_id`` with fixed joint names and ``points``
    points."""
    msg = JointTrajectory()
    msg.header.frame_id = run_id
    msg.joint_names = list(names)
    for i in range(points):
        msg.points.append(trajectory_point(i, 0))
    return msg


def trajectory_point(index: int, period_ns: int) -> JointTrajectoryPoint:
    """Point ``index`` of a windowed reference: ``time_from_start = index * period_ns``."""
    offset = index * period_ns
    return JointTrajectoryPoint(time_from_start=Duration(sec=offset // 1_000_000_000,
                                                         nanosec=offset % 1_000_000_000))


def ack(run_id: str = "") -> Header:
    """The recorder's acknowledgement (:func:`xy_interfaces_py.contract.write_ack`)."""
    return Header(frame_id=run_id)


def parameter_change(period_ns: int, change: contract.ParameterChange,
                     run_id: str = "") -> DiagnosticArray:
    """A ``/xy/parameter_changes`` message (:func:`contract.write_parameter_change`)."""
    msg = DiagnosticArray()
    msg.header.frame_id = run_id
    return contract.write_parameter_change(
        msg, period_ns, change, lambda ok: DiagnosticStatus(level=DiagnosticStatus.OK),
        KeyValue)


def run_end(step: int, period_ns: int, status: str, reason: str, steps: int,
            run_id: str = "", node: str = "",
            values: tuple[tuple[str, str], ...] = ()) -> DiagnosticArray:
    """The run-end marker of the run ``run_id``
    (:func:`xy_interfaces_py.contract.write_run_end`)."""
    def new_status(complete: bool) -> DiagnosticStatus:
        return DiagnosticStatus(level=DiagnosticStatus.OK if complete else
                                DiagnosticStatus.ERROR)

    msg = DiagnosticArray()
    msg.header.frame_id = run_id
    return contract.write_run_end(msg, step, period_ns, contract.RunEnd(status, reason, steps,
                                                                   node, values),
                                  new_status, KeyValue)


def diagnostics(stamp_ns: int, run_id: str, statuses: Sequence[Any]) -> DiagnosticArray:
    """A ``/diagnostics`` message of the run ``run_id`` stamped ``stamp_ns`` (sim time) from
    :class:`xy_graph.core.diagnostics.Report`-like objects (``level``, ``name``,
    ``message``, ``hardware_id``, ``values``: key-value pairs of strings)."""
    msg = DiagnosticArray()
    msg.header.frame_id = run_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.status = [DiagnosticStatus(level=bytes([s.level]), name=s.name, message=s.message,
                                   hardware_id=s.hardware_id,
                                   values=[KeyValue(key=k, value=v) for k, v in s.values])
                  for s in statuses]
    return msg


def text(value: str, run_id: str | None = None) -> String:
    """A ``std_msgs/String`` of the contract (config, ready, done), tagged with the run
    ``run_id`` (:func:`xy_interfaces_py.contract.write_tagged`) unless None."""
    if run_id is None:
        return contract.write_text(String(), value)
    return contract.write_tagged(String(), run_id, value)
