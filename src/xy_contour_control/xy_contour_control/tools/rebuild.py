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
        raise BagError(f"{recorded.path}: no {contract.CONFIG} message: the run's "
                       "configuration is unknown")
    try:
        doc = load_yaml(contract.read_text(messages[0]), f"{recorded.path}: {contract.CONFIG}")
        params = doc["/**"]["ros__parameters"]
    except InputError as exc:
        raise BagError(str(exc)) from None
    except (yaml.YAMLError, KeyError, TypeError):
        raise BagError(f"{recorded.path}: {contract.CONFIG} is not a params file") from None
    return load_experiment(None, flatten(params))


#: How each per-step topic is read: ``message -> (step, value)`` (the contract's readers).
def _readers(period_ns: int) -> dict[str, Callable[[Any], tuple[int, Any]]]:
    readers: dict[str, Callable[[Any], tuple[int, Any]]] = {
        contract.CLOCK: lambda m: (contract.read_clock(m, period_ns), True),
        contract.STATE: lambda m: contract.read_state(m, period_ns),
        contract.TRUTH: lambda m: _split(contract.read_truth(m, period_ns)),
        contract.COMPENSATION: lambda m: _split(contract.read_compensation(m, period_ns)),
    }
    for axis in contract.AXES:
        readers[contract.COMMAND[axis]] = lambda m: _split(contract.read_command(m, period_ns))
    readers[contract.APPLIED] = lambda m: contract.read_applied(m, period_ns)
    return readers


def _split(decoded: tuple[Any, ...]) -> tuple[int, tuple[Any, ...]]:
    return decoded[0], decoded[1:]


def per_step(recorded: Recorded, topic: str, steps: int, period_ns: int,
             run: str | None = None, rejected: dict[str, int] | None = None,
             duplicates: dict[str, int] | None = None) -> list[Any]:
    """The decoded values of ``topic`` by step (the first of the run ``run`` per step wins,
    as in the nodes; None where missing); unusable messages are counted in ``rejected``, a
    second message for a step in ``duplicates``."""
    read = _readers(period_ns)[topic]
    out: list[Any] = [None] * steps
    for msg in recorded.messages.get(topic, []):
        if not of_run(msg, run):
            continue
        try:
            k, value = read(msg)
        except (MessageError, AttributeError, TypeError, IndexError):
            if rejected is not None:
                rejected[topic] = rejected.get(topic, 0) + 1
            continue
        if 0 <= k < steps:
            if out[k] is None:
                out[k] = value
            elif duplicates is not None:
                duplicates[topic] = duplicates.get(topic, 0) + 1
    return out


def reference_steps(recorded: Recorded, steps: int, period_ns: int, run: str | None = None,
                    rejected: dict[str, int] | None = None) -> list[contract.Reference | None]:
    """The reference of every step, from the windowed reference messages."""
    out: list[contract.Reference | None] = [None] * steps
    for msg in recorded.messages.get(contract.REFERENCE, []):
        if not of_run(msg, run):
            continue
        try:
            first, refs = contract.read_reference(msg, period_ns)
        except (MessageError, AttributeError, TypeError, IndexError):
            if rejected is not None:
                rejected[contract.REFERENCE] = rejected.get(contract.REFERENCE, 0) + 1
            continue
        for i, ref in enumerate(refs):
            if 0 <= first + i < steps and out[first + i] is None:
                out[first + i] = ref
    return out


def contiguous(items: list[Any]) -> int:
    """How many leading items are present."""
    for k, item in enumerate(items):
        if item is None:
            return k
    return len(items)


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
    from step 0 on; columns of topics that are missing altogether are NaN (and named)."""
    config = config_from_bag(recorded)
    n_all, period_ns = config.experiment.steps, config.experiment.period_ns
    # memory bounded by the bag, not by the run its configuration asked for: no per-step
    # topic holds more steps than it has messages
    bound = min(n_all, max([len(recorded.messages.get(t, [])) for t in contract.PER_STEP_TOPICS]
                           + [contract.REFERENCE_POINTS * len(recorded.messages.get(
                               contract.REFERENCE, []))]))
    run = run_id_of(recorded)
    rejected: dict[str, int] = {}
    duplicates: dict[str, int] = {}
    ref = reference_steps(recorded, bound, period_ns, run, rejected)
    topics = {t: per_step(recorded, t, bound, period_ns, run, rejected, duplicates)
              for t in contract.PER_STEP_TOPICS}
    # the steps every recorded topic holds from step 0 on: a run that ended early (aborted,
    # truncated) ends on a step some node had not finished, which is not corruption
    applied = (per_step(recorded, contract.APPLIED, bound, period_ns, run, rejected,
                        duplicates) if recorded.messages.get(contract.APPLIED) else None)
    # real time: the plant's topics set the steps (the controllers' last ones may never come)
    counted = ((contract.STATE, contract.TRUTH, contract.CLOCK) if applied is not None
               else tuple(topics))
    n = min(contiguous(ref), contiguous(topics[contract.STATE]),
            *(contiguous(topics[t]) for t in counted if recorded.messages.get(t)),
            *([contiguous(applied)] if applied is not None else []))
    missing = [t for t in (*contract.PER_STEP_TOPICS, contract.RUN_END, contract.CONFIG)
               if not recorded.messages.get(t)]
    if n == 0:
        absent = [t for t in REQUIRED if not recorded.messages.get(t)]
        raise BagError(f"{recorded.path}: nothing to score: "
                       + (f"no {', '.join(absent)} messages" if absent else
                          "step 0 of the reference or the state is missing"))
    nan = float("nan")

    def col(items: list[Any], pick: Callable[[Any], float]) -> NDArray[np.float64]:
        return np.asarray([pick(v) if v is not None else nan for v in items[:n]],
                          dtype=np.float64)

    state, truth, comp = (topics[t] for t in (contract.STATE, contract.TRUTH,
                                              contract.COMPENSATION))
    raw: dict[str, NDArray[np.float64]] = {}
    d = config.experiment.coupling_delay_steps
    for i, axis in enumerate(contract.AXES):
        cmd = topics[contract.COMMAND[axis]]
        for j, name in enumerate((f"ref_{axis}", f"ref_v{axis}", f"ref_a{axis}")):
            raw[name] = col(ref, _reference_part(i, j))
        raw[f"meas_{axis}"] = col(state, _item(i))
        if applied is not None:  # real time: the force that drove the plant, not the k-th
            raw[f"cmd_{axis}"] = col(applied, _item(1, i))  # (Applied.force_n)
        for attr, name in (("position_m", f"true_{axis}"), ("velocity_mps", f"vel_{axis}"),
                           ("force_n", f"{axis}_force_n"), ("load_n", f"{axis}_load_n"),
                           ("added_mass_kg", f"{axis}_added_mass_kg")):
            raw[name] = col(truth, _attribute(i, attr))
        if applied is None:
            raw[f"cmd_{axis}"] = col(cmd, _item(0))
        for j in range(3):
            raw[f"{axis}_state{j}"] = col(cmd, _item(1, j))
        used = [None] * d + comp[:max(0, n - d)]  # the compensation used at step k is k - d's
        for j, part in enumerate("pva"):
            values = col(used, _item(1 + i, j))
            values[:min(d, n)] = 0.0
            raw[f"comp_{axis}_{part}"] = values
    raw["eps_est"] = col(comp, _item(0))
    return BagTrace(Trace(config=config, data=derive_trace(config, raw)), n_all, missing,
                    rejected, duplicates, parameter_changes(recorded, period_ns, run, rejected),
                    None if applied is None else applied[:n],
                    contradictions(recorded, config, run))


def contradictions(recorded: Recorded, config: ExperimentConfig, run: str | None
                   ) -> list[str]:
    """Where the run's messages say another controller than its ``/xy/config``: each axis'
    first command of the run carries the controller's state names
    (:func:`xy_interfaces_py.contract.command_names`)."""
    controller = config.experiment.controller
    out = []
    for axis in contract.AXES:
        topic = contract.COMMAND[axis]
        first = next((m for m in recorded.messages.get(topic, []) if of_run(m, run)), None)
        names = tuple(getattr(first, "name", None) or ())
        if first is None or names == contract.command_names(axis, controller):
            continue
        theirs = [c for c in contract.STATE_NAMES
                  if contract.command_names(axis, c) == names]
        out.append(f"{topic} carries {', '.join(theirs) if theirs else 'no controller'}'s "
                   f"state names {list(names)}, not {controller}'s as {contract.CONFIG} says")
    return out


def parameter_changes(recorded: Recorded, period_ns: int, run: str | None = None,
                      rejected: dict[str, int] | None = None
                      ) -> list[contract.ParameterChange]:
    """The run's parameter changes, in step order (unreadable ones counted in
    ``rejected``)."""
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
    return sorted(out, key=lambda c: c.step)


def _item(*index: int) -> Callable[[Any], float]:
    """``value[index[0]][index[1]]...`` of a decoded value."""
    def pick(value: Any) -> float:
        for i in index:
            value = value[i]
        return float(value)
    return pick


def _attribute(index: int, name: str) -> Callable[[Any], float]:
    return lambda value: float(getattr(value[index], name))


def _reference_part(axis: int, part: int) -> Callable[[contract.Reference], float]:
    return lambda ref: ref.axis(axis)[part]


def trace_from_bag(path: str | Path) -> Trace:
    """Rebuild the offline simulator's trace from a complete bag (BagError otherwise)."""
    recorded = read_bag(path)
    rebuilt = rebuild(recorded)
    n = len(rebuilt.trace.data["t"])
    if recorded.ending != "complete" or n < rebuilt.steps_expected or rebuilt.missing_topics:
        raise BagError(f"{path}: incomplete bag ({recorded.problem or 'steps missing'}; "
                       f"{n} of {rebuilt.steps_expected} steps; missing topics: "
                       f"{', '.join(rebuilt.missing_topics) or 'none'}): use xyc score")
    return rebuilt.trace
