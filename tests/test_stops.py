"""Stops that tell the truth, bags that survive, gains changed while a run goes.

Real processes (``xyc graph``, one process per node or one for all) are killed, frozen or
talked to as a user would (``set_parameters_atomically``, as ``ros2 param set`` does); each
test asserts the exit codes, the bag's status and reason, what the bag kept, and ends at a
hard deadline so that a hang fails. Times are printed (``pytest -s``), bounded only by the
watchdog and close timeouts they must beat.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from xy_graph.core.domains import clean_shm, ports_of

from .test_faults import DEADLINE_S, VENV_BIN, Graph, env_for, score

SET_PARAM = Path(__file__).parent / "tools" / "set_param.py"
#: graph.timeout_s of the frozen-recorder test (the watchdog: above a cold start's first
#: step), and the default close timeout
WATCHDOG_S = 5.0
CLOSE_S = 10.0


def wait_progress(graph: Graph) -> None:
    graph.wait_for("recorder: ", timeout_s=DEADLINE_S)  # a tenth of the run done


def victim(pattern: str, graph: Graph) -> int:
    """The pid of the node process of ``graph`` whose command line matches ``pattern``."""
    found = subprocess.run(["pgrep", "-P", str(graph.proc.pid), "-f", pattern],
                           capture_output=True, text=True)
    pids = found.stdout.split()
    assert pids, f"no process {pattern!r} under the graph"
    return int(pids[0])


def exits(stderr: str) -> dict[str, int]:
    """Each node's exit code from ``xyc graph``'s last line."""
    return {name: int(code) for name, code in re.findall(r"(\w+) exited (\d+)", stderr)}


def progress(stderr: str, node: str = r"\w+") -> list[int]:
    """The steps the nodes' run-end lines name (``... at step N``: N steps done)."""
    found = re.findall(rf"\[{node}\]: {node}: .* (?:at|after) step (\d+)", stderr)
    assert found, stderr
    return [int(f) for f in found]


def kill_mid_run(bag: Path, domain_id: int, pattern: str) -> tuple[Graph, int, float]:
    """A 3 s run of one process per node; SIGKILL of the node matching ``pattern`` once a
    tenth is done: the graph, its exit code and the seconds from the kill to its end."""
    graph = Graph(bag, domain_id, duration=3.0)  # the default 10 s watchdog
    wait_progress(graph)
    os.kill(victim(pattern, graph), signal.SIGKILL)
    killed = time.monotonic()
    code = graph.wait()
    took = time.monotonic() - killed
    print(f"killed {pattern.split()[0]}: xyc graph ended {took:.2f} s after the kill")
    return graph, code, took


def test_a_killed_coupling_node_ends_every_process_as_peer_lost(tmp_path: Path,
                                                                 domain_id: int) -> None:
    """SIGKILL of the coupling node mid-run (one process per node): the launcher sees it,
    tells the others (peer lost); every other process exits 4 within a second or two, the
    bag is closed and scores `aborted` with "peer lost", and the killed process's
    shared-memory files of this domain are gone."""
    graph, code, took = kill_mid_run(tmp_path / "bag", domain_id, "coupling_node --ros-args")
    assert code == 4, graph.stderr
    codes = exits(graph.stderr)
    assert codes.pop("coupling_node") == 137
    assert codes and set(codes.values()) == {4}, graph.stderr
    assert took < 10.0  # the launcher's signal ended it, not the nodes' 10 s watchdog
    assert "Traceback" not in graph.stderr
    rc, result, _ = score(tmp_path / "bag", tmp_path)
    assert rc == 6 and result["status"] == "aborted", result
    assert "peer lost" in str(result["reason"])
    assert 1000 <= int(result["steps_scored"]) < int(result["steps_expected"])
    ports = {f"fastrtps_port{p}" for p in ports_of(domain_id)}
    left = [p.name for p in Path("/dev/shm").glob("fastrtps_port*")
            if p.name.removesuffix("_el") in ports]
    assert not left, left


def test_a_killed_recorder_leaves_a_bag_that_recover_completes(tmp_path: Path,
                                                                domain_id: int) -> None:
    """SIGKILL of the recorder: the others are told the recorder is gone and exit 4 at once
    (nobody waits for a bag that no one will close); the unclosed .mcap holds every step
    but at most the loss bound (the plant's window, the acknowledgement interval and one
    chunk) and `xyc bag recover` makes a complete, indexed bag of it that scores
    `truncated` and opens in rosbags."""
    from xy_contour_control.ros.bag_writer import CHUNK_BYTES
    from xy_contour_control.ros.recorder_node import ACK_EVERY

    bag = tmp_path / "bag"
    graph, code, took = kill_mid_run(bag, domain_id, "recorder --ros-args")
    assert code == 4 and took < CLOSE_S, graph.stderr
    assert "xyc bag recover" in graph.stderr and "Traceback" not in graph.stderr
    mcap = bag / "bag.mcap"
    assert mcap.is_file() and not (bag / "metadata.yaml").exists()
    plant = progress(graph.stderr, "plant")[0]
    out = tmp_path / "recovered"
    done = subprocess.run([str(VENV_BIN / "xyc"), "bag", "recover", str(mcap), "--out",
                           str(out)], capture_output=True, text=True, timeout=DEADLINE_S)
    assert done.returncode == 0, done.stderr
    assert "the file ends early" in done.stdout
    rc, result, _ = score(out, tmp_path)
    assert rc == 6 and result["status"] == "truncated", result
    kept = int(result["steps_scored"])
    chunk_steps = CHUNK_BYTES // 500  # a step is about 1,000 bytes before compression
    bound = 1000 + ACK_EVERY + chunk_steps  # graph.recorder_window_steps's default
    print(f"plant at step {plant}, the bag keeps {kept} steps: lost {plant - kept} "
          f"(bound {bound})")
    assert plant - bound <= kept <= plant
    from rosbags.highlevel import AnyReader

    with AnyReader([out]) as reader:
        count = sum(1 for _ in reader.messages())
    assert f"recovered {count} messages" in done.stdout


def test_a_frozen_recorder_is_drained_before_the_bag_closes(tmp_path: Path,
                                                             domain_id: int) -> None:
    """SIGSTOP of the recorder for longer than the watchdog: the plant stops at its window,
    the others end the run (peer lost: no progress) and wait for the bag; after SIGCONT the
    recorder records what the peers sent while it was frozen before it closes: the bag
    holds every step the plant made."""
    bag = tmp_path / "bag"
    graph = Graph(bag, domain_id, "--set", f"graph.timeout_s={WATCHDOG_S}", duration=3.0)
    wait_progress(graph)
    pid = victim("recorder --ros-args", graph)
    os.kill(pid, signal.SIGSTOP)
    time.sleep(WATCHDOG_S + 2.0)
    os.kill(pid, signal.SIGCONT)
    code = graph.wait()
    assert code == 4, graph.stderr
    assert set(exits(graph.stderr).values()) == {4}, graph.stderr
    rc, result, _ = score(bag, tmp_path)
    assert rc == 6 and result["status"] == "aborted", result
    assert f"no progress for {WATCHDOG_S:g} s" in str(result["reason"])
    # every node that steps said where it stood: each sent this many steps
    done = min(progress(graph.stderr, "(?:plant|axis_x|axis_y|coupling_node)"))
    print(f"nodes at step {done}, the bag holds {result['steps_scored']} steps")
    # what they sent while it froze is in: the follow-up markers say how far each got
    assert int(result["steps_scored"]) >= done, graph.stderr


@pytest.mark.parametrize("script", [False, True], ids=["xyc-graph", "run_experiment.sh"])
def test_a_node_that_hangs_at_its_exit_is_killed_after_the_bound(tmp_path: Path,
                                                                  domain_id: int,
                                                                  script: bool) -> None:
    """A node that does not exit once the run is over (SIGSTOP of the trajectory node after
    it streamed the whole reference): the launcher waits the close bound past the first
    clean exit, kills it with a warning, and the run is what it was: complete, exit 0."""
    from xy_graph.ros.launcher import bag_bound_s

    bag = tmp_path / "bag"
    graph = Graph(bag, domain_id, duration=0.3, script=script)
    graph.wait_for("recorder: 2700/3000", timeout_s=DEADLINE_S)  # the reference is all out
    os.kill(victim("trajectory_node --ros-args", graph), signal.SIGSTOP)
    code = graph.wait()
    assert code == 0, graph.stderr
    warned = graph.first("did not exit within")
    assert warned is not None and "Traceback" not in graph.stderr, graph.stderr
    rc, result, _ = score(bag, tmp_path)
    assert rc == 0 and result["status"] == "complete", result
    print(f"killed the hung node {bag_bound_s(None):g} s after the run's end")


def test_gains_change_while_the_run_goes(tmp_path: Path, domain_id: int) -> None:
    """A user sets gains on a live run (set_parameters_atomically): accepted changes apply at
    a step boundary and are recorded at their step; refused ones say why (the CEAM gate, a
    read-only parameter, a gain another node owns, a wrong type); the bag equals the offline
    run with the same changes at the same steps, bit for bit, and differs from the run
    without them from the first change on."""
    from xy_contour_control.core.experiment import load_experiment
    from xy_contour_control.core.simulator import simulate
    from xy_contour_control.tools.bag_reader import read_bag
    from xy_contour_control.tools.rebuild import rebuild

    bag = tmp_path / "bag"
    graph = Graph(bag, domain_id, "--single-process", "--controller", "M2",
                  "--compare-offline", duration=2.0)
    graph.wait_for("ready: stepping")  # (a participant there first: the graph refuses)
    asked = subprocess.run(
        [sys.executable, str(SET_PARAM), "--after", "2000",
         "coupling_node:control.m2.cx=300.0",
         "coupling_node:control.m2.cx=20000.0,control.m2.cy=20000.0",
         "axis_x:control.cascade.x.position_kt=0.3",
         "axis_x:plant.x.mass_kg=30.0",
         "axis_x:control.m2.cx=300.0",
         "coupling_node:control.m2.cx=abc"],
        env=env_for(domain_id), capture_output=True, text=True, timeout=DEADLINE_S)
    code = graph.wait()
    assert asked.returncode == 0, asked.stdout + asked.stderr
    answers = [json.loads(line) for line in asked.stdout.splitlines()]
    ok = [a["successful"] for a in answers]
    assert ok == [True, False, True, False, False, False], answers
    assert "Routh table unstable" in answers[1]["reason"]
    assert "read-only" in answers[3]["reason"]
    assert "control.cascade.x.position_kt" in answers[4]["reason"]
    assert "finite number" in answers[5]["reason"]
    assert code == 0, graph.stderr
    assert "offline comparison: the bag's trace equals" in graph.proc.stdout.read()  \
        if graph.proc.stdout else False
    rebuilt = rebuild(read_bag(bag))
    changes = [(c.node, c.values) for c in rebuilt.changes]
    assert changes == [("coupling_node", {"control.m2.cx": "300.0"}),
                       ("axis_x", {"control.cascade.x.position_kt": "0.3"})]
    first = rebuilt.changes[0].step
    assert first >= 2000
    config = rebuilt.trace.config
    unchanged = simulate(load_experiment(None, config.values)).data
    changed = simulate(config, changes=rebuilt.changes).data
    for name in ("cmd_x", "eps_est", "meas_x"):
        np.testing.assert_array_equal(rebuilt.trace.data[name], changed[name])
        np.testing.assert_array_equal(rebuilt.trace.data[name][:first], unchanged[name][:first])
    assert not np.array_equal(rebuilt.trace.data["eps_est"][first:],
                              unchanged["eps_est"][first:])
    rc, result, _ = score(bag, tmp_path)
    assert rc == 0 and [c["step"] for c in result["parameter_changes"]] == [
        c.step for c in rebuilt.changes]


def test_clean_shm_removes_only_the_runs_unmapped_files(tmp_path: Path) -> None:
    """The run's domain port files and the segments its processes mapped go, unless a live
    process maps them; other domains' files and foreign segments stay."""
    base = ports_of(7)[0]
    names = [f"fastrtps_port{base + 11}", f"fastrtps_port{base + 11}_el",
             f"sem.fastrtps_port{base + 11}_mutex", f"fastrtps_port{base + 13}",
             f"fastrtps_port{ports_of(8)[0] + 11}", "fastrtps_0123456789abcdef",
             "fastrtps_0123456789abcdef_el", "fastrtps_fedcba9876543210", "unrelated"]
    for name in names:
        (tmp_path / name).write_bytes(b"x")
    removed = clean_shm(7, ["fastrtps_0123456789abcdef", "fastrtps_fedcba9876543210"],
                        shm=tmp_path, mapped={f"fastrtps_port{base + 13}",
                                              "fastrtps_fedcba9876543210"})
    assert removed == sorted([f"fastrtps_port{base + 11}", f"fastrtps_port{base + 11}_el",
                              f"sem.fastrtps_port{base + 11}_mutex",
                              "fastrtps_0123456789abcdef", "fastrtps_0123456789abcdef_el"])
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [f"fastrtps_port{base + 13}", f"fastrtps_port{ports_of(8)[0] + 11}",
         "fastrtps_fedcba9876543210", "unrelated"])
