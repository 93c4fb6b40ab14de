"""Hostile inputs: files and texts nobody writes by accident (an alias bomb, a FIFO, a 50 MB
file, nesting 5,000 deep, bytes that are not UTF-8, a sweep file of the wrong shape or of
another sweep) get one line and their exit code from every entry point that reads them, in
far less than a second here and with nothing built (the reader refuses before it parses or
expands); through the real command line in the slow tier, each under a hard deadline."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from xy_interfaces_py.errors import BagError, ConfigError, InputError, XycError
from xy_interfaces_py.reading import (
    MAX_ALIASES,
    MAX_DEPTH,
    MAX_NODES,
    PARAMS_LIMIT_BYTES,
    check_shape,
    load_json,
    load_yaml,
    read_text,
)

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent

#: nine levels of ten aliases each: 10**9 leaves from 500 bytes
BOMB = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join(['*' + chr(97 + i)] * 10)}]\n"
    for i in range(8))
DEEP = "/**:\n  ros__parameters:\n    x: " + "[" * 5000 + "]" * 5000 + "\n"


def params(tmp_path: Path, text: str | bytes, name: str = "p.yaml") -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


def hostile_files(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    """Each hostile params file and the words its refusal has."""
    big = tmp_path / "big.yaml"
    with open(big, "wb") as stream:  # (50 MB that take no disk: a sparse file)
        stream.truncate(50_000_000)
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    return {
        "alias bomb": (params(tmp_path, "/**:\n  ros__parameters:\n" + "".join(
            "    " + line + "\n" for line in BOMB.splitlines()), "bomb.yaml"), "aliases"),
        "nested 5,000 deep": (params(tmp_path, DEEP, "deep.yaml"), "nests deeper"),
        "50 MB": (big, "more than the"),
        "a FIFO with no writer": (fifo, "is a FIFO"),
        "a directory": (tmp_path, "is a directory"),
        "not UTF-8": (params(tmp_path, b"/**: \xff\xfe\n", "bin.yaml"), "not UTF-8"),
    }


def test_the_yaml_budgets() -> None:
    with pytest.raises(InputError, match="aliases are expanded|more than 64 YAML aliases"):
        load_yaml(BOMB, "the bomb")
    with pytest.raises(InputError, match=f"nests deeper than {MAX_DEPTH} levels"):
        load_yaml("[" * 5000 + "]" * 5000, "deep")
    with pytest.raises(InputError, match=f"more than {MAX_ALIASES} YAML aliases"):
        load_yaml("a: &a 1\nb: [" + ", ".join(["*a"] * (MAX_ALIASES + 1)) + "]", "many")
    with pytest.raises(InputError, match="more than"):
        load_yaml("x" * (PARAMS_LIMIT_BYTES + 1), "huge")
    wide = "[" + ", ".join(["1"] * (MAX_NODES + 1)) + "]"
    with pytest.raises(InputError, match=f"more than {MAX_NODES:,} YAML nodes"):
        load_yaml(wide, "wide", limit_bytes=len(wide))
    # what a params file of this project holds still reads, ROS's way (1e-6 is a number)
    deepest = "[" * (MAX_DEPTH - 1) + "]" * (MAX_DEPTH - 1)  # (under the top mapping)
    assert load_yaml("a: &g [1, 2]\nb: *g\nc: 1e-6\nd: " + deepest) == {
        "a": [1, 2], "b": [1, 2], "c": 1e-6, "d": load_yaml(deepest)}


def test_every_hostile_params_file_is_one_refusal_everywhere(tmp_path: Path) -> None:
    """Through ``load_config`` (``xyc sim/graph --config``), a node's ``--params-file``
    check, the CLI and a tuned-gain file read back (the same loader): InputError, exit 3."""
    from xy_contour_control.core.experiment import load_experiment
    from xy_graph.ros.node import check_ros_arguments

    for label, (path, words) in hostile_files(tmp_path).items():
        for entry in (lambda p: load_experiment(p),
                      lambda p: check_ros_arguments(["plant", "--ros-args", "--params-file",
                                                     str(p)])):
            with pytest.raises(InputError) as caught:
                entry(path)
            assert words in str(caught.value) and str(path) in str(caught.value), label
            assert caught.value.exit_code == 3


def test_set_and_p_values_go_through_the_same_budgets(capsys: Any) -> None:
    from xy_contour_control.tools.cli import main
    from xy_graph.ros.node import check_ros_arguments

    code = main(["sim", "--set", "experiment.case=" + "[" * 100 + "]" * 100])
    assert code == 3 and "--set experiment.case nests deeper" in capsys.readouterr().err
    with pytest.raises(InputError, match="-p plant.x.mass_kg nests deeper"):
        check_ros_arguments(["plant", "--ros-args", "-p",
                             "plant.x.mass_kg:=" + "[" * 100 + "]" * 100])


def test_read_text_refuses_what_is_not_a_regular_file_of_its_size(tmp_path: Path) -> None:
    ok = params(tmp_path, "a: 1\n")
    assert read_text(ok, "params file") == "a: 1\n"
    with pytest.raises(InputError, match="holds 5 bytes, more than the 4 bytes"):
        read_text(ok, "params file", limit_bytes=4)
    with pytest.raises(InputError, match="cannot read params file"):
        read_text(tmp_path / "missing.yaml", "params file")
    with pytest.raises(InputError, match="is a character device"):
        read_text("/dev/zero", "params file")


def test_a_bag_config_beyond_the_budgets_is_a_bag_error(tmp_path: Path) -> None:
    from xy_contour_control.tools.bag_reader import Recorded
    from xy_contour_control.tools.rebuild import config_from_bag
    from xy_interfaces_py import contract
    from xy_interfaces_py.ros import messages

    for text in (BOMB, DEEP):
        recorded = Recorded(tmp_path, {contract.CONFIG: [messages.text(text)]}, {}, {})
        with pytest.raises(BagError, match="/xy/config"):
            config_from_bag(recorded)


def test_json_and_shapes_name_the_first_wrong_field() -> None:
    with pytest.raises(InputError, match="line 1 column 2"):
        load_json("{x", "f")
    with pytest.raises(InputError, match="nests too deep"):
        load_json("[" * 100_000 + "]" * 100_000, "f")
    shape = {"points": [{"index": int, "metrics": ({"rms": float}, type(None))}]}
    check_shape({"points": [{"index": 1, "metrics": None}, {"index": 2, "metrics":
                                                            {"rms": 1.5}}]}, shape, "f")
    for doc, where in (({"points": 3}, "f.points: expected a list"),
                       ({"points": [{"index": True, "metrics": None}]}, "f.points[0].index"),
                       ({"points": [{"index": 1}]}, "f.points[0]: the field 'metrics'"),
                       ({"points": [{"index": 1, "metrics": "abc"}]}, "f.points[0].metrics"),
                       ({"points": [{"index": 1, "metrics": {"rms": "x"}}]},
                        "f.points[0].metrics.rms")):
        with pytest.raises(InputError, match=where.replace("[", r"\[").replace("]", r"\]")):
            check_shape(doc, shape, "f")


def sweep_file(tmp_path: Path, capsys: Any) -> tuple[Path, list[str]]:
    """A finished 2-point sweep of a 0.2 s run and the command that made it."""
    from xy_contour_control.tools.cli import main

    out = tmp_path / "s.json"
    argv = ["sweep", "--duration", "0.2", "--set", "experiment.window_start_s=0.05",
            "--vary", "control.ladrc.x.omega_c_rad_s=300,400", "--workers", "1",
            "--json", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    capsys.readouterr()
    return out, argv


def test_resume_refuses_a_sweep_file_of_the_wrong_shape_or_another_sweep(
        tmp_path: Path, capsys: Any) -> None:
    from xy_contour_control.tools.cli import main

    out, argv = sweep_file(tmp_path, capsys)
    good = json.loads(out.read_text())
    resume = [*argv, "--resume"]
    assert main(resume) == 0  # (its own file: every point reused)
    assert "2 already done" in capsys.readouterr().err
    broken: dict[str, tuple[Any, str]] = {
        "points of numbers": ({**good, "points": [1, 2]}, "points[0]: expected a mapping"),
        "points a string": ({**good, "points": "abc"}, "points: expected a list"),
        "points null": ({**good, "points": None}, "points: expected a list"),
        "no controller": ({**good, "points": [{k: v for k, v in p.items()
                                               if k != "controller"} for p in good["points"]]},
                          "points[0]: the field 'controller' is missing"),
        "metrics a string": ({**good, "points": [{**good["points"][0], "metrics": "abc"}]},
                             "points[0].metrics: expected"),
        "another base": ({**good, "base": {**good["base"], "experiment.duration_s": 0.3}},
                         "experiment.duration_s = 0.3"),
        "other axes": ({**good, "varied": ["control.ladrc.y.omega_c_rad_s"]}, "it varies"),
        "nested deep": ("[" * 100_000 + "]" * 100_000, "nests too deep"),
    }
    for label, (doc, words) in broken.items():
        out.write_text(doc if isinstance(doc, str) else json.dumps(doc))
        code = main(resume)
        err = capsys.readouterr().err
        assert code == 3 and words in err and "Traceback" not in err, (label, err)
        assert len(err.strip().splitlines()) == 1, (label, err)


@pytest.mark.slow
def test_hostile_files_through_the_real_entry_points(tmp_path: Path) -> None:
    """``xyc sim --config``, ``xyc graph --config`` and a node's script with
    ``--params-file``: one line, exit 3, under a hard deadline of 10 s each (a hang or a
    parse that expands the bomb would go on for minutes), and under 500 MB each (measured
    apart: this process's children of earlier tests do not count)."""
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": "0"}
    peak = tmp_path / "peak"
    for label, (path, words) in hostile_files(tmp_path).items():
        for argv in ([str(VENV_BIN / "xyc"), "sim", "--config", str(path)],
                     [str(VENV_BIN / "xyc"), "graph", "--config", str(path), "--bag",
                      str(tmp_path / "never")],
                     ["bash", str(ROOT / "scripts" / "plant_node.sh"), "--ros-args",
                      "--params-file", str(path)]):
            done = subprocess.run([sys.executable, "-c", MEASURED, str(peak), *argv],
                                  capture_output=True, text=True, timeout=20, env=env)
            assert done.returncode == 3, (label, argv, done.stderr)
            lines = done.stderr.strip().splitlines()
            assert len(lines) == 1 and words in lines[0], (label, argv, done.stderr)
            peak_mb = int(peak.read_text()) / 1024
            assert peak_mb < 500, (label, argv, peak_mb)


#: ``python -c MEASURED FILE ARGV...``: ARGV under a hard deadline of 10 s, its exit code
#: passed on, and the peak RSS of it and its children [kB] written to FILE.
MEASURED = """
import resource, subprocess, sys
code = subprocess.run(sys.argv[2:], timeout=10).returncode
with open(sys.argv[1], "w") as out:
    out.write(str(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss))
sys.exit(code)
"""


def test_errors_are_the_projects(tmp_path: Path) -> None:
    """(Every refusal above is a project error: the command line prints it as one line.)"""
    assert issubclass(InputError, XycError) and not issubclass(InputError, ConfigError)


@pytest.mark.parametrize("argv, code, words", [
    (["sim", "--duration", "1e308"], 2, "'experiment.duration_s': expected a finite number > 0"),
    (["sim", "--duration", "nan"], 2, "experiment.duration_s"),
    (["sweep", "--connect-timeout", "nan", "--json", "x.json"], 3,
     "--connect-timeout must be a finite number > 0"),
    (["sweep", "--sample", "2.5", "--json", "x.json"], 3, "--sample must be an integer >= 1"),
    (["sweep", "--seed", "-1", "--json", "x.json"], 3, "--seed must be an integer >= 0"),
    (["sweep", "--chunk", "0", "--json", "x.json"], 3, "--chunk must be"),
    (["topic", "list", "--wait", "nan"], 3, "--wait must be a finite number >= 0"),
    (["topic", "echo", "/xy/state", "--wait", "inf"], 3, "--wait must be"),
    (["tune", "-o", "t.yaml", "--time-budget", "nan"], 3, "--time-budget must be"),
    (["tune", "-o", "t.yaml", "--generations", "0"], 3, "--generations must be"),
    (["tune", "-o", "t.yaml", "--fit", "eps_est_rms_um=inf"], 3, "a finite number > 0"),
    (["graph", "--realtime-rate", "inf"], 3, "--realtime-rate must be"),
    (["bag", "echo", "b", "/xy/state", "--limit", "0"], 3, "--limit must be"),
    (["score", "b", "--window", "nan", "1"], 3, "--window must be"),
    (["sweep", "--sample", "1000000000", "--range", "control.m2.cx=1:2", "--json", "x.json"],
     3, "points needs about"),
    (["sweep", "--vary", "control.m2.cx=0:1:1e9", "--json", "x.json"], 3, "at most 1,000,000"),
    (["sim", "--controller", "M9"], 2, "invalid choice"),
])
def test_every_number_is_checked_for_what_it_means(tmp_path: Path, capsys: Any,
                                                   monkeypatch: Any, argv: list[str],
                                                   code: int, words: str) -> None:
    """One line, its exit code, before any work (the sweep of a billion points is refused
    from its size, not built)."""
    from xy_contour_control.tools.cli import main

    monkeypatch.chdir(tmp_path)
    try:
        got = main(argv)
    except SystemExit as exc:  # (argparse's refusal)
        got = int(exc.code or 0)
    err = capsys.readouterr().err
    assert got == code and words in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err


@pytest.mark.parametrize("domain", ["abc", "-5", "300", "1.5"])
def test_a_domain_id_ros_refuses_is_one_line(capsys: Any, monkeypatch: Any,
                                             domain: str) -> None:
    """``xyc topic`` and every node script (their common ``main_for``) check
    ``ROS_DOMAIN_ID`` before rcl does (rcl's refusal is a traceback)."""
    from xy_contour_control.ros.trajectory_node import main as trajectory_main
    from xy_contour_control.tools.cli import main

    monkeypatch.setenv("ROS_DOMAIN_ID", domain)
    assert main(["topic", "list"]) == 3
    assert trajectory_main(["trajectory_node"]) == 3
    err = capsys.readouterr().err
    assert err.count("ROS_DOMAIN_ID") == 2 and len(err.strip().splitlines()) == 2, err


def test_a_log_folder_rcl_cannot_write_is_one_line_or_avoided(tmp_path: Path) -> None:
    """rcl refuses to start (a traceback) where it cannot make its log folder. A ``HOME``
    whose ``.ros/log`` cannot be made is treated as no ``HOME``: the logs go to the temporary
    folder. A ``ROS_LOG_DIR`` or ``ROS_HOME`` the user set to such a place is refused in one
    line (exit 3). (A folder under a file stands for an unwritable one: root writes through
    permission bits.)"""
    from xy_graph.core.environment import check_ros_environment, ensure_ros_environment

    blocker = tmp_path / "a_file"
    blocker.write_text("")
    env = ensure_ros_environment({"HOME": str(blocker)})
    assert env["ROS_LOG_DIR"].endswith("xyc_ros_log")
    assert ensure_ros_environment({"HOME": str(tmp_path)}).get("ROS_LOG_DIR") is None
    for name in ("ROS_LOG_DIR", "ROS_HOME"):
        with pytest.raises(InputError, match=f"{name} .*cannot be made or written"):
            check_ros_environment({name: str(blocker / "logs")})
        check_ros_environment({name: str(tmp_path / "new" / "logs")})  # (can be made)
    check_ros_environment({"ROS_LOG_DIR": str(tmp_path), "ROS_HOME": str(blocker)})


def test_the_project_names_its_fast_dds_profiles_unless_the_user_did() -> None:
    """The project's profiles file (the run-end markers' heartbeat, so that a node's last
    wait for their acknowledgement takes milliseconds, not its bound) is set where no
    profiles file is named; one the user named, under either of Fast DDS's names, stays."""
    import xml.etree.ElementTree as ET

    from xy_graph.core.environment import PROFILES, ensure_ros_environment
    from xy_interfaces_py import contract

    env = ensure_ros_environment({"HOME": "/nonexistent"})
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == PROFILES
    spaces = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    (writer,) = ET.parse(PROFILES).getroot().findall("f:profiles/f:publisher", spaces)
    assert writer.get("profile_name") == contract.RUN_END  # (the topic's name, unmangled)
    period = writer.find("f:times/f:heartbeatPeriod", spaces)
    assert period is not None and 0 < int(period.find("f:nanosec", spaces).text) < 1e8
    for name in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"):
        mine = ensure_ros_environment({"HOME": "/nonexistent", name: "/etc/mine.xml"})
        assert mine[name] == "/etc/mine.xml"
        assert mine.get("FASTRTPS_DEFAULT_PROFILES_FILE", "/etc/mine.xml") == "/etc/mine.xml"


@pytest.mark.slow
def test_the_environment_through_the_real_entry_points(tmp_path: Path) -> None:
    """A log folder that cannot be made: ``xyc topic list``, ``xyc graph`` and a node script
    say so in one line (exit 3) instead of rcl's traceback; an unusable ``HOME`` does not
    stop them (``topic list`` runs, exit 0)."""
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    base = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": "0",
            "AMENT_PREFIX_PATH": sys.prefix}
    base.pop("ROS_LOG_DIR", None)
    base.pop("ROS_HOME", None)
    bad = {**base, "ROS_LOG_DIR": str(blocker / "log")}
    for argv in ([str(VENV_BIN / "xyc"), "topic", "list", "--wait", "0.1"],
                 [str(VENV_BIN / "xyc"), "graph", "--bag", str(tmp_path / "bag")],
                 ["bash", str(ROOT / "scripts" / "plant_node.sh")]):
        done = subprocess.run(argv, capture_output=True, text=True, timeout=60, env=bad)
        lines = done.stderr.strip().splitlines()
        assert done.returncode == 3 and len(lines) == 1, (argv, done.stderr)
        assert "ROS_LOG_DIR" in lines[0] and "cannot be made or written" in lines[0]
    # an unusable HOME and an unusable TMPDIR: the logs go to the first writable temporary
    # folder (Python's tempfile skips one it cannot write)
    done = subprocess.run([str(VENV_BIN / "xyc"), "topic", "list", "--wait", "0.1"],
                          capture_output=True, text=True, timeout=60,
                          env={**base, "HOME": str(blocker), "TMPDIR": str(blocker / "t")})
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr


@pytest.mark.slow
def test_a_read_only_working_directory(tmp_path: Path) -> None:
    """What would be written in a read-only working directory (a default bag, ``--json``)
    is refused in one line: exit 5 for the bag, 3 for the file. (A read-only tmpfs: root
    writes through permission bits.)"""
    folder = tmp_path / "ro"
    folder.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=1m", "tmpfs",
                              str(folder)], capture_output=True, text=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a read-only tmpfs here: {mounted.stderr.strip()}")
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
           "AMENT_PREFIX_PATH": sys.prefix}
    short = ["--duration", "0.01", "--set", "experiment.window_start_s=0"]
    try:
        for argv, code, words in (
                ([str(VENV_BIN / "xyc"), "graph", "--single-process", *short], 5,
                 "cannot create bag runs/"),
                ([str(VENV_BIN / "xyc"), "sim", *short, "--json", "m.json"], 3,
                 "cannot write m.json")):
            done = subprocess.run(argv, capture_output=True, text=True, timeout=120,
                                  env=env, cwd=folder)
            lines = done.stderr.strip().splitlines()
            assert done.returncode == code and len(lines) == 1, (argv, done.stderr)
            assert words in lines[0], (argv, done.stderr)
    finally:
        subprocess.run(["umount", str(folder)], capture_output=True)
