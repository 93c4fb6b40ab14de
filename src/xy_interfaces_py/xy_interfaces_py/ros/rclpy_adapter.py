"""The one place that reaches into rclpy's private attributes (written against rclpy 7.1.6,
ROS 2 Jazzy). rclpy has no public API for either need; if a later rclpy renames them, these
functions degrade as documented instead of failing."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


def parameter_overrides(node: Any) -> dict[str, Any]:
    """The node's parameter overrides (``--ros-args -p``, params files and
    ``parameter_overrides=``) by name: rclpy 7.1's ``Node._parameter_overrides``. Used to
    name the value rclpy refused and to refuse overrides nobody declares. Empty if absent."""
    overrides = getattr(node, "_parameter_overrides", None)
    return dict(overrides) if isinstance(overrides, dict) else {}


def share_time_source(nodes: Sequence[Any]) -> None:
    """Nodes in one process need one ``/clock`` subscription, not one each: detach the time
    sources of all but the first node and drive every node's clock from the first one. Each
    node keeps ``use_sim_time: true`` and a sim-time clock. (rclpy 7.1's per-node
    ``Node._time_source``; without it the nodes simply keep their own subscriptions.)"""
    source = getattr(nodes[0], "_time_source", None) if nodes else None
    if source is None or not source.ros_time_is_active:
        return
    for node in nodes[1:]:
        own = getattr(node, "_time_source", None)
        if own is None or not own.ros_time_is_active:
            continue
        own.detach_node()
        source.attach_clock(node.get_clock())
