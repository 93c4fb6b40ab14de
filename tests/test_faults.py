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


def test_a_second_run_on_a_named_busy_domain_refuses_to_start(tmp_path: Path,
                                                              domain_id: int) -> None:
    """Two `xyc graph` on one domain: the second refuses at once with a line, the first
    completes with the offline run's exact trace."""
    first = Graph(tmp_path / "a", domain_id, "--single-process", "--compare-offline",
                  duration=1.5)
    first.wait_for("recorder:")
    second = subprocess.run(
        [str(VENV_BIN / "xyc"), "graph", "--single-process", "--duration", "1",
         "--bag", str(tmp_path / "b"), "--domain-id", str(domain_id), "--controller", "M1"],
        env=env_for(domain_id), capture_output=True, text=True, timeout=DEADLINE_S)
    assert second.returncode == 3, second.stderr
    assert f"ROS_DOMAIN_ID {domain_id} is in use" in second.stderr
    assert "Traceback" not in second.stderr and not (tmp_path / "b").exists()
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


def test_a_hand_started_second_plant_refuses_and_the_first_run_completes(
        tmp_path: Path, domain_id: int) -> None:
    """A plant node started by hand on the domain of a running graph (another run id): it
    sees the other run's writers at its handshake and refuses; the running graph ignores it
    and completes exactly."""
    first = Graph(tmp_path / "a", domain_id, "--single-process", "--compare-offline",
                  duration=2.0)
    first.wait_for("recorder:")
    plant = subprocess.run(
        [str(VENV_BIN / "python"), "-m", "xy_plant_sim.ros.plant_node", "--ros-args", "-p",
         "graph.run_id:=intruder", "-p", "graph.startup_timeout_s:=30.0"],
        env=env_for(domain_id), capture_output=True, text=True, timeout=DEADLINE_S)
    assert plant.returncode == 4, plant.stderr
    assert f"ROS_DOMAIN_ID {domain_id} is in use by another run" in plant.stderr
    assert "Traceback" not in plant.stderr
    assert first.wait() == 0, first.stderr
    assert "the bag's trace equals xyc sim's" in first.proc.stdout.read()  # type: ignore[union-attr]


def test_a_bag_nobody_may_create_is_refused_before_the_run() -> None:
    """run_experiment.sh with the bag where nobody may create one (``/proc``, refused even to
    root): one line and exit 5 before any node starts."""
    done = subprocess.run([str(ROOT / "scripts" / "run_experiment.sh"), "--bag",
                           "/proc/xyc_bag", "--duration", "1"],
                          env={**os.environ, "AMENT_PREFIX_PATH": sys.prefix},
                          capture_output=True, text=True, timeout=DEADLINE_S)
    assert done.returncode == 5, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot create bag /proc/xyc_bag" in lines[0], done.stderr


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


def node(*args: str, domain_id: int) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(VENV_BIN / "python"), "-m", "xy_plant_sim.ros.plant_node",
                           "--ros-args", *args], env=env_for(domain_id), capture_output=True,
                          text=True, timeout=DEADLINE_S)


def test_a_wrongly_typed_p_is_refused_even_where_the_params_file_sets_it(
        tmp_path: Path, domain_id: int) -> None:
    params = tmp_path / "p.yaml"
    params.write_text("/**:\n  ros__parameters:\n    plant:\n      x:\n        mass_kg: 21.0\n")
    done = node("--params-file", str(params), "-p", "plant.x.mass_kg:=abc",
                domain_id=domain_id)
    assert done.returncode == 2, done.stderr
    assert "parameter 'plant.x.mass_kg': expected a finite number" in done.stderr
    assert "'abc'" in done.stderr and "Traceback" not in done.stderr


@pytest.mark.parametrize("content, code, words", [
    (bytes(range(256)) * 4, 3, "is not UTF-8 text"),
    (b"/**:\n  ros__parameters:\n    plant: [\n", 3, "is not valid YAML"),
    (b"just text\n", 2, "a mapping of node names"),
])
def test_an_unreadable_params_file_is_refused_by_a_node(tmp_path: Path, domain_id: int,
                                                        content: bytes, code: int,
                                                        words: str) -> None:
    params = tmp_path / "p.yaml"
    params.write_bytes(content)
    done = node("--params-file", str(params), domain_id=domain_id)
    assert done.returncode == code, done.stderr
    assert words in done.stderr and "Traceback" not in done.stderr


def test_a_trailing_p_is_refused(domain_id: int) -> None:
    done = node("-p", domain_id=domain_id)
    assert done.returncode == 2 and "an argument after it" in done.stderr, done.stderr
