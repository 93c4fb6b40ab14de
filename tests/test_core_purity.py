"""The core imports no rclpy: every core module imports with rclpy blocked."""

import subprocess
import sys

CORE_MODULES = [
    "xy_interfaces_py.errors", "xy_interfaces_py.parameters", "xy_interfaces_py.checks",
    "xy_interfaces_py.experiment", "xy_interfaces_py.contract",
    "xy_plant_sim.pmlsm", "xy_plant_sim.disturbance", "xy_plant_sim.plant",
    "xy_contour_control.trajectory", "xy_contour_control.contour",
    "xy_contour_control.tuning", "xy_contour_control.cascade", "xy_contour_control.ladrc",
    "xy_contour_control.coupling", "xy_contour_control.metrics", "xy_contour_control.config",
    "xy_contour_control.simulator", "xy_contour_control.cli",
]


def test_core_modules_import_without_rclpy() -> None:
    code = ("import sys\n"
            "for name in ('rclpy', 'rclpy.node'):\n"
            "    sys.modules[name] = None\n"
            f"for module in {CORE_MODULES!r}:\n"
            "    __import__(module)\n"
            "assert not any(m.startswith('rclpy') and sys.modules[m] is not None\n"
            "               for m in sys.modules)\n"
            "print('ok')\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"


def test_blocking_works() -> None:
    """The blocking trick itself makes an rclpy import fail (so the test above can fail)."""
    code = "import sys\nsys.modules['rclpy'] = None\nimport rclpy\n"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode != 0 and "rclpy halted" in done.stderr
