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
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from xy_interfaces_py import contract, ros
from xy_interfaces_py.errors import SafetyTrip
from xy_interfaces_py.node_base import LockstepNode, console_main
from xy_interfaces_py.parameters import ParamSpec

from .ceam import check_stable
from .config import ExperimentConfig
from .coupling import ZERO, Compensation

AXIS_PARAMETER = ParamSpec("axis", "x", "the axis this node controls (quote it: YAML reads a "
                           "bare y as true; -p axis:=\"'y'\")", choices=contract.AXES,
                           read_only=True)


class AxisNode(LockstepNode):
    def __init__(self, axis: str | None = None, **kwargs: Any) -> None:
        """``axis`` given (in-process use) names the node ``axis_<axis>``; without it the
        ``axis`` parameter decides (the scripts also remap the name to ``axis_<axis>``)."""
        if axis is not None:
            kwargs["parameter_overrides"] = [*kwargs.get("parameter_overrides", []),
                                             Parameter("axis", value=axis)]
        name = kwargs.pop("node_name", f"axis_{axis}" if axis else "axis_node")
        super().__init__(name, extra=[AXIS_PARAMETER], **kwargs)
        self.axis = str(self.local["axis"])
        self.index = contract.AXES.index(self.axis)
        config = ExperimentConfig(self.values)
        check_stable(config)  # the CEAM stability gate
        self.controller = config.axis_controller(self.axis)
        self.state_names = (self.axis, *(f"{self.axis}/{n}" for n in
                                         contract.STATE_NAMES[config.controller]))
        self.delay = config.delay_steps
        self.pub = self.create_publisher(JointState, contract.COMMAND[self.axis], ros.STREAM_QOS)
        self.msg = ros.JointStateBuilder(self.period_ns, self.state_names)
        self.refs: dict[int, tuple[float, float, float]] = {}
        self.states: dict[int, float] = {}
        self.comps: dict[int, Compensation] = {}
        self.next_k = 0
        self.watch(self.create_subscription(JointState, contract.STATE, self.on_state,
                                            ros.STREAM_QOS))
        self.watch(self.create_subscription(JointTrajectory, contract.REFERENCE, self.on_ref,
                                            ros.STREAM_QOS))
        self.watch(self.create_subscription(JointTrajectory, contract.COMPENSATION,
                                            self.on_comp, ros.STREAM_QOS))

    @property
    def ready_name(self) -> str:
        return f"axis_{self.axis}"

    def on_state(self, msg: JointState) -> None:
        k = contract.header_step(msg, self.period_ns)
        if k >= self.next_k:
            self.states[k] = msg.position[self.index]
            self.compute()

    def on_ref(self, msg: JointTrajectory) -> None:
        first = contract.header_step(msg, self.period_ns)
        i = self.index
        for j, p in enumerate(msg.points):
            if first + j >= self.next_k:
                self.refs[first + j] = (p.positions[i], p.velocities[i], p.accelerations[i])
        self.compute()

    def on_comp(self, msg: JointTrajectory) -> None:
        k = contract.header_step(msg, self.period_ns)
        if k + self.delay >= self.next_k:
            _, cx, cy = contract.parse_compensation(msg)
            self.comps[k] = cx if self.index == 0 else cy
            self.compute()

    def compute(self) -> None:
        d = self.delay
        while self.run_status is None:
            k = self.next_k
            if k not in self.states or k not in self.refs:
                return
            if k >= d and (k - d) not in self.comps:
                return
            comp = self.comps.pop(k - d) if k >= d else ZERO
            ref_p, ref_v, ref_a = self.refs.pop(k)
            meas = self.states.pop(k)
            try:
                force = self.controller.step(ref_p, ref_v, ref_a, meas, comp[0], comp[1],
                                             comp[2], self.period_s)
            except SafetyTrip as trip:
                self.abort(str(trip))
                return
            state = self.controller.state()
            self.pub.publish(self.msg(k, effort=(force, *state)))
            self.next_k = k + 1
            self.progress = self.next_k


main = console_main(AxisNode)

if __name__ == "__main__":
    raise SystemExit(main())
