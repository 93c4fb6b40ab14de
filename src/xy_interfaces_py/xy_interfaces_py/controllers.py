"""The controller kinds, one object each, registered under its name (pure: no rclpy).

What tells one controller from another, in one place: which axis law it runs (the cascade of
M1/M2 or the LADRC of M3), which coupling law (none, M2's velocity CCC, M3's APC and CCC) with
which gains section, which section holds its axis gains (what an axis node may change while it
runs), and the names its three state values carry on the wire. Every layer asks this table
(``kind(config.experiment.controller)``) instead of comparing names: the configuration (its
choices, coupling gains, run-time writable parameters), the contract (the state names), the
core objects and the fast engine (the law), CEAM and the stability gate (the loop model).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

from .parameters import ParamSpec

#: The axis laws (``ControllerKind.law``): the cascade, the LADRC, or a plug-in's own kernel.
CASCADE, LADRC, KERNEL = "cascade", "ladrc", "kernel"
#: The entry point group of controller kinds from other packages: each entry point names a
#: :class:`ControllerKind` (``PD = my_package.pd:KIND``).
ENTRY_POINTS = "xy_contour_control.controllers"
#: The coupling laws (``ControllerKind.coupling``): none; a velocity-reference offset ``C_c C_i
#: n_i eps`` (M2's CCC, eq. 6); a position pre-compensation ``m_i C_c n_i eps`` and an
#: acceleration feed ``C_i C_c n_i eps`` (M3's APC and CCC, eq. 31).
NO_COUPLING, VELOCITY_CCC, APC_CCC = "none", "velocity_ccc", "apc_ccc"
#: A plug-in's own coupling law (``ControllerKind.coupling``): its ``coupling_kernel``.
COUPLING_KERNEL = "kernel"


@dataclass(frozen=True)
class ControllerKind:
    """One controller: its ``name`` (``experiment.controller``), what it is, its axis law and
    the section of its axis gains (``control.<axis_gains>.<x|y>.*``), its coupling law and
    the section of its coupling gains (``control.<coupling_gains>.*``, None without coupling),
    and the names of its three state values in a command message."""

    name: str
    description: str
    law: str
    axis_gains: str
    coupling: str
    coupling_gains: str | None
    state: tuple[str, str, str]
    #: A plug-in's axis law (``law == KERNEL``): a kernel (``xy_interfaces_py.kernels``)
    #: ``kernel(c, st, dt, ref_p, ref_v, ref_a, meas_p, comp_p, comp_v, comp_a) -> force``
    #: that updates its state array ``st`` in place; ``constants(values, axis)`` its constant
    #: array ``c`` from the run's flat parameter values; ``state_size`` the length of ``st``
    #: (zero at the start); ``state_out`` which three of ``st`` are the trace's and the wire's
    #: state values.
    kernel: Callable[..., float] | None = None
    constants: Callable[[Mapping[str, object], str], tuple[float, ...]] | None = None
    state_size: int = 0
    state_out: tuple[int, int, int] = (0, 1, 2)
    #: Its own parameters (full dotted names, ``control.<axis_gains>.<x|y>.*`` for the axis
    #: gains an axis node may change while it runs).
    parameters: tuple[ParamSpec, ...] = ()
    #: A plug-in's own coupling law (``coupling == COUPLING_KERNEL``): a kernel
    #: ``coupling_kernel(c, eps, cos_theta, sin_theta, ref_vx, ref_vy, ref_ax, ref_ay) ->
    #: (dp_x, dv_x, da_x, dp_y, dv_y, da_y)`` of the contour error estimate ``eps`` (the run's
    #: ``control.contour_estimate``) and the reference's tangent, with its constant array
    #: ``c = coupling_constants(values)``.
    coupling_kernel: Callable[..., tuple[float, ...]] | None = None
    coupling_constants: Callable[[Mapping[str, object]], tuple[float, ...]] | None = None
    #: Its tuning knobs: ``(label, low, high, parameter names it sets)``.
    knobs: tuple[tuple[str, float, float, tuple[str, ...]], ...] = ()

    @property
    def is_ladrc(self) -> bool:
        return self.law == LADRC

    @property
    def has_model(self) -> bool:
        """Whether CEAM (and so the stability gate) can judge it: the built-in laws only (a
        plug-in cannot bring a loop model yet; the gate refuses it unless the run sets
        ``experiment.stability_gate: false``)."""
        return self.law != KERNEL and self.coupling != COUPLING_KERNEL

    def coupling_prefix(self) -> str | None:
        """``control.<coupling_gains>.`` (None without coupling)."""
        return None if self.coupling_gains is None else f"control.{self.coupling_gains}."

    def axis_prefix(self, axis: str) -> str:
        """``control.<axis_gains>.<axis>.``: one axis' own gains."""
        return f"control.{self.axis_gains}.{axis}."


_CASCADE_STATE = ("velocity_filtered", "velocity_integrator", "velocity_reference")

KINDS: dict[str, ControllerKind] = {k.name: k for k in (
    ControllerKind("M1", "P-PI-PI cascade, each axis alone", CASCADE, "cascade", NO_COUPLING,
                   None, _CASCADE_STATE),
    ControllerKind("M2", "M1 + cross-coupled control (CCC) on the contour error", CASCADE,
                   "cascade", VELOCITY_CCC, "m2", _CASCADE_STATE),
    ControllerKind("M3", "ACPDC: LADRC + LESO per axis, active pre-compensation and CCC",
                   LADRC, "ladrc", APC_CCC, "m3", ("z1", "z2", "z3")),
)}


def _any_registered() -> bool:
    """Whether any installed distribution on ``sys.path`` names the group at all (its
    ``entry_points.txt`` holds ``[xy_contour_control.controllers]``): reading those small
    files is about ten times cheaper than ``importlib.metadata``'s scan, which every node
    process would otherwise pay at start-up for nothing."""
    import glob
    import os
    import sys

    header = f"[{ENTRY_POINTS}]"
    for folder in sys.path:
        if not folder or not os.path.isdir(folder):
            continue
        for path in glob.glob(os.path.join(glob.escape(folder), "*-info", "entry_points.txt")):
            try:
                with open(path, encoding="utf-8", errors="replace") as stream:
                    if header in stream.read():
                        return True
            except OSError:
                continue
    return False


def _load_plugins() -> None:
    """Add the kinds other installed packages register (:data:`ENTRY_POINTS`). One that does
    not load, is not a kind with its own law, or takes a name already taken is left out, with
    one line on stderr saying why (a broken plug-in must not stop every command)."""
    import sys

    if not _any_registered():
        return
    from importlib.metadata import entry_points

    for point in entry_points(group=ENTRY_POINTS):
        try:
            found = point.load()
        except Exception as exc:  # noqa: BLE001 (whatever a plug-in's import raises)
            why = f"it does not load ({type(exc).__name__}: {exc})"
        else:
            if not isinstance(found, ControllerKind) or found.law != KERNEL or \
                    found.kernel is None or found.constants is None:
                why = "it is not a ControllerKind with law KERNEL, a kernel and constants"
            elif found.coupling == COUPLING_KERNEL and (found.coupling_kernel is None or
                                                        found.coupling_constants is None):
                why = "its coupling law is its own but it brings no coupling_kernel and constants"
            elif found.name in KINDS or found.name != point.name:
                why = f"its name {found.name!r} is taken or is not the entry point's"
            else:
                KINDS[found.name] = found
                continue
        print(f"xy-contour: controller plug-in {point.name} ({point.value}) left out: {why}",
              file=sys.stderr)


_load_plugins()


def kind(name: str) -> ControllerKind:
    """The kind registered as ``name`` (a configuration's controller is checked against
    :data:`KINDS` when it is read; a core object made by hand is refused here)."""
    found = KINDS.get(name)
    if found is None:
        from .errors import ConfigError

        raise ConfigError("experiment.controller", "one of " + ", ".join(KINDS), name)
    return found
