"""Refusals before anything runs: a node started with bad parameters or an unreadable
params file, a bag nobody may create, the executables where ``ros2 run`` looks. These start
processes (the slow tier) but hold no deadline a second test beside them could break, so they
share the two workers with the rest of the suite (not marked ``alone``). Every wait has a
hard deadline, so a hang fails the test."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from xy_graph.ros.launcher import executable
from xy_interfaces_py.topology import GRAPH

from .tools.stops import DEADLINE_S, VENV_BIN, env_for

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("package, name", sorted({(n.package, n.executable) for n in GRAPH}))
def test_executables_are_where_ros2_run_looks(package: str, name: str) -> None:
    from ament_index_python.packages import get_package_prefix

    path = executable(package, name)
    assert path == Path(get_package_prefix(package)) / "lib" / package / name
    assert os.access(path, os.X_OK)


BAD_PARAMETERS = [
    (["-p", "plant.x.mass_kg:=-1.0"], "plant.x.mass_kg"),
    (["-p", "plant.x.mas_kg:=1.0"], "plant.x.mas_kg"),
    (["-p", "control.ladrc.x.omega_o_rad_s:=50000.0"], "omega_o"),
    (["-p", "experiment.period_s:=1.0000005e-4"], "'experiment.period_s': expected a whole "
                                                  "number of nanoseconds"),
    (["-p", "plant.y.static_n:=0.5"], "'plant.y.static_n': expected >= coulomb_n"),
]
#: The CEAM gate needs the control package: the control nodes run it, the plant cannot.
UNSTABLE = (["-p", "experiment.controller:=M2", "-p", "control.m2.cx:=20000.0", "-p",
             "control.m2.cy:=20000.0"], "Routh table unstable")


@pytest.mark.parametrize("package, name, args, message", [
    *(("xy_contour_control", "axis_node", *case) for case in (*BAD_PARAMETERS, UNSTABLE)),
    *(("xy_plant_sim", "plant_node", *case) for case in BAD_PARAMETERS)])
def test_a_node_refuses_bad_parameters_in_one_line(domain_id: int, package: str, name: str,
                                                   args: list[str], message: str) -> None:
    """Every node loads its parameters with the rules xyc sim applies, in one line."""
    exe = executable(package, name)
    done = subprocess.run([str(exe), "--ros-args", *args], env=env_for(domain_id),
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in done.stderr


def test_colcon_build_installs_where_ros2_run_looks(tmp_path: Path, domain_id: int) -> None:
    """``colcon build`` of ros2_ws/ (as on a full ROS install) puts every executable in
    install/<pkg>/lib/<pkg>/, and the installed node runs."""
    colcon = VENV_BIN / "colcon"
    if not colcon.exists():
        pytest.skip("colcon is not installed (requirements-dev.txt installs it)")
    install = tmp_path / "install"
    done = subprocess.run(
        [str(colcon), "--log-base", str(tmp_path / "log"), "build", "--build-base",
         str(tmp_path / "build"), "--install-base", str(install)],
        cwd=ROOT / "ros2_ws", env=env_for(domain_id), capture_output=True, text=True,
        timeout=300)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    for node in GRAPH:
        lib = install / node.package / "lib" / node.package
        assert os.access(lib / node.executable, os.X_OK), node.name
    env = env_for(domain_id)
    env["PYTHONPATH"] = os.pathsep.join(
        str(p) for p in sorted(install.glob("*/lib/python3*/site-packages")))
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(
        [*(str(install / p) for p in ("xy_interfaces_py", "xy_graph", "xy_plant_sim",
                                      "xy_contour_control")), sys.prefix])
    run = subprocess.run([sys.executable, str(install / "xy_contour_control" / "lib" /
                                              "xy_contour_control" / "axis_node"),
                          "--ros-args", "-p", "plant.x.mass_kg:=-1.0"],
                         env=env, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and "plant.x.mass_kg" in run.stderr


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
