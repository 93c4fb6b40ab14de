"""The examples in ``examples/`` and the Python one-liners of the README run as written (short
variants where an example takes a duration), and print what the API gives."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

import xy_contour_control as xyc

from .conftest import free_domain, release_domain
from .tools.stops import env_for

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def _run(*argv: str, env: dict[str, str] | None = None, timeout: float = 240.0
         ) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, *argv], capture_output=True, text=True, cwd=ROOT,
                          env=env, timeout=timeout)


def test_every_example_is_run_here() -> None:
    tested = set(re.findall(r'EXAMPLES / "(\w+\.py)"', Path(__file__).read_text()))
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_table3_example() -> None:
    done = _run(str(EXAMPLES / "table3.py"), "--duration", "0.05")
    assert done.returncode == 0, done.stderr
    table = xyc.table3(duration=0.05, overrides={"experiment.window_start_s": 0.0125})
    lines = done.stdout.splitlines()
    for _, row in table.iterrows():
        shown = [line.split() for line in lines if line.split()[:2] == [row["controller"],
                                                                         row["case"]]]
        assert shown and shown[0][-1] == f"{row['eps_true_rms_um']:.3f}"


def test_robustness_sweep_example(tmp_path: Path) -> None:
    done = _run(str(EXAMPLES / "robustness_sweep.py"), "--out", str(tmp_path), "--points",
                "3", "--duration", "0.05")
    assert done.returncode == 0, done.stderr
    assert "'ok': 6" in done.stdout
    assert (tmp_path / "robustness_y_mass.png").stat().st_size > 10_000


def test_contour_estimates_example() -> None:
    done = _run(str(EXAMPLES / "contour_estimates.py"), "--duration", "0.05", "--markdown",
                "--workers", "1")
    assert done.returncode == 0, done.stderr
    rows = [line for line in done.stdout.splitlines() if line.startswith("| ") and
            "plant" not in line and "---" not in line]
    assert len(rows) == 3 * 3 * 2  # controllers x cases x plants
    # M1 has no coupling: the estimate changes its estimated error, not its true one
    m1 = [r.split(" | ") for r in rows if "| M1 |" in r]
    assert all(r[6] == r[7] == r[8] for r in m1)


@pytest.mark.slow
def test_tune_then_graph_example(tmp_path: Path) -> None:
    domain = free_domain()
    try:
        done = _run(str(EXAMPLES / "tune_then_graph.py"), "--bag", str(tmp_path / "bag"),
                    "--budget", "5", "--duration", "0.1", "--domain-id", str(domain),
                    env=env_for(domain))
    finally:
        release_domain(domain)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "graph == offline, bit for bit" in done.stdout
    assert (tmp_path / "bag" / "metadata.yaml").exists()


@pytest.mark.slow
def test_score_and_compare_example(tmp_path: Path) -> None:
    domain = free_domain()
    try:
        done = _run(str(EXAMPLES / "score_and_compare.py"), "--record", str(tmp_path),
                    "--duration", "0.1", "--domain-id", str(domain), env=env_for(domain))
    finally:
        release_domain(domain)
    assert done.returncode == 0, done.stderr[-3000:]
    table = xyc.compare([tmp_path / "M2", tmp_path / "M3"])
    assert list(table["status"]) == ["complete", "complete"]
    best = table.loc[table["eps_true_rms_um"].idxmin()]
    assert f"smallest true contour error: {best['controller']}" in done.stdout


def _readme_lines() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text.split("## From Python", 1)[1].split("\n## ", 1)[0]
    return re.findall(r'^\.venv/bin/python -c "(.+)"$', section, flags=re.M)


def test_the_readme_has_one_liners() -> None:
    assert len(_readme_lines()) >= 5


@pytest.mark.parametrize("code", _readme_lines())
def test_the_readmes_python_lines_run_as_written(code: str) -> None:
    done = _run("-c", code)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.strip() and "Traceback" not in done.stderr
