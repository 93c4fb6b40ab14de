"""The topic contract of the node graph (pure: no rclpy).

Topic names, message types, and for each topic the one pair of functions that writes a message
(``write_*``: fills a message object it is given) and reads it (``read_*``). Every publisher,
every subscriber and the bag reader use these pairs; they touch attributes only, so a message
decoded without rclpy (``mcap-ros2-support``) reads the same, and the ROS shell
(``xy_interfaces_py.ros.messages``) only supplies the message objects.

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
  ERROR (aborted, tripped), message = the reason, values ``status`` and ``steps``.
* ``/xy/config`` (``std_msgs/msg/String``): the run's resolved params file (YAML).
* ``/xy/ready`` (``std_msgs/msg/String``): start-up handshake, a node's name.
* ``/xy/recorder/ack`` (``std_msgs/msg/Header``): the last step the recorder holds.
* ``/xy/recorder/done`` (``std_msgs/msg/String``): the bag's path, once it is closed.

The run's identity (``graph.run_id``) is in every message that can carry it: the
``header.frame_id`` of every message with a header, the first line of every text
(``# xy-contour run: <id>``, a YAML comment in the params file). ``/clock`` has no field for
it. A reader checks it (:func:`run_of`, :func:`read_tagged`) before anything else.

The readers check what they read: a stamp before step 0 or off the step grid, or arrays of
the wrong length, raise :class:`~xy_interfaces_py.errors.MessageError`.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

from .config import AXES as AXES  # the axes' names, re-exported for the shells
from .controllers import KINDS
from .errors import MessageError

CLOCK = "/clock"
STATE = "/xy/state"
TRUTH = "/xy/plant/truth"
#: Real-time mode only: which command the plant applied at each step.
APPLIED = "/xy/plant/applied"
REFERENCE = "/xy/reference"
COMPENSATION = "/xy/compensation"
COMMAND = {"x": "/xy/x/command", "y": "/xy/y/command"}
RUN_END = "/xy/run_end"
CONFIG = "/xy/config"
PARAMETER_CHANGES = "/xy/parameter_changes"
READY = "/xy/ready"
RECORDER_ACK = "/xy/recorder/ack"
RECORDER_DONE = "/xy/recorder/done"
#: Every node's health, about once a second of wall time (the ROS convention's topic and
#: type: rqt's and Foxglove's diagnostics panels read it); stamped at the node's sim time.
DIAGNOSTICS = "/diagnostics"

CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
HEADER = "std_msgs/msg/Header"
JOINT_STATE = "sensor_msgs/msg/JointState"
JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
STRING = "std_msgs/msg/String"

#: Every topic the recorder writes, with its message type.
RECORDED_TOPICS: dict[str, str] = {
    CLOCK: CLOCK_TYPE,
    STATE: JOINT_STATE,
    TRUTH: JOINT_STATE,
    REFERENCE: JOINT_TRAJECTORY,
    COMPENSATION: JOINT_TRAJECTORY,
    COMMAND["x"]: JOINT_STATE,
    COMMAND["y"]: JOINT_STATE,
    RUN_END: DIAGNOSTIC_ARRAY,
    CONFIG: STRING,
    PARAMETER_CHANGES: DIAGNOSTIC_ARRAY,
    APPLIED: JOINT_STATE,
    DIAGNOSTICS: DIAGNOSTIC_ARRAY,
}
#: The topics of the graph that are not recorded (handshake and flow control).
CONTROL_TOPICS: dict[str, str] = {READY: STRING, RECORDER_ACK: HEADER,
                                  RECORDER_DONE: STRING}
#: Topics whose few messages must reach a reader that matches late.
LATCHED_TOPICS = (CONFIG, READY, RUN_END, RECORDER_DONE, PARAMETER_CHANGES)

#: Topics carrying one message per step (stamped k for k = 0 .. steps - 1).
PER_STEP_TOPICS = (CLOCK, STATE, TRUTH, COMPENSATION, COMMAND["x"], COMMAND["y"])
#: Steps per reference message.
REFERENCE_POINTS = 16
TRUTH_NAMES = ("x", "y", "x_load", "y_load")
COMPENSATION_NAMES = ("x", "y", "contour_error")

#: The controller-state names carried in a command message, per controller (its kind's).
STATE_NAMES = {name: k.state for name, k in KINDS.items()}

RUN_COMPLETE = "complete"
RUN_ABORTED = "aborted"
#: A safety limit ended the run (see ``xy_contour_control.core.limits``).
RUN_TRIPPED = "tripped"
RUN_END_NAME = "xy_contour/run"
#: The key-value of a follow-up run-end marker: a node that saw another end the run says
#: where it stood; the value names the node that ended it (the marker readers keep the first).
FOLLOWS_KEY = "follows"

# --- stamps --------------------------------------------------------------------------------------


def stamp_of(step: int, period_ns: int) -> tuple[int, int]:
    """``(sec, nanosec)`` of step ``step`` for a period in nanoseconds."""
    total = step * period_ns
    return total // 1_000_000_000, total % 1_000_000_000


def step_of(sec: int, nanosec: int, period_ns: int) -> int:
    """Step index of a stamp; MessageError if it is before step 0 or off the step grid."""
    total = sec * 1_000_000_000 + nanosec
    if total < 0:
        raise MessageError(f"stamp {total} ns is before step 0")
    step, rest = divmod(total, period_ns)
    if rest:
        raise MessageError(f"stamp {sec}.{nanosec:09d} is not on the {period_ns} ns step grid")
    return step


def _length(field: str, values: Sequence[Any], size: int) -> Sequence[Any]:
    if len(values) != size:
        raise MessageError(f"{field} holds {len(values)} values, not {size}")
    return values


# --- the run's identity --------------------------------------------------------------------------

#: The first line of every text message: the run's identity (a YAML comment in a params file).
RUN_TAG = "# xy-contour run: "


def run_of(msg: Any) -> str:
    """The run a message with a header belongs to (its ``header.frame_id``; a Header's own
    ``frame_id``); AttributeError for a message without one (``/clock``)."""
    return str(getattr(msg, "header", msg).frame_id)


def frame_id_of(data: bytes | memoryview) -> str | None:
    """The ``header.frame_id`` of a CDR-serialized message with a header (None if the bytes
    are too short to hold one): after the stamp, a CDR string (uint32 length with the NUL,
    the characters, NUL)."""
    if len(data) < 16:
        return None
    fmt = "<I" if bytes(data[0:2]) in (b"\x00\x01", b"\x00\x03") else ">I"
    (length,) = struct.unpack_from(fmt, data, 12)
    if length == 0 or 16 + length > len(data):
        return None
    return bytes(data[16:16 + length - 1]).decode("utf-8", "replace")


def frame_id_bytes(run_id: str) -> bytes:
    """How a little-endian CDR header encodes the frame id ``run_id`` (from byte 12 on), for
    a fast comparison (:func:`of_run_cdr`)."""
    text = run_id.encode("utf-8") + b"\0"
    return struct.pack("<I", len(text)) + text


def of_run_cdr(data: bytes | memoryview, encoded: bytes) -> bool:
    """Whether serialized ``data`` with a header carries the frame id ``encoded``
    (:func:`frame_id_bytes`): one comparison of bytes in the common, little-endian case."""
    if isinstance(data, bytes) and len(data) > 1 and data[1] == 1:
        return data.startswith(encoded, 12)
    return frame_id_of(data) == encoded[4:-1].decode("utf-8")


def write_tagged(msg: Any, run_id: str, text: str) -> Any:
    """A text message of the run ``run_id`` (config, ready, done)."""
    msg.data = f"{RUN_TAG}{run_id}\n{text}"
    return msg


def read_tagged(msg: Any) -> tuple[str | None, str]:
    """``(run id, text)`` of a text message; run id None for an untagged text (a bag
    recorded before runs had identities)."""
    data = str(msg.data)
    if not data.startswith(RUN_TAG):
        return None, data
    first, _, rest = data.partition("\n")
    return first[len(RUN_TAG):], rest


def header_step(msg: Any, period_ns: int) -> int:
    """Step index of a message with ``header.stamp`` (or a Clock's ``clock``)."""
    header = getattr(msg, "header", None)
    stamp = header.stamp if header is not None else msg.clock
    return step_of(stamp.sec, stamp.nanosec, period_ns)


def _stamp(msg: Any, step: int, period_ns: int) -> None:
    stamp = msg.header.stamp
    stamp.sec, stamp.nanosec = stamp_of(step, period_ns)


def stamp_ns(data: bytes | memoryview) -> int:
    """The header stamp (or a Clock's time) of a CDR-serialized message, in nanoseconds.

    Every stamped message of the contract starts with it: the 4-byte encapsulation header,
    then ``int32 sec``, ``uint32 nanosec``.
    """
    if len(data) < 12:
        raise MessageError("message too short to carry a stamp")
    kind = bytes(data[0:2])
    fmt = "<iI" if kind in (b"\x00\x01", b"\x00\x03") else ">iI"
    sec, nanosec = struct.unpack_from(fmt, data, 4)
    return sec * 1_000_000_000 + nanosec


# --- /clock, /xy/recorder/ack --------------------------------------------------------------------

def write_clock(msg: Any, step: int, period_ns: int) -> Any:
    stamp = msg.clock
    stamp.sec, stamp.nanosec = stamp_of(step, period_ns)
    return msg


def read_clock(msg: Any, period_ns: int) -> int:
    return step_of(msg.clock.sec, msg.clock.nanosec, period_ns)


def read_clock_cdr(data: bytes | memoryview, period_ns: int) -> int:
    """:func:`read_clock` of a serialized ``/clock`` (a raw subscription: no message object)."""
    return step_of(0, stamp_ns(data), period_ns)


def write_ack(msg: Any, step: int, period_ns: int) -> Any:
    """``/xy/recorder/ack``: a Header stamped with the last step the recorder holds."""
    msg.stamp.sec, msg.stamp.nanosec = stamp_of(step, period_ns)
    return msg


def read_ack(msg: Any, period_ns: int) -> int:
    return step_of(msg.stamp.sec, msg.stamp.nanosec, period_ns)


# --- /xy/state -----------------------------------------------------------------------------------

def write_state(msg: Any, step: int, period_ns: int, position: tuple[float, float]) -> Any:
    """``msg.name`` must be :data:`AXES` (see ``init_names``)."""
    _stamp(msg, step, period_ns)
    msg.position = position
    return msg


def read_state(msg: Any, period_ns: int) -> tuple[int, tuple[float, float]]:
    """``(step, (x, y))``: the encoder readings [m]."""
    p = msg.position
    if len(p) != 2:
        _length("position", p, 2)
    return header_step(msg, period_ns), (p[0], p[1])


# --- /xy/plant/truth -----------------------------------------------------------------------------

class AxisTruth(NamedTuple):
    """What the plant applied and where one axis was over a step (SI)."""

    position_m: float
    velocity_mps: float
    force_n: float
    load_n: float
    added_mass_kg: float


def write_truth(msg: Any, step: int, period_ns: int, x: AxisTruth, y: AxisTruth) -> Any:
    _stamp(msg, step, period_ns)
    msg.position = (x.position_m, y.position_m, x.added_mass_kg, y.added_mass_kg)
    msg.velocity = (x.velocity_mps, y.velocity_mps, 0.0, 0.0)
    msg.effort = (x.force_n, y.force_n, x.load_n, y.load_n)
    return msg


def read_truth(msg: Any, period_ns: int) -> tuple[int, AxisTruth, AxisTruth]:
    p, v, f = msg.position, msg.velocity, msg.effort
    if not len(p) == len(v) == len(f) == 4:
        for name, values in (("position", p), ("velocity", v), ("effort", f)):
            _length(name, values, 4)
    return (header_step(msg, period_ns), AxisTruth(p[0], v[0], f[0], f[2], p[2]),
            AxisTruth(p[1], v[1], f[1], f[3], p[3]))


# --- /xy/plant/applied (real-time mode) ----------------------------------------------------------

class Applied(NamedTuple):
    """What the free-running plant did at one step: the step of the command it applied per
    axis (-1: none had come yet, the force was zero), the applied force commands [N], how
    late the step ran after its deadline on the steady clock [s] and its wall time since the
    first step [s]."""

    command_step: tuple[int, int]
    force_n: tuple[float, float]
    late_s: float
    wall_s: float


def write_applied(msg: Any, step: int, period_ns: int, applied: Applied) -> Any:
    """``msg.name`` must be :data:`AXES`: position = the applied command steps, effort = the
    applied forces, velocity = ``(late_s, wall_s)``."""
    _stamp(msg, step, period_ns)
    msg.position = (float(applied.command_step[0]), float(applied.command_step[1]))
    msg.effort = applied.force_n
    msg.velocity = (applied.late_s, applied.wall_s)
    return msg


def read_applied(msg: Any, period_ns: int) -> tuple[int, Applied]:
    p, v, f = msg.position, msg.velocity, msg.effort
    if not len(p) == len(v) == len(f) == 2:
        for name, values in (("position", p), ("velocity", v), ("effort", f)):
            _length(name, values, 2)
    return header_step(msg, period_ns), Applied((int(p[0]), int(p[1])), (f[0], f[1]),
                                                v[0], v[1])


# --- /xy/reference -------------------------------------------------------------------------------

class Reference(NamedTuple):
    """One reference sample (both axes): position [m], velocity [m/s], acceleration [m/s^2].
    (Small values of the wire are named tuples: immutable, typed and cheap to make at 10 kHz.)"""

    x: float
    y: float
    vx: float
    vy: float
    ax: float
    ay: float

    def axis(self, index: int) -> tuple[float, float, float]:
        """``(p*, v*, a*)`` of axis ``index`` (0: x, 1: y)."""
        if index == 0:
            return self.x, self.vx, self.ax
        return self.y, self.vy, self.ay


def write_reference(msg: Any, step: int, period_ns: int, references: Sequence[Reference],
                    new_point: Callable[[int], Any]) -> Any:
    """Fill ``msg`` with the references of steps ``step ..``; ``new_point(i)`` makes the
    point object of index ``i`` (with its ``time_from_start``) when the message has too few."""
    _stamp(msg, step, period_ns)
    points = msg.points
    while len(points) < len(references):
        points.append(new_point(len(points)))
    for point, r in zip(points, references):
        point.positions = (r.x, r.y)
        point.velocities = (r.vx, r.vy)
        point.accelerations = (r.ax, r.ay)
    if len(points) > len(references):
        del points[len(references):]
    return msg


def read_reference(msg: Any, period_ns: int) -> tuple[int, list[Reference]]:
    """``(first step, references)`` of a reference message."""
    points = msg.points
    if not 1 <= len(points) <= REFERENCE_POINTS:
        raise MessageError(f"a reference holds {len(points)} points, not 1 to "
                           f"{REFERENCE_POINTS}")
    refs = []
    for p in points:
        pos, vel, acc = p.positions, p.velocities, p.accelerations
        if not len(pos) == len(vel) == len(acc) == 2:
            raise MessageError(f"a reference point holds {len(pos)}, {len(vel)} and "
                               f"{len(acc)} values, not 2 of each")
        refs.append(Reference(pos[0], pos[1], vel[0], vel[1], acc[0], acc[1]))
    return header_step(msg, period_ns), refs


def last_reference_stamp(steps: int) -> int:
    """Step of the stamp of the last reference message of a run of ``steps`` steps."""
    return (steps - 1) - (steps - 1) % REFERENCE_POINTS


# --- /xy/compensation ----------------------------------------------------------------------------

#: One axis' compensation ``(dp [m], dv [m/s], da [m/s^2])``.
Compensation = tuple[float, float, float]
ZERO: Compensation = (0.0, 0.0, 0.0)


def write_compensation(msg: Any, step: int, period_ns: int, eps: float, x: Compensation,
                       y: Compensation) -> Any:
    """``msg.points`` must hold one point (see ``xy_interfaces_py.ros.messages``)."""
    _stamp(msg, step, period_ns)
    point = msg.points[0]
    point.positions = (x[0], y[0], eps)
    point.velocities = (x[1], y[1], 0.0)
    point.accelerations = (x[2], y[2], 0.0)
    return msg


def read_compensation(msg: Any, period_ns: int) -> tuple[int, float, Compensation, Compensation]:
    """``(step, eps [m], compensation of x, compensation of y)``."""
    points = msg.points
    if len(points) != 1:
        _length("points", points, 1)
    p = points[0]
    pos, vel, acc = p.positions, p.velocities, p.accelerations
    if not len(pos) == len(vel) == len(acc) == 3:
        for name, values in (("positions", pos), ("velocities", vel), ("accelerations", acc)):
            _length(name, values, 3)
    return (header_step(msg, period_ns), pos[2], (pos[0], vel[0], acc[0]),
            (pos[1], vel[1], acc[1]))


# --- /xy/<axis>/command --------------------------------------------------------------------------

def command_names(axis: str, controller: str) -> tuple[str, ...]:
    """The joint names of an axis' command: the axis, then ``<axis>/<state name>``."""
    return (axis, *(f"{axis}/{n}" for n in STATE_NAMES[controller]))


def write_command(msg: Any, step: int, period_ns: int, force: float,
                  state: tuple[float, float, float]) -> Any:
    _stamp(msg, step, period_ns)
    msg.effort = (force, *state)
    return msg


def read_command(msg: Any, period_ns: int) -> tuple[int, float, tuple[float, float, float]]:
    """``(step, force command [N], controller state)``."""
    e = msg.effort
    if len(e) != 4:
        _length("effort", e, 4)
    return header_step(msg, period_ns), e[0], (e[1], e[2], e[3])


# --- /xy/run_end ---------------------------------------------------------------------------------

class RunEnd(NamedTuple):
    """The run-end marker: ``status`` (complete, aborted or tripped), the reason, the run's
    steps and the node that ended the run (``hardware_id``; the recorder knows from the
    plant's marker how far the plant got)."""

    status: str
    reason: str
    steps: int
    node: str = ""
    #: further key-values (the real-time plant's rate and deadline misses)
    values: tuple[tuple[str, str], ...] = ()


def write_run_end(msg: Any, step: int, period_ns: int, end: RunEnd,
                  new_status: Callable[[bool], Any], new_value: Callable[[], Any]) -> Any:
    """Fill a DiagnosticArray with one status, level OK for a complete run, else ERROR:
    ``new_status(complete)`` makes the status with its level, ``new_value()`` a key-value."""
    _stamp(msg, max(step, 0), period_ns)
    return _one_status(msg, new_status(end.status == RUN_COMPLETE), RUN_END_NAME, end.reason,
                       end.node, (("status", end.status), ("steps", str(end.steps)),
                                  *end.values), new_value)


def _one_status(msg: Any, status: Any, name: str, message: str, hardware_id: str,
                values: Sequence[tuple[str, str]], new_value: Callable[[], Any]) -> Any:
    """``msg.status = [status]`` with its name, message, hardware id and key-values."""
    status.name, status.message, status.hardware_id = name, message, hardware_id
    pairs = []
    for key, value in values:
        kv = new_value()
        kv.key, kv.value = key, value
        pairs.append(kv)
    status.values = pairs
    msg.status = [status]
    return msg


def read_run_end(msg: Any) -> RunEnd:
    status = _length("status", msg.status, 1)[0]
    values = {kv.key: kv.value for kv in status.values}
    steps = values.get("steps", "0")
    extra = tuple((k, v) for k, v in values.items() if k not in ("status", "steps"))
    return RunEnd(values.get("status", RUN_ABORTED), status.message,
                  int(steps) if steps.isdigit() else 0,
                  str(getattr(status, "hardware_id", "")), extra)


# --- /xy/parameter_changes -----------------------------------------------------------------------

PARAMETER_CHANGE_NAME = "xy_contour/parameters"


class ParameterChange(NamedTuple):
    """Parameters a node changed while the run went: its outputs from ``step`` on use
    ``values`` (dotted name -> the value as YAML text)."""

    step: int
    node: str
    values: dict[str, str]


def write_parameter_change(msg: Any, period_ns: int, change: ParameterChange,
                           new_status: Callable[[bool], Any],
                           new_value: Callable[[], Any]) -> Any:
    """Fill a DiagnosticArray stamped at the change's step: one status (level OK) named
    :data:`PARAMETER_CHANGE_NAME`, ``hardware_id`` the node, a key-value per parameter."""
    _stamp(msg, change.step, period_ns)
    return _one_status(msg, new_status(True), PARAMETER_CHANGE_NAME,
                       ", ".join(f"{k}={v}" for k, v in change.values.items()), change.node,
                       tuple(change.values.items()), new_value)


def read_parameter_change(msg: Any, period_ns: int) -> ParameterChange:
    status = _length("status", msg.status, 1)[0]
    return ParameterChange(header_step(msg, period_ns), str(status.hardware_id),
                           {str(kv.key): str(kv.value) for kv in status.values})


# --- /xy/config, /xy/ready, /xy/recorder/done (std_msgs/String) ---------------------------------

def write_text(msg: Any, text: str) -> Any:
    """The params file (``/xy/config``), a node's name (``/xy/ready``) or the bag's path
    (``/xy/recorder/done``)."""
    msg.data = text
    return msg


def read_text(msg: Any) -> str:
    return str(msg.data)


# --- the usual shape of the per-step messages ----------------------------------------------------

def usual_messages(run_id: str, period_ns: int, controller: str) -> dict[str, Any]:
    """Per recorded topic read by a node of the lockstep, a message view
    (:mod:`xy_interfaces_py.cdr`) of the shape this run's writers send: a reader decodes
    messages of that shape fast (:class:`~xy_interfaces_py.cdr.Expected`), any other in
    full."""
    from . import cdr

    full = [Reference(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)] * REFERENCE_POINTS
    return {
        STATE: write_state(cdr.joint_state(AXES, run_id), 0, period_ns, (0.0, 0.0)),
        REFERENCE: write_reference(cdr.trajectory(AXES, run_id=run_id), 0, period_ns, full,
                                   lambda i: cdr.trajectory_point(i, period_ns)),
        COMPENSATION: write_compensation(cdr.trajectory(COMPENSATION_NAMES, 1, run_id), 0,
                                         period_ns, 0.0, ZERO, ZERO),
        **{COMMAND[a]: write_command(cdr.joint_state(command_names(a, controller), run_id), 0,
                                     period_ns, 0.0, (0.0, 0.0, 0.0)) for a in AXES},
    }

