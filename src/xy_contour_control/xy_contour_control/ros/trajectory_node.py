"""``trajectory_node``: streams the reference ``/xy/reference`` in windows of
``REFERENCE_POINTS`` steps ahead of the plant, so that it stays off the critical path. With a
recorder in the graph it follows the recorder's acknowledgements (one every 50 steps): the
plant is never more than ``graph.recorder_window_steps`` past the last one, so the node streams
that far plus ``graph.lookahead_steps`` ahead of it and is woken once in 50 steps instead of
every step; without a recorder, or in real-time mode (where the plant does not wait for the
recorder), it follows ``/clock`` (raw), ``graph.lookahead_steps`` ahead.
``/clock`` carries no run identity; what a foreign ``/clock`` can do here is harmless: make this
node stream its own run's reference early. The reference is sampled block by block exactly as
the offline simulator does.

Run: ``ros2 run xy_contour_control trajectory_node --ros-args --params-file experiment.yaml``
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import Any

from xy_graph.ros.node import LockstepNode, console_main
from xy_interfaces_py import cdr, contract
from xy_interfaces_py.contract import Reference
from xy_interfaces_py.errors import MessageError

from ..core.experiment import load_experiment_values, trajectory
from ..core.trajectory import REFERENCE_CHUNK, reference_chunk


class TrajectoryNode(LockstepNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("trajectory_node", loader=load_experiment_values, **kwargs)

    def setup_run(self) -> None:
        self.trajectory = trajectory(self.config)
        self.pub = self.publisher(contract.REFERENCE)
        self.msg = cdr.trajectory(contract.AXES, run_id=self.run_id)
        self.new_point = partial(cdr.trajectory_point, period_ns=self.experiment.period_ns)
        if self.graph.recorder and not self.graph.realtime_rate_hz:
            self.ahead = self.graph.recorder_window_steps + self.graph.lookahead_steps
            self.subscribe(contract.RECORDER_ACK, self.on_ack, watched=False)
        else:
            self.ahead = self.graph.lookahead_steps
            self.subscribe(contract.CLOCK, self.on_clock, raw=True)  # bytes: no message
        self.next_k = 0
        self._chunk_start = -1
        self._chunk: list[Reference] = []

    def before_ready(self) -> None:
        self.publish_until(self.ahead - 1)

    def on_ack(self, msg: Any) -> None:
        """The recorder holds step a: the plant is at most ``recorder_window_steps`` past
        (once the run is over the plant makes no more steps: the recorder's acknowledgements
        while it drains ask for nothing)."""
        if not self.announced or msg.frame_id != self.run_id or not self.taking:
            return  # (another run's recorder, or the run is over)
        self.follow(contract.RECORDER_ACK, lambda: contract.read_ack(
            msg, self.experiment.period_ns))

    def on_clock(self, data: bytes) -> None:
        """The plant is at step k: stream the reference ``graph.lookahead_steps`` ahead."""
        if self.announced:
            self.follow(contract.CLOCK, lambda: contract.read_clock_cdr(
                data, self.experiment.period_ns))

    def follow(self, topic: str, read: Callable[[], int]) -> None:
        """The plant is at least at the step ``read()`` gives (rejected if unreadable):
        stream the reference ``self.ahead`` steps past it."""
        try:
            k = read()
        except MessageError as exc:
            self.reject(topic, str(exc))
            return
        self.set_sim_time(k * self.experiment.period_ns)
        self.progressed(max(self.progress, k + 1))
        self.publish_until(k + self.ahead)

    def publish_until(self, last: int) -> None:
        """Publish every window whose first step is at most ``last``."""
        steps, period_ns = self.experiment.steps, self.experiment.period_ns
        while self.next_k <= min(last, steps - 1):
            k = self.next_k
            start = k - k % REFERENCE_CHUNK
            if start != self._chunk_start:
                s = reference_chunk(self.trajectory, start, min(REFERENCE_CHUNK, steps - start),
                                    self.experiment.period_s)
                self._chunk = [Reference(*v) for v in zip(s.x.tolist(), s.y.tolist(),
                                                          s.vx.tolist(), s.vy.tolist(),
                                                          s.ax.tolist(), s.ay.tolist())]
                self._chunk_start = start
            count = min(contract.REFERENCE_POINTS, steps - k)
            window = self._chunk[k - start:k - start + count]
            self.pub.publish(contract.write_reference(self.msg, k, period_ns, window,
                                                      self.new_point))
            self.next_k = k + count


main = console_main(TrajectoryNode)

if __name__ == "__main__":
    raise SystemExit(main())
