"""``recorder``: writes every topic of the run, ``/clock`` and the run-end marker included, to a
rosbag2-style MCAP bag (see :mod:`.bag_writer`), from the serialized bytes rclpy receives.

It acknowledges its progress on ``/xy/recorder/ack`` so that the plant never outruns it by
more than ``graph.recorder_window_steps`` (nothing is dropped), closes the bag when the run
ended and every per-step topic reached the last step (or after ``graph.timeout_s``), and
announces the closed bag on ``/xy/recorder/done``. On SIGINT/SIGTERM it records an
"aborted" run-end marker and closes the bag cleanly.

Run: ``ros2 run xy_contour_control recorder --ros-args --params-file experiment.yaml
-p bag.path:=runs/my_run``
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Any

from rclpy.serialization import serialize_message

from xy_interfaces_py import contract
from xy_interfaces_py.errors import MessageError
from xy_interfaces_py.parameters import ParamSpec, dump_params_file
from xy_interfaces_py.ros import messages
from xy_interfaces_py.ros.runtime import SINGLE_WRITER, LockstepNode, console_main
from xy_interfaces_py.topology import RECORDER

from ..core.experiment import load_experiment_values
from .bag_writer import BagWriter

BAG_PARAMETER = ParamSpec("bag.path", "", "directory of the new bag (default: "
                          "xyc_<date>_<time> in the working directory)")
ACK_EVERY = 50


class RecorderNode(LockstepNode):
    def __init__(self, bag_path: str | None = None, progress: bool = True,
                 **kwargs: Any) -> None:
        super().__init__(RECORDER, extra=[BAG_PARAMETER], loader=load_experiment_values,
                         **kwargs)
        path = bag_path or str(self.local["bag.path"]) or time.strftime("xyc_%Y%m%d_%H%M%S")
        depths = {t: messages.qos_for(t).depth for t in contract.RECORDED_TOPICS}
        self.bag = BagWriter(path, depths, dump_params_file(self.config.values), self.run_id)
        self.show_progress = progress
        steps = self.experiment.steps
        self.last_step = {t: -1 for t in (*contract.PER_STEP_TOPICS, contract.REFERENCE)}
        self.final_step = {t: steps - 1 for t in self.last_step}
        self.final_step[contract.REFERENCE] = contract.last_reference_stamp(steps)
        self.run_end_seen = False
        self.ack_pub = self.publisher(contract.RECORDER_ACK)
        self.ack_msg = messages.ack(self.run_id)
        self._frame_id = contract.frame_id_bytes(self.run_id)
        self.done_pub = self.publisher(contract.RECORDER_DONE)
        self._acked = -1
        self._started_at = 0.0
        self._next_report = max(1, steps // 10)
        self._report_by = time.monotonic() + 10.0
        for topic in contract.RECORDED_TOPICS:
            self.subscribe(topic, self._raw_callback(topic), raw=True,
                           watched=topic != contract.RUN_END)

    def _raw_callback(self, topic: str) -> Callable[[bytes], None]:
        return lambda data: self.on_message(topic, data)

    def on_message(self, topic: str, data: bytes) -> None:
        """Record a message of this run (another run's ends this one, see
        :meth:`~LockstepNode.take`). A message of the run is recorded as it came, unusable
        ones too (the scorer rejects them as the nodes did), except one stamped before 0,
        which MCAP cannot hold: rejected here."""
        if self.bag.closed:
            return
        if topic == contract.CONFIG:
            if self.config_run(data) == self.run_id:
                self.bag.write(topic, 0, data)
            return
        if topic != contract.CLOCK and not contract.of_run_cdr(data, self._frame_id):
            run = contract.frame_id_of(data)
            if run is None:
                self.reject(topic, "too short to hold a header")
            elif topic in SINGLE_WRITER:
                self.foreign(topic, run)
            return  # (another run's end marker is not this run's)
        try:
            log_time = contract.stamp_ns(data)
        except MessageError as exc:
            self.reject(topic, str(exc))
            return
        if log_time < 0:
            self.reject(topic, f"stamp {log_time} ns is before step 0")
            return
        self.bag.write(topic, log_time, data)
        if topic == contract.RUN_END:
            self.run_end_seen = True
            self.maybe_close()
        else:
            step = log_time // self.experiment.period_ns
            if step > self.last_step[topic]:
                self.last_step[topic] = step
            if topic == contract.STATE:
                self.on_state_step(step)
            if self.run_end_seen:
                self.maybe_close()

    @staticmethod
    def config_run(data: bytes) -> str | None:
        """The run id of a serialized ``/xy/config`` (its text's first line)."""
        from rclpy.serialization import deserialize_message

        try:
            return contract.read_tagged(deserialize_message(data, messages.message_type(
                contract.CONFIG)))[0]
        except Exception:  # noqa: BLE001 - undecodable bytes belong to no run
            return None

    def on_state_step(self, step: int) -> None:
        if step == 0:
            self._started_at = time.monotonic()
            self._report_by = self._started_at + 10.0
        self.progress = step + 1
        steps = self.experiment.steps
        if step - self._acked >= ACK_EVERY:
            self._acked = step
            self.ack_pub.publish(contract.write_ack(self.ack_msg, step,
                                                    self.experiment.period_ns))
        if self.show_progress and (step + 1 >= self._next_report or (
                step % ACK_EVERY == 0 and time.monotonic() > self._report_by)):
            # every tenth of the run, and at least every 10 s of a long one
            now = time.monotonic()
            rate = (step + 1) / max(now - self._started_at, 1e-9)
            print(f"recorder: {step + 1}/{steps} steps, {rate:,.0f} steps/s",
                  file=sys.stderr, flush=True)
            while self._next_report <= step + 1:
                self._next_report += max(1, steps // 10)
            self._report_by = now + 10.0

    def maybe_close(self) -> None:
        complete = all(s >= self.final_step[t] for t, s in self.last_step.items())
        if self.run_end_seen and (complete or self.run_status == contract.RUN_ABORTED):
            self.close()

    def on_tick(self) -> None:
        age = self.run_end_age_s()
        if age is not None and not self.bag.closed and age > self.graph.timeout_s:
            self.get_logger().error("run ended but some per-step topics are incomplete: "
                                    f"{self.last_step}")
            self.close()

    def close(self) -> None:
        if self.bag.closed:
            return
        self.bag.close()
        self.done_pub.publish(messages.text(str(self.bag.path), self.run_id))
        self.finished = True

    def on_stop(self) -> None:
        if not self.bag.closed:
            if not self.run_end_seen:
                step = max(self.last_step.values())
                data = serialize_message(messages.run_end(
                    max(step, 0), self.experiment.period_ns, contract.RUN_ABORTED,
                    "recorder stopped by a signal", self.experiment.steps, self.run_id))
                self.bag.write(contract.RUN_END, contract.stamp_ns(data), data)
            self.close()
        super().on_stop()


main = console_main(RecorderNode)

if __name__ == "__main__":
    raise SystemExit(main())
