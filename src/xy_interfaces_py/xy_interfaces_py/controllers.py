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

from dataclasses import dataclass

#: The axis laws (``ControllerKind.law``).
CASCADE, LADRC = "cascade", "ladrc"
#: The coupling laws (``ControllerKind.coupling``): none; a velocity-reference offset ``C_c C_i
#: n_i eps`` (M2's CCC, eq. 6); a position pre-compensation ``m_i C_c n_i eps`` and an
#: acceleration feed ``C_i C_c n_i eps`` (M3's APC and CCC, eq. 31).
NO_COUPLING, VELOCITY_CCC, APC_CCC = "none", "velocity_ccc", "apc_ccc"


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

    @property
    def is_ladrc(self) -> bool:
        return self.law == LADRC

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


def kind(name: str) -> ControllerKind:
    """The kind registered as ``name`` (a configuration's controller is checked against
    :data:`KINDS` when it is read; a core object made by hand is refused here)."""
    found = KINDS.get(name)
    if found is None:
        from .errors import ConfigError

        raise ConfigError("experiment.controller", "one of " + ", ".join(KINDS), name)
    return found
