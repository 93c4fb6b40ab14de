"""The message-integrity gate of a node (pure).

Every message of the graph carries its run's identity (``header.frame_id``, the text topics'
first line). For each message a node receives the gate gives a :class:`Verdict`:

* ``TAKE``: this run's message (the node then reads it; a message the protocol cannot use is
  *rejected*: :meth:`IntegrityGate.reject` counts it, and past ``max_rejected`` the run ends);
* ``FOREIGN``: another run's message on a topic only this run writes (a per-step topic, the
  reference): the run ends, before its first step as "the domain is in use by another run",
  once stepping as a foreign writer;
* ``NOT_OURS``: another run's control message (ready, run end, acknowledgements), simply not
  this run's business.

Messages that cannot be decoded at all are judged by their frame id if it can be read
(another run's: as above), else rejected.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable


class Verdict(enum.Enum):
    TAKE = "take"
    FOREIGN = "foreign"
    NOT_OURS = "not ours"


class IntegrityGate:
    """``single_writer``: the topics only one node of a run writes."""

    def __init__(self, run_id: str, max_rejected: int, single_writer: Iterable[str]) -> None:
        if not (max_rejected >= 0):
            raise ValueError("max_rejected must be >= 0")
        self.run_id = run_id
        self.max_rejected = max_rejected
        self.single_writer = frozenset(single_writer)
        #: rejected messages by topic
        self.rejected: dict[str, int] = {}

    def judge(self, topic: str, run: str | None) -> Verdict:
        """The verdict on a message of the run ``run`` on ``topic`` (None: no identity could
        be read: the caller rejects it)."""
        if run == self.run_id:
            return Verdict.TAKE
        if topic in self.single_writer:
            return Verdict.FOREIGN
        return Verdict.NOT_OURS

    def reject(self, topic: str) -> bool:
        """Count a message of the run that the protocol cannot use; True when the count is
        past ``max_rejected`` (the run ends)."""
        self.rejected[topic] = self.rejected.get(topic, 0) + 1
        return self.total > self.max_rejected

    @property
    def total(self) -> int:
        return sum(self.rejected.values())

    @staticmethod
    def foreign_reason(node: str, topic: str, run: str, own: str, stepping: bool,
                       domain: int, writers: str) -> str:
        """The line a foreign message ends the run with."""
        if not stepping:
            return (f"{node}: ROS_DOMAIN_ID {domain} is in use by another run (a message of "
                    f"run '{run}' on {topic}, writers {writers}); this run ('{own}') refuses "
                    "to start")
        return (f"{node}: foreign writer on {topic}: a message of run '{run}', not '{own}' "
                f"(writers {writers})")
