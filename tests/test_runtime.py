"""The runtime's pure components, without rclpy: a run's phases and their transitions, the
watchdog on a synthetic steady clock, the message-integrity gate."""

from __future__ import annotations

import itertools

import pytest

from xy_graph.core.integrity import IntegrityGate, Verdict
from xy_graph.core.phases import OVER, TRANSITIONS, Phase, PhaseError, Run
from xy_graph.core.watchdog import Alarm, Watchdog


def test_a_run_walks_its_phases_in_order() -> None:
    run = Run()
    assert run.phase is Phase.HANDSHAKE and not run.over and run.status is None
    run.go(Phase.READY)
    run.go(Phase.STEPPING)
    assert run.stepping
    assert run.end("tripped", "a limit", 12, now_s=5.0, failure=True)
    assert run.phase is Phase.ENDED and run.over and run.status == "tripped"
    assert run.failure == "a limit" and run.ending is not None and run.ending.step == 12
    run.go(Phase.DRAINING)
    run.finish()
    assert run.phase is Phase.FINISHED
    run.finish()  # (once is enough)
    assert run.phase is Phase.FINISHED


def test_the_first_end_wins() -> None:
    """A run ends once: a later end (another node's marker, a second fault) changes
    nothing; an end that came from another node is not this node's failure."""
    run = Run()
    assert run.end("aborted", "peer lost", 3, now_s=1.0, by="plant")
    assert run.failure is None and run.ending is not None and run.ending.by == "plant"
    assert not run.end("tripped", "later", 4, now_s=2.0, failure=True)
    assert run.status == "aborted" and run.failure is None


@pytest.mark.parametrize("start, target", [
    (a, b) for a, b in itertools.product(Phase, Phase) if b not in TRANSITIONS[a]])
def test_every_other_transition_is_refused(start: Phase, target: Phase) -> None:
    run = Run()
    run.phase = start
    with pytest.raises(PhaseError, match=f"from {start.label} to {target.label}"):
        run.go(target)
    assert run.phase is start


def test_the_table_reaches_every_phase_and_ends_in_finished() -> None:
    reached, todo = {Phase.HANDSHAKE}, [Phase.HANDSHAKE]
    while todo:
        for nxt in TRANSITIONS[todo.pop()]:
            if nxt not in reached:
                reached.add(nxt)
                todo.append(nxt)
    assert reached == set(Phase)
    assert TRANSITIONS[Phase.FINISHED] == frozenset() and Phase.FINISHED in OVER
    assert all(Phase.ENDED in TRANSITIONS[p] for p in (Phase.HANDSHAKE, Phase.READY,
                                                      Phase.STEPPING))


def ticks(dog: Watchdog, start: float, seconds: float, stepping: bool, progress: int,
          step_s: float = 0.02) -> tuple[float, Alarm | None]:
    """Tick every 20 ms for ``seconds``; the time and the first alarm."""
    t = start
    for _ in range(round(seconds / step_s)):
        t += step_s
        alarm = dog.tick(t, stepping, progress)
        if alarm is not None:
            return t, alarm
    return t, None


def test_the_startup_deadline_counts_from_the_nodes_start() -> None:
    dog = Watchdog(timeout_s=2.0, startup_timeout_s=5.0, now_s=100.0, stall_s=1.0)
    t, alarm = ticks(dog, 100.0, 4.9, stepping=False, progress=0)
    assert alarm is None
    t, alarm = ticks(dog, t, 0.2, stepping=False, progress=0)
    assert alarm is Alarm.STARTUP and t == pytest.approx(105.02)


def test_a_slow_start_up_is_not_a_stall() -> None:
    """The progress watchdog times the run from its start: 4 s of start-up, then progress,
    then none for 2 s: the stall is seen 2 s after the last progress, not before."""
    dog = Watchdog(timeout_s=2.0, startup_timeout_s=60.0, now_s=0.0, stall_s=1.0)
    t, alarm = ticks(dog, 0.0, 4.0, stepping=False, progress=0)
    assert alarm is None
    t, alarm = ticks(dog, t, 1.0, stepping=True, progress=1)
    assert alarm is None
    t, alarm = ticks(dog, t, 1.0, stepping=True, progress=2)
    last_progress = t - 1.0 + 0.02
    t, alarm = ticks(dog, t, 3.0, stepping=True, progress=2)
    assert alarm is Alarm.STALLED
    assert t - last_progress == pytest.approx(2.0, abs=0.05)


def test_a_node_that_was_stopped_itself_does_not_blame_its_peers() -> None:
    """A gap of 7 s between two ticks (the process was stopped): the deadlines move by it;
    without progress after that, the watchdog still trips, 2 s of running time later."""
    dog = Watchdog(timeout_s=2.0, startup_timeout_s=60.0, now_s=1000.0, stall_s=1.0)
    assert dog.tick(1000.02, True, 5) is None  # the watchdog starts
    assert dog.tick(1007.02, True, 5) is None  # back after 7 s
    t, alarm = ticks(dog, 1007.02, 1.9, True, 5)
    assert alarm is None
    t, alarm = ticks(dog, t, 0.3, True, 5)
    assert alarm is Alarm.STALLED and 1009.0 < t < 1009.3
    # the start-up deadline moves too
    dog = Watchdog(timeout_s=2.0, startup_timeout_s=5.0, now_s=0.0, stall_s=1.0)
    assert dog.tick(4.0, False, 0) is None  # a gap of 4 s counts as lost: 0 s used
    t, alarm = ticks(dog, 4.0, 4.9, False, 0)
    assert alarm is None and dog.started_s(t) == pytest.approx(4.9, abs=0.03)


@pytest.mark.parametrize("args", [(0.0, 1.0, 1.0), (1.0, 0.0, 1.0), (float("nan"), 1.0, 1.0),
                                  (1.0, 1.0, 0.0), (1.0, 1.0, float("nan"))])
def test_a_watchdog_needs_positive_timeouts(args: tuple[float, float, float]) -> None:
    with pytest.raises(ValueError):
        Watchdog(args[0], args[1], now_s=0.0, stall_s=args[2])


@pytest.mark.parametrize("stall_s, lost", [(1.4, True), (1.6, False)])
def test_a_gap_counts_as_lost_beyond_the_stall_bound(stall_s: float, lost: bool) -> None:
    """A gap of 1.5 s between two ticks moves the deadline only past ``stall_s``."""
    dog = Watchdog(timeout_s=2.0, startup_timeout_s=60.0, now_s=0.0, stall_s=stall_s)
    assert dog.tick(0.02, True, 5) is None
    assert dog.tick(1.52, True, 5) is None
    assert (dog.tick(2.1, True, 5) is None) is lost


def test_the_gate_takes_its_run_refuses_foreign_writers_and_ignores_the_rest() -> None:
    gate = IntegrityGate("r1", max_rejected=2, single_writer=("/xy/state",))
    assert gate.judge("/xy/state", "r1") is Verdict.TAKE
    assert gate.judge("/xy/ready", "r1") is Verdict.TAKE
    assert gate.judge("/xy/state", "r2") is Verdict.FOREIGN
    assert gate.judge("/xy/state", "") is Verdict.FOREIGN
    assert gate.judge("/xy/ready", "r2") is Verdict.NOT_OURS
    assert gate.judge("/xy/run_end", None) is Verdict.NOT_OURS


def test_the_gate_counts_rejections_and_ends_past_the_limit() -> None:
    gate = IntegrityGate("r1", max_rejected=2, single_writer=())
    assert [gate.reject("/a"), gate.reject("/b"), gate.reject("/a")] == [False, False, True]
    assert gate.rejected == {"/a": 2, "/b": 1} and gate.total == 3
    assert IntegrityGate("r1", 0, ()).reject("/a")
    with pytest.raises(ValueError):
        IntegrityGate("r1", -1, ())


def test_the_gate_names_a_foreign_writer_by_the_phase() -> None:
    before = IntegrityGate.foreign_reason("axis_x", "/xy/state", "r2", "r1", False, 7, "/p")
    during = IntegrityGate.foreign_reason("axis_x", "/xy/state", "r2", "r1", True, 7, "/p")
    assert before == ("axis_x: ROS_DOMAIN_ID 7 is in use by another run (a message of run "
                      "'r2' on /xy/state, writers /p); this run ('r1') refuses to start")
    assert during == ("axis_x: foreign writer on /xy/state: a message of run 'r2', not 'r1' "
                      "(writers /p)")


def test_the_watchdogs_bounds_exactly() -> None:
    """Each deadline at its value is not yet passed, a step past it is (binary-exact times);
    a gap equal to ``stall_s`` is not a stall; any positive bounds are taken."""
    dog = Watchdog(timeout_s=2.0, startup_timeout_s=4.0, now_s=0.0, stall_s=0.5)
    for t in (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0):  # gaps of exactly stall_s
        assert dog.tick(t, False, 0) is None
    assert dog.tick(4.25, False, 0) is Alarm.STARTUP
    dog = Watchdog(timeout_s=2.0, startup_timeout_s=60.0, now_s=0.0, stall_s=0.5)
    assert dog.tick(0.25, True, 1) is None  # stepping from here
    for t in (0.5, 1.0, 1.5, 2.0, 2.25):
        assert dog.tick(t, True, 1) is None
    assert dog.tick(2.5, True, 1) is Alarm.STALLED
    assert dog.started_s(2.5) == 2.5
    Watchdog(timeout_s=0.25, startup_timeout_s=0.25, now_s=0.0, stall_s=0.25)
