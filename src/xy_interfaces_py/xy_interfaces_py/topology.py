"""The node graph as one table (pure: no rclpy).

Every runner takes the graph from :data:`GRAPH`: the multi-process runner and
``scripts/run_experiment.sh`` start one process per row (``python -m xy_interfaces_py.topology``
prints the rows for the script), the single-process runner builds one node per row, and the
plant waits for every row but its own before it steps (the default of ``graph.expect``).

A row's ``name`` is the node's name and what it announces on ``/xy/ready``; ``parameters``
are the node's own parameters (``-p axis:='x'`` on the command line, parameter overrides in
process); a node whose name differs from its executable is renamed (``-r __node:=axis_x``).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass


@dataclass(frozen=True)
class GraphNode:
    """One node of the graph: its name, where ``ros2 run`` finds it (package, executable),
    the class an in-process run builds (``module:Class``, imported only then: the table
    names the node packages without depending on them) and its own parameters."""

    name: str
    package: str
    executable: str
    node_class: str
    parameters: tuple[tuple[str, str], ...] = ()

    def ros_arguments(self) -> tuple[str, ...]:
        """The node's own ``--ros-args`` (after the params file): its parameters and, where
        its name is not its executable's, the remapped node name. String values are quoted
        for YAML (a bare ``y`` would read as ``true``)."""
        args: list[str] = []
        for key, value in self.parameters:
            args += ["-p", f"{key}:='{value}'"]
        if self.name != self.executable:
            args += ["-r", f"__node:={self.name}"]
        return tuple(args)


#: The node that owns sim time; it waits for every other node.
PLANT = "plant"
#: The node that writes the bag.
RECORDER = "recorder"

#: Every node of the graph, in start order (the plant last: it starts the stepping).
_CC = "xy_contour_control.ros."
GRAPH: tuple[GraphNode, ...] = (
    GraphNode(RECORDER, "xy_contour_control", "recorder", _CC + "recorder_node:RecorderNode"),
    GraphNode("trajectory_node", "xy_contour_control", "trajectory_node",
              _CC + "trajectory_node:TrajectoryNode"),
    GraphNode("coupling_node", "xy_contour_control", "coupling_node",
              _CC + "coupling_node:CouplingNode"),
    GraphNode("axis_x", "xy_contour_control", "axis_node", _CC + "axis_node:AxisNode",
              (("axis", "x"),)),
    GraphNode("axis_y", "xy_contour_control", "axis_node", _CC + "axis_node:AxisNode",
              (("axis", "y"),)),
    GraphNode(PLANT, "xy_plant_sim", "plant_node", "xy_plant_sim.ros.plant_node:PlantNode"),
)

#: What the plant waits for before it steps.
EXPECTED_BY_PLANT: tuple[str, ...] = tuple(n.name for n in GRAPH if n.name != PLANT)


def main() -> int:
    """Print one row per node for shell scripts: ``name package executable [ros args...]``."""
    for node in GRAPH:
        print(" ".join((node.name, node.package, node.executable, *node.ros_arguments())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
