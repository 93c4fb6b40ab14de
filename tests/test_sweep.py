"""``xyc sweep``: grids and samples, every point gated and recorded, replayable, resumable, and
the same results whatever runs the points."""

from __future__ import annotations

import json
import shlex
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from xy_contour_control.core.simulator import simulate
from xy_contour_control.tools import sweep
from xy_contour_control.tools.cli import main
from xy_contour_control.tools.executors import LocalExecutor
from xy_interfaces_py.config import load_config
from xy_interfaces_py.errors import ConfigError, InputError

SHORT = ["--duration", "0.05", "--set", "experiment.window_start_s=0.01"]
VENV_BIN = Path(sys.executable).parent


def test_grids_lists_and_integers() -> None:
    assert sweep.parse_vary("control.m2.cc=0:2:5") == ("control.m2.cc", [0.0, 0.5, 1.0, 1.5, 2.0])
    assert sweep.parse_vary("experiment.coupling_delay_steps=0:3:7")[1] == [0, 1, 2, 3]
    assert sweep.parse_vary("control.ladrc.form=paper,tracking")[1] == ["paper", "tracking"]
    points = sweep.grid([("a", [1, 2]), ("b", ["x", "y", "z"])])
    assert len(points) == 6 and points[0] == {"a": 1, "b": "x"}
    assert sweep.grid([]) == [{}]


@pytest.mark.parametrize("text, error", [
    ("control.m2.ccc=0:1:2", ConfigError), ("control.m2.cc=-1:1:2", ConfigError),
    ("control.m2.cc=0:1:0", InputError), ("control.m2.cc=0:1", InputError),
    ("control.m2.cc", InputError), ("control.m2.cc=a:1:2", InputError),
])
def test_bad_grids_are_refused_before_anything_runs(text: str, error: type) -> None:
    with pytest.raises(error):
        sweep.parse_vary(text)


def test_samples_are_seeded_and_inside_their_ranges() -> None:
    ranges = [sweep.parse_range("plant.y.mass_kg=2:6"),
              sweep.parse_range("experiment.coupling_delay_steps=0:10")]
    a = sweep.sample(ranges, 16, seed=3)
    assert a == sweep.sample(ranges, 16, seed=3) != sweep.sample(ranges, 16, seed=4)
    assert all(2 <= p["plant.y.mass_kg"] <= 6 for p in a)  # type: ignore[operator]
    assert all(isinstance(p["experiment.coupling_delay_steps"], int) for p in a)
    # a Latin hypercube puts one sample in each of the 16 strata of every range
    strata = sorted(int((float(p["plant.y.mass_kg"]) - 2.0) / 4.0 * 16) for p in a)
    assert strata == list(range(16))


def test_points_are_gated_recorded_and_replayable(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "study" / "sweep.json"  # the folder is made for it
    code = main(["sweep", *SHORT, "--controller", "M2", "--vary", "control.m2.cx=270,20000",
                 "--vary", "control.m2.cc=1.0", "--json", str(out), "--csv",
                 str(tmp_path / "s.csv"), "--workers", "1"])
    assert code == 0
    doc = json.loads(out.read_text())
    assert doc["schema"] == "xyc.sweep/1" and doc["complete"] is True
    assert doc["varied"] == ["control.m2.cx", "control.m2.cc"]
    ok, unstable = doc["points"]
    assert ok["status"] == "ok" and ok["stable"] is True
    assert ok["metrics"]["schema"] == "xyc.metrics/1" and "force_n" in ok["metrics"]
    assert unstable["status"] == "unstable" and unstable["stable"] is False
    assert "Routh table unstable" in unstable["reason"] and unstable["metrics"] is None
    assert (tmp_path / "s.csv").read_text().count("\n") == 3
    # the recorded command replays the point exactly
    capsys.readouterr()
    replay = tmp_path / "replay.json"
    argv = shlex.split(ok["command"])[1:] + ["--json", str(replay)]
    assert main(argv) == 0
    assert json.loads(replay.read_text()) == ok["metrics"]


@pytest.mark.slow
def test_local_workers_give_the_results_of_one_process(tmp_path: Path) -> None:
    base = load_config(None, {"experiment.duration_s": 0.05,
                              "experiment.window_start_s": 0.01}).values
    sets = sweep.as_sets(sweep.grid([("disturbance.case2_time_s", [0.01, 0.03])]))
    pts = sweep.points(["M1", "M3-tracking"], ["0", "2"], lambda variant: sets)
    assert pts[-1]["controller"] == "M3" and pts[-1]["parameters"] == {
        "control.ladrc.form": "tracking", "disturbance.case2_time_s": 0.03}
    results = []
    for workers in (1, 2):
        out = tmp_path / f"w{workers}.json"
        summary = sweep.run_sweep(base, {}, ["disturbance.case2_time_s"], pts,
                                  LocalExecutor(workers), out, chunk_size=3)
        assert summary.total == 8 and sum(summary.counts.values()) == 8
        results.append(json.loads(out.read_text())["points"])
        assert list(summary.points()) == results[-1]
        assert not sweep.parts_path(out).exists()
    assert len(results[0]) == 8 and results[0] == results[1]


def test_resume_keeps_finished_points_and_runs_the_rest(tmp_path: Path) -> None:
    out = tmp_path / "sweep.json"
    argv = ["sweep", *SHORT, "--vary", "control.ladrc.x.xi=0.8:1.2:3", "--json", str(out),
            "--workers", "1"]
    assert main(argv) == 0
    doc = json.loads(out.read_text())
    first = doc["points"][0]
    first["metrics"]["marker"] = "kept"  # a finished point must not be run again
    doc["points"] = doc["points"][:1]
    doc["complete"] = False
    out.write_text(json.dumps(doc))
    assert main(argv) == 3  # the file exists: refuse to overwrite it without --resume
    assert main([*argv, "--resume"]) == 0
    resumed = json.loads(out.read_text())
    assert resumed["complete"] is True and len(resumed["points"]) == 3
    assert resumed["points"][0]["metrics"]["marker"] == "kept"
    assert all(p["status"] == "ok" for p in resumed["points"])


POINTS = 160


@pytest.mark.slow
def test_ctrl_c_leaves_a_valid_partial_result_that_resume_finishes(tmp_path: Path) -> None:
    """SIGINT once the first point is done: the sweep stops after the chunk in progress,
    exit 130, a valid partial file, and --resume finishes it. (In two fresh-clone runs the
    sweep went on to the end, exit 0, after the signal: a KeyboardInterrupt raised inside a
    finalizer is swallowed; the sweep now takes the signal as a flag it checks after each
    chunk. 160 points: about 7 s after the first.)"""
    out = tmp_path / "sweep.json"
    argv = [str(VENV_BIN / "xyc"), "sweep", *SHORT, "--vary",
            f"control.ladrc.x.xi=0.5:1.5:{POINTS}", "--json", str(out), "--workers", "1",
            "--chunk", "1"]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stderr is not None
        for line in proc.stderr:  # wait until points are finishing
            if line.startswith("sweep: ") and f"/{POINTS} points" in line:
                break
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130 and "Traceback" not in err and "--resume" in err, err[-3000:]
    partial = json.loads(out.read_text())
    assert partial["complete"] is False and 0 < len(partial["points"]) < POINTS
    done = subprocess.run([*argv, "--resume"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    full = json.loads(out.read_text())
    assert full["complete"] is True and len(full["points"]) == POINTS
    assert [p["index"] for p in full["points"]] == list(range(POINTS))


@pytest.mark.parametrize("argv, code, words", [
    (["--vary", "plant.x.mas_kg=1:2:2"], 2, "did you mean"),
    (["--vary", "control.m2.cc=0:1:2", "--range", "control.m2.cc=0:1"], 3, "do not mix"),
    (["--range", "control.m2.cc=0:1"], 3, "--sample"),
    (["--sample", "4"], 3, "--range"),
    (["--controller", "M1,M9"], 3, "--controller"),
    (["--set", "experiment.period_s=1.0000005e-4"], 2, "experiment.period_s"),
])
def test_bad_sweeps_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                 argv: list[str], code: int, words: str) -> None:
    assert main(["sweep", *SHORT, *argv, "--json", str(tmp_path / "s.json")]) == code
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]


def test_sweep_plots(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    one = ["sweep", *SHORT, "--controller", "M1,M3", "--vary",
           "experiment.coupling_delay_steps=0,2", "--workers", "1"]
    assert main([*one, "--json", str(tmp_path / "a.json"), "--plot", str(tmp_path / "p1")]) == 0
    two = [*one, "--vary", "control.ladrc.x.xi=0.9,1.1"]
    assert main([*two, "--json", str(tmp_path / "b.json"), "--plot", str(tmp_path / "p2")]) == 0
    assert (tmp_path / "p1" / "sweep.png").stat().st_size > 0
    assert (tmp_path / "p2" / "sweep_map.png").stat().st_size > 0


@pytest.mark.slow
def test_a_dask_cluster_gives_the_local_results(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    """A real distributed.LocalCluster (scheduler and two worker processes on loopback) runs
    the same sweep to the same results, and --scheduler reaches it from the command line."""
    from distributed import LocalCluster

    from xy_contour_control.tools.executors import DaskExecutor

    argv = ["sweep", *SHORT, "--controller", "M2,M3", "--vary", "control.ladrc.x.xi=0.9,1.1",
            "--chunk", "1"]
    assert main([*argv, "--workers", "1", "--json", str(tmp_path / "local.json")]) == 0
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, local_directory=str(tmp_path / "dask")) as cluster:
        assert main([*argv, "--scheduler", cluster.scheduler_address,
                     "--json", str(tmp_path / "dask.json")]) == 0
        executor = DaskExecutor(cluster.scheduler_address)
        chunks = [[1, 2], [3]]
        assert sorted(executor.run(len, chunks)) == [(0, 2), (1, 1)]
        executor.close()
    assert "on the Dask cluster at tcp://127.0.0.1:" in capsys.readouterr().err
    local, dask = (json.loads((tmp_path / f"{n}.json").read_text()) for n in ("local", "dask"))
    assert local["points"] == dask["points"] and len(local["points"]) == 4


@pytest.mark.slow
def test_a_scheduler_without_workers_is_refused_after_the_wait(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A reachable scheduler with no worker would hold the tasks for ever: the sweep says it
    waits for one, then refuses in one line (exit 3) after --connect-timeout."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=0, processes=True, host="127.0.0.1", dashboard_address=None,
                      local_directory=str(tmp_path / "dask")) as cluster:
        code = main(["sweep", *SHORT, "--json", str(tmp_path / "s.json"), "--scheduler",
                     cluster.scheduler_address, "--connect-timeout", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 3 and "has no workers (none joined within 1 s)" in err[-1], err
    assert any("has no workers yet; waiting 1 s" in line for line in err), err


def test_an_unreachable_scheduler_is_one_line(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["sweep", *SHORT, "--json", str(tmp_path / "s.json"), "--scheduler",
                 "tcp://127.0.0.1:9", "--connect-timeout", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 3 and "no Dask scheduler reached at tcp://127.0.0.1:9 within 1 s" in err[-1]


def test_presets_are_relative_to_the_base_and_plot_as_a_map(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "y.json"
    assert main(["sweep", *SHORT, "--preset", "y-mass", "--controller", "M1,M3-tracking",
                 "--set", "plant.y.mass_kg=5.0", "--json", str(out), "--plot",
                 str(tmp_path / "p"), "--workers", "1"]) == 0
    doc = json.loads(out.read_text())
    assert doc["varied"] == ["Y mass factor"] and len(doc["points"]) == 22
    last = doc["points"][-1]
    assert last["variant"] == "M3-tracking" and last["controller"] == "M3"
    assert last["coordinates"] == {"Y mass factor": 1.5}
    assert last["parameters"] == {"control.ladrc.form": "tracking", "plant.y.mass_kg": 7.5}
    assert all(p["status"] == "ok" for p in doc["points"])
    assert (tmp_path / "p" / "robustness.png").stat().st_size > 0
    capsys.readouterr()
    assert main(["sweep", *SHORT, "--preset", "observer", "--controller", "M1",
                 "--json", str(tmp_path / "o.json")]) == 3
    assert "no point" in capsys.readouterr().err
    assert main(["sweep", *SHORT, "--preset", "nope", "--json", str(tmp_path / "n.json")]) == 3
    assert "presets: y-mass, x-mass" in capsys.readouterr().err


def test_the_cases_preset_runs_every_case(tmp_path: Path) -> None:
    out = tmp_path / "c.json"
    assert main(["sweep", *SHORT, "--preset", "cases", "--controller", "M2", "--json",
                 str(out), "--workers", "1", "--set", "disturbance.case2_time_s=0.02"]) == 0
    points = json.loads(out.read_text())["points"]
    assert [p["case"] for p in points] == ["0", "1", "2"]
    assert points[0]["metrics"] != points[2]["metrics"]


def test_a_first_ctrl_c_stops_the_sweep_after_its_chunk_a_second_at_once() -> None:
    """The sweep's SIGINT handler (in process): the first signal is a flag the loop checks
    after each chunk (nothing raised in between, so a finalizer cannot swallow it), the
    second raises at once; the previous handler comes back after."""
    import os

    from xy_contour_control.tools.sweep import StopAfterChunk

    before = signal.getsignal(signal.SIGINT)
    with StopAfterChunk() as stop:
        os.kill(os.getpid(), signal.SIGINT)
        assert stop.hit
        with pytest.raises(KeyboardInterrupt):
            stop.check()
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):  # (the handler runs at the next bytecode boundary)
                pass
    assert signal.getsignal(signal.SIGINT) is before


def test_a_plan_makes_the_points_of_the_lists_one_at_a_time() -> None:
    """A grid's plan (GridSets, Plan) gives the points the lists give, in their order, and a
    sample's sets are the sample's; nothing is made before it is asked for."""
    axes = [("control.m2.cc", [0.5, 1.0, 2.0]), ("control.m2.cx", [10.0, 20.0]),
            ("experiment.coupling_delay_steps", [0, 1])]
    fixed = sweep.as_sets(sweep.grid(axes))
    lazy = sweep.GridSets(axes)
    assert len(lazy) == 12 and list(lazy) == fixed and lazy[-1] == fixed[-1]
    plan = sweep.Plan(["M1", "M3-tracking"], ["0", "2"], lambda variant: lazy)
    listed = sweep.points(["M1", "M3-tracking"], ["0", "2"], lambda variant: fixed)
    assert len(plan) == 48 and list(plan) == listed
    assert [plan[i] for i in (0, 13, 47)] == [listed[i] for i in (0, 13, 47)]
    assert plan[47]["parameters"]["control.ladrc.form"] == "tracking"
    with pytest.raises(IndexError):
        plan[48]
    huge = sweep.GridSets([("plant.x.mass_kg", list(range(1000))),
                           ("plant.y.mass_kg", list(range(1000)))])
    assert len(huge) == 10**6 and huge[999_999][1] == {"plant.x.mass_kg": 999,
                                                         "plant.y.mass_kg": 999}
    ranges = [sweep.parse_range("plant.y.mass_kg=2:6"),
              sweep.parse_range("experiment.coupling_delay_steps=0:10")]
    drawn = sweep.SampleSets(ranges, 16, seed=3)
    assert [p for _, p in drawn] == sweep.sample(ranges, 16, seed=3)


def test_an_executor_draws_a_chunk_only_when_a_worker_is_free() -> None:
    """However many chunks there are, at most the limit are submitted and not finished."""
    from xy_contour_control.tools.executors import bounded

    drawn: list[int] = []
    running: set[int] = set()
    most = [0]

    def chunks() -> Iterator[int]:  # a lazy source: records how far it was drawn
        for i in range(100):
            drawn.append(i)
            yield i

    def submit(chunk: int) -> int:
        running.add(chunk)
        most[0] = max(most[0], len(running))
        return chunk

    def wait_one(pending: set[int]) -> int:
        done = min(pending)
        running.discard(done)
        return done

    seen = []
    for index, done in bounded(submit, wait_one, chunks(), 4):
        assert len(drawn) <= index + 5
        seen.append((index, done))
    assert most[0] == 4 and sorted(seen) == [(i, i) for i in range(100)]


def test_a_killed_sweep_resumes_from_its_parts_file(tmp_path: Path) -> None:
    """A sweep killed after some chunks leaves its parts file (a point a line, the last maybe
    cut short) and the file of its start: --resume keeps the points of the parts file
    (not run again) and runs the rest; the whole file is the uninterrupted sweep's."""
    argv = ["sweep", *SHORT, "--vary", "control.ladrc.x.xi=0.8:1.2:5", "--workers", "1",
            "--chunk", "2"]
    whole = tmp_path / "whole.json"
    assert main([*argv, "--json", str(whole)]) == 0
    assert not sweep.parts_path(whole).exists()
    doc = json.loads(whole.read_text())
    assert [p["index"] for p in doc["points"]] == list(range(5))
    assert [p["index"] for p in sweep.read_points(whole)] == list(range(5))
    # what a kill after two chunks leaves: the start's file and the parts of two chunks
    out = tmp_path / "killed.json"
    out.write_text(json.dumps({**doc, "complete": False, "points": []}))
    kept = [dict(p) for p in doc["points"][:4]]
    kept[3]["metrics"] = {**kept[3]["metrics"], "marker": "kept"}
    header = {k: doc[k] for k in ("base", "varied", "controllers", "cases")}
    lines = [json.dumps({"schema": "xyc.sweep-parts/1", **header})]
    lines += [json.dumps(p) for p in reversed(kept)]  # (in the order chunks finished)
    sweep.parts_path(out).write_text("\n".join(lines) + "\n" + json.dumps(doc["points"][4])[:40])
    assert main([*argv, "--json", str(out), "--resume"]) == 0
    resumed = json.loads(out.read_text())
    assert resumed["complete"] is True and not sweep.parts_path(out).exists()
    assert resumed["points"][3]["metrics"]["marker"] == "kept"
    del resumed["points"][3]["metrics"]["marker"]
    assert resumed == doc


def test_a_parts_file_of_another_sweep_is_refused(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["sweep", *SHORT, "--vary", "control.ladrc.x.xi=0.8:1.2:2", "--workers", "1"]
    out = tmp_path / "s.json"
    assert main([*argv, "--json", str(out)]) == 0
    header = {"schema": "xyc.sweep-parts/1", "base": {"experiment.case": "9"},
              "varied": ["control.ladrc.x.xi"]}
    sweep.parts_path(out).write_text(json.dumps(header) + "\n")
    capsys.readouterr()
    assert main([*argv, "--json", str(out), "--resume"]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "another base configuration" in err[0], err


def test_a_damaged_parts_file_is_one_line(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    """A parts line that is not a point (not JSON, or a point of the wrong shape) before the
    last line is refused in one line naming the file, exit 3; nothing is run."""
    argv = ["sweep", *SHORT, "--vary", "control.ladrc.x.xi=0.8:1.2:2", "--workers", "1"]
    out = tmp_path / "s.json"
    assert main([*argv, "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    header = {"schema": "xyc.sweep-parts/1",
              **{k: doc[k] for k in ("base", "varied", "controllers", "cases")}}
    for bad in ("{not json", json.dumps({**doc["points"][0], "status": 7})):
        sweep.parts_path(out).write_text("\n".join(
            [json.dumps(header), bad, json.dumps(doc["points"][1])]) + "\n")
        capsys.readouterr()
        assert main([*argv, "--json", str(out), "--resume"]) == 3
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "s.json.parts" in err[0] and "Traceback" not in err[0], err


def test_a_large_sweep_map_is_drawn(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A map of 60 x 60 points (some not run) is drawn with thinned ticks and a cross per
    point that did not run: each point found in its cell by a lookup, not a search."""
    from matplotlib import pyplot as plt

    from xy_contour_control.tools.plots import plot_sweep

    points: list[dict[str, Any]] = []
    for i in range(60):
        for j in range(60):
            ok = (i + j) % 97 != 0
            metrics = {"contour_error_um": {"true": {"rms": float(i + j)}}} if ok else None
            points.append({"index": len(points), "variant": "M3", "controller": "M3",
                           "case": "0", "coordinates": {"a": float(i), "b": float(j)},
                           "status": "ok" if ok else "unstable", "metrics": metrics})
    shown: list[Any] = []
    real_savefig = plt.Figure.savefig

    def savefig(fig: Any, *args: Any, **kwargs: Any) -> Any:
        shown.append(fig)
        return real_savefig(fig, *args, **kwargs)

    monkeypatch.setattr(plt.Figure, "savefig", savefig)
    written = plot_sweep({"varied": ["a", "b"], "points": points}, tmp_path)
    assert [p.name for p in written] == ["sweep_map.png"] and written[0].stat().st_size > 0
    ax = shown[0].axes[0]
    assert len(ax.get_xticks()) <= 13 and len(ax.texts) == 0
    crosses = [line for line in ax.lines if line.get_marker() == "x"]
    assert len(crosses) == 1 and len(crosses[0].get_xdata()) == sum(
        p["status"] != "ok" for p in points)


def _worker_threads(chunk: Any) -> list[Any]:
    """(A worker's task: what its libraries run their parallel loops on.)"""
    import os

    import numba

    return [os.environ.get("OPENBLAS_NUM_THREADS"), numba.config.NUMBA_NUM_THREADS]


@pytest.mark.slow
def test_local_workers_share_the_cores(monkeypatch: pytest.MonkeyPatch) -> None:
    """Each of N local workers runs numba's and OpenBLAS's parallel loops on cores / N
    threads (at least one), not on every core; a thread count the user set is kept."""
    import os

    from xy_contour_control.tools.executors import THREAD_VARIABLES

    for name in THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    share = max(1, (os.cpu_count() or 1) // 2)
    pool = LocalExecutor(2)
    try:
        results = [r for _, r in pool.run(_worker_threads, [0, 1, 2])]
    finally:
        pool.close()
    assert results == [[str(share), share]] * 3
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", str(share + 1))
    pool = LocalExecutor(2)
    try:
        assert [r[0] for _, r in pool.run(_worker_threads, [0])] == [str(share + 1)]
    finally:
        pool.close()


def test_a_process_that_runs_points_of_two_bases_in_turn_runs_each_on_its_own() -> None:
    """A worker keeps the configurations of the last base it ran (its chunks share them):
    points of another base, then of the first again, are each what they are alone."""
    point = {"index": 0, "controller": "M3", "case": "0", "parameters": {"plant.x.mass_kg": 20.0}}
    short = {"experiment.duration_s": 0.02, "experiment.window_start_s": 0.0}
    other = {**short, "control.ladrc.x.omega_c_rad_s": 300.0}
    first = sweep.run_points(short, [point])[0]["metrics"]
    second = sweep.run_points(other, [point])[0]["metrics"]
    again = sweep.run_points(short, [point])[0]["metrics"]
    assert first == again and first != second
    alone = load_config(None, {**other, "plant.x.mass_kg": 20.0})
    assert second == simulate(alone).metrics()
