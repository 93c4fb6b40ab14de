"""Faults injected into real runs: foreign and malformed messages, a second run on a domain,
nodes that never start. Each test starts the real processes, injects the fault and checks the
exit codes, the bag's status and reason, the time to detect (on the steady clock, against the
watchdog's 10 s: a fault must be caught by its check, not by the watchdog) and that nothing
printed a traceback. Every wait has a hard deadline, so a hang fails the test.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from .tools.stops import (
    DEADLINE_S,
    MESSAGE_FAULTS,
    VENV_BIN,
    WATCHDOG_S,
    Graph,
    env_for,
    message_fault,
)

ROOT = Path(__file__).resolve().parents[1]

#: Every test here starts processes: the slow tier.
pytestmark = [pytest.mark.slow, pytest.mark.alone]


@pytest.mark.parametrize("mode", ["single", "multi"])
@pytest.mark.parametrize("case, args, words", MESSAGE_FAULTS, ids=[f[0] for f in MESSAGE_FAULTS])
def test_a_bad_message_ends_the_run_with_a_named_fault(tmp_path: Path, domain_id: int,
                                                       mode: str, case: str, args: list[str],
                                                       words: str) -> None:
    if mode == "multi" and case not in ("foreign-command", "state-ahead", "empty-position"):
        pytest.skip("multi-process: three representative faults (each takes ~15 s)")
    outcome = message_fault(args, words, single=mode == "single")(tmp_path, domain_id)
    print(f"{case} ({mode}): detected {outcome.detect_s:.3f} s after the injection")


def test_intruders_on_a_running_graphs_domain_refuse_and_the_run_completes(
        tmp_path: Path, domain_id: int) -> None:
    """Two intruders on the domain of a running graph, started together: a second `xyc
    graph` naming that domain refuses at once with a line (exit 3, no bag); a plant node
    started by hand (another run id) sees the other run's writers at its handshake and
    refuses (exit 4). The running graph ignores both and completes with the offline run's
    exact trace."""
    # (3 s of run: about 10 s of stepping in one process, so that a hand-started plant on a
    # loaded machine still finds the run going at its handshake)
    first = Graph(tmp_path / "a", domain_id, "--single-process", "--compare-offline",
                  duration=3.0)
    first.wait_for("recorder:")
    second = subprocess.Popen(
        [str(VENV_BIN / "xyc"), "graph", "--single-process", "--duration", "1",
         "--bag", str(tmp_path / "b"), "--domain-id", str(domain_id), "--controller", "M1"],
        env=env_for(domain_id), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    plant = subprocess.Popen(
        [str(VENV_BIN / "python"), "-m", "xy_plant_sim.ros.plant_node", "--ros-args", "-p",
         "graph.run_id:=intruder", "-p", "graph.startup_timeout_s:=30.0"],
        env=env_for(domain_id), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, second_err = second.communicate(timeout=DEADLINE_S)
    assert second.returncode == 3, second_err
    assert f"ROS_DOMAIN_ID {domain_id} is in use" in second_err
    assert "Traceback" not in second_err and not (tmp_path / "b").exists()
    _, plant_err = plant.communicate(timeout=DEADLINE_S)
    assert plant.returncode == 4, plant_err
    assert f"ROS_DOMAIN_ID {domain_id} is in use by another run" in plant_err
    assert "Traceback" not in plant_err
    assert first.wait() == 0, first.stderr
    assert "the bag's trace equals xyc sim's" in first.proc.stdout.read()  # type: ignore[union-attr]


def test_runs_without_a_named_domain_get_free_ones(tmp_path: Path) -> None:
    """Two `xyc graph` started together, no domain named: both complete, each exactly."""
    runs = [subprocess.Popen(
        [str(VENV_BIN / "xyc"), "graph", "--single-process", "--duration", "0.5", "--set",
         "experiment.window_start_s=0.05", "--controller", controller, "--case", case,
         "--bag", str(tmp_path / controller), "--compare-offline"],
        env={**os.environ, "AMENT_PREFIX_PATH": sys.prefix}, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True) for controller, case in (("M3", "0"), ("M1", "2"))]
    for run in runs:
        out, err = run.communicate(timeout=DEADLINE_S)
        assert run.returncode == 0, err
        assert "the bag's trace equals xyc sim's" in out


def test_a_killed_node_before_stepping_ends_the_scripted_run(tmp_path: Path) -> None:
    """SIGKILL of axis_y 0.2 s after the start: the script notices the death, stops the
    other nodes (peer lost) and exits 4; no process is left."""
    proc = subprocess.Popen([str(ROOT / "scripts" / "run_experiment.sh"), "--bag",
                             str(tmp_path / "bag"), "--duration", "1"],
                            env={**os.environ, "AMENT_PREFIX_PATH": sys.prefix},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    deadline = time.monotonic() + 60
    victim = None
    while victim is None and time.monotonic() < deadline:
        found = subprocess.run(["pgrep", "-s", str(proc.pid), "-f", "__node:=axis_y"],
                               capture_output=True, text=True)
        if found.stdout.strip():
            victim = int(found.stdout.split()[0])
        time.sleep(0.05)
    assert victim is not None
    time.sleep(0.2)
    os.kill(victim, 9)
    killed = time.monotonic()
    _, err = proc.communicate(timeout=DEADLINE_S)
    assert proc.returncode == 4, err  # a lost peer: 4, as for every fault of a run
    print(f"the script ended {time.monotonic() - killed:.1f} s after the kill")
    assert time.monotonic() - killed < WATCHDOG_S
    left = subprocess.run(["pgrep", "-s", str(proc.pid)], capture_output=True, text=True)
    assert not left.stdout.strip()
