"""``coupling_node``: the contour error estimate (4)-(5) and each axis' compensation.

For every step k it takes the reference and the measured state stamped k, runs the same
:class:`~.coupling.CouplingLaw` as the offline simulator and publishes ``/xy/compensation``
stamped k. The axes use it at step k + d (``experiment.coupling_delay_steps``).

Run: ``ros2 run xy_contour_control coupling_node --ros-args --params-file experiment.yaml``
"""

from __future__ import annotations

from typing import Any

from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from xy_interfaces_py import contract, ros
from xy_interfaces_py.node_base import LockstepNode, console_main

from .ceam import check_stable
from .config import ExperimentConfig
from .coupling import CouplingLaw


class CouplingNode(LockstepNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("coupling_node", **kwargs)
        config = ExperimentConfig(self.values)
        check_stable(config)  # the CEAM stability gate
        self.law = CouplingLaw(config.controller, config.coupling_gains())
        self.pub = self.create_publisher(JointTrajectory, contract.COMPENSATION, ros.STREAM_QOS)
        self.msg = ros.TrajectoryBuilder(self.period_ns, (*contract.AXES,
                                                          contract.CONTOUR_JOINT))
        self.refs: dict[int, contract.Reference] = {}
        self.states: dict[int, tuple[float, float]] = {}
        self.next_k = 0
        self.watch(self.create_subscription(JointTrajectory, contract.REFERENCE, self.on_ref,
                                            ros.STREAM_QOS))
        self.watch(self.create_subscription(JointState, contract.STATE, self.on_state,
                                            ros.STREAM_QOS))

    def on_ref(self, msg: JointTrajectory) -> None:
        first, refs = contract.parse_references(msg, self.period_ns)
        for i, ref in enumerate(refs):
            if first + i >= self.next_k:
                self.refs[first + i] = ref
        self.compute()

    def on_state(self, msg: JointState) -> None:
        k = contract.header_step(msg, self.period_ns)
        if k >= self.next_k:
            self.states[k] = contract.parse_state(msg)
            self.compute()

    def compute(self) -> None:
        while self.next_k in self.refs and self.next_k in self.states:
            k = self.next_k
            r = self.refs.pop(k)
            mx, my = self.states.pop(k)
            eps, cx, cy = self.law.step(r.x, r.y, r.vx, r.vy, mx, my)
            self.pub.publish(self.msg(k, [((cx[0], cy[0], eps), (cx[1], cy[1], 0.0),
                                           (cx[2], cy[2], 0.0))]))
            self.next_k = k + 1
            self.progress = self.next_k


main = console_main(CouplingNode)

if __name__ == "__main__":
    raise SystemExit(main())
