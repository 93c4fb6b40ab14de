"""Scoring a run from its bag alone: the paper's metrics, the configuration and the status.

Status of a run (``status`` in the ``xyc.metrics/1`` JSON):

* ``complete``: the run-end marker says complete and every step of every topic is there;
* ``aborted``: a fault ended the run; ``reason`` says which (the run-end marker's message);
* ``truncated``: the file or the run ends early (no footer, no run-end marker, steps missing);
  the steps that survived are scored and ``steps_scored`` of ``steps_expected`` says how many;
* ``corrupt``: a CRC or a record failed, a topic is missing, or a value is not finite; what
  precedes the damage is scored.

The status is that of the first of the bag's findings in :class:`Finding`'s order (a file
damaged or cut short outranks what its markers say, and so on); ``findings`` in the JSON
names them all, and ``reason`` joins every finding's reason.

``xyc score`` exits 0 for a complete run, :data:`INCOMPLETE_EXIT` for a scored run that is not
complete, and 5 (BagError) when nothing can be scored.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from xy_interfaces_py import contract
from xy_interfaces_py.config import CouplingGains, ExperimentConfig
from xy_interfaces_py.errors import BagError, MessageError

from ..core.coupling import CouplingLaw
from ..core.experiment import trajectory
from ..core.trace import Trace
from .bag_reader import Recorded
from .rebuild import BagTrace, of_run, read_for_trace, rebuild, run_id_of

INCOMPLETE_EXIT = 6
#: Signals that must be finite for a step to be scored.
SCORED = ("ref_x", "ref_y", "meas_x", "meas_y", "eps_est")


@dataclass
class Scored:
    """A scored bag: the metrics JSON (``result``), the rebuilt trace and what was read."""

    result: dict[str, Any]
    trace: Trace
    recorded: Recorded
    rebuilt: BagTrace


def run_end_of(recorded: Recorded) -> contract.RunEnd | None:
    """The run's run-end marker, if the bag holds a readable one: the first that ended the
    run (a follow-up marker, :data:`~xy_interfaces_py.contract.FOLLOWS_KEY`, only when no
    other survived)."""
    run = run_id_of(recorded)
    found: list[contract.RunEnd] = []
    for marker in recorded.messages.get(contract.RUN_END, []):
        if of_run(marker, run):
            try:
                found.append(contract.read_run_end(marker))
            except (MessageError, AttributeError, TypeError, IndexError):
                continue
    first = [end for end in found if contract.FOLLOWS_KEY not in dict(end.values)]
    return next(iter(first or found), None)


class Finding(IntEnum):
    """What the scorer can find wrong with a bag, in rank order: the bag's status is that of
    its first finding (``complete`` if it has none), and every finding's reason is kept.

    The ranks say which evidence still holds given another: a file damaged or cut short
    says nothing about what its lost part held (its missing topics are not judged), values
    that are not finite end what can be scored, the run's own verdict (its run-end marker)
    counts only on a record that is whole, and messages a node would not have taken
    (a second writer, a forged clock, another controller's state names) make a record
    corrupt only if nothing else is wrong with it."""

    DAMAGED_FILE = 0  #: a CRC or a record failed: corrupt
    CUT_FILE = 1  #: the file ends early or has no footer: truncated
    NOT_FINITE = 2  #: a scored signal is NaN or infinite: corrupt
    TOPICS_MISSING = 3  #: a topic of the run has no message (a whole file only): corrupt
    RUN_ENDED = 4  #: the run-end marker says aborted or tripped: its status
    NO_MARKER = 5  #: no run-end marker of the run: truncated
    STEPS_MISSING = 6  #: fewer steps than the run had: truncated
    FOREIGN = 7  #: a message no node would have taken: corrupt


#: The status each finding gives (RUN_ENDED: the marker's).
FINDING_STATUS = {Finding.DAMAGED_FILE: "corrupt", Finding.CUT_FILE: "truncated",
                  Finding.NOT_FINITE: "corrupt", Finding.TOPICS_MISSING: "corrupt",
                  Finding.NO_MARKER: "truncated", Finding.STEPS_MISSING: "truncated",
                  Finding.FOREIGN: "corrupt"}


def status_of(findings: dict[Finding, str]) -> str:
    """The status of a bag with these findings (the status of the marker's RUN_ENDED
    finding: :data:`~xy_interfaces_py.contract.RUN_TRIPPED` or ``ABORTED``)."""
    if not findings:
        return contract.RUN_COMPLETE
    first = min(findings)
    return findings[first] if first == Finding.RUN_ENDED else FINDING_STATUS[first]


def score_bag(path: str | Path, window: tuple[float, float] | None = None) -> Scored:
    """Score a bag (directory or ``.mcap``); BagError when nothing can be scored. The status
    is :func:`status_of` the bag's :class:`Finding` s."""
    recorded = read_for_trace(path)
    rebuilt = rebuild(recorded)
    trace = rebuilt.trace
    data = trace.data
    n = len(data["t"])
    expected = rebuilt.steps_expected
    reasons: list[str] = []
    findings: dict[Finding, str] = {}
    missing_eps = np.isnan(data["eps_est"])
    if (missing_eps.all() and contract.COMPENSATION in rebuilt.missing_topics) or (
            rebuilt.applied is not None and missing_eps.any()):
        # without the coupling node's output (or, in real time, where its last steps never
        # came), recompute the run's estimate ((4) unless it asked for another) from the bag:
        # it holds no gain
        config = trace.config
        law = CouplingLaw("M1", CouplingGains(0.0, 0.0, 0.0), config.control.contour_estimate,
                          trajectory(config).path_constants())
        eps = np.asarray([law.step(*v)[0] for v in zip(
            data["ref_x"], data["ref_y"], data["ref_vx"], data["ref_vy"], data["meas_x"],
            data["meas_y"], data["ref_ax"], data["ref_ay"], data["t"])], dtype=np.float64)
        data["eps_est"] = np.where(missing_eps, eps, data["eps_est"])
    bad = [(int(np.flatnonzero(~np.isfinite(data[c]))[0]), c) for c in SCORED
           if not np.isfinite(data[c]).all()]
    if bad:
        k, column = min(bad)
        findings[Finding.NOT_FINITE] = f"non-finite {column} at step {k}: scored the steps " \
                                       "before it"
        reasons.append(findings[Finding.NOT_FINITE])
        n = k
        if n == 0:
            raise BagError(f"{path}: nothing to score: non-finite {column} at step 0")
        for name in list(data):
            data[name] = data[name][:n]
        trace.eps_true = None
    marker = run_end_of(recorded)
    lacking = [t for t in rebuilt.missing_topics if t != contract.RUN_END]
    if rebuilt.applied is not None and lacking:
        # real time: the plant's topics make the run; a controller that sent nothing before
        # the run ended (the plant never waits) is what happened, not damage
        reasons.append("sent nothing before the run ended: " + ", ".join(lacking))
        lacking = [t for t in lacking if t in (contract.STATE, contract.TRUTH,
                                               contract.CLOCK, contract.CONFIG)]
    not_due = ""
    if (marker is not None and marker.status != contract.RUN_COMPLETE and lacking
            and recorded.count(contract.STATE) <= 1):
        # ended before the plant made its first step: step 0's outputs were not all due
        not_due = "the run ended before its first step: no " + ", ".join(lacking)
        lacking = [t for t in lacking if t in (contract.STATE, contract.CLOCK, contract.CONFIG)]
    if recorded.ending != "complete":
        damage = Finding.DAMAGED_FILE if recorded.ending == "corrupt" else Finding.CUT_FILE
        findings[damage] = recorded.problem
        reasons.insert(0, recorded.problem)
    elif lacking:  # (what a damaged or cut file lacks is what it lost)
        findings[Finding.TOPICS_MISSING] = "topics missing: " + ", ".join(lacking)
        reasons.append(findings[Finding.TOPICS_MISSING])
    if marker is not None and marker.status != contract.RUN_COMPLETE:
        findings[Finding.RUN_ENDED] = (marker.status if marker.status == contract.RUN_TRIPPED
                                       else contract.RUN_ABORTED)
        reasons.extend(r for r in (marker.reason, not_due) if r)
    elif marker is None:
        findings[Finding.NO_MARKER] = "no run-end marker"
        reasons.append(findings[Finding.NO_MARKER])
    if n < expected:
        findings[Finding.STEPS_MISSING] = f"{n} of {expected} steps scored"
        reasons.append(findings[Finding.STEPS_MISSING])
    for counts, what in ((rebuilt.rejected, "unusable message(s)"),
                         (rebuilt.duplicates, "second message(s) for a step")):
        if counts:
            reasons.append(f"{sum(counts.values())} {what} ignored ("
                           + ", ".join(f"{t}: {c}" for t, c in sorted(counts.items())) + ")")
    reasons.extend(rebuilt.contradictions)
    # judged as the wire judges: a second message for a step ends a run (it is a forged or a
    # second writer), and so does any /clock that is not the plant's one a step; a bag whose
    # messages say another controller than its configuration is not that run's record
    if rebuilt.duplicates or rebuilt.rejected.get(contract.CLOCK) or rebuilt.contradictions:
        findings[Finding.FOREIGN] = "messages no node would have taken"
    status = status_of(findings)
    t_last = float(data["t"][-1])
    if window is None:
        experiment = trace.config.experiment
        start, end = experiment.window() if n == expected else (
            min(experiment.window_start_s, t_last), t_last)
        if not (start < end):
            start = 0.0
        window = (start, end)
    result = trace.metrics(window)
    result.update(status=status, reason="; ".join(r for r in reasons if r),
                  findings=[f.name.lower() for f in sorted(findings)], steps_scored=n,
                  steps_expected=expected, bag=str(path), config=dict(trace.config.values))
    if rebuilt.applied is not None:
        result["realtime"] = realtime_metrics(rebuilt.applied, marker)
    if rebuilt.changes:  # the config is the run's at its start; these came after
        period = trace.config.experiment.period_s
        result["parameter_changes"] = [
            {"step": c.step, "t_s": c.step * period, "node": c.node, "values": c.values}
            for c in rebuilt.changes]
    return Scored(result, trace, recorded, rebuilt)


def command_ages(applied: list[contract.Applied]) -> dict[str, NDArray[np.int64]]:
    """Per axis, how many steps old the command the plant applied at each step was (a step
    before any command came: its index + 1)."""
    k = np.arange(len(applied), dtype=np.int64)
    return {axis: k - np.asarray([a.command_step[i] for a in applied], dtype=np.int64)
            for i, axis in enumerate(contract.AXES)}


def realtime_metrics(applied: list[contract.Applied], marker: contract.RunEnd | None
                     ) -> dict[str, Any]:
    """The ``realtime`` section of a free-running run's metrics, from the bag alone: the
    rate asked (the plant's run-end marker; else the one achieved), late steps (the command
    applied was not the step's own) and command ages per axis, deadline misses (steps that
    ran more than a period after their deadline) and the wall time of the run."""
    values = dict(marker.values) if marker is not None else {}
    wall = applied[-1].wall_s if applied else 0.0
    achieved = len(applied) / wall if wall > 0 else 0.0
    try:
        rate = float(values["realtime_rate_hz"])
    except (KeyError, ValueError):
        rate = achieved
    late = np.asarray([a.late_s for a in applied], dtype=np.float64)
    ages = command_ages(applied)
    out: dict[str, Any] = {
        "rate_hz": rate, "achieved_hz": achieved, "wall_s": wall,
        "deadline_misses": int(np.count_nonzero(late > 1.0 / rate)) if rate > 0 else 0,
        "late_steps": {a: int(np.count_nonzero(v > 0)) for a, v in ages.items()},
        "command_age_steps": {a: {"mean": float(v.mean()) if len(v) else 0.0,
                                  "p99": float(np.percentile(v, 99)) if len(v) else 0.0,
                                  "max": int(v.max()) if len(v) else 0}
                              for a, v in ages.items()}}
    return out


def prepare(config: ExperimentConfig) -> None:
    """Do ahead what scoring the bag of a run of ``config`` starts with: numba's import, the
    compiled kernels loaded from their cache (the chunk walker, the friction samples, the
    true contour error's searches) and the path table of the run's trajectory (memoised, so
    the scoring finds it made). ``xyc graph`` runs it in a thread while the nodes of a run of
    one process per node start and step. Nothing of a result changes: the same functions,
    the same table. Any failure is left for the scoring itself to meet and report."""
    from xy_interfaces_py.kernels import compiled
    from xy_plant_sim.core.pmlsm import friction_samples

    from ..core.contour import true_contour_error
    from .bag_reader import chunk_records

    compiled(chunk_records)(np.frombuffer(b"", dtype=np.uint8), np.empty((1, 5), np.int64))
    compiled(friction_samples)(np.zeros(1), np.empty(1), 0.0, 0.0, 0.0, 1.0, 1.0)
    exp = config.experiment
    # the first sample and the last, as the scorer's time column has them: the same span
    t = np.array([0.0, np.float64(exp.steps - 1) * exp.period_s])
    path = trajectory(config)
    at = path.sample(t)
    true_contour_error(path, t, np.ascontiguousarray(at.x), np.ascontiguousarray(at.y))
