"""The free-running (real-time) mode: the plant steps on a wall-clock schedule and never
waits. The tests assert the bookkeeping, never the wall-clock speed: every step records which
command it applied, ages are never negative and never point past the step, late counts and
deadline misses agree with what was recorded, the run scores from its bag alone, and a run
whose every command came in time is the lockstep run, bit for bit."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from xy_contour_control.core.simulator import simulate
from xy_contour_control.tools.bag_reader import read_bag
from xy_contour_control.tools.scoring import command_ages, score_bag
from xy_graph.ros.launcher import run_single_process
from xy_interfaces_py import contract

from .conftest import short_config
from .tools.stops import DEADLINE_S, VENV_BIN, env_for

#: Every test here starts processes or runs against the wall clock: the slow tier.
pytestmark = [pytest.mark.slow, pytest.mark.alone]


def check_bookkeeping(bag: Path) -> dict[str, object]:
    """Assert what every real-time bag must hold; returns the metrics."""
    scored = score_bag(bag)
    result = scored.result
    assert result["status"] == "complete", result
    applied = scored.rebuilt.applied
    assert applied is not None
    n = result["steps_scored"]
    assert n == result["steps_expected"] == len(applied)
    period = scored.trace.config.experiment.period_ns
    stamps = sorted(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                    for m in read_bag(bag).messages[contract.APPLIED])
    assert stamps == [k * period for k in range(n)]  # one record for every step
    rt = result["realtime"]
    ages = command_ages(applied)
    # each record against the bag's own command messages: the command of the step it names
    # (sent by its controller; none before the first: zero force) is the force applied
    recorded = read_bag(bag)
    sent = {axis: dict(contract.read_command(m, period)[:2]
                       for m in recorded.messages.get(contract.COMMAND[axis], []))
            for axis in contract.AXES}
    for k, record in enumerate(applied):
        for i, axis in enumerate(contract.AXES):
            step = record.command_step[i]
            assert step <= k, (k, record)
            expected = 0.0 if step < 0 else sent[axis][step]
            assert record.force_n[i] == expected, (k, axis, record)
    for i, axis in enumerate(contract.AXES):
        age = ages[axis]
        assert (age >= 0).all()  # never a command from a later step
        steps = np.asarray([a.command_step[i] for a in applied])
        assert (np.diff(steps) >= 0).all()  # the newest held: never an older one after
        assert rt["late_steps"][axis] == int(np.count_nonzero(age > 0))
        assert rt["command_age_steps"][axis]["max"] == int(age.max())
        assert rt["command_age_steps"][axis]["mean"] == pytest.approx(float(age.mean()))
        # the force applied is the command of the step it names (or zero before any)
        cmd = scored.rebuilt.trace.data[f"cmd_{axis}"]
        assert np.array_equal(cmd, [a.force_n[i] for a in applied])
    late = np.asarray([a.late_s for a in applied])
    assert rt["deadline_misses"] == int(np.count_nonzero(late > 1.0 / rt["rate_hz"]))
    wall = np.asarray([a.wall_s for a in applied])
    assert (np.diff(wall) >= 0).all()
    return result


def test_a_free_run_in_one_process_keeps_its_books(tmp_path: Path, domain_id: int) -> None:
    """500 steps/s, 1,000 steps, one process: complete, and every step's books agree; if no
    command came late (the usual case on an idle machine), it is the lockstep run exactly."""
    config = short_config(0.1)
    bag = run_single_process(config, tmp_path / "bag", domain_id, recorder_progress=False,
                             graph={"graph.realtime_rate_hz": 500.0})
    result = check_bookkeeping(bag)
    rt = result["realtime"]
    print(f"real time 500 steps/s: {rt}")
    assert rt["rate_hz"] == 500.0
    # a controller that sent nothing before the run ended (the plant never waits for it):
    # the run is still complete, the reason says so, the ages count from no command at all
    from .test_bags import rewrite

    silent = rewrite(bag, tmp_path / "silent.mcap", lambda topic, t, d: None if topic in (
        contract.COMPENSATION, contract.COMMAND["x"]) else d)
    quiet = score_bag(silent).result
    assert quiet["status"] == "complete" and "sent nothing" in quiet["reason"], quiet
    assert quiet["realtime"] == rt
    trace = score_bag(bag).trace.data
    if all(v == 0 for v in rt["late_steps"].values()):
        offline = simulate(config).data
        for name in ("meas_x", "meas_y", "cmd_x", "cmd_y", "eps_est", "true_x", "vel_y"):
            np.testing.assert_array_equal(trace[name], offline[name])


def test_a_rate_beyond_the_machine_still_finishes_and_scores(tmp_path: Path,
                                                             domain_id: int) -> None:
    """20,000 steps/s across processes (far past what this stack sustains): the plant still
    runs every step on its schedule, the run completes, and its late steps and command ages
    are reported as recorded; `xyc score` reads it from the bag. (With commands that stale
    the stage runs away and the default limits trip it, as they should: here they are wide
    open, this test is about the books.)"""
    bag = tmp_path / "bag"
    wide = [a for name in ("following_error_m", "min_following_error_m", "contour_error_m",
                           "saturation_s")
            for a in ("--set", f"limits.{name}=1.0")]
    done = subprocess.run(
        [str(VENV_BIN / "xyc"), "graph", "--duration", "0.1", "--set",
         "experiment.window_start_s=0.02", "--bag", str(bag), "--domain-id", str(domain_id),
         "--realtime-rate", "20000", *wide],
        env=env_for(domain_id), capture_output=True, text=True, timeout=DEADLINE_S)
    assert done.returncode == 0, done.stderr
    assert "real time: 20,000 steps/s asked" in done.stdout
    result = check_bookkeeping(bag)
    print(f"real time 20,000 steps/s, multi-process: {result['realtime']}")
    out = tmp_path / "score.json"
    scored = subprocess.run([str(VENV_BIN / "xyc"), "score", str(bag), "--json", str(out)],
                            capture_output=True, text=True, timeout=DEADLINE_S)
    assert scored.returncode == 0, scored.stderr
    assert json.loads(out.read_text())["realtime"] == result["realtime"]
    plotted = subprocess.run([str(VENV_BIN / "xyc"), "plot", str(bag), "--out",
                              str(tmp_path / "plots")], capture_output=True, text=True,
                             timeout=DEADLINE_S)
    assert plotted.returncode == 0 and "command_age.png" in plotted.stdout, plotted.stderr
