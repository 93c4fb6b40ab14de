"""The topic contract of the node graph (pure: no rclpy).

Topic names, message types, the meaning of every field, and the conversions between stamps and
step indices. The ROS shells (``xy_interfaces_py.ros``) build messages from this; the bag reader
parses recorded messages with the same functions (they read attributes only, so a message
decoded without rclpy works too).

All stamps are simulated time: step ``k`` is stamped ``k * period`` exactly, in integer
nanoseconds. Standard messages only, chosen so that a ROS user reading a topic understands it:

* ``/clock`` (``rosgraph_msgs/msg/Clock``): sim time of the step the plant is at.
* ``/xy/state`` (``sensor_msgs/msg/JointState``): name [x, y]; position = encoder readings [m]
  at step k.
* ``/xy/plant/truth`` (``sensor_msgs/msg/JointState``): name [x, y, x_load, y_load]; for x and
  y: position, velocity = the true state at t_k [m, m/s], effort = the motor force applied over
  step k [N]; for x_load and y_load: effort = the external load force over step k [N],
  position = the load mass riding on the mover [kg], velocity 0.
* ``/xy/reference`` (``trajectory_msgs/msg/JointTrajectory``): joint_names [x, y]; stamped
  t_k, it holds the reference of steps k .. k + REFERENCE_POINTS - 1 (k a multiple of
  REFERENCE_POINTS; fewer points at the end of the run): point i has time_from_start = i T and
  the positions, velocities and accelerations at t_{k+i}. Streaming the reference in windows
  keeps it off the critical path at a sixteenth of the messages.
* ``/xy/compensation`` (``trajectory_msgs/msg/JointTrajectory``): joint_names [x, y,
  contour_error]; one point: positions = [dp_x, dp_y, eps] [m], velocities = [dv_x, dv_y, 0]
  [m/s], accelerations = [da_x, da_y, 0] [m/s^2], computed from step k.
* ``/xy/x/command``, ``/xy/y/command`` (``sensor_msgs/msg/JointState``): name [axis, then the
  controller's state names]; effort = [force command [N], state...] (M3: z1 [m], z2 [m/s], z3
  [m/s^2]; M1/M2: filtered velocity [m/s], integrator [N], velocity reference [m/s]).
* ``/xy/run_end`` (``diagnostic_msgs/msg/DiagnosticArray``): one status, level OK (complete) or
  ERROR (aborted), message = the reason, values ``status`` and ``steps``.
* ``/xy/config`` (``std_msgs/msg/String``): the run's resolved params file (YAML).
* ``/xy/ready`` (``std_msgs/msg/String``): start-up handshake, a node's name.
* ``/xy/recorder/ack`` (``rosgraph_msgs/msg/Clock``): the last step the recorder holds.
* ``/xy/recorder/done`` (``std_msgs/msg/String``): the bag's path, once it is closed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from .errors import InputError
from .experiment import AXES as AXES  # the axes' names, re-exported for the shells

CLOCK = "/clock"
STATE = "/xy/state"
TRUTH = "/xy/plant/truth"
REFERENCE = "/xy/reference"
COMPENSATION = "/xy/compensation"
COMMAND = {"x": "/xy/x/command", "y": "/xy/y/command"}
RUN_END = "/xy/run_end"
CONFIG = "/xy/config"
READY = "/xy/ready"
RECORDER_ACK = "/xy/recorder/ack"
RECORDER_DONE = "/xy/recorder/done"

CONTOUR_JOINT = "contour_error"

#: Every topic the recorder writes, with its message type.
RECORDED_TOPICS: dict[str, str] = {
    CLOCK: "rosgraph_msgs/msg/Clock",
    STATE: "sensor_msgs/msg/JointState",
    TRUTH: "sensor_msgs/msg/JointState",
    REFERENCE: "trajectory_msgs/msg/JointTrajectory",
    COMPENSATION: "trajectory_msgs/msg/JointTrajectory",
    COMMAND["x"]: "sensor_msgs/msg/JointState",
    COMMAND["y"]: "sensor_msgs/msg/JointState",
    RUN_END: "diagnostic_msgs/msg/DiagnosticArray",
    CONFIG: "std_msgs/msg/String",
}

#: Topics carrying one message per step (stamped k for k = 0 .. steps - 1).
PER_STEP_TOPICS = (CLOCK, STATE, TRUTH, COMPENSATION, COMMAND["x"], COMMAND["y"])
#: Steps per reference message.
REFERENCE_POINTS = 16
TRUTH_NAMES = ("x", "y", "x_load", "y_load")

#: The controller-state names carried in a command message, per controller.
STATE_NAMES = {
    "M3": ("z1", "z2", "z3"),
    "M1": ("velocity_filtered", "velocity_integrator", "velocity_reference"),
    "M2": ("velocity_filtered", "velocity_integrator", "velocity_reference"),
}

RUN_COMPLETE = "complete"
RUN_ABORTED = "aborted"


def ensure_ros_environment(environ: dict[str, str] | None = None) -> dict[str, str]:
    """Fill what the ROS 2 wheels need and the project's loopback rule, where unset:
    ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, ``AMENT_PREFIX_PATH`` = this environment's
    prefix, and a log directory (``ROS_LOG_DIR``) when there is no ``HOME``. Changes
    ``os.environ`` unless a mapping is given; returns it."""
    import os
    import sys
    import tempfile

    env = os.environ if environ is None else environ
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if not env.get("AMENT_PREFIX_PATH"):
        env["AMENT_PREFIX_PATH"] = sys.prefix
    if not env.get("HOME") and not env.get("ROS_LOG_DIR"):
        env["ROS_LOG_DIR"] = os.path.join(tempfile.gettempdir(), "xyc_ros_log")
    return env  # type: ignore[return-value]


def period_ns(period_s: float) -> int:
    """The control period in integer nanoseconds; refuses periods that are not whole ns."""
    ns = round(period_s * 1e9)
    if not (ns > 0 and abs(ns - period_s * 1e9) < 1e-3):
        raise InputError(f"period {period_s!r} s is not a whole number of nanoseconds")
    return int(ns)


def stamp_of(step: int, period: int) -> tuple[int, int]:
    """``(sec, nanosec)`` of step ``step`` for a period in nanoseconds."""
    total = step * period
    return total // 1_000_000_000, total % 1_000_000_000


def step_of(sec: int, nanosec: int, period: int) -> int:
    """Step index of a stamp; raises InputError if it is not on the step grid."""
    total = sec * 1_000_000_000 + nanosec
    step, rest = divmod(total, period)
    if rest:
        raise InputError(f"stamp {sec}.{nanosec:09d} is not on the {period} ns step grid")
    return step


def header_step(msg: Any, period: int) -> int:
    """Step index of a message with ``header.stamp`` (or a Clock's ``clock``)."""
    stamp = msg.clock if hasattr(msg, "clock") else msg.header.stamp
    return step_of(stamp.sec, stamp.nanosec, period)


@dataclass(frozen=True)
class Reference:
    """One reference sample (both axes)."""

    x: float
    y: float
    vx: float
    vy: float
    ax: float
    ay: float


def parse_references(msg: Any, period: int) -> tuple[int, list[Reference]]:
    """``(first step, references)`` of a reference message."""
    first = header_step(msg, period)
    refs = []
    for p in msg.points:
        refs.append(Reference(p.positions[0], p.positions[1], p.velocities[0], p.velocities[1],
                              p.accelerations[0], p.accelerations[1]))
    return first, refs


def last_reference_stamp(steps: int) -> int:
    """Step of the stamp of the last reference message of a run of ``steps`` steps."""
    return (steps - 1) - (steps - 1) % REFERENCE_POINTS


def parse_state(msg: Any) -> tuple[float, float]:
    """Encoder readings ``(x, y)`` [m] of a ``/xy/state`` message."""
    return msg.position[0], msg.position[1]


def parse_compensation(msg: Any) -> tuple[float, tuple[float, float, float],
                                          tuple[float, float, float]]:
    """``(eps, (dp_x, dv_x, da_x), (dp_y, dv_y, da_y))`` of a compensation message."""
    p = msg.points[0]
    return (p.positions[2], (p.positions[0], p.velocities[0], p.accelerations[0]),
            (p.positions[1], p.velocities[1], p.accelerations[1]))


def parse_command(msg: Any) -> tuple[float, Sequence[float]]:
    """``(force [N], controller state)`` of an axis command."""
    effort = msg.effort
    return effort[0], tuple(effort[1:4])
