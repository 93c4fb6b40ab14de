"""The floor plan holds: the pure core imports no ROS, and every layer imports only from below.

Layers, bottom up (the folders say which a module is in):

0. core: ``xy_interfaces_py`` (all but ``ros/``), ``xy_graph/core``, ``xy_plant_sim/core``,
   ``xy_contour_control/core``; no rclpy, no ROS message package;
1. ros: the ``ros/`` folders of the four packages;
2. tools: ``xy_contour_control/tools``, and the package ``xy_contour_control`` itself, whose
   ``__init__`` is the face of the Python API in ``tools/api.py`` (its names loaded when first
   used, so that a node's import does not load the tools: the last test here checks it).

Among the packages, ``xy_interfaces_py`` < ``xy_graph`` < ``xy_plant_sim`` <
``xy_contour_control``: the runtime imports only the contract, the node packages the runtime. Every
module below ``src/`` is walked, so a new module is covered without editing a list; imports
inside functions count as much as those at the top.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGES = ("xy_interfaces_py", "xy_graph", "xy_plant_sim", "xy_contour_control")
LAYERS = ("core", "ros", "tools")
#: Top-level modules that are the ROS middleware or its messages.
ROS_MODULES = {"rclpy", "rosgraph_msgs", "sensor_msgs", "std_msgs", "trajectory_msgs",
               "diagnostic_msgs", "builtin_interfaces", "rcl_interfaces", "rosidl_runtime_py",
               "rmw", "rosbag2_py", "ament_index_python"}


def modules() -> dict[str, Path]:
    """Every module of the four packages by dotted name."""
    out = {}
    for package in PACKAGES:
        root = SRC / package
        for path in sorted((root / package).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def place(module: str) -> tuple[int, int]:
    """``(layer, package)`` ranks of a first-party module."""
    parts = module.split(".")
    if module == "xy_contour_control":  # (the API's face)
        return LAYERS.index("tools"), PACKAGES.index(module)
    layer = LAYERS.index(parts[1]) if len(parts) > 1 and parts[1] in LAYERS else 0
    return layer, PACKAGES.index(parts[0])


def imports(module: str, path: Path) -> list[str]:
    """Every module ``module`` imports (absolute names; relative imports resolved)."""
    tree = ast.parse(path.read_text(), str(path))
    is_package = path.name == "__init__.py"
    base = module.split(".") if is_package else module.split(".")[:-1]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                anchor = base[:len(base) - node.level + 1]
                target = ".".join(anchor + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            out.append(target)
            # `from . import contract` imports a module too
            out += [f"{target}.{alias.name}" for alias in node.names
                    if f"{target}.{alias.name}" in ALL]
    return out


ALL = modules()
CORE = sorted(m for m in ALL if place(m)[0] == 0)


def test_the_walk_finds_the_layers() -> None:
    """The walk sees every layer (so that the tests below can fail)."""
    assert {place(m)[0] for m in ALL} == {0, 1, 2}
    assert "xy_contour_control.core.ladrc" in CORE and "xy_interfaces_py.config" in CORE
    assert "xy_plant_sim.ros.plant_node" not in CORE and "xy_graph.core.domains" in CORE
    runtime = "xy_graph.ros.node"
    assert "rclpy" in {i.split(".")[0] for i in imports(runtime, ALL[runtime])}


@pytest.mark.parametrize("module", CORE)
def test_core_module_imports_no_ros(module: str) -> None:
    ros = sorted({i for i in imports(module, ALL[module]) if i.split(".")[0] in ROS_MODULES})
    assert not ros, f"{module} (core) imports {ros}"


@pytest.mark.parametrize("module", sorted(ALL))
def test_imports_only_from_the_layers_below(module: str) -> None:
    layer, package = place(module)
    for target in imports(module, ALL[module]):
        if target.split(".")[0] not in PACKAGES:
            continue
        t_layer, t_package = place(target)
        assert t_layer <= layer, f"{module} ({LAYERS[layer]}) imports {target} " \
                                 f"({LAYERS[t_layer]}): a higher layer"
        if t_layer == layer:
            assert t_package <= package, f"{module} imports {target}: a package above it"


def test_core_modules_import_without_rclpy() -> None:
    """And at run time: every core module imports with rclpy and the messages blocked."""
    code = ("import sys\n"
            f"for name in {sorted(ROS_MODULES)!r}:\n"
            "    sys.modules[name] = None\n"
            f"for module in {CORE!r}:\n"
            "    __import__(module)\n"
            "print('ok')\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"


def test_blocking_works() -> None:
    """The blocking trick itself makes an rclpy import fail (so the test above can fail)."""
    code = "import sys\nsys.modules['rclpy'] = None\nimport rclpy\n"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode != 0 and "rclpy halted" in done.stderr


def test_a_ros_import_in_a_core_folder_would_be_caught(tmp_path: Path) -> None:
    """The checker on a planted file: a core module importing rclpy, or the ROS shell."""
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    import rclpy.node\n    from ..ros import graph\n")
    found = imports("xy_contour_control.core.bad", bad)
    assert "rclpy.node" in found and "xy_contour_control.ros" in found
    assert place("xy_contour_control.ros") > place("xy_contour_control.core.bad")


def test_the_api_face_loads_the_tools_only_when_asked() -> None:
    """``import xy_contour_control`` (which every node module's import runs) loads no tool;
    the first API name asked for does."""
    code = ("import sys\nimport xy_contour_control as x\n"
            "before = sorted(m for m in sys.modules if m.startswith('xy_contour_control.'))\n"
            "x.simulate\n"
            "print(before, 'xy_contour_control.tools.api' in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[] True"
