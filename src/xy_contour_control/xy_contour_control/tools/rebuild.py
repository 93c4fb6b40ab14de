"""The offline simulator's trace, rebuilt from a bag with the contract's readers.

The configuration comes from the bag's ``/xy/config`` message; every column is read with the
``read_*`` function of its topic (:mod:`xy_interfaces_py.contract`), so the wire layout is
written in one place only. The bag is read as the nodes read the wire: only messages of the
run (``header.frame_id`` = the run id on the config's first line, where it has one), the
first message of each step, and a message no node could use (off the step grid, before step
0, wrong field lengths) is rejected and counted (:attr:`BagTrace.rejected`), not fatal.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from xy_interfaces_py import contract
from xy_interfaces_py.config import ExperimentConfig
from xy_interfaces_py.errors import BagError, InputError, MessageError
from xy_interfaces_py.parameters import flatten, load_yaml

from ..core.experiment import load_experiment
from ..core.trace import Trace, derive_trace
from .bag_reader import Recorded, read_bag


def run_id_of(recorded: Recorded) -> str | None:
    """The run's identity from its ``/xy/config`` message (None: a bag from before runs had
    identities, whose messages all count)."""
    messages = recorded.messages.get(contract.CONFIG)
    return contract.read_tagged(messages[0])[0] if messages else None


def of_run(msg: Any, run: str | None) -> bool:
    """Whether a decoded message belongs to the run ``run`` (any, if None)."""
    if run is None:
        return True
    try:
        return contract.run_of(msg) == run
    except AttributeError:
        return True  # /clock carries no identity


def config_from_bag(recorded: Recorded) -> ExperimentConfig:
    """The run's configuration, from its ``/xy/config`` message (the resolved params file)."""
    import yaml

    messages = recorded.messages.get(contract.CONFIG)
    if not messages:
        ended = (f" (the reading ended early: {recorded.problem})"
                 if recorded.ending != "complete" and recorded.problem else "")
        raise BagError(f"{recorded.path}: no {contract.CONFIG} message: the run's "
                       f"configuration is unknown{ended}")
    try:
        doc = load_yaml(contract.read_text(messages[0]), f"{recorded.path}: {contract.CONFIG}")
        params = doc["/**"]["ros__parameters"]
    except InputError as exc:
        raise BagError(str(exc)) from None
    except (yaml.YAMLError, KeyError, TypeError):
        raise BagError(f"{recorded.path}: {contract.CONFIG} is not a params file") from None
    return load_experiment(None, flatten(params))


# --- the per-step topics, as rows ----------------------------------------------------------------
#
# Each per-step topic's messages are kept as one row of doubles per message (``flat``: what
# its contract reader returns, flattened), read either in bulk from the bag's bytes
# (:class:`~xy_interfaces_py.cdr.Fixed`: the messages of the channel's first shape) or, for
# any other, through the reader on the decoded message. The two agree by construction: a
# channel is read in bulk only when its first message gives the same row both ways.

def _flat_state(value: Any) -> tuple[float, ...]:
    return tuple(value)


def _flat_truth(value: Any) -> tuple[float, ...]:
    return (*value[0], *value[1])


def _flat_command(value: Any) -> tuple[float, ...]:
    return (value[0], *value[1])


def _flat_compensation(value: Any) -> tuple[float, ...]:
    return (value[0], *value[1], *value[2])


def _flat_applied(value: contract.Applied) -> tuple[float, ...]:
    return (*map(float, value.command_step), *value.force_n, value.late_s, value.wall_s)


def _flat_references(value: list[contract.Reference]) -> tuple[float, ...]:
    return tuple(v for ref in value for v in ref)


#: topic -> (the contract's reader: message -> (step, value), value -> its row)
READS: dict[str, tuple[Callable[[Any, int], Any], Callable[[Any], tuple[float, ...]]]] = {
    contract.CLOCK: (lambda m, p: (contract.read_clock(m, p), ()), lambda v: ()),
    contract.STATE: (contract.read_state, _flat_state),
    contract.TRUTH: (lambda m, p: _split(contract.read_truth(m, p)), _flat_truth),
    contract.COMPENSATION: (lambda m, p: _split(contract.read_compensation(m, p)),
                            _flat_compensation),
    **{contract.COMMAND[a]: (lambda m, p: _split(contract.read_command(m, p)),
                             _flat_command) for a in contract.AXES},
    contract.APPLIED: (contract.read_applied, _flat_applied),
    contract.REFERENCE: (contract.read_reference, _flat_references),
}


def _split(decoded: tuple[Any, ...]) -> tuple[int, tuple[Any, ...]]:
    return decoded[0], decoded[1:]


#: topic -> the width of its rows
WIDTHS = {contract.CLOCK: 0, contract.STATE: 2, contract.TRUTH: 10, contract.COMPENSATION: 7,
          **{contract.COMMAND[a]: 4 for a in contract.AXES}, contract.APPLIED: 6,
          contract.REFERENCE: 6}


def _picks(topic: str, fixed: Any) -> list[tuple[Any, int]]:
    """Where each value of a row is in a message of ``fixed``'s shape, as :data:`READS`
    flattens it: ``(field slot, index in that field)`` (slots as
    :class:`~xy_interfaces_py.cdr.Fixed`'s)."""
    if topic == contract.CLOCK:
        return []
    if topic == contract.STATE:
        return [(0, 0), (0, 1)]
    if topic == contract.TRUTH:  # AxisTruth(position, velocity, force, load, added mass)
        return [(0, 0), (1, 0), (2, 0), (2, 2), (0, 2), (0, 1), (1, 1), (2, 1), (2, 3), (0, 3)]
    if topic == contract.APPLIED:  # command steps, forces, late, wall
        return [(0, 0), (0, 1), (2, 0), (2, 1), (1, 0), (1, 1)]
    if topic == contract.COMPENSATION:  # eps, then (dp, dv, da) of x and of y
        p, v, a = (0, 0), (0, 1), (0, 2)
        return [(p, 2), (p, 0), (v, 0), (a, 0), (p, 1), (v, 1), (a, 1)]
    if topic == contract.REFERENCE:  # per point: x, y, vx, vy, ax, ay
        points = sum(1 for slot in fixed.fields if slot[1] == 0)
        return [((i, j), k) for i in range(points) for j in range(3) for k in range(2)]
    return [(2, k) for k in range(4)]  # a command: force, then the controller's state


def _value_bytes(topic: str, fixed: Any) -> NDArray[np.int64]:
    """The byte offsets in a message of ``fixed``'s shape of a row's doubles, in row order
    (8 per value); IndexError if the shape lacks one."""
    where = []
    for slot, k in _picks(topic, fixed):
        offset, count = fixed.fields.get(slot, (0, 0))
        if k >= count:
            raise IndexError(f"{topic}: no value {k} in field {slot}")
        where.append(offset + 8 * k)
    return (np.asarray(where, dtype=np.int64)[:, None] + np.arange(8)).ravel()


#: where a header's stamp (or a Clock's time) is: ``int32 sec, uint32 nanosec``
STAMP_BYTES = np.arange(4, 12, dtype=np.int64)


def _gather(block: Any, rows: NDArray[np.int64], where: NDArray[np.int64]
            ) -> NDArray[np.uint8]:
    """The bytes at offsets ``where`` of messages ``rows`` of ``block``: one row each."""
    data = np.frombuffer(block.data, dtype=np.uint8)
    return data[block.offset[rows][:, None] + where]


class Rows:
    """One per-step topic's messages in file order (a :class:`~.bag_reader.Columns`): most
    as rows of doubles read in bulk, the rest as decoded messages. Its rows are taken once
    (:meth:`steps` or :meth:`windows`, which :func:`rebuild` calls): the bulk parts are let
    go as they are gathered, so that a long bag is not held twice; a second take is an
    error, not an empty topic."""

    def __init__(self, topic: str) -> None:
        self.topic = topic
        self.count = 0
        #: per channel: its shape read in bulk, frame id, names, where a row's doubles are
        #: (None: the channel is not read in bulk)
        self.shapes: dict[int, tuple[Any, str | None, tuple[str, ...] | None,
                                     NDArray[np.int64]] | None] = {}
        self.parts: list[tuple[int, NDArray[np.int64], NDArray[np.int64],
                               NDArray[np.float64]]] | None = []
        self.decoded: list[tuple[int, Any]] = []

    @classmethod
    def of(cls, topic: str, messages: list[Any]) -> Rows:
        """The rows of decoded messages (a :class:`~.bag_reader.Recorded` read whole)."""
        rows = cls(topic)
        rows.decoded = list(enumerate(messages))
        rows.count = len(messages)
        return rows

    def _shape(self, data: bytes, type_name: str) -> Any:
        """The shape read in bulk that the channel's first message gives, if its row is the
        same both ways (else None)."""
        from xy_interfaces_py import cdr

        if type_name not in cdr.CODECS or self.topic not in READS:
            return None
        read, flat = READS[self.topic]
        try:
            view = cdr.CODECS[type_name][1](data)
            expected = flat(read(view, 1)[1])
            fixed = cdr.Fixed(view)
            where = _value_bytes(self.topic, fixed)
        except (MessageError, AttributeError, TypeError, IndexError, ValueError, KeyError):
            return None
        if len(data) < fixed.size:
            return None
        row = np.frombuffer(data, dtype=np.uint8, count=fixed.size)
        if not (row[fixed.compare] == fixed.template[fixed.compare]).all():
            return None
        if row[where].tobytes() != np.asarray(expected, dtype="<f8").tobytes():
            return None
        header = getattr(view, "header", None)
        names = getattr(view, "name", None)
        return (fixed, None if header is None else header.frame_id,
                None if names is None else tuple(names), where)

    def matches(self, block: Any, rows: NDArray[np.int64], channel: int,
                type_name: str) -> NDArray[np.bool_]:
        if channel not in self.shapes:
            self.shapes[channel] = self._shape(block.message(int(rows[0])), type_name)
        shape = self.shapes[channel]
        if shape is None:
            return np.zeros(len(rows), dtype=bool)
        fixed = shape[0]
        long_enough = block.length[rows] >= fixed.size
        fast = np.zeros(len(rows), dtype=bool)
        fast[long_enough] = (_gather(block, rows[long_enough], fixed.compare)
                             == fixed.template[fixed.compare]).all(axis=1)
        return fast

    def take(self, block: Any, rows: NDArray[np.int64], index: NDArray[np.int64]) -> None:
        if not len(rows):
            return
        channel = int(block.channel[rows[0]])
        where = self.shapes[channel][3]  # type: ignore[index]
        stamp = _gather(block, rows, STAMP_BYTES)
        stamps = (stamp[:, :4].copy().view("<i4")[:, 0].astype(np.int64) * 1_000_000_000
                  + stamp[:, 4:].copy().view("<u4")[:, 0])
        values = _gather(block, rows, where).view("<f8")
        assert self.parts is not None  # (taken only once the whole bag is read)
        self.parts.append((channel, index, stamps, values))

    def add(self, index: int, message: Any) -> None:
        self.decoded.append((index, message))

    def _of_run(self, run: str | None, period_ns: int, rejected: dict[str, int]
                ) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.int64],
                           tuple[str, ...] | None]:
        """The usable messages of the run ``run`` in file order: their steps, their rows
        (NaN-padded to the widest), each row's width, and the names of the run's first
        message; the unusable ones counted in ``rejected``."""
        read, flat = READS[self.topic]
        if self.parts is None:
            raise RuntimeError(f"the rows of {self.topic} were taken already")
        index: list[NDArray[np.int64]] = []
        steps: list[NDArray[np.int64]] = []
        values: list[NDArray[np.float64]] = []
        firsts: list[tuple[int, tuple[str, ...] | None]] = []
        bad, seen = 0, False
        parts, self.parts = self.parts, None
        parts.reverse()
        while parts:  # (each part let go once gathered: the topic held once, not twice)
            channel, where, stamps, rows = parts.pop()
            _, frame, names, _ = self.shapes[channel]  # type: ignore[misc]
            if run is not None and frame is not None and frame != run:
                continue
            firsts.append((int(where[0]), names))
            usable = (stamps >= 0) & (stamps % period_ns == 0)
            if usable.all():  # (the usual case: no copy)
                index.append(where)
                steps.append(stamps // period_ns)
                values.append(rows)
                continue
            bad += int(np.count_nonzero(~usable))
            index.append(where[usable])
            steps.append(stamps[usable] // period_ns)
            values.append(rows[usable])
        one_index, one_step, one_rows = [], [], []
        for at, message in self.decoded:
            if not of_run(message, run):
                continue
            if not seen:
                seen = True
                firsts.append((at, tuple(getattr(message, "name", None) or ())))
            try:
                k, value = read(message, period_ns)
                row = flat(value)
            except (MessageError, AttributeError, TypeError, IndexError):
                bad += 1
                continue
            one_index.append(at)
            one_step.append(k)
            one_rows.append(row)
        if bad:
            rejected[self.topic] = rejected.get(self.topic, 0) + bad
        widths = [np.full(len(v), v.shape[1], dtype=np.int64) for v in values]
        if one_rows:
            index.append(np.asarray(one_index, dtype=np.int64))
            steps.append(np.asarray(one_step, dtype=np.int64))
            widths.append(np.asarray([len(r) for r in one_rows], dtype=np.int64))
            wide = max(len(r) for r in one_rows)
            values.append(np.asarray([r + (np.nan,) * (wide - len(r)) for r in one_rows],
                                     dtype=np.float64).reshape(len(one_rows), wide))
        first = min(firsts, key=lambda f: f[0])[1] if firsts else None
        if not index:
            return np.empty(0, np.int64), np.empty((0, 0)), np.empty(0, np.int64), first
        wide = max(v.shape[1] for v in values)
        values = [v if v.shape[1] == wide else np.pad(
            v, ((0, 0), (0, wide - v.shape[1])), constant_values=np.nan) for v in values]
        place = np.concatenate(index)
        all_steps, all_widths = np.concatenate(steps), np.concatenate(widths)
        all_values = np.concatenate(values)
        del values
        if len(place) > 1 and not (place[1:] > place[:-1]).all():  # (else in file order)
            order = np.argsort(place, kind="stable")
            all_steps, all_values, all_widths = all_steps[order], all_values[order], \
                all_widths[order]
        return all_steps, all_values, all_widths, first

    def steps(self, run: str | None, steps: int, period_ns: int, rejected: dict[str, int],
              duplicates: dict[str, int]) -> Steps:
        """The rows by step (the first message of the run for a step wins, as in the
        nodes); a second message for a step counted in ``duplicates``."""
        k, rows, _, first = self._of_run(run, period_ns, rejected)
        inside = (k >= 0) & (k < steps)
        if not inside.all():
            k, rows = k[inside], rows[inside]
        if len(k) > 1 and not (k[1:] > k[:-1]).all():  # (else one message a step, in order)
            unique, at = np.unique(k, return_index=True)
            if len(k) > len(unique):
                duplicates[self.topic] = duplicates.get(self.topic, 0) + len(k) - len(unique)
            k, rows = unique, rows[at]
        return Steps.of(steps, k, rows, WIDTHS[self.topic], first)

    def windows(self, run: str | None, steps: int, period_ns: int, rejected: dict[str, int]
                ) -> Steps:
        """The rows by step of a windowed topic (the reference: a message holds the steps
        from its stamp's on, six values each; the first message for a step wins)."""
        first_step, rows, widths, _ = self._of_run(run, period_ns, rejected)
        points = rows.shape[1] // 6
        offsets = np.arange(points)
        k = (first_step[:, None] + offsets).ravel()
        values = rows.reshape(-1, 6)
        inside = ((k >= 0) & (k < steps)
                  & (offsets[None, :] < (widths // 6)[:, None]).ravel())
        if not inside.all():
            k, values = k[inside], values[inside]
        if len(k) > 1 and not (k[1:] > k[:-1]).all():  # (else windows end to end, in order)
            k, at = np.unique(k, return_index=True)
            values = values[at]
        return Steps.of(steps, k, values, 6, None)


@dataclass
class Steps:
    """A per-step topic by step: whether each step is there and its row (NaN if not)."""

    present: NDArray[np.bool_]
    values: NDArray[np.float64]
    #: the names of the run's first message (None: no message of the run)
    first_names: tuple[str, ...] | None

    @classmethod
    def of(cls, steps: int, at: NDArray[np.int64], rows: NDArray[np.float64], width: int,
           first_names: tuple[str, ...] | None) -> Steps:
        present = np.zeros(steps, dtype=bool)
        present[at] = True
        if len(at) == steps and rows.shape[1] == width:  # (every step: the rows themselves)
            return cls(present, rows, first_names)
        values = np.full((steps, width), np.nan)
        if len(at):
            values[at] = rows[:, :width]
        return cls(present, values, first_names)

    def contiguous(self) -> int:
        """How many leading steps are there."""
        missing = np.flatnonzero(~self.present)
        return int(missing[0]) if len(missing) else len(self.present)


def read_for_trace(path: str | Path) -> Recorded:
    """A bag read for its trace: the per-step topics in bulk (:class:`Rows`), every other
    message decoded (:func:`~.bag_reader.read_bag`)."""
    return read_bag(path, columns=lambda topic: Rows(topic) if topic in READS else None)


def rows_of(recorded: Recorded, topic: str) -> Rows:
    """A topic's rows: as read in bulk, or from its decoded messages."""
    bulk = recorded.columns.get(topic)
    return bulk if bulk is not None else Rows.of(topic, recorded.messages.get(topic, []))


@dataclass
class BagTrace:
    """A trace rebuilt from a bag, with what was missing."""

    trace: Trace
    steps_expected: int
    missing_topics: list[str]
    #: Messages of the run no node could use, by topic (not part of the trace).
    rejected: dict[str, int]
    #: A second (third...) message of the run for a step of a per-step topic, by topic: the
    #: first one is the step's, as in the nodes (not part of the trace).
    duplicates: dict[str, int] = field(default_factory=dict)
    #: Run-time parameter changes the nodes applied (``/xy/parameter_changes``).
    changes: list[contract.ParameterChange] = field(default_factory=list)
    #: Real-time mode: what the plant applied at each scored step (else None).
    applied: list[contract.Applied] | None = None
    #: Where the bag's own messages contradict its ``/xy/config`` (one line each).
    contradictions: list[str] = field(default_factory=list)


#: The topics a trace cannot be scored without.
REQUIRED = (contract.REFERENCE, contract.STATE)


def rebuild(recorded: Recorded) -> BagTrace:
    """The offline simulator's trace from a bag, over the steps every recorded topic holds
    from step 0 on; columns of topics that are missing altogether are NaN (and named). The
    rows ``recorded`` read in bulk are taken (:class:`Rows`): rebuild a bag once."""
    config = config_from_bag(recorded)
    n_all, period_ns = config.experiment.steps, config.experiment.period_ns
    # memory bounded by the bag, not by the run its configuration asked for: no per-step
    # topic holds more steps than it has messages
    bound = min(n_all, max([recorded.count(t) for t in contract.PER_STEP_TOPICS]
                           + [contract.REFERENCE_POINTS * recorded.count(contract.REFERENCE)]))
    run = run_id_of(recorded)
    rejected: dict[str, int] = {}
    duplicates: dict[str, int] = {}
    ref = rows_of(recorded, contract.REFERENCE).windows(run, bound, period_ns, rejected)
    topics = {t: rows_of(recorded, t).steps(run, bound, period_ns, rejected, duplicates)
              for t in contract.PER_STEP_TOPICS}
    # the steps every recorded topic holds from step 0 on: a run that ended early (aborted,
    # truncated) ends on a step some node had not finished, which is not corruption
    applied = (rows_of(recorded, contract.APPLIED).steps(run, bound, period_ns, rejected,
                                                         duplicates)
               if recorded.count(contract.APPLIED) else None)
    # real time: the plant's topics set the steps (the controllers' last ones may never come)
    counted = ((contract.STATE, contract.TRUTH, contract.CLOCK) if applied is not None
               else tuple(topics))
    n = min(ref.contiguous(), topics[contract.STATE].contiguous(),
            *(topics[t].contiguous() for t in counted if recorded.count(t)),
            *([applied.contiguous()] if applied is not None else []))
    missing = [t for t in (*contract.PER_STEP_TOPICS, contract.RUN_END, contract.CONFIG)
               if not recorded.count(t)]
    if n == 0:
        absent = [t for t in REQUIRED if not recorded.count(t)]
        raise BagError(f"{recorded.path}: nothing to score: "
                       + (f"no {', '.join(absent)} messages" if absent else
                          "step 0 of the reference or the state is missing"))

    # each topic's columns taken, then its rows let go (a long bag's steps held once more
    # at most, not once per copy)
    made: dict[str, NDArray[np.float64]] = {}

    def take(steps: Steps, columns: dict[str, int]) -> None:
        for name, j in columns.items():
            made[name] = steps.values[:n, j].copy()

    axes = tuple(enumerate(contract.AXES))
    # (Reference: x, y, vx, vy, ax, ay)
    take(ref, {f"ref_{p}{a}": 2 * j + i for i, a in axes for j, p in enumerate(("", "v", "a"))})
    del ref
    take(topics.pop(contract.STATE), {f"meas_{a}": i for i, a in axes})
    take(topics.pop(contract.TRUTH), {  # (AxisTruth of x, then of y)
        name: 5 * i + j for i, a in axes for j, name in enumerate(
            (f"true_{a}", f"vel_{a}", f"{a}_force_n", f"{a}_load_n", f"{a}_added_mass_kg"))})
    firsts = {a: topics[contract.COMMAND[a]].first_names for a in contract.AXES}
    for i, a in axes:
        # real time: the force that drove the plant (Applied.force_n), not the k-th command
        if applied is not None:
            take(applied, {f"cmd_{a}": 2 + i})
        take(topics.pop(contract.COMMAND[a]), {
            **({} if applied is not None else {f"cmd_{a}": 0}),
            **{f"{a}_state{j}": 1 + j for j in range(3)}})
    comp = topics.pop(contract.COMPENSATION)
    d = config.experiment.coupling_delay_steps
    for i, a in axes:
        for j, part in enumerate("pva"):  # the compensation used at step k is k - d's
            values = np.full(n, np.nan)
            values[d:] = comp.values[:max(0, n - d), 1 + 3 * i + j]
            values[:min(d, n)] = 0.0
            made[f"comp_{a}_{part}"] = values
    take(comp, {"eps_est": 0})
    del comp, topics
    realtime = applied is not None  # (the trace's columns in the order they always had)
    raw = {name: made.pop(name) for a in contract.AXES for name in (
        f"ref_{a}", f"ref_v{a}", f"ref_a{a}", f"meas_{a}", *([f"cmd_{a}"] if realtime else []),
        f"true_{a}", f"vel_{a}", f"{a}_force_n", f"{a}_load_n", f"{a}_added_mass_kg",
        *([] if realtime else [f"cmd_{a}"]), *(f"{a}_state{j}" for j in range(3)),
        *(f"comp_{a}_{p}" for p in "pva"))}
    raw["eps_est"] = made.pop("eps_est")
    return BagTrace(Trace(config=config, data=derive_trace(config, raw)), n_all, missing,
                    rejected, duplicates, parameter_changes(recorded, period_ns, run, rejected),
                    None if applied is None else _applied(applied.values[:n]),
                    contradictions(recorded, config, run, firsts))


def _applied(rows: NDArray[np.float64]) -> list[contract.Applied]:
    return [contract.Applied((int(r[0]), int(r[1])), (float(r[2]), float(r[3])), float(r[4]),
                             float(r[5])) for r in rows]


def contradictions(recorded: Recorded, config: ExperimentConfig, run: str | None,
                   first_names: dict[str, tuple[str, ...] | None]) -> list[str]:
    """Where the run's messages say another controller than its ``/xy/config``: each axis'
    first command of the run (``first_names``: its names, None if there is none) carries
    the controller's state names (:func:`xy_interfaces_py.contract.command_names`)."""
    controller = config.experiment.controller
    out = []
    for axis in contract.AXES:
        topic = contract.COMMAND[axis]
        names = first_names.get(axis)
        if names is None or names == contract.command_names(axis, controller):
            continue
        theirs = [c for c in contract.STATE_NAMES
                  if contract.command_names(axis, c) == names]
        out.append(f"{topic} carries {', '.join(theirs) if theirs else 'no controller'}'s "
                   f"state names {list(names)}, not {controller}'s as {contract.CONFIG} says")
    return out


def parameter_changes(recorded: Recorded, period_ns: int, run: str | None = None,
                      rejected: dict[str, int] | None = None
                      ) -> list[contract.ParameterChange]:
    """The run's parameter changes, in step order and by node within a step (unreadable
    ones counted in ``rejected``): changes of two nodes that apply at one step come in either
    order on the wire, and commute (each node changes only the gains it owns)."""
    out = []
    for msg in recorded.messages.get(contract.PARAMETER_CHANGES, []):
        if not of_run(msg, run):
            continue
        try:
            out.append(contract.read_parameter_change(msg, period_ns))
        except (MessageError, AttributeError, TypeError, IndexError):
            if rejected is not None:
                rejected[contract.PARAMETER_CHANGES] = rejected.get(
                    contract.PARAMETER_CHANGES, 0) + 1
    return sorted(out, key=lambda c: (c.step, c.node))


def trace_from_bag(path: str | Path) -> Trace:
    """Rebuild the offline simulator's trace from a complete bag (BagError otherwise)."""
    recorded = read_for_trace(path)
    rebuilt = rebuild(recorded)
    n = len(rebuilt.trace.data["t"])
    if recorded.ending != "complete" or n < rebuilt.steps_expected or rebuilt.missing_topics:
        raise BagError(f"{path}: incomplete bag ({recorded.problem or 'steps missing'}; "
                       f"{n} of {rebuilt.steps_expected} steps; missing topics: "
                       f"{', '.join(rebuilt.missing_topics) or 'none'}): use xyc score")
    return rebuilt.trace
