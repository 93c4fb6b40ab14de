"""The ROS side of the contract: QoS profiles and message builders (imports rclpy).

Every topic is reliable with enough depth that nothing is dropped in lockstep: the plant never
runs more than ``recorder_window`` steps ahead of the recorder and the trajectory never more
than its look-ahead ahead of the plant, both far below the depth. Transient-local durability
lets a reader that matches a writer late still get what it missed (DDS discovery is
asynchronous).
"""

from __future__ import annotations

from collections.abc import Sequence

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from . import contract

#: Depth of every per-step topic, in messages.
STREAM_DEPTH = 4000

STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STREAM_DEPTH,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

MESSAGE_TYPES = {
    "rosgraph_msgs/msg/Clock": Clock,
    "sensor_msgs/msg/JointState": JointState,
    "trajectory_msgs/msg/JointTrajectory": JointTrajectory,
    "diagnostic_msgs/msg/DiagnosticArray": DiagnosticArray,
    "std_msgs/msg/String": String,
}


def qos_for(topic: str) -> QoSProfile:
    latched = (contract.CONFIG, contract.READY, contract.RUN_END, contract.RECORDER_DONE)
    return LATCHED_QOS if topic in latched else STREAM_QOS


def time_msg(step: int, period: int) -> Time:
    sec, nanosec = contract.stamp_of(step, period)
    return Time(sec=sec, nanosec=nanosec)


def clock_msg(step: int, period: int) -> Clock:
    return Clock(clock=time_msg(step, period))


class ClockBuilder:
    """Fills one reused Clock message (publishing copies it, so reuse is safe and cheaper
    than building nested messages every step)."""

    def __init__(self, period: int) -> None:
        self.period = period
        self.msg = Clock()

    def __call__(self, step: int) -> Clock:
        stamp = self.msg.clock
        stamp.sec, stamp.nanosec = contract.stamp_of(step, self.period)
        return self.msg


class JointStateBuilder:
    """Fills one reused JointState with fixed names."""

    def __init__(self, period: int, names: Sequence[str]) -> None:
        self.period = period
        self.msg = JointState()
        self.msg.name = list(names)

    def __call__(self, step: int, position: Sequence[float] = (),
                 velocity: Sequence[float] = (), effort: Sequence[float] = ()) -> JointState:
        msg = self.msg
        stamp = msg.header.stamp
        stamp.sec, stamp.nanosec = contract.stamp_of(step, self.period)
        msg.position = position
        msg.velocity = velocity
        msg.effort = effort
        return msg


class TrajectoryBuilder:
    """Fills one reused JointTrajectory with fixed joint names."""

    def __init__(self, period: int, names: Sequence[str]) -> None:
        self.period = period
        self.msg = JointTrajectory()
        self.msg.joint_names = list(names)
        self._points: list[JointTrajectoryPoint] = []

    def __call__(self, step: int, points: Sequence[tuple[Sequence[float], Sequence[float],
                                                          Sequence[float]]]) -> JointTrajectory:
        msg = self.msg
        stamp = msg.header.stamp
        stamp.sec, stamp.nanosec = contract.stamp_of(step, self.period)
        while len(self._points) < len(points):
            point = JointTrajectoryPoint()
            offset = len(self._points) * self.period
            point.time_from_start = Duration(sec=offset // 1_000_000_000,
                                             nanosec=offset % 1_000_000_000)
            self._points.append(point)
        for point, (positions, velocities, accelerations) in zip(self._points, points):
            point.positions = positions
            point.velocities = velocities
            point.accelerations = accelerations
        msg.points = self._points[:len(points)]
        return msg


def run_end(step: int, period: int, status: str, reason: str, steps: int) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = time_msg(step, period)
    level = DiagnosticStatus.OK if status == contract.RUN_COMPLETE else DiagnosticStatus.ERROR
    msg.status = [DiagnosticStatus(level=level, name="xy_contour/run", message=reason,
                                   hardware_id="xy_plant_sim",
                                   values=[KeyValue(key="status", value=status),
                                           KeyValue(key="steps", value=str(steps))])]
    return msg
