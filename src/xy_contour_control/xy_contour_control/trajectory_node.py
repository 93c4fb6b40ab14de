"""``trajectory_node``: streams the reference ``/xy/reference`` in windows of
``REFERENCE_POINTS`` steps, up to ``graph.lookahead_steps`` ahead of the plant (it follows
``/clock``), so that it stays off the critical path. The reference is sampled block by block
exactly as the offline simulator does.

Run: ``ros2 run xy_contour_control trajectory_node --ros-args --params-file experiment.yaml``
"""

from __future__ import annotations

from typing import Any

from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import JointTrajectory

from xy_interfaces_py import contract, ros
from xy_interfaces_py.node_base import LockstepNode, console_main

from .config import ExperimentConfig
from .trajectory import REFERENCE_CHUNK, reference_chunk


class TrajectoryNode(LockstepNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("trajectory_node", **kwargs)
        self.config = ExperimentConfig(self.values)
        self.trajectory = self.config.trajectory()
        self.lookahead = int(self.local["graph.lookahead_steps"])  # type: ignore[arg-type]
        self.pub = self.create_publisher(JointTrajectory, contract.REFERENCE, ros.STREAM_QOS)
        self.msg = ros.TrajectoryBuilder(self.period_ns, contract.AXES)
        self.watch(self.create_subscription(Clock, contract.CLOCK, self.on_clock,
                                            ros.STREAM_QOS))
        self.next_k = 0
        self._chunk_start = -1
        self._chunk: list[list[float]] = []
        self.publish_until(self.lookahead - 1)

    def on_clock(self, msg: Clock) -> None:
        k = contract.header_step(msg, self.period_ns)
        self.progress = k + 1
        self.publish_until(k + self.lookahead)

    def publish_until(self, last: int) -> None:
        """Publish every window whose first step is at most ``last``."""
        while self.next_k <= min(last, self.steps - 1):
            k = self.next_k
            start = k - k % REFERENCE_CHUNK
            if start != self._chunk_start:
                s = reference_chunk(self.trajectory, start,
                                    min(REFERENCE_CHUNK, self.steps - start), self.period_s)
                self._chunk = [a.tolist() for a in (s.x, s.y, s.vx, s.vy, s.ax, s.ay)]
                self._chunk_start = start
            count = min(contract.REFERENCE_POINTS, self.steps - k)
            x, y, vx, vy, ax, ay = self._chunk
            points = [((x[i], y[i]), (vx[i], vy[i]), (ax[i], ay[i]))
                      for i in range(k - start, k - start + count)]
            self.pub.publish(self.msg(k, points))
            self.next_k = k + count


main = console_main(TrajectoryNode)

if __name__ == "__main__":
    raise SystemExit(main())
