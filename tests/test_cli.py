"""The command line: results, and one clear line for every user mistake."""

import json
import os
from pathlib import Path

import pytest

from xy_contour_control.tools.cli import main
from xy_contour_control.tools.report import format_table3


def run(capsys, *argv: str) -> tuple[int, str, str]:  # type: ignore[no-untyped-def]
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_sim_writes_metrics_json(tmp_path: Path, capsys) -> None:  # type: ignore
    out = tmp_path / "m.json"
    code, stdout, _ = run(capsys, "sim", "--duration", "0.3", "--controller", "M2",
                          "--set", "experiment.window_start_s=0.1", "--json", str(out))
    assert code == 0 and "M2 case 0 clover" in stdout
    data = json.loads(out.read_text())
    assert data["controller"] == "M2" and data["steps"] == 3000


@pytest.mark.parametrize("argv, exit_code, message", [
    (["--set", "plant.x.mass_kg=.nan"], 2, "plant.x.mass_kg"),
    (["--set", "plant.y.mass_kg=-4"], 2, "plant.y.mass_kg"),
    (["--set", "control.m2.cx=-1"], 2, "control.m2.cx"),
    (["--set", "control.ladrc.x.omega_c_rad_s=0"], 2, "omega_c_rad_s"),
    (["--set", "control.ladrc.y.omega_o_rad_s=50000"], 2, "omega_o"),
    (["--set", "experiment.period_s=0"], 2, "experiment.period_s"),
    (["--set", "plant.x.mas_kg=3"], 2, "did you mean"),
    (["--set", "experiment.controller=M4"], 2, "experiment.controller"),
    (["--duration", "0"], 2, "experiment.duration_s"),
    (["--duration", "0.02"], 2, "window_start_s"),
    (["--duration", "-1"], 2, "experiment.duration_s"),
    (["--config", "/nonexistent/p.yaml"], 3, "cannot read"),
    (["--json", "/nonexistent/dir/m.json"], 3, "does not exist"),
    (["--trace", "/"], 3, "is a directory"),
    (["--set", "novalue"], 3, "NAME=VALUE"),
])
def test_bad_input_one_line(capsys, argv, exit_code, message) -> None:  # type: ignore
    code, _, err = run(capsys, "sim", "--duration", "0.1",
                       "--set", "experiment.window_start_s=0.05", *argv)
    assert code == exit_code
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("xyc: error:") and message in lines[0]
    assert "Traceback" not in err


def test_unwritable_output(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    if os.geteuid() == 0:
        target = Path("/proc/xyc-test.json")  # not writable even for root
    else:
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        target = locked / "m.json"
    code, _, err = run(capsys, "sim", "--duration", "0.1", "--json", str(target),
                       "--set", "experiment.window_start_s=0.05")
    assert code == 3 and "cannot write" in err


def test_unknown_controller_choice_is_refused(capsys) -> None:  # type: ignore
    with pytest.raises(SystemExit) as exc:
        main(["sim", "--controller", "M9"])
    assert exc.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_bad_yaml_file(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "bad.yaml"
    path.write_text("/**:\n  ros__parameters:\n    plant: [\n")
    code, _, err = run(capsys, "sim", "--config", str(path))
    assert code == 3 and "not valid YAML" in err


def test_config_dump_reads_back(tmp_path: Path, capsys) -> None:  # type: ignore
    out = tmp_path / "p.yaml"
    assert run(capsys, "config", "-o", str(out))[0] == 0
    code, stdout, _ = run(capsys, "sim", "--config", str(out), "--duration", "0.1",
                          "--set", "experiment.window_start_s=0")
    assert code == 0


def test_table3_format() -> None:
    rows = []
    for case in "012":
        for i, c in enumerate(("M1", "M2", "M3")):
            v = {"max": 3.0 - i, "rms": 2.0 - 0.5 * i}
            rows.append({"controller": c, "case": case,
                         "contour_error_um": {"estimated": v, "true": v}})
    text = format_table3(rows)
    assert "18.00" in text and "36.1" in text  # paper M1 max and M2 improvement
    assert "33.3" in text  # ours: (3 - 2) / 3


@pytest.mark.parametrize("argv, words", [
    (["graph", "--duration", "1e9"], "GB free; shorten it"),
    (["sim", "--duration", "0.3", "--trace", "/dev/full"], "cannot write /dev/full"),
])
def test_resources_are_refused_in_one_line(argv: list[str], words: str, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(argv) == 3
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if line.startswith("xyc: error:")]
    assert len(errors) == 1 and words in errors[0] and "Traceback" not in err


def bad_bag(kind: str, tmp_path: Path) -> tuple[Path, str]:
    """A bag path that cannot take a bag, and the words of its refusal."""
    afile = tmp_path / "afile"
    afile.write_text("x")
    if kind == "dangling-symlink":
        (tmp_path / "link").symlink_to(tmp_path / "nowhere")
        return tmp_path / "link", "a symlink to"
    if kind == "existing":
        (tmp_path / "there").mkdir()
        return tmp_path / "there", "exists already"
    if kind == "under-a-file":
        return afile / "sub", "is not a directory"
    if kind == "deep-under-a-file":
        return afile / "a" / "b", "cannot create bag"
    return Path("/proc/xyc_bag"), "cannot create bag /proc/xyc_bag"  # refused even to root


BAD_BAGS = ["dangling-symlink", "existing", "under-a-file", "deep-under-a-file",
            "unwritable"]


@pytest.mark.parametrize("kind", BAD_BAGS)
def test_a_bag_path_that_cannot_take_a_bag_is_one_line_exit_5(tmp_path, capsys,  # type: ignore[no-untyped-def]
                                                               kind: str) -> None:
    bag, words = bad_bag(kind, tmp_path)
    assert main(["graph", "--duration", "0.3", "--bag", str(bag)]) == 5
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0] and err[0].startswith("xyc: error:"), err


@pytest.mark.slow
@pytest.mark.parametrize("kind", BAD_BAGS)
def test_a_recorder_started_alone_refuses_a_bad_bag_path_in_one_line(tmp_path: Path,
                                                                     domain_id: int,
                                                                     kind: str) -> None:
    """The recorder on its own (``ros2 run xy_contour_control recorder -p bag.path:=...``):
    its configure fails, one line, exit 5, nothing else printed."""
    import os
    import subprocess
    import sys

    bag, words = bad_bag(kind, tmp_path)
    done = subprocess.run(
        [sys.executable, "-m", "xy_contour_control.ros.recorder_node", "--ros-args", "-p",
         f"bag.path:={bag}"], capture_output=True, text=True, timeout=120,
        env={**os.environ, "ROS_DOMAIN_ID": str(domain_id),
             "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
    assert done.returncode == 5, done.stderr
    err = done.stderr.strip().splitlines()
    assert len(err) == 1 and words in err[0] and err[0].startswith("recorder: error:"), err


def test_a_tripped_graph_says_where_its_metrics_are(tmp_path: Path, capfd,  # type: ignore
                                                    domain_id: int) -> None:
    """A graph run that a limit trips exits 4 with the trip's line, writes the metrics of what
    it ran to ``--json`` and names the command that scores its bag (which holds every step up
    to the trip)."""
    bag, out = tmp_path / "bag", tmp_path / "m.json"
    code = main(["graph", "--single-process", "--duration", "0.05", "--domain-id",
                 str(domain_id), "--set", "limits.contour_error_m=2e-7", "--set",
                 "experiment.window_start_s=0.01", "--bag", str(bag), "--json", str(out)])
    err = capfd.readouterr().err
    assert code == 4
    assert "contour error" in err and f"xyc score {bag}" in err
    data = json.loads(out.read_text())  # --json: the tripped run's metrics
    assert data["status"] == "tripped" and "contour error" in data["reason"]
    assert 0 < data["steps_scored"] < data["steps_expected"]
    code = main(["score", str(bag)])
    assert code == 6 and "status: tripped" in capfd.readouterr().out  # (6: incomplete run)
