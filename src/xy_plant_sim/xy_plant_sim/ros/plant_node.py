"""``plant_node``: integrates both PMLSM axes and owns simulated time.

Step k: publish ``/clock`` = t_k and the encoder readings ``/xy/state`` stamped k; wait for
both axis commands stamped k; integrate to t_{k+1}; publish ``/xy/plant/truth`` stamped k.
After the last step it publishes the run-end marker. It starts once every node named in
``graph.expect`` announced itself, and never runs more than ``graph.recorder_window_steps``
ahead of the recorder's acknowledgements.

Real-time mode (``graph.realtime_rate_hz`` > 0): the plant steps on a steady wall-clock
schedule, step ``k`` at ``t0 + (k + 1) / rate`` (one period after its state went out), and
never waits: it applies the newest command it holds for each axis (stamped at or before
``k``; zero force before the first), holds it while none is newer, and records on
``/xy/plant/applied`` which command step it applied, how late the step ran and when. A tick
that comes late runs every step that is due (each later than its deadline by more than a
period is a deadline miss); the run-end marker carries the rate and the misses.

Run: ``ros2 run xy_plant_sim plant_node --ros-args --params-file experiment.yaml``
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

from xy_graph.core.diagnostics import Reading
from xy_graph.ros.node import LockstepNode, console_main
from xy_interfaces_py import cdr, contract
from xy_interfaces_py.contract import AxisTruth
from xy_interfaces_py.errors import MessageError
from xy_interfaces_py.parameters import dump_params_file
from xy_interfaces_py.ros import messages
from xy_interfaces_py.stepping import StepJoin
from xy_interfaces_py.topology import PLANT, RECORDER

from ..core.plant import XyPlant


class PlantNode(LockstepNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(PLANT, **kwargs)

    def setup_run(self) -> None:
        self.plant = XyPlant.from_config(self.config)
        self.expected = set(self.graph.expect)
        if not self.graph.recorder:
            self.expected.discard(RECORDER)
        self.ready: set[str] = set()
        self.running = False
        self.recorder_step = -1
        self.last_command = (0.0, 0.0)
        self.period_s, self.period_ns = self.experiment.period_s, self.experiment.period_ns
        # a command for step k comes only after the state of k: exactly the next step
        self.commands = StepJoin(contract.AXES, ahead={axis: 0 for axis in contract.AXES})
        self.clock_pub = self.publisher(contract.CLOCK)
        self.state_pub = self.publisher(contract.STATE)
        self.truth_pub = self.publisher(contract.TRUTH)
        self.config_pub = self.publisher(contract.CONFIG)
        self.clock_msg = cdr.Clock()
        self.state_msg = cdr.joint_state(contract.AXES, self.run_id)
        self.truth_msg = cdr.joint_state(contract.TRUTH_NAMES, self.run_id)
        self.realtime = self.graph.realtime_rate_hz > 0.0
        if self.realtime:
            self.applied_pub = self.publisher(contract.APPLIED)
            self.applied_msg = cdr.joint_state(contract.AXES, self.run_id)
            #: the newest command per axis: (its step, its force)
            self.newest = {axis: (-1, 0.0) for axis in contract.AXES}
            self.deadline_misses = 0
            self._t0 = 0.0
        for axis in contract.AXES:
            self.subscribe(contract.COMMAND[axis], self._command_callback(axis))
        self.subscribe(contract.READY, self.on_ready, watched=False)
        self.subscribe(contract.RECORDER_ACK, self.on_ack, watched=False)

    def before_ready(self) -> None:
        self.config_pub.publish(messages.text(dump_params_file(self.config.values),
                                              self.run_id))

    def missing(self) -> str:
        absent = sorted(self.expected - self.ready)
        if absent:
            return "never ready: " + ", ".join(absent)
        return super().missing()

    def on_ready(self, msg: Any) -> None:
        run, name = contract.read_tagged(msg)
        if run == self.run_id:
            self.ready.add(name)
            self.maybe_start()

    def on_tick(self) -> None:
        self.maybe_start()

    def maybe_start(self) -> None:
        """Start stepping once every expected node is ready and both commands have writers."""
        if (self.running or not self.taking or not self.announced
                or not (self.expected <= self.ready and self.handshake_done())):
            return
        self.running = True
        self.begin_stepping()
        rate = (f" in real time at {self.graph.realtime_rate_hz:g} steps/s" if self.realtime
                else "")
        self.get_logger().info(f"{', '.join(sorted(self.expected))} ready: stepping "
                               f"{self.experiment.steps} steps{rate}")
        self.publish_step()
        if self.realtime:
            self._t0 = time.monotonic()
            period = 1.0 / self.graph.realtime_rate_hz
            self.create_timer(max(period, 0.0005), self.realtime_tick, clock=self.steady)

    def realtime_tick(self) -> None:
        """Run every step whose deadline passed, each with the newest commands held."""
        if not self.taking:
            return
        now = time.monotonic()
        rate, steps = self.graph.realtime_rate_hz, self.experiment.steps
        due = min(int((now - self._t0) * rate), steps)
        period_ns = self.experiment.period_ns
        while self.progress < due and self.taking:
            k = self.progress
            late = now - (self._t0 + (k + 1) / rate)
            if late > 1.0 / rate:
                self.deadline_misses += 1
            (jx, fx), (jy, fy) = self.newest["x"], self.newest["y"]
            self.step_plant(k, fx, fy)
            self.applied_pub.publish(contract.write_applied(
                self.applied_msg, k, period_ns,
                contract.Applied((jx, jy), (fx, fy), late, now - self._t0)))
            self.progressed(k + 1)
            if self.progress == steps:
                self.end_run(contract.RUN_COMPLETE, f"all {steps} steps done in real time at "
                             f"{rate:g} steps/s ({self.deadline_misses} deadline misses)", k,
                             (("realtime_rate_hz", repr(rate)),
                              ("deadline_misses", str(self.deadline_misses))))
                return
            self.publish_step()

    def on_ack(self, msg: Any) -> None:
        if msg.frame_id != self.run_id:
            return  # another run's recorder
        try:
            step = contract.read_ack(msg, self.experiment.period_ns)
        except MessageError as exc:
            self.reject(contract.RECORDER_ACK, str(exc))
            return
        self.recorder_step = max(self.recorder_step, step)
        self.advance()

    def _command_callback(self, axis: str) -> Callable[[Any], None]:
        return lambda msg: self.on_command(axis, msg)

    def on_command(self, axis: str, msg: Any) -> None:
        topic = contract.COMMAND[axis]
        decoded = self.take(topic, msg, contract.read_command)
        if decoded is None:
            return
        step, force, _ = decoded
        if self.realtime:
            self.hold_newest(axis, topic, step, force)
        elif self.placed(topic, self.commands.put(axis, step, force), step):
            self.advance()

    def hold_newest(self, axis: str, topic: str, step: int, force: float) -> None:
        """Real-time mode: keep the newest command of an axis (an older one came late and is
        not used; one for a step whose state was not published yet breaks the protocol)."""
        if step > self.progress:
            self.reject(topic, f"a command for step {step} before its state (the plant is at "
                               f"step {self.progress})")
        elif not math.isfinite(force):
            self.abort(f"plant: non-finite command at step {step}: {axis} {force!r}")
        elif step > self.newest[axis][0]:
            self.newest[axis] = (step, force)

    def advance(self) -> None:
        """Step while both commands of the current step are in (and the recorder keeps up)."""
        commands, experiment, step_plant = self.commands, self.experiment, self.step_plant
        while (self.running and self.taking and commands.ready()
               and (not self.graph.recorder
                    or commands.next_step - self.recorder_step
                    <= self.graph.recorder_window_steps)):
            k, (fx, fy) = commands.pop()
            if not (math.isfinite(fx) and math.isfinite(fy)):
                self.abort(f"plant: non-finite command at step {k}: x {fx!r}, y {fy!r}")
                return
            step_plant(k, fx, fy)
            self.progressed(k + 1)
            if self.progress == experiment.steps:
                self.end_run(contract.RUN_COMPLETE, f"all {experiment.steps} steps done", k)
                return
            self.publish_step()

    def step_plant(self, k: int, fx: float, fy: float) -> None:
        """Integrate step ``k`` with the forces held and publish its truth."""
        period_s = self.period_s
        self.last_command = (fx, fy)
        ax, ay = self.plant.axes
        px, py, vx, vy = ax.position_m, ay.position_m, ax.velocity_mps, ay.velocity_mps
        self.plant.step(fx, fy, k * period_s, period_s)
        (lx, ly), (mx, my) = self.plant.load_force_n, self.plant.added_mass_kg
        self.truth_pub.publish(contract.write_truth(
            self.truth_msg, k, self.period_ns, AxisTruth(px, vx, ax.force_n, lx, mx),
            AxisTruth(py, vy, ay.force_n, ly, my)))

    def run_ended(self, end: contract.RunEnd) -> None:
        """A limit tripped elsewhere: with ``limits.safe_action: ramp`` the stage is brought
        down as a drive's quick-stop ramp would: from the step the trip held back, both
        force commands go linearly from their last values to zero over ``limits.ramp_s``
        (the controllers are not consulted any more), each step's truth recorded; with
        ``stop`` nothing more is stepped."""
        if end.status != contract.RUN_TRIPPED or self.config.limits.safe_action != "ramp":
            return
        steps = max(1, round(self.config.limits.ramp_s / self.experiment.period_s))
        fx, fy = self.last_command
        first = self.progress
        last = min(first + steps, self.experiment.steps)
        for k in range(first, last):
            scale = 1.0 - (k - first + 1) / steps
            self.step_plant(k, fx * scale, fy * scale)
        self.get_logger().info(f"safe action: force ramped to zero over steps {first}-"
                               f"{last - 1} (from x {fx:.3f} N, y {fy:.3f} N)")

    def readings(self) -> list[Reading]:
        """The last force commands applied against the motors' peak forces, and how far the
        plant is ahead of the recorder's acknowledgement against the window at which it
        waits (``graph.recorder_window_steps``)."""
        out = [Reading(f"force_{axis}", force, self.config.plant.axis(axis).peak_force_n,
                       unit="N") for axis, force in zip(contract.AXES, self.last_command)]
        if self.graph.recorder and not self.realtime:
            out.append(Reading("steps_ahead_of_recorder",
                               max(self.progress - 1 - self.recorder_step, 0),
                               self.graph.recorder_window_steps))
        return out

    def publish_step(self) -> None:
        k, period_ns = self.progress, self.experiment.period_ns  # (= the commands' next step)
        self.set_sim_time(k * period_ns)
        self.clock_pub.publish(contract.write_clock(self.clock_msg, k, period_ns))
        self.state_pub.publish(contract.write_state(self.state_msg, k, period_ns,
                                                    self.plant.measured()))


main = console_main(PlantNode)

if __name__ == "__main__":
    raise SystemExit(main())
