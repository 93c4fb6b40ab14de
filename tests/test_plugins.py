"""A controller kind from outside the package (``examples/controller_plugin``, installed the
way a user installs it, into a folder of its own): ``xyc``, the nodes and the API pick it up
by its entry point, without a file of the package edited; both engines give the same bits,
the graph equals ``xyc sim``, a sweep and a tune run it, the gate refuses it unless asked."""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import free_domain, release_domain
from .tools.stops import env_for

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = ROOT / "examples" / "controller_plugin"
SHORT = ["--duration", "0.1", "--set", "experiment.window_start_s=0.02"]
OPEN = ["--set", "experiment.stability_gate=false"]


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The example plug-in, installed with pip into a folder of its own (as a user would
    install it; the tests put the folder on PYTHONPATH)."""
    target = tmp_path_factory.mktemp("plugin")
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                    "--no-build-isolation", "--target", str(target), str(PLUGIN)],
                   check=True, capture_output=True, timeout=240)
    return target


def _env(installed: Path | None, base: dict[str, str] | None = None) -> dict[str, str]:
    env = dict(base or os.environ)
    if installed is not None:
        env["PYTHONPATH"] = f"{installed}:{env.get('PYTHONPATH', '')}"
    return env


def _xyc(installed: Path | None, *argv: str, env: dict[str, str] | None = None,
         cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "xy_contour_control.tools.cli", *argv],
                          capture_output=True, text=True, timeout=300, cwd=cwd,
                          env=_env(installed, env))


@pytest.mark.slow  # (each kind's loop compiled: about 10 s the first time)
@pytest.mark.parametrize("name", ["PD", "PDC"])  # (PDC: its own coupling law too)
def test_both_engines_run_the_plugin_to_the_same_bits(installed: Path, tmp_path: Path,
                                                      name: str) -> None:
    out = {}
    for engine in ("fast", "reference"):
        done = _xyc(installed, "sim", "--controller", name, "--case", "2", *SHORT, *OPEN,
                    "--set", "disturbance.case2_time_s=0.05", "--set",
                    "experiment.coupling_delay_steps=2", "--engine", engine, "--json",
                    str(tmp_path / f"{engine}.json"), "--trace", str(tmp_path / f"{engine}.csv"))
        assert done.returncode == 0, done.stderr
        out[engine] = json.loads((tmp_path / f"{engine}.json").read_text())
    assert out["fast"] == out["reference"] and out["fast"]["controller"] == name
    assert (tmp_path / "fast.csv").read_bytes() == (tmp_path / "reference.csv").read_bytes()


def test_the_gate_refuses_a_kind_without_a_model_unless_asked(installed: Path) -> None:
    done = _xyc(installed, "sim", "--controller", "PD", *SHORT)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "xyc: error: parameter 'experiment.controller': expected a controller with a CEAM "
        "loop model for the stability gate (or --set experiment.stability_gate=false to run "
        "it unjudged), got 'PD'"]
    ceam = _xyc(installed, "ceam", "--controller", "PD")
    assert ceam.returncode == 3 and "PD has no CEAM loop model" in ceam.stderr
    assert "Traceback" not in ceam.stderr
    every = _xyc(installed, "ceam")  # (all: the kinds CEAM can analyse)
    assert every.returncode == 0 and "CEAM of M3" in every.stdout and "PD" not in every.stdout


def test_without_the_plugin_the_name_is_unknown_and_its_parameters_too() -> None:
    done = _xyc(None, "sim", "--controller", "PD", *SHORT)
    assert done.returncode != 0 and "invalid choice: 'PD'" in done.stderr


def test_its_parameters_are_the_params_files_and_its_gains_are_writable(
        installed: Path) -> None:
    code = ("from xy_interfaces_py.config import PARAMETERS, RUNTIME_WRITABLE\n"
            "from xy_contour_control.core.experiment import load_experiment, owned_gains\n"
            "c = load_experiment(None, {'experiment.controller': 'PD', "
            "'experiment.stability_gate': False})\n"
            "print(sorted(owned_gains(c, 'x')), sorted(owned_gains(c, 'coupling')))\n"
            "c = load_experiment(None, {'experiment.controller': 'PDC', "
            "'experiment.stability_gate': False})\n"
            "print(sorted(owned_gains(c, 'coupling')))\n"
            "print(PARAMETERS['control.pd.x.zeta'].default)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=_env(installed), timeout=120)
    assert done.returncode == 0, done.stderr
    own, own_coupling, default = done.stdout.splitlines()
    assert own_coupling == "['control.pdc.ca', 'control.pdc.cv']"
    assert own == ("['control.pd.x.omega_n_rad_s', 'control.pd.x.zeta'] "
                   "['control.m2.cc', 'control.m2.cx', 'control.m2.cy']")
    assert default == "1.0"
    config = _xyc(installed, "config")
    assert "omega_n_rad_s: 500.0  # PD X: natural frequency" in config.stdout


@pytest.mark.slow  # (the batch loop with the plug-in's law compiled: about 10 s the first time)
def test_a_sweep_and_a_tune_run_the_plugin(installed: Path, tmp_path: Path) -> None:
    out = tmp_path / "s.json"
    done = _xyc(installed, "sweep", "--controller", "PD,M2,PDC", *SHORT, *OPEN, "--vary",
                "control.pd.x.omega_n_rad_s=300:600:3", "--workers", "1", "--json", str(out))
    assert done.returncode == 0, done.stderr
    points = json.loads(out.read_text())["points"]
    assert [p["variant"] for p in points] == ["PD"] * 3 + ["M2"] * 3 + ["PDC"] * 3
    assert all(p["status"] == "ok" for p in points)
    pd_rms = [p["metrics"]["contour_error_um"]["true"]["rms"] for p in points[:3]]
    assert len(set(pd_rms)) == 3  # (the varied gain reaches the kernel)
    replay = _xyc(installed, *shlex.split(points[1]["command"])[1:], "--json",
                  str(tmp_path / "one.json"))
    assert replay.returncode == 0, replay.stderr
    assert json.loads((tmp_path / "one.json").read_text()) == points[1]["metrics"]
    tuned = _xyc(installed, "tune", "--controller", "PD", "--case", "0", *SHORT, *OPEN,
                 "--generations", "1", "--population", "2", "--workers", "1", "-o",
                 str(tmp_path / "pd.yaml"), "--json", str(tmp_path / "t.json"))
    assert tuned.returncode == 0, tuned.stderr
    doc = json.loads((tmp_path / "t.json").read_text())
    assert set(doc["knobs"]) == {"omega_n [rad/s]", "zeta"}
    assert doc["objective_value"] <= doc["start_objective_value"]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["PD", "PDC"])
def test_the_graph_runs_the_plugin_to_xyc_sims_bits(installed: Path, tmp_path: Path,
                                                    name: str) -> None:
    domain = free_domain()
    try:
        done = _xyc(installed, "graph", "--controller", name, "--case", "1", *SHORT, *OPEN,
                    "--bag", str(tmp_path / "bag"), "--domain-id", str(domain),
                    "--compare-offline", env=env_for(domain))
    finally:
        release_domain(domain)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "equals xyc sim's, every sample of every signal" in done.stdout
