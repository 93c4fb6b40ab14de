"""``coupling_node``: the contour error estimate (4)-(5) and each axis' compensation.

For every step k it takes the reference and the measured state stamped k, runs the same
:class:`~..core.coupling.CouplingLaw` as the offline simulator and publishes
``/xy/compensation`` stamped k. The axes use it at step k + d
(``experiment.coupling_delay_steps``).

Run: ``ros2 run xy_contour_control coupling_node --ros-args --params-file experiment.yaml``
"""

from __future__ import annotations

from typing import Any

from xy_graph.core.diagnostics import Reading
from xy_graph.ros.node import LockstepNode, console_main
from xy_interfaces_py import cdr, contract
from xy_interfaces_py.stepping import StepJoin

from ..core import limits
from ..core.experiment import coupling_law, load_experiment_values, owned_gains


class CouplingNode(LockstepNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("coupling_node", loader=load_experiment_values, **kwargs)

    def setup_run(self) -> None:
        self.law = coupling_law(self.config)
        #: the largest |contour error estimate| since the last report [m]
        self.worst = 0.0
        self.pub = self.publisher(contract.COMPENSATION)
        self.msg = cdr.trajectory(contract.COMPENSATION_NAMES, points=1, run_id=self.run_id)
        # the plant may be up to d steps ahead of this node (the axes use k - d)
        free = self.graph.realtime_rate_hz > 0.0  # real time: the plant does not wait
        self.inputs = StepJoin(("reference", "state"), ahead={
            "reference": None, "state": None if free else self.experiment.coupling_delay_steps})
        self.subscribe(contract.REFERENCE, self.on_ref)
        self.subscribe(contract.STATE, self.on_state)

    def writable(self) -> frozenset[str]:
        """The coupling gains of the configured controller (``control.m2.*``,
        ``control.m3.*``; none for M1)."""
        return owned_gains(self.config, "coupling")

    def retune(self, config: Any) -> None:
        self.law = coupling_law(config)

    def on_ref(self, msg: Any) -> None:
        decoded = self.take(contract.REFERENCE, msg, contract.read_reference)
        if decoded is None:
            return
        first, refs = decoded
        if self.placed_window(contract.REFERENCE, self.inputs, "reference", first, refs):
            self.compute()

    def on_state(self, msg: Any) -> None:
        decoded = self.take(contract.STATE, msg, contract.read_state)
        if decoded is None:
            return
        k, position = decoded
        self.set_sim_time(k * self.experiment.period_ns)
        if self.placed(contract.STATE, self.inputs.put("state", k, position), k):
            self.compute()

    def compute(self) -> None:
        inputs, period_ns = self.inputs, self.experiment.period_ns
        bound = self.config.limits.contour_error_m
        while self.taking and inputs.ready():
            k, (r, (mx, my)) = inputs.pop()
            if self.pending_change is not None:
                self.apply_changes(k)
            eps, cx, cy = self.law.step(r.x, r.y, r.vx, r.vy, mx, my, r.ax, r.ay,
                                        k * self.experiment.period_s)
            if not abs(eps) <= self.worst:  # (a NaN is kept: the report says so)
                self.worst = abs(eps)
            if limits.contour_beyond(eps, bound):  # no compensation for a tripping step
                self.trip(str(limits.trip(limits.CONTOUR, "", eps, bound, k,
                                          self.experiment.period_s)), k)
                return
            self.pub.publish(contract.write_compensation(self.msg, k, period_ns, eps, cx, cy))
            self.progressed(k + 1)


    def readings(self) -> list[Reading]:
        """The largest contour error estimate since the last report against its limit
        (``limits.contour_error_m``)."""
        worst, self.worst = self.worst, 0.0
        return [Reading("contour_error", worst, self.config.limits.contour_error_m, 1e6, "um")]


main = console_main(CouplingNode)

if __name__ == "__main__":
    raise SystemExit(main())
