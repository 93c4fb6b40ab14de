"""What a ROS 2 user's tools meet: the launch file, the rosdep keys, ``xyc param``, ``xyc node
list`` and ``xyc topic hz``."""

from __future__ import annotations

import os
import signal
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

from xy_interfaces_py.topology import GRAPH

ROOT = Path(__file__).resolve().parent.parent
LAUNCH = ROOT / "src" / "xy_contour_control" / "launch" / "graph.launch.xml"


def test_the_launch_file_starts_the_topologys_graph() -> None:
    """Every node of the one topology table, in its order, with its package, executable,
    name and own parameters (string values quoted, as the scripts quote them), each with the
    params file and the run's id."""
    root = ET.parse(LAUNCH).getroot()
    nodes = root.findall("node")
    assert [(n.get("pkg"), n.get("exec"), n.get("name")) for n in nodes] == [
        (g.package, g.executable, g.name) for g in GRAPH]
    for node, spec in zip(nodes, GRAPH):
        params = node.findall("param")
        assert params[0].get("from") == "$(var params_file)"
        given = {p.get("name"): p.get("value") for p in params if p.get("name")}
        assert given.pop("graph.run_id") == "'$(var run_id)'"
        if spec.name == "recorder":
            given.pop("bag.path"), given.pop("graph.live_view_port")
        assert given == {k: f"'{v}'" for k, v in spec.parameters}, spec.name
    args = {a.get("name") for a in root.findall("arg")}
    assert args == {"params_file", "bag", "run_id", "live_view_port"}


def test_the_rosdep_keys_name_the_pinned_versions_and_cover_the_package_xml() -> None:
    keys = yaml.safe_load((ROOT / "rosdep" / "xy_contour.yaml").read_text())
    pins = dict(line.split("==", 1) for line in (ROOT / "requirements.txt").read_text()
                .splitlines() if "==" in line and not line.startswith("#"))
    for key, rule in keys.items():
        for package in rule["ubuntu"]["pip"]["packages"]:
            name, version = package.split("==")
            assert pins[name] == version, key
    package = ET.parse(ROOT / "src" / "xy_contour_control" / "package.xml").getroot()
    depends = {d.text for d in package.findall("exec_depend")}
    ours = {"python3-numba", "python3-mcap", "python3-mcap-ros2-support", "python3-rosbags",
            "python3-foxglove-sdk", "python3-xarray"}
    assert ours <= depends and set(keys) == ours


def _ours(stderr: str) -> list[str]:
    """The lines of a run's stderr but Fast DDS's own log: with the plant stopped (SIGSTOP),
    Fast DDS in a newcomer's process may report that it could not take over the stopped
    process's shared-memory port (`[RTPS_TRANSPORT_SHM Error] Failed init_port ...`), on
    stderr (the project's profiles file sends Fast DDS's log there, not to stdout)."""
    return [line for line in stderr.splitlines() if "RTPS_TRANSPORT_SHM" not in line]


def _xyc(domain_id: int, *args: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    from .tools.stops import VENV_BIN, env_for

    return subprocess.run([str(VENV_BIN / "xyc"), *args], env=env_for(domain_id),
                          capture_output=True, text=True, timeout=timeout)


def _xyc_all(domain_id: int, calls: dict[str, tuple[str, ...]]
             ) -> dict[str, subprocess.CompletedProcess[str]]:
    """Every call of ``calls`` at once, each within 60 s."""
    from .tools.stops import VENV_BIN, env_for

    procs = {name: subprocess.Popen([str(VENV_BIN / "xyc"), *args], env=env_for(domain_id),
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for name, args in calls.items()}
    done = {}
    try:
        for name, proc in procs.items():
            out, err = proc.communicate(timeout=60.0)
            done[name] = subprocess.CompletedProcess(proc.args, proc.returncode, out, err)
    finally:
        for proc in procs.values():
            proc.kill()
    return done


@pytest.mark.slow
@pytest.mark.alone
def test_param_node_and_hz_on_a_live_run(tmp_path: Path, domain_id: int) -> None:
    """`xyc node list`, `xyc param list|get|set|dump` and `xyc topic hz` on a live M2 run,
    the plant held (SIGSTOP, under a watchdog longer than the calls take) from 900 steps of
    3,000 so that the run is still going for every call: a change the node accepts is
    applied and recorded (the bag equals the offline run with it at its step); an unstable
    one is refused with the CEAM reason (exit 2), as are a read-only parameter and a gain
    another node owns; a missing node, a missing parameter and a wrong type are one line,
    exit 3; the dump is a params file the nodes accept, with the change in it."""
    from xy_contour_control.tools.bag_reader import read_bag
    from xy_contour_control.tools.rebuild import rebuild
    from xy_interfaces_py.config import load_config
    from xy_interfaces_py.parameters import read_params_file

    from .tools.stops import m2_run_held

    bag = tmp_path / "bag"
    graph, plant = m2_run_held(bag, domain_id)
    try:
        got = _xyc(domain_id, "param", "get", "axis_x", "control.cascade.x.position_kt")
        accepted = _xyc(domain_id, "param", "set", "/axis_x", "control.cascade.x.position_kt",
                        "0.3")
        # (the rest at once, after the change: each waits on its own discovery, not on the
        # others; none of them changes anything)
        calls = {"nodes": ("node", "list", "--wait", "5"),
                 "listed": ("param", "list", "/axis_x"),
                 "unstable": ("param", "set", "/coupling_node", "control.m2.cx", "20000.0"),
                 "read_only": ("param", "set", "/axis_x", "plant.x.mass_kg", "30.0"),
                 "not_owned": ("param", "set", "/axis_x", "control.m2.cx", "300.0"),
                 "wrong_type": ("param", "set", "/coupling_node", "control.m2.cx", "abc"),
                 "no_param": ("param", "get", "/axis_x", "control.nothing"),
                 "no_node": ("param", "get", "/axis_z", "axis", "--timeout", "1"),
                 "dump": ("param", "dump", "/axis_x", "-o", str(tmp_path / "dump.yaml")),
                 "hz": ("topic", "hz", "/diagnostics", "--window", "3", "--count", "2"),
                 "no_topic": ("topic", "hz", "/xy/nothing", "--timeout", "1")}
        done = _xyc_all(domain_id, calls)
    finally:
        os.kill(plant, signal.SIGCONT)
    code = graph.wait()
    assert code == 0, graph.stderr
    nodes, listed = done["nodes"], done["listed"]
    names = set(nodes.stdout.split())
    # (the plant is stopped: nothing of its process answers a newcomer's discovery)
    assert {f"/{n.name}" for n in GRAPH if n.name != "plant"} <= names, nodes.stdout
    assert "  control.cascade.x.position_kt" in listed.stdout.splitlines(), listed.stderr
    assert got.stdout == "Double value is: 0.25\n", got.stdout + got.stderr
    assert (accepted.returncode, accepted.stdout) == (0, "Set parameter successful\n"), \
        accepted.stderr
    for name, code_, words in (("unstable", 2, "Routh table unstable"),
                               ("read_only", 2, "read-only"),
                               ("not_owned", 2, "one of the gains axis_x may change"),
                               ("wrong_type", 3, "is a double parameter"),
                               ("no_param", 3, "has no parameter control.nothing"),
                               ("no_node", 3, "no node /axis_z"),
                               ("no_topic", 3, "no publisher of /xy/nothing")):
        refused = done[name]
        assert refused.returncode == code_, (words, refused.returncode, refused.stderr)
        lines = _ours(refused.stderr)
        assert len(lines) == 1 and words in lines[0], refused.stderr
    dump, hz = done["dump"], done["hz"]
    assert dump.returncode == 0, dump.stderr
    assert hz.returncode == 0 and "average rate: " in hz.stdout, hz.stdout + hz.stderr
    dumped = read_params_file(tmp_path / "dump.yaml")
    assert dumped["control.cascade.x.position_kt"] == 0.3
    load_config(None, dumped)  # (the nodes' own checks accept it)
    assert "offline comparison: the bag's trace equals" in (graph.proc.stdout.read()
                                                            if graph.proc.stdout else "")
    changes = rebuild(read_bag(bag)).changes
    assert [(c.node, c.values) for c in changes] == [
        ("axis_x", {"control.cascade.x.position_kt": "0.3"})]
    assert changes[0].step >= 900


@pytest.mark.parametrize("argv, words", [
    (["param", "get", "/axis_q", "axis"], "no node /axis_q with parameter services"),
    (["param", "set", "/axis_q", "axis", "x"], "no node /axis_q with parameter services"),
    (["param", "dump", "axis_q"], "no node /axis_q with parameter services"),
    (["topic", "hz", "/xy/nothing"], "no publisher of /xy/nothing found within 0.3 s"),
])
def test_a_live_verb_on_nothing_is_one_line_and_exit_3(argv: list[str], words: str,
                                                       capsys: pytest.CaptureFixture[str],
                                                       monkeypatch: pytest.MonkeyPatch,
                                                       domain_id: int) -> None:
    from xy_contour_control.tools import cli

    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    assert cli.main([*argv, "--timeout", "0.3"]) == 3
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and words in err, err


@pytest.mark.parametrize("argv", [["param", "get", "/a", "b", "--timeout", "0"],
                                  ["topic", "hz", "/a", "--window", "nan"],
                                  ["topic", "hz", "/a", "--count", "0"],
                                  ["node", "list", "--wait", "-1"]])
def test_bad_numbers_of_the_live_verbs_are_one_line_and_exit_3(
        argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    from xy_contour_control.tools import cli

    assert cli.main(argv) == 3
    assert len(capsys.readouterr().err.splitlines()) == 1


def test_param_set_without_a_value_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    from xy_contour_control.tools import cli

    with pytest.raises(SystemExit) as usage:
        cli.main(["param", "set", "/axis_x", "control.m2.cx"])
    assert usage.value.code == 2 and len(capsys.readouterr().err.splitlines()) == 1
