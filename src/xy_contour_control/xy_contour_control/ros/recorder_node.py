"""``recorder``: writes every topic of the run, ``/clock`` and the run-end marker included, to a
rosbag2-style MCAP bag (see :mod:`.bag_writer`), from the serialized bytes rclpy receives.

It acknowledges its progress on ``/xy/recorder/ack`` so that the plant never outruns it by
more than ``graph.recorder_window_steps`` (nothing is dropped), closes the bag when the run
ended and every per-step topic reached the last step, and announces the closed bag on
``/xy/recorder/done``. A run that ended otherwise (aborted, tripped) is drained first: the bag
closes once nothing came for :data:`QUIET_TICKS` (what the peers sent before they stopped is
recorded, a recorder that was frozen included) and every step the run-end markers say was
published is in (the peers keep their writers, and with them what a frozen recorder has yet
to receive, as long: Fast DDS resends it at its next heartbeat), at the latest
``graph.close_timeout_s`` (counted in ticks) after the run end. On SIGINT/SIGTERM (or the
launcher's peer-lost signal) it records an "aborted" run-end marker, drains what arrives
within the stop's grace time and closes the bag cleanly.

Run: ``ros2 run xy_contour_control recorder --ros-args --params-file experiment.yaml
-p bag.path:=runs/my_run``
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Any

from rclpy.serialization import serialize_message

from xy_graph.core.phases import Phase
from xy_graph.ros.node import SINGLE_WRITER, STALL_S, TICK_S, LockstepNode, console_main
from xy_interfaces_py import contract
from xy_interfaces_py.errors import BagError, MessageError
from xy_interfaces_py.parameters import ParamSpec, dump_params_file
from xy_interfaces_py.ros import messages
from xy_interfaces_py.topology import PLANT, RECORDER

from ..core.experiment import load_experiment_values
from .bag_writer import BagWriter

BAG_PARAMETER = ParamSpec("bag.path", "", "directory of the new bag (default: "
                          "xyc_<date>_<time> in the working directory)")
ACK_EVERY = 50
#: What a node's run-end marker at progress ``P`` tells was published: topic -> ``P +``
#: offset (an axis at ``P`` sent its commands to ``P - 1`` and had the state of ``P - 1``).
PUBLISHED = {
    PLANT: {contract.TRUTH: -1, contract.STATE: 0, contract.CLOCK: 0},
    **{f"axis_{a}": {contract.COMMAND[a]: -1, contract.STATE: -1} for a in contract.AXES},
    "coupling_node": {contract.COMPENSATION: -1, contract.STATE: -1},
}
#: Recorded topics the handshake does not wait for: written only when something happens
#: (the run end, a gain change) or only in real-time mode (what the plant applied).
UNWATCHED = (contract.RUN_END, contract.PARAMETER_CHANGES, contract.APPLIED)
#: Once an incomplete run ended, the bag closes after this many ticks (20 ms of steady time
#: each) in a row with no message between them: counted in ticks, not read off the clock,
#: so that a recorder that was frozen (SIGSTOP) drains its queue before it calls it quiet.
QUIET_TICKS = 13


class RecorderNode(LockstepNode):
    follows_run_end = False
    closes_the_bag = True

    def __init__(self, bag_path: str | None = None, progress: bool = True,
                 **kwargs: Any) -> None:
        super().__init__(RECORDER, extra=[BAG_PARAMETER], loader=load_experiment_values,
                         **kwargs)
        self._bag_path, self._show_progress = bag_path, progress

    def setup_run(self) -> None:
        """The bag is created here (a path that cannot take it fails the configure: one
        line, exit 5)."""
        progress = self._show_progress
        path = (self._bag_path or str(self.local["bag.path"])
                or time.strftime("xyc_%Y%m%d_%H%M%S"))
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
        self._quiet_ticks = 0
        self._peer_lost_ticks: int | None = None
        self.expected_steps: dict[str, int] = {}
        #: the stepping nodes whose run-end marker (their own or a follow-up) is in
        self.marked: set[str] = set()
        #: whether this recorder's process did not run for a while (its ticks say so)
        self.was_frozen = False
        self._last_tick_at = time.monotonic()
        self._idle_ticks = 0
        self._recorded_since_tick = False
        self._own_marker = b""
        self._started_at = 0.0
        self._next_report = max(1, steps // 10)
        self._report_by = time.monotonic() + 10.0
        for topic in contract.RECORDED_TOPICS:
            self.subscribe(topic, self._raw_callback(topic), raw=True,
                           watched=topic not in UNWATCHED)

    def _raw_callback(self, topic: str) -> Callable[[bytes], None]:
        return lambda data: self.on_message(topic, data)

    def on_message(self, topic: str, data: bytes) -> None:
        """Record a message of this run (another run's ends this one, see
        :meth:`~LockstepNode.take`). A message of the run is recorded as it came, unusable
        ones too (the scorer rejects them as the nodes did), except one stamped before 0,
        which MCAP cannot hold: rejected here."""
        if self.bag.closed:
            return
        self._quiet_ticks = 0
        try:
            self.record(topic, data)
        except BagError as exc:  # the disk is full: end the run, keep what the file holds
            self.bag_failed(exc)

    def record(self, topic: str, data: bytes) -> None:
        """:meth:`on_message`'s work (BagError: the bag cannot take it)."""
        if topic == contract.CONFIG:
            if self.config_run(data) == self.run_id:
                self.bag.write(topic, 0, data)
            return
        if topic == contract.RUN_END and data == self._own_marker:
            return  # this recorder's own marker, written when it was sent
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
        self._idle_ticks = 0
        self._recorded_since_tick = True
        if topic == contract.RUN_END:
            self.run_end_seen = True
            self.note_end(data)
            self.maybe_close()
        elif topic in self.last_step:
            step = log_time // self.experiment.period_ns
            if step > self.last_step[topic]:
                self.last_step[topic] = step
            if topic == contract.STATE:
                self.on_state_step(step)
            elif topic == contract.CLOCK:
                self.set_sim_time(log_time)
            if self.run_end_seen:
                self.maybe_close()

    def note_end(self, data: bytes) -> None:
        """From a node's run-end marker (stamped at its progress ``P``: steps ``0 .. P - 1``
        done), the steps known to have been published (:data:`PUBLISHED`); an incomplete
        run's bag is not called drained before they are in."""
        from rclpy.serialization import deserialize_message

        try:
            end = contract.read_run_end(deserialize_message(
                data, messages.message_type(contract.RUN_END)))
        except Exception:  # noqa: BLE001 - an unreadable marker tells nothing more
            return
        progress = contract.stamp_ns(data) // self.experiment.period_ns
        self.marked.add(end.node)
        last = self.experiment.steps - 1
        for topic, offset in PUBLISHED.get(end.node, {}).items():
            step = min(progress + offset, last)
            if step > self.expected_steps.get(topic, -1):
                self.expected_steps[topic] = step

    def drained(self) -> bool:
        """Whether every step the run-end markers say was published is in: the marker that
        ended the run and the follow-up of each node that saw it (where it stood). A node
        that died sends none: nobody retransmits what it sent, so nothing is waited for.

        But what a recorder missed while it was frozen (:attr:`was_frozen`) comes back in
        bursts, at its writers' heartbeats (Fast DDS: seconds apart), a follow-up marker
        too: then quiet for a moment is no sign that all is in, and it waits for the marker
        of every node that steps (:data:`PUBLISHED`) unless the launcher said a process of
        the run is gone (its marker will never come); ``graph.close_timeout_s`` of nothing
        recorded ends the wait at the latest (:meth:`on_tick`)."""
        if (self.was_frozen and self._peer_lost_ticks is None
                and not set(PUBLISHED) <= self.marked):
            return False
        return all(self.last_step.get(t, -1) >= s for t, s in self.expected_steps.items())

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
        self.progressed(step + 1)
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
        """Close a complete run's bag as soon as every per-step topic reached its last step
        (an incomplete run's is drained, see :meth:`on_tick`)."""
        if self.run_end_seen and all(s >= self.final_step[t]
                                     for t, s in self.last_step.items()):
            self.close()

    def on_tick(self) -> None:
        now = time.monotonic()
        if now - self._last_tick_at > STALL_S:  # (this process did not run meanwhile)
            self.was_frozen = True
        self._last_tick_at = now
        self._quiet_ticks += 1
        if self._peer_lost_ticks is not None:
            self._peer_lost_ticks += 1
            if self._peer_lost_ticks > QUIET_TICKS:
                self.record_own_end("peer lost: another process of the run ended (its "
                                    "launcher said so)")
        run = self.run
        if run is None or not run.over or self.bag.closed or not self.run_end_seen:
            return
        if run.phase is Phase.ENDED:
            run.go(Phase.DRAINING)
        # ticks, not the clock: a recorder that was frozen has its whole time to drain, and
        # one that records still (a backlog coming in) is not given up on
        self._idle_ticks += 1
        if self._recorded_since_tick:  # draining: tell the peers, who wait for the bag
            self._recorded_since_tick = False
            self.ack_pub.publish(contract.write_ack(self.ack_msg, max(self.last_step[
                contract.STATE], 0), self.experiment.period_ns))
        complete = self.run_status == contract.RUN_COMPLETE
        # (a real-time run ends complete with the controllers' last steps never sent)
        if ((not complete or self.graph.realtime_rate_hz)
                and self._quiet_ticks >= QUIET_TICKS and self.drained()):
            self.close()
        elif self._idle_ticks * TICK_S > self.graph.close_timeout_s:
            unmarked = sorted(set(PUBLISHED) - self.marked)
            self.get_logger().error(
                f"run ended; nothing more came for {self.graph.close_timeout_s:g} s: "
                + (f"no run-end marker from {', '.join(unmarked)}; " if unmarked
                   and not complete else "")
                + f"last steps {self.last_step}")
            self.close()

    def close(self) -> None:
        if self.bag.closed:
            return
        try:
            self.bag.close()
        except BagError as exc:
            self.bag_failed(exc)
        self.done_pub.publish(messages.text(str(self.bag.path), self.run_id))
        self.finish()

    def bag_failed(self, exc: BagError) -> None:
        """The bag cannot take more (a full disk): the run ends as aborted with the reason,
        the file keeps what it holds, and the recorder exits with the bag's code (5)."""
        self.error = exc
        print(f"{self.get_name()}: error: {exc}", file=sys.stderr, flush=True)
        self.bag.abandon()
        self.abort(f"{self.get_name()}: {exc} at step {self.progress}")
        self.done_pub.publish(messages.text(str(self.bag.path), self.run_id))
        self.finish()

    def finish(self) -> None:
        if self.run is not None and not self.run.over:
            self._done = True  # (closed with no run end heard: a stop)
        super().finish()

    def on_stop(self, peer_lost: bool = False) -> None:
        """Record an aborted run-end marker unless one came (a lost peer: unless a peer's
        comes within :data:`QUIET_TICKS`, a peer that saw the loss first names it better); keep
        recording what still arrives until the bag closes (:meth:`destroy_node` at the
        latest)."""
        if peer_lost:
            self._peer_lost_ticks = 0
        else:
            self.record_own_end("stopped by a signal")

    def on_shutdown(self, state: Any) -> Any:
        """As every node's; one that was never active (the run did not start) closes its bag
        at once, with its own aborted marker."""
        if self.run is not None and not self._active:
            self.record_own_end("shut down before the run started")
            self.close()
        return super().on_shutdown(state)

    def record_own_end(self, why: str) -> None:
        """Write this recorder's aborted run-end marker (none came from the run) and send it,
        so that the other nodes end the run too."""
        if self.bag.closed or self.run_end_seen or self.run is None:
            return
        step = max(self.last_step.values())
        reason = f"recorder: {why} at step {step + 1}"
        marker = messages.run_end(max(step, 0), self.experiment.period_ns,
                                  contract.RUN_ABORTED, reason, self.experiment.steps,
                                  self.run_id, self.get_name())
        data = serialize_message(marker)
        self._own_marker = data
        try:
            self.bag.write(contract.RUN_END, contract.stamp_ns(data), data)
        except BagError as exc:
            self.bag_failed(exc)
            return
        self.run_end_seen = True
        if self.run.end(contract.RUN_ABORTED, reason, step + 1, time.monotonic(),
                        failure=True):
            self.run_end_pub.publish(marker)

    def destroy_node(self) -> None:
        if self.run is not None:
            self.close()
        super().destroy_node()


main = console_main(RecorderNode)

if __name__ == "__main__":
    raise SystemExit(main())
