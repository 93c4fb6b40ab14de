"""The axis controller of a plug-in controller kind (``ControllerKind.law == KERNEL``): the
kind's own kernel stepped on its state array, behind the same input guard and interface as
the cascade's and the LADRC's objects, so that the reference engine and the axis node run it
as they run those (and the fast engine runs the very same kernel compiled)."""

from __future__ import annotations

import numpy as np

from xy_interfaces_py.controllers import ControllerKind

from .guard import InputGuard


class KernelAxisController:
    """One axis of a plug-in kind: ``kind.kernel(c, st, dt, ref_p, ref_v, ref_a, meas_p,
    comp_p, comp_v, comp_a) -> force`` with the constants ``c`` (``kind.constants``) and the
    state ``st`` (``kind.state_size`` floats, zero at the start); the force is limited to
    ``force_limit_n`` here, as the built-in laws limit theirs."""

    def __init__(self, kind: ControllerKind, axis: str, constants: tuple[float, ...],
                 force_limit_n: float, max_bad_steps: int) -> None:
        assert kind.kernel is not None
        self.kind = kind
        self.axis = axis
        self.constants = np.asarray(constants, dtype=np.float64)
        self.force_limit_n = float(force_limit_n)
        self.st = np.zeros(max(1, kind.state_size))
        self.guard = InputGuard(f"{axis} axis controller", 7, max_bad_steps)

    def state(self) -> tuple[float, float, float]:
        """The three state values the kind shows (``kind.state_out``)."""
        a, b, c = self.kind.state_out
        return float(self.st[a]), float(self.st[b]), float(self.st[c])

    def take_state(self, other: KernelAxisController) -> None:
        """Continue from ``other``'s state and input guard (a run-time change of gains)."""
        self.st = other.st.copy()
        self.guard = other.guard

    def step(self, ref_p: float, ref_v: float, ref_a: float, meas_p: float,
             comp_p: float, comp_v: float, comp_a: float, dt: float) -> float:
        values = (ref_p, ref_v, ref_a, meas_p, comp_p, comp_v, comp_a)
        check = ref_p + ref_v + ref_a + meas_p + comp_p + comp_v + comp_a
        if check - check != 0.0:
            ref_p, ref_v, ref_a, meas_p, comp_p, comp_v, comp_a = self.guard.filter(values)
        else:
            self.guard.good(values)
        force = float(self.kind.kernel(self.constants, self.st, dt, ref_p, ref_v,  # type: ignore[misc]
                                       ref_a, meas_p, comp_p, comp_v, comp_a))
        limit = self.force_limit_n
        return limit if force > limit else -limit if force < -limit else force
