"""A node's run inside the lifecycle's ``active`` state: one enum of phases and the only
transitions between them (pure: no rclpy, no clock; time is an argument).

The ROS lifecycle (``unconfigured -> inactive -> active -> finalized``) says whether a node
may take part in a run; :class:`Phase` says where the run stands for that node:

======================  ==========================================================
``HANDSHAKE``           waiting for a writer on each of its inputs
``READY``               announced on ``/xy/ready``; the first step has not come
``STEPPING``            the run goes (the watchdog watches progress)
``ENDED``               the run ended: status, reason and step are latched; the
                        node waits for the bag to close (its writers keep what a
                        slow recorder has yet to receive)
``DRAINING``            the recorder only: recording what the peers sent before
                        they stopped, until the bag is complete or quiet
``FINISHED``            nothing more to do: the node may exit
======================  ==========================================================

:data:`TRANSITIONS` lists every allowed move; :class:`Run` refuses any other with a
:class:`PhaseError` (a bug in the node, never a user's mistake). The first end wins: a run
ends once, with the status and reason of whoever ended it first.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass


class Phase(enum.Enum):
    """Where a node's run stands (see the module docstring); ``over``: whether a run in this
    phase has ended (an attribute of the member: asked on every message, it costs no
    hashing)."""

    HANDSHAKE = ("handshake", False)
    READY = ("ready", False)
    STEPPING = ("stepping", False)
    ENDED = ("ended", True)
    DRAINING = ("draining", True)
    FINISHED = ("finished", True)

    def __init__(self, label: str, over: bool) -> None:
        self.label = label
        self.over = over


#: Every allowed transition: ``phase -> the phases it may go to``.
TRANSITIONS: dict[Phase, frozenset[Phase]] = {
    Phase.HANDSHAKE: frozenset({Phase.READY, Phase.ENDED}),
    Phase.READY: frozenset({Phase.STEPPING, Phase.ENDED}),
    Phase.STEPPING: frozenset({Phase.ENDED}),
    Phase.ENDED: frozenset({Phase.DRAINING, Phase.FINISHED}),
    Phase.DRAINING: frozenset({Phase.FINISHED}),
    Phase.FINISHED: frozenset(),
}

#: The phases of a run that is over.
OVER = frozenset(p for p in Phase if p.over)


class PhaseError(RuntimeError):
    """A transition :data:`TRANSITIONS` does not allow (a bug in a node)."""


@dataclass(frozen=True)
class Ending:
    """How a run ended: ``status`` (``complete``, ``aborted``, ``tripped``), the reason, the
    step it ended at, the node that ended it (empty: this node) and the steady time [s]."""

    status: str
    reason: str
    step: int
    by: str
    at_s: float


class Run:
    """One node's run: its :class:`Phase`, its :class:`Ending` once over, and whether this
    node itself failed (``failure``: the reason it ended the run with, if it did so on a
    fault)."""

    def __init__(self) -> None:
        self.phase = Phase.HANDSHAKE
        self.ending: Ending | None = None
        self.failure: str | None = None

    def go(self, phase: Phase) -> None:
        """Move to ``phase`` (PhaseError unless :data:`TRANSITIONS` allows it)."""
        if phase not in TRANSITIONS[self.phase]:
            raise PhaseError(f"a run cannot go from {self.phase.label} to {phase.label}")
        self.phase = phase

    @property
    def over(self) -> bool:
        """Whether the run ended (it may still be draining)."""
        return self.phase.over

    @property
    def stepping(self) -> bool:
        return self.phase is Phase.STEPPING

    @property
    def status(self) -> str | None:
        """The run's status once it ended (None while it goes)."""
        return None if self.ending is None else self.ending.status

    def end(self, status: str, reason: str, step: int, now_s: float, by: str = "",
            failure: bool = False) -> bool:
        """End the run (HANDSHAKE, READY or STEPPING -> ENDED) with its status and reason;
        ``failure``: this node ended it on a fault. Only the first end counts: False (and
        nothing changes) when the run was over already."""
        if self.over:
            return False
        self.go(Phase.ENDED)
        self.ending = Ending(status, reason, step, by, now_s)
        if failure:
            self.failure = reason
        return True

    def finish(self) -> None:
        """The node has nothing more to do (from ENDED or DRAINING; once)."""
        if self.phase is not Phase.FINISHED:
            self.go(Phase.FINISHED)
