"""Matching inputs by stamp (pure): what every lockstep node does with its inputs.

A node computes step ``k`` only when it holds every input for ``k``, in step order, whatever
order the messages arrive in. :class:`StepJoin` keeps one slot per input keyed by step; an input
that is used at a later step than its stamp (the axes use the compensation of ``k - d``) is put
under the step that uses it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

#: Why :meth:`StepJoin.put` refused a value.
CONSUMED = "a step already used"
DUPLICATE = "a second message for a step"
AHEAD = "a step further ahead than the protocol allows"


class StepJoin:
    """Inputs ``names`` by step; :meth:`pop` hands out step ``next_step`` once all are in.

    ``ahead[name]`` bounds how far past ``next_step`` a value of that input may be stamped
    (the protocol's look-ahead; None: unbounded)."""

    def __init__(self, names: Sequence[str], first_step: int = 0,
                 ahead: Mapping[str, int | None] | None = None) -> None:
        self.names = tuple(names)
        self.next_step = first_step
        self._slots: tuple[dict[int, Any], ...] = tuple({} for _ in self.names)
        self._index = {name: i for i, name in enumerate(self.names)}
        self._ahead = tuple((ahead or {}).get(name) for name in self.names)

    def put(self, name: str, step: int, value: Any) -> str | None:
        """Hold ``value`` of input ``name`` for ``step``; None if taken, else why not
        (:data:`CONSUMED`, :data:`DUPLICATE`, :data:`AHEAD`): such a value is never used."""
        index = self._index[name]
        if step < self.next_step:
            return CONSUMED
        ahead = self._ahead[index]
        if ahead is not None and step > self.next_step + ahead:
            return AHEAD
        slot = self._slots[index]
        if step in slot:
            return DUPLICATE
        slot[step] = value
        return None

    def ready(self) -> bool:
        """Whether every input of ``next_step`` is in."""
        k = self.next_step
        for slot in self._slots:
            if k not in slot:
                return False
        return True

    def pop(self) -> tuple[int, tuple[Any, ...]]:
        """``(step, values in the order of names)`` of ``next_step``, which advances; call only
        when :meth:`ready`."""
        k = self.next_step
        self.next_step = k + 1
        return k, tuple([slot.pop(k) for slot in self._slots])

    def held(self) -> int:
        """How many input values are held (for a bound on the buffers)."""
        return sum(len(slot) for slot in self._slots)
