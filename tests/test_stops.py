"""Stops that tell the truth, bags that survive, gains changed while a run goes.

Every row of the README's stop table is a function of ``tests/tools/stops.py`` that starts
real processes (``xyc graph``, one process per node or one for all), kills, freezes or
signals one as a user or a crash would, and asserts the exit codes, the bag's status and
reason and what the bag kept; here each row runs once (``benchmarks/stress_stops.py`` runs
them N times, beside a CPU-bound process if asked, and counts). Every wait has a hard
deadline, so that a hang fails. Times are printed (``pytest -s``), bounded only by the
watchdog and close timeouts they must beat.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from xy_graph.core.domains import clean_shm, ports_of

from .tools.stops import DEADLINE_S, ROWS, Graph, Row, env_for, m2_run_held, score

#: Every test here starts processes: the slow tier.
pytestmark = [pytest.mark.slow, pytest.mark.alone]
SET_PARAM = Path(__file__).parent / "tools" / "set_param.py"


HERE = [r for r in ROWS if not r.elsewhere]


@pytest.mark.parametrize("row", HERE, ids=[r.name for r in HERE])
def test_every_stop_holds(row: Row, tmp_path: Path, domain_id: int) -> None:
    outcome = row.run(tmp_path, domain_id)
    print(f"{row.name}: {outcome}")


def test_gains_change_while_the_run_goes(tmp_path: Path, domain_id: int) -> None:
    """A user sets gains on a live run (set_parameters_atomically): accepted changes apply at
    a step boundary and are recorded at their step; refused ones say why (the CEAM gate, a
    read-only parameter, a gain another node owns, a wrong type); the bag equals the offline
    run with the same changes at the same steps, bit for bit, and differs from the run
    without them from the first change on.

    The plant is held (SIGSTOP, under a watchdog longer than the changes take) from 900 steps
    of 3,000 until every change is answered: a newcomer's discovery takes up to a few
    seconds here (the peers' announcement period), so without the hold the run could end
    before the last change, as it did once in a fresh clone."""
    from xy_contour_control.core.experiment import load_experiment
    from xy_contour_control.core.simulator import simulate
    from xy_contour_control.tools.bag_reader import read_bag
    from xy_contour_control.tools.rebuild import rebuild

    bag = tmp_path / "bag"
    graph, plant = m2_run_held(bag, domain_id)
    try:
        asked = subprocess.run(
            [sys.executable, str(SET_PARAM), "--wait", f"{DEADLINE_S / 4:g}",
             "coupling_node:control.m2.cx=300.0",
             "coupling_node:control.m2.cx=20000.0,control.m2.cy=20000.0",
             "axis_x:control.cascade.x.position_kt=0.3",
             "axis_x:plant.x.mass_kg=30.0",
             "axis_x:control.m2.cx=300.0",
             "coupling_node:control.m2.cx=abc"],
            env=env_for(domain_id), capture_output=True, text=True, timeout=DEADLINE_S / 3)
    finally:
        os.kill(plant, signal.SIGCONT)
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
    # (in step order, and by node within a step: with the plant held, the two may come at
    # one step, in either order on the wire, as they did once in a fresh clone)
    assert [(c.step, c.node) for c in rebuilt.changes] == sorted(
        (c.step, c.node) for c in rebuilt.changes)
    changes = sorted(((c.node, c.values) for c in rebuilt.changes), key=lambda c: c[0])
    assert changes == [("axis_x", {"control.cascade.x.position_kt": "0.3"}),
                       ("coupling_node", {"control.m2.cx": "300.0"})]
    first = rebuilt.changes[0].step
    assert first >= 900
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


def test_a_disk_that_fills_during_the_run_ends_it_with_exit_5(tmp_path: Path,
                                                              domain_id: int) -> None:
    """The bag's disk fills while the run goes (an 8 MB tmpfs, another writer takes what is
    left once the run is under way): the recorder ends the run as aborted with the reason,
    one error line of the launcher, exit 5; the bag keeps what fit: it scores, and
    `xyc bag recover` makes a complete bag of it."""
    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", str(disk)],
                             capture_output=True, text=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {mounted.stderr.strip()}")
    graph: Graph | None = None
    try:
        bag = disk / "bag"
        # the other writer's file exists before the run: a recorder that fills the disk by
        # itself before the test wakes up leaves no room to create one (that failed in CI)
        with open(disk / "filler", "wb", buffering=0) as filler:  # (nothing left to flush)
            graph = Graph(bag, domain_id, duration=1.5)
            graph.wait_for("recorder: ", timeout_s=DEADLINE_S)
            try:
                while True:
                    filler.write(b"\0" * 65536)
                    filler.flush()
            except OSError:
                pass  # (full: by the filler or by the recorder already)
        code = graph.wait()
        assert code == 5, graph.stderr
        errors = [line for _, line in graph.lines if line.startswith("xyc: error:")]
        assert len(errors) == 1 and "No space left on device" in errors[0], graph.stderr
        assert "Traceback" not in graph.stderr
        (disk / "filler").unlink()
        rc, result, _ = score(bag, tmp_path)
        assert rc == 6 and result["status"] in ("truncated", "aborted"), result
        out = tmp_path / "recovered"
        done = subprocess.run([sys.executable, "-m", "xy_contour_control.tools.cli", "bag",
                               "recover", str(bag / "bag.mcap"), "--out", str(out)],
                              capture_output=True, text=True, timeout=DEADLINE_S)
        assert done.returncode == 0, done.stderr
        rc, recovered, _ = score(out, tmp_path)
        assert rc == 6 and recovered["steps_scored"] == result["steps_scored"], recovered
    finally:
        if graph is not None and graph.proc.poll() is None:  # (a failed test: its run)
            graph.proc.kill()
            graph.proc.wait()
        if subprocess.run(["umount", str(disk)], capture_output=True).returncode != 0:
            subprocess.run(["umount", "-l", str(disk)], capture_output=True)  # (still busy)
