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
within the stop's grace time and closes the bag cleanly. With ``graph.live_view_port`` it
also serves every message it records, the same bytes at the same log time, to Foxglove
(:mod:`.live_view`).

Run: ``ros2 run xy_contour_control recorder --ros-args --params-file experiment.yaml
-p bag.path:=runs/my_run``
"""

from __future__ import annotations

import sys
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from typing import Any

from rclpy.serialization import serialize_message

from xy_graph.core.diagnostics import Reading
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
UNWATCHED = (contract.RUN_END, contract.PARAMETER_CHANGES, contract.APPLIED,
             contract.DIAGNOSTICS)
#: Once an incomplete run ended, the bag closes after this many ticks (20 ms of steady time
#: each) in a row with no message between them: counted in ticks, not read off the clock,
#: so that a recorder that was frozen (SIGSTOP) drains its queue before it calls it quiet.
QUIET_TICKS = 13


class Rescue:
    """A second DDS participant in the recorder's process, subscribed to every recorded topic
    again: made once the recorder was stopped for more than :data:`STALL_S` (SIGSTOP, or
    starved of the CPU), so that what a writer sent meanwhile reaches the bag even when the
    recorder's first participant will never get it.

    Why: under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` rmw_fastrtps_cpp gives every
    participant Fast DDS's shared-memory transport with a fixed 1 s health check. A listener
    that has not moved for 1 s is marked dead by the processes that write to it; they make
    new port files under its name, and when it resumes it makes one of its own. A writer
    that opened one in between is left sending into a deleted file for good (its sends
    succeed; nobody reads them; the reliable protocol's resends go the same way): a frozen
    recorder once got nothing more from the coupling node. The new participant has a port
    of its own, which every writer opens afresh, and the topics are transient-local with a
    depth of 4,000 messages: each writer sends it what it still holds, which covers the
    plant's window. The recorder records what it did not have (:meth:`RecorderNode.record`
    drops what it has). Its callbacks only queue the bytes (:attr:`inbox`): the recorder
    takes them on its own thread at each tick."""

    def __init__(self, name: str, domain_id: int) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        self.inbox: deque[tuple[str, bytes]] = deque()
        #: messages it received, by topic
        self.received: Counter[str] = Counter()
        self.context = rclpy.Context()
        rclpy.init(args=[], context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context, enable_rosout=False,
                                      start_parameter_services=False)
        for topic in contract.RECORDED_TOPICS:
            self.node.create_subscription(messages.message_type(topic), topic,
                                          self._queue(topic), messages.qos_for(topic),
                                          raw=True)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, name=name, daemon=True)
        self.thread.start()

    def _queue(self, topic: str) -> Callable[[bytes], None]:
        def queue(data: bytes) -> None:
            self.received[topic] += 1
            self.inbox.append((topic, data))
        return queue

    def _spin(self) -> None:
        while not self._stop.is_set():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - the context shut down under it: done
                return

    def close(self, delete: bool) -> None:
        """Stop taking messages; ``delete``: also delete the participant (not when that is
        unsafe: :attr:`LockstepNode.may_delete_participant`; the process's end frees it)."""
        import rclpy

        self._stop.set()
        self.thread.join(timeout=2.0)
        if delete and not self.thread.is_alive():
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
            rclpy.try_shutdown(context=self.context)


class RecorderNode(LockstepNode):
    follows_run_end = False
    closes_the_bag = True
    #: the second participant made after a stop of this process (:class:`Rescue`); none
    #: before, nor in a recorder whose bag could not be made
    rescue: Rescue | None = None

    def __init__(self, bag_path: str | None = None, progress: bool = True,
                 **kwargs: Any) -> None:
        super().__init__(RECORDER, extra=[BAG_PARAMETER], loader=load_experiment_values,
                         **kwargs)
        self._bag_path, self._show_progress = bag_path, progress

    def setup_run(self) -> None:
        """The bag is created here (a path that cannot take it fails the configure: one
        line, exit 5)."""
        progress = self._show_progress
        self.live = None
        port = self.graph.live_view_port
        if port >= 0:  # (before the bag: a port that is taken refuses the run, leaving none)
            from .live_view import LiveView

            self.live = LiveView(port, BagWriter.topic_schemas())
            print(f"recorder: live view on {self.live.url} (Foxglove: Open connection, "
                  "Foxglove WebSocket)", file=sys.stderr, flush=True)
        path = (self._bag_path or str(self.local["bag.path"])
                or time.strftime("xyc_%Y%m%d_%H%M%S"))
        depths = {t: messages.qos_for(t).depth for t in contract.RECORDED_TOPICS}
        try:
            self.bag = BagWriter(path, depths, dump_params_file(self.config.values),
                                 self.run_id)
        except BagError:
            self.close_live_view()
            raise
        self._serve: dict[str, Callable[[bytes, int, None], None]] = (
            {} if self.live is None else self.live.loggers)
        #: the per-step topics are served every N-th step (graph.live_view_every_steps)
        self._serve_every_ns = self.graph.live_view_every_steps * self.experiment.period_ns
        self._thinned = frozenset(contract.PER_STEP_TOPICS) if (
            self.graph.live_view_every_steps > 1) else frozenset()
        #: records one message: the bag's write, or :meth:`_write_and_serve` with the view
        self._write: Callable[[str, int, bytes], None] = (
            self.bag.write if self.live is None else self._write_and_serve)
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
        self.rescue = None
        #: what the run's topics that are not stepped carried so far (:meth:`content`: the
        #: rescue's copies of them are dropped), and the last stamp of what the plant applied
        self._seen: set[str] = set()
        self._last_applied = -1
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
            if self.config_run(data) == self.run_id and (
                    seen := self.content(topic, data)) not in self._seen:
                self._seen.add(seen)
                self._write(topic, 0, data)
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
        if self.rescue is not None and self.had(topic, log_time, data):
            return  # (both participants get it: the first copy is in)
        if topic in (contract.RUN_END, contract.PARAMETER_CHANGES, contract.DIAGNOSTICS):
            self._seen.add(self.content(topic, data))
        elif topic == contract.APPLIED:
            self._last_applied = max(self._last_applied, log_time)
        self._write(topic, log_time, data)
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

    def _write_and_serve(self, topic: str, log_time: int, data: bytes) -> None:
        """Record one message and serve the same bytes on the live view (a per-step topic's
        of every ``graph.live_view_every_steps``-th step only)."""
        self.bag.write(topic, log_time, data)
        if topic not in self._thinned or log_time % self._serve_every_ns == 0:
            self._serve[topic](data, log_time, None)

    def close_live_view(self) -> None:
        live = getattr(self, "live", None)
        if live is not None:
            live.close()

    def had(self, topic: str, log_time: int, data: bytes) -> bool:
        """Whether the bag has this message already. Each topic of the run has one writer,
        whose messages come in order, each step once: a stepped topic's message of a step
        not past the last one recorded is a copy, and so is another topic's message with the
        same content as one recorded (what the plant applied: by its stamp)."""
        if topic in self.last_step:
            return log_time // self.experiment.period_ns <= self.last_step[topic]
        if topic == contract.APPLIED:
            return log_time <= self._last_applied
        return self.content(topic, data) in self._seen

    @staticmethod
    def content(topic: str, data: bytes) -> str:
        """What a message of a topic that is not stepped says, whoever serialized it: its
        fields (rclpy's serialization leaves the padding bytes as they were in memory, so
        two serializations of one message can differ)."""
        from rclpy.serialization import deserialize_message

        try:
            return repr(deserialize_message(data, messages.message_type(topic)))
        except Exception:  # noqa: BLE001 - bytes that are no message: the bytes themselves
            return data.hex()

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

    def readings(self) -> list[Reading]:
        """The bag's size and how far the recorder is behind the newest step it has (the
        per-step topic it waits for longest)."""
        newest = max(self.last_step.values())
        behind = newest - min(self.last_step[t] for t in contract.PER_STEP_TOPICS)
        return [Reading("bag_bytes", self.bag.size_bytes()),
                Reading("messages_recorded", self.bag.count),
                Reading("steps_behind", max(behind, 0))]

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
            if self.rescue is None and not self.bag.closed:
                self.start_rescue(now - self._last_tick_at)
        self._last_tick_at = now
        if self.live is not None:
            self.live.time(max(self.last_step[contract.CLOCK], 0) * self.experiment.period_ns)
        inbox = self.rescue.inbox if self.rescue is not None else None
        while inbox:
            self.on_message(*inbox.popleft())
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

    def start_rescue(self, stopped_s: float) -> None:
        """Make the second participant (:class:`Rescue`) after a stop of ``stopped_s``."""
        print(f"recorder: this process did not run for {stopped_s:.1f} s; subscribed again "
              "through a second DDS participant (what a writer sent meanwhile may not reach "
              "the first)", file=sys.stderr, flush=True)
        self.rescue = Rescue(f"{self.get_name()}_rescue", self.context.get_domain_id())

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

    def on_activate(self, state: Any) -> Any:
        """As every node's; its ticks (:meth:`on_tick`, which tell a stop of this process)
        count from here: a node is not ticked before (the time from configure to activate,
        seconds under a lifecycle manager, is no stop)."""
        self._last_tick_at = time.monotonic()
        return super().on_activate(state)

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
        self._seen.add(self.content(contract.RUN_END, data))
        try:
            self._write(contract.RUN_END, contract.stamp_ns(data), data)
        except BagError as exc:
            self.bag_failed(exc)
            return
        self.run_end_seen = True
        if self.run.end(contract.RUN_ABORTED, reason, step + 1, time.monotonic(),
                        failure=True):
            self.run_end_pub.publish(marker)

    def close_outputs(self) -> None:
        if self.run is not None:
            self.close()

    def destroy_node(self) -> None:
        self.close_outputs()
        self.close_live_view()
        if self.rescue is not None:
            self.rescue.close(delete=self.may_delete_participant)
        super().destroy_node()


main = console_main(RecorderNode)

if __name__ == "__main__":
    raise SystemExit(main())
