"""The one place that reaches into rclpy's private attributes (written against rclpy 7.1.6,
ROS 2 Jazzy). rclpy has no public API for either need; if a later rclpy renames them, these
functions degrade as documented instead of failing."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def parameter_overrides(node: Any) -> dict[str, Any]:
    """The node's parameter overrides (``--ros-args -p``, params files and
    ``parameter_overrides=``) by name: rclpy 7.1's ``Node._parameter_overrides``. Used to
    name the value rclpy refused and to refuse overrides nobody declares. Empty if absent."""
    overrides = getattr(node, "_parameter_overrides", None)
    return dict(overrides) if isinstance(overrides, dict) else {}


def clock_from_stamps(node: Any) -> Callable[[int], None]:
    """Let a ``use_sim_time`` node keep its sim-time clock without a ``/clock`` subscription
    of its own: detach its time source's subscription (rclpy 7.1's ``Node._time_source``) and
    return a function that sets the clock to a stamp (integer nanoseconds) the node read off a
    message it receives anyway. Every node of the lockstep knows the step from its inputs, so
    ``/clock`` needs to reach only the nodes that use it (the recorder; the trajectory node)
    instead of waking every process every step. Without the private attribute, or without
    ``use_sim_time``, the node keeps its subscription and the function does nothing."""
    from rclpy.clock import ROSClock
    from rclpy.time import Time

    source = getattr(node, "_time_source", None)
    clock = node.get_clock()
    if (source is None or not source.ros_time_is_active or not isinstance(clock, ROSClock)
            or not hasattr(source, "detach_node")):
        return lambda ns: None
    source.detach_node()
    return _time_setter(clock, Time)


def _time_setter(clock: Any, time_class: Any) -> Callable[[int], None]:
    """``clock.set_ros_time_override(Time(nanoseconds=ns))`` without the Time object: the
    clock's handle takes an ``rcl_time_point_t`` (rclpy 7.1's ``Clock.handle`` and
    ``_rclpy.rcl_time_point_t``; 1 us instead of 4, five times a step in one process); the
    public calls where those are absent."""
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

    handle = getattr(clock, "handle", None)
    point = getattr(_rclpy, "rcl_time_point_t", None)
    if handle is None or point is None or not hasattr(handle, "set_ros_time_override"):
        override = clock.set_ros_time_override
        return lambda ns: override(time_class(nanoseconds=ns))
    kind = clock.clock_type
    set_point = handle.set_ros_time_override

    def set_ns(ns: int) -> None:
        with handle:
            set_point(point(ns, kind))

    return set_ns
