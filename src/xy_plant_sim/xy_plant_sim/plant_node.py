"""``plant_node``: integrates both PMLSM axes and owns simulated time.

Step k: publish ``/clock`` = t_k and the encoder readings ``/xy/state`` stamped k; wait for
both axis commands stamped k; integrate to t_{k+1}; publish ``/xy/plant/truth`` and
stamped k. After the last step it publishes the run-end marker. It starts
once every node named in ``graph.expect`` announced itself, and never runs more than
``graph.recorder_window_steps`` ahead of the recorder's acknowledgements.

Run: ``ros2 run xy_plant_sim plant_node --ros-args --params-file experiment.yaml``
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from xy_interfaces_py import contract, ros
from xy_interfaces_py.node_base import LockstepNode, console_main, finite
from xy_interfaces_py.parameters import dump_params_file

from .plant import PlantConfig, XyPlant


class PlantNode(LockstepNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("plant", **kwargs)
        self.plant = XyPlant(PlantConfig.from_params(self.values,
                                                     str(self.values["experiment.case"])))
        self.expected = set(self.local["graph.expect"])  # type: ignore[arg-type]
        if not self.with_recorder:
            self.expected.discard("recorder")
        self.window = int(self.local["graph.recorder_window_steps"])  # type: ignore[arg-type]
        self.ready: set[str] = set()
        self.k = 0
        self.running = False
        self.recorder_step = -1
        self.commands: dict[str, dict[int, float]] = {"x": {}, "y": {}}
        self.clock_pub = self.create_publisher(Clock, contract.CLOCK, ros.STREAM_QOS)
        self.state_pub = self.create_publisher(JointState, contract.STATE, ros.STREAM_QOS)
        self.truth_pub = self.create_publisher(JointState, contract.TRUTH, ros.STREAM_QOS)
        self.clock_msg = ros.ClockBuilder(self.period_ns)
        self.state_msg = ros.JointStateBuilder(self.period_ns, contract.AXES)
        self.truth_msg = ros.JointStateBuilder(self.period_ns, contract.TRUTH_NAMES)
        config_pub = self.create_publisher(String, contract.CONFIG, ros.LATCHED_QOS)
        config_pub.publish(String(data=dump_params_file(self.values)))
        for axis in contract.AXES:
            self.watch(self.create_subscription(
                JointState, contract.COMMAND[axis], self._command_callback(axis),
                ros.STREAM_QOS))
        self.create_subscription(String, contract.READY, self.on_ready, ros.LATCHED_QOS)
        self.create_subscription(Clock, contract.RECORDER_ACK, self.on_ack, ros.STREAM_QOS)

    def started(self) -> bool:
        return self.running

    def on_ready(self, msg: String) -> None:
        self.ready.add(msg.data)
        self.maybe_start()

    def _housekeeping(self) -> None:
        super()._housekeeping()
        self.maybe_start()

    def maybe_start(self) -> None:
        """Start stepping once every expected node is ready and both commands have writers."""
        if self.running or not (self.expected <= self.ready and self.handshake_done()):
            return
        self.running = True
        self.get_logger().info(f"{', '.join(sorted(self.expected))} ready: stepping "
                               f"{self.steps} steps")
        self.publish_step()

    def on_ack(self, msg: Clock) -> None:
        self.recorder_step = contract.header_step(msg, self.period_ns)
        self.advance()

    def _command_callback(self, axis: str) -> Callable[[JointState], None]:
        return lambda msg: self.on_command(axis, msg)

    def on_command(self, axis: str, msg: JointState) -> None:
        step = contract.header_step(msg, self.period_ns)
        force, _ = contract.parse_command(msg)
        if step < self.k:
            return  # a repeat delivered to a late-matched reader
        self.commands[axis][step] = force
        self.advance()

    def advance(self) -> None:
        """Step while both commands of the current step are in (and the recorder keeps up)."""
        cx, cy = self.commands["x"], self.commands["y"]
        while (self.running and self.run_status is None and self.k in cx and self.k in cy
               and (not self.with_recorder or self.k - self.recorder_step <= self.window)):
            k = self.k
            fx, fy = cx.pop(k), cy.pop(k)
            if not finite(fx, fy):
                self.abort(f"plant: non-finite command at step {k}: x {fx!r}, y {fy!r}")
                return
            ax, ay = self.plant.axes
            px, py, vx, vy = ax.position_m, ay.position_m, ax.velocity_mps, ay.velocity_mps
            self.plant.step(fx, fy, k * self.period_s, self.period_s)
            (lx, ly), (mx, my) = self.plant.load_force_n, self.plant.added_mass_kg
            self.truth_pub.publish(self.truth_msg(k, (px, py, mx, my), (vx, vy, 0.0, 0.0),
                                                  (ax.force_n, ay.force_n, lx, ly)))
            self.k = k + 1
            self.progress = self.k
            if self.k == self.steps:
                self.end_run(contract.RUN_COMPLETE, f"all {self.steps} steps done", k)
                return
            self.publish_step()

    def publish_step(self) -> None:
        k = self.k
        self.clock_pub.publish(self.clock_msg(k))
        self.state_pub.publish(self.state_msg(k, self.plant.measured()))


main = console_main(PlantNode)

if __name__ == "__main__":
    raise SystemExit(main())
