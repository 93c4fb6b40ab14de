"""``axis_node``: one axis' controller (run it twice, ``-p axis:=x`` and ``-p axis:=y``).

M3: LADRC + LESO with the unified law (31); M1/M2: the P-PI-PI cascade. Step k runs when the
node holds the measured state and the reference stamped k and the compensation stamped k - d
(zero before step d); it publishes its force command stamped k, with its controller state.

Run: ``ros2 run xy_contour_control axis_node --ros-args --params-file experiment.yaml
-p axis:=x -r __node:=axis_x``
"""

from __future__ import annotations

from typing import Any

from rclpy.parameter import Parameter

from xy_graph.core.diagnostics import Reading
from xy_graph.ros.node import LockstepNode, console_main
from xy_interfaces_py import cdr, contract
from xy_interfaces_py.contract import ZERO
from xy_interfaces_py.errors import SafetyTrip
from xy_interfaces_py.parameters import ParamSpec
from xy_interfaces_py.stepping import StepJoin

from ..core import limits
from ..core.experiment import axis_controller, load_experiment_values, owned_gains, retuned

AXIS_PARAMETER = ParamSpec("axis", "x", "the axis this node controls (quote it: YAML reads a "
                           "bare y as true; -p axis:=\"'y'\")", choices=contract.AXES)


class AxisNode(LockstepNode):
    def __init__(self, axis: str | None = None, **kwargs: Any) -> None:
        """``axis`` given (in-process use) names the node ``axis_<axis>``; without it the
        ``axis`` parameter decides (the scripts also remap the name to ``axis_<axis>``)."""
        if axis is not None:
            kwargs["parameter_overrides"] = [*kwargs.get("parameter_overrides", []),
                                             Parameter("axis", value=axis)]
        name = kwargs.pop("node_name", f"axis_{axis}" if axis else "axis_node")
        super().__init__(name, extra=[AXIS_PARAMETER], loader=load_experiment_values,
                         **kwargs)

    def setup_run(self) -> None:
        self.axis = str(self.local["axis"])
        self.index = contract.AXES.index(self.axis)
        self.controller = axis_controller(self.config, self.axis)
        self.pub = self.publisher(contract.COMMAND[self.axis])
        self.msg = cdr.joint_state(contract.command_names(
            self.axis, self.experiment.controller), self.run_id)
        self.delay = self.experiment.coupling_delay_steps
        # the state of k comes only after this axis' command of k - 1: exactly the next step;
        # the compensation of j (used at j + d) no earlier than j = next step
        self.limits = (self.config.limits.min_following_error_m,
                       self.config.limits.following_error_m,
                       self.config.limits.max_velocity_mps, self.config.limits.travel_m,
                       limits.saturation_steps(self.config))
        self.peak = self.config.plant.axis(self.axis).peak_force_n
        self.saturated = 0.0
        #: the largest following error since the last report, as a fraction of the limit at
        #: its step, with the error and that limit [m] (:meth:`readings`)
        self.worst = (0.0, 0.0, self.limits[0])
        free = self.graph.realtime_rate_hz > 0.0  # real time: the plant does not wait
        self.inputs = StepJoin(("state", "reference", "compensation"),
                               ahead={"state": None if free else 0, "reference": None,
                                      "compensation": None if free else self.delay})
        for k in range(self.delay):  # the compensation used before step d is zero
            self.inputs.put("compensation", k, ZERO)
        self.subscribe(contract.STATE, self.on_state)
        self.subscribe(contract.REFERENCE, self.on_ref)
        self.subscribe(contract.COMPENSATION, self.on_comp)

    @property
    def ready_name(self) -> str:
        return f"axis_{self.local['axis']}"

    def writable(self) -> frozenset[str]:
        """This axis' gains of its controller (``control.ladrc.<axis>.*`` for M3,
        ``control.cascade.<axis>.*`` for M1/M2)."""
        return owned_gains(self.config, str(self.get_parameter("axis").value))

    def retune(self, config: Any) -> None:
        self.controller = retuned(self.controller, config, self.axis)

    def on_state(self, msg: Any) -> None:
        decoded = self.take(contract.STATE, msg, contract.read_state)
        if decoded is None:
            return
        k, position = decoded
        self.set_sim_time(k * self.experiment.period_ns)
        if self.placed(contract.STATE, self.inputs.put("state", k, position[self.index]), k):
            self.compute()

    def on_ref(self, msg: Any) -> None:
        decoded = self.take(contract.REFERENCE, msg, contract.read_reference)
        if decoded is None:
            return
        first, refs = decoded
        if self.placed_window(contract.REFERENCE, self.inputs, "reference", first,
                              [ref.axis(self.index) for ref in refs]):
            self.compute()

    def on_comp(self, msg: Any) -> None:
        decoded = self.take(contract.COMPENSATION, msg, contract.read_compensation)
        if decoded is None:
            return
        k, _, cx, cy = decoded
        if self.placed(contract.COMPENSATION, self.inputs.put(
                "compensation", k + self.delay, cy if self.index else cx), k):
            self.compute()

    def compute(self) -> None:
        inputs, period_s = self.inputs, self.experiment.period_s
        while self.taking and inputs.ready():
            k, (meas, (ref_p, ref_v, ref_a), comp) = inputs.pop()
            if self.pending_change is not None:
                self.apply_changes(k)
            try:
                force = self.controller.step(ref_p, ref_v, ref_a, meas, comp[0], comp[1],
                                             comp[2], period_s)
            except SafetyTrip as trip:
                self.abort(str(trip))
                return
            code, self.saturated, value, bound = limits.axis_limit(
                ref_p, ref_v, meas, force, self.peak, self.saturated, *self.limits)
            error = ref_p - meas
            allowed = max(self.limits[0], self.limits[1] * abs(ref_v) / self.limits[2])
            if abs(error) > self.worst[0] * allowed:
                self.worst = (abs(error) / allowed, error, allowed)
            if code:  # the command of a tripping step is not sent: the plant stops there
                self.trip(str(limits.trip(code, self.axis, value, bound, k, period_s)), k)
                return
            self.pub.publish(contract.write_command(self.msg, k, self.experiment.period_ns,
                                                    force, self.controller.state()))
            self.progressed(k + 1)


    def readings(self) -> list[Reading]:
        """The largest following error since the last report against the limit that trips
        it (``limits.*following_error_m``: the limit at that step, which grows with the
        reference's speed)."""
        _, error, allowed = self.worst
        self.worst = (0.0, 0.0, self.limits[0])
        return [Reading("following_error", error, allowed, 1e6, "um")]


main = console_main(AxisNode)

if __name__ == "__main__":
    raise SystemExit(main())
