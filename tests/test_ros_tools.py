"""What a ROS 2 user's tools meet: the launch file, the rosdep keys, ``xyc param``, ``xyc node
list`` and ``xyc topic hz``."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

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
            "python3-foxglove-sdk"}
    assert ours <= depends and set(keys) == ours
