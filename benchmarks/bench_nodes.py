"""Python cost per step of the nodes' callbacks, in process, without DDS in the way.

Run on purpose, not as a test:  .venv/bin/python benchmarks/bench_nodes.py [--steps N]
Builds the axis, coupling and plant nodes (no peers, no recorder), hands their subscriptions'
callbacks prepared messages of ``N`` steps as the graph delivers them (serialized bytes; a
reference window every 16 steps) and prints the wall time per step of each node's own work:
decoding, parsing with the contract, the by-stamp join, stepping the core object, encoding
and publishing (to no subscriber).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from typing import Any

from xy_graph.core.environment import ensure_ros_environment
from xy_graph.core.phases import Phase
from xy_interfaces_py import cdr, contract
from xy_interfaces_py.contract import Reference

PERIOD_NS = 100_000


def per_step_us(steps: int, node: Any, body: Callable[[Any, int], None]) -> float:
    started = time.perf_counter()
    for k in range(steps):
        body(node, k)
    return (time.perf_counter() - started) / steps * 1e6


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=20_000)
    n = parser.parse_args().steps
    ensure_ros_environment()
    os.environ.setdefault("ROS_DOMAIN_ID", "97")
    import rclpy
    from rclpy.parameter import Parameter

    from xy_contour_control.ros.axis_node import AxisNode
    from xy_contour_control.ros.coupling_node import CouplingNode
    from xy_plant_sim.ros.plant_node import PlantNode

    rclpy.init()
    period = contract.REFERENCE_POINTS
    states = [cdr.encode(contract.write_state(cdr.joint_state(contract.AXES), k, PERIOD_NS,
                                              (1e-6 * k, 2e-6 * k))) for k in range(n)]
    refs = [cdr.encode(contract.write_reference(
        cdr.trajectory(contract.AXES), k, PERIOD_NS,
        [Reference(1e-6 * (k + i), 2e-6 * (k + i), 0.01, 0.02, 0.0, 0.0) for i in range(period)],
        lambda i: cdr.trajectory_point(i, PERIOD_NS))) for k in range(0, n, period)]
    comps = [cdr.encode(contract.write_compensation(
        cdr.trajectory(contract.COMPENSATION_NAMES, 1), k, PERIOD_NS, 1e-7, (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0))) for k in range(n)]
    commands = {axis: [cdr.encode(contract.write_command(cdr.joint_state(
        contract.command_names(axis, "M3")), k, PERIOD_NS, 1.0, (0.0, 0.0, 0.0)))
        for k in range(n)] for axis in contract.AXES}
    overrides = [Parameter("experiment.duration_s", value=n * 1e-4 + 1.0),
                 Parameter("graph.recorder", value=False),
                 # the prepared messages are not a physical run: no limit may end it
                 *(Parameter(f"limits.{name}", value=1e6) for name in (
                     "following_error_m", "min_following_error_m", "contour_error_m",
                     "travel_m", "saturation_s"))]
    def taker(node: Any, topic: str) -> Callable[[bytes], None]:
        """What the node's subscription of ``topic`` calls with each message's bytes."""
        (sub,) = [s for s in node.subscriptions if s.topic_name == topic]
        return sub.callback  # type: ignore[no-any-return]

    def axis_step(node: AxisNode, k: int) -> None:
        if k % period == 0:
            node.take_ref(refs[k // period])
        node.take_state(states[k])
        node.take_comp(comps[k])

    def coupling_step(node: CouplingNode, k: int) -> None:
        if k % period == 0:
            node.take_ref(refs[k // period])
        node.take_state(states[k])

    def plant_step(node: PlantNode, k: int) -> None:
        node.take_x(commands["x"][k])
        node.take_y(commands["y"][k])

    def wire(node: Any) -> Any:
        for name, topic in (("take_ref", contract.REFERENCE), ("take_state", contract.STATE),
                            ("take_comp", contract.COMPENSATION),
                            ("take_x", contract.COMMAND["x"]),
                            ("take_y", contract.COMMAND["y"])):
            if any(s.topic_name == topic for s in node.subscriptions):
                setattr(node, name, taker(node, topic))
        return node

    print(f"{n:,} steps, python {sys.version.split()[0]}")
    cases: list[tuple[str, Callable[[], Any], Callable[[Any, int], None]]] = [
        ("axis node", lambda: AxisNode(axis="x", parameter_overrides=overrides), axis_step),
        ("coupling node", lambda: CouplingNode(parameter_overrides=overrides), coupling_step),
        ("plant node", lambda: PlantNode(parameter_overrides=overrides), plant_step)]
    for label, make, step in cases:
        made = make()  # one at a time: a publisher with no subscriber in this process
        made.trigger_configure()
        made.run.go(Phase.READY)  # as after its handshake
        node = wire(made)
        if isinstance(node, PlantNode):
            node.running = True  # as if every peer had announced itself
            node.begin_stepping()
        print(f"{label:14} {per_step_us(n - 1, node, step):6.1f} us/step")
        node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
