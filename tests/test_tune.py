"""``xyc tune``: a seeded search that never ends worse than its start and writes a params
file every entry point accepts."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from xy_contour_control.core.experiment import load_experiment
from xy_contour_control.tools.cli import main
from xy_contour_control.tools.tune import INFEASIBLE, KNOBS, Objective, decode, start_vector

SHORT = ["--duration", "0.05", "--set", "experiment.window_start_s=0.01"]


def test_knobs_set_both_axes_and_start_at_the_base() -> None:
    base = load_experiment()
    x = start_vector("M3", base)
    assert x == pytest.approx([550.0, 5.0, 0.5, 151250.0, 1.0])
    params = decode("M3", [600.0, 4.0, 0.3, 1e5, 1.5])
    assert params["control.ladrc.y.omega_c_rad_s"] == 600.0
    assert params["control.ladrc.x.omega_o_rad_s"] == 2400.0
    assert params["control.m3.my"] == 0.3 and params["control.m3.cc"] == 1.5
    assert set(KNOBS) == {"M1", "M2", "M3"}


def test_the_objective_refuses_unstable_and_saturating_gains() -> None:
    base = load_experiment(None, {"experiment.duration_s": 0.05,
                                  "experiment.window_start_s": 0.01,
                                  "experiment.controller": "M2"})
    objective = Objective(dict(base.values), "M2", ("0",))
    assert objective(start_vector("M2", base)) < INFEASIBLE
    assert objective([0.25, 20000.0, 2.0]) == INFEASIBLE  # CEAM: unstable
    saturating = Objective({**base.values, "plant.x.peak_force_n": 150.0,
                            "plant.x.continuous_force_n": 100.0}, "M2", ("0",))
    low = dict(saturating.base)
    low["plant.x.peak_force_n"] = 5.0
    low["plant.x.continuous_force_n"] = 5.0
    assert Objective(low, "M2", ("0",))(start_vector("M2", base)) == INFEASIBLE


@pytest.mark.slow
def test_tune_improves_and_writes_a_params_file_every_entry_point_takes(
        tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    """(capfd, not capsys: rclpy's EventsExecutor needs a real stderr file descriptor.)"""
    out, report = tmp_path / "tuned.yaml", tmp_path / "tune.json"
    assert main(["tune", *SHORT, "--case", "0,2", "--set", "disturbance.case2_time_s=0.02",
                 "--generations", "1", "--population", "2", "--workers", "1", "-o", str(out),
                 "--json", str(report)]) == 0
    doc = json.loads(report.read_text())
    assert doc["schema"] == "xyc.tune/1" and doc["objective_value"] <= doc[
        "start_objective_value"]
    assert doc["evaluations"] >= 10
    tuned = load_experiment(out)
    assert tuned.control.ladrc.x.omega_c_rad_s == pytest.approx(
        doc["knobs"]["omega_c [rad/s]"])
    capfd.readouterr()
    assert main(["sim", "--config", str(out), "--json", str(tmp_path / "m.json")]) == 0
    assert main(["graph", "--single-process", "--config", str(out), "--bag",
                 str(tmp_path / "bag"), "--compare-offline"]) == 0
    assert "equals xyc sim's" in capfd.readouterr().out


@pytest.mark.parametrize("argv, words", [
    (["--time-budget", "0"], "--time-budget"), (["--population", "0"], "--population"),
    (["--case", "3"], "--case"), (["--noise-weight", "-1"], "--noise-weight"),
])
def test_bad_tunes_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                argv: list[str], words: str) -> None:
    assert main(["tune", *SHORT, *argv, "-o", str(tmp_path / "t.yaml")]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]


@pytest.mark.slow
def test_calibration_fits_plant_parameters_to_given_figures(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Fit the encoder resolution so that M1's estimated eps rms comes near 1.3x its default;
    the report predicts every controller and case beside Table 3."""
    out, report = tmp_path / "cal.yaml", tmp_path / "cal.json"
    assert main(["sim", *SHORT, "--controller", "M1", "--json", str(tmp_path / "m.json")]) == 0
    base_rms = json.loads((tmp_path / "m.json").read_text())["contour_error_um"]["estimated"][
        "rms"]
    target = 1.3 * base_rms
    assert main(["tune", *SHORT, "--controller", "M1", "--case", "0", "--fit",
                 f"eps_est_rms_um={target}", "--free", "plant.encoder_resolution_m=1e-7:8e-6",
                 "--generations", "3", "--population", "4", "--workers", "1", "-o", str(out),
                 "--json", str(report)]) == 0
    doc = json.loads(report.read_text())
    assert doc["schema"] == "xyc.calibration/1" and len(doc["predictions"]) == 9
    m1 = next(p for p in doc["predictions"] if p["controller"] == "M1" and p["case"] == "0")
    assert abs(m1["eps_est_rms_um"] - target) < abs(base_rms - target)  # moved towards it
    assert m1["paper_eps_rms_um"] == 7.45
    fitted = load_experiment(out)
    assert fitted.plant.encoder_resolution_m == pytest.approx(
        doc["parameters"]["plant.encoder_resolution_m"])
    assert "beside Table 3" in capsys.readouterr().out


def test_a_calibration_needs_targets_and_free_parameters(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for argv in (["--fit", "eps_est_rms_um=7"], ["--free", "plant.x.mass_kg=10:30"],
                 ["--fit", "eps_bad=7", "--free", "plant.x.mass_kg=10:30"],
                 ["--fit", "eps_est_rms_um=-1", "--free", "plant.x.mass_kg=10:30"]):
        assert main(["tune", *SHORT, *argv, "-o", str(tmp_path / "c.yaml")]) == 3
        assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_the_written_file_holds_the_best_gains_found(tmp_path: Path) -> None:
    """From deliberately slow loops (omega_c = 150 rad/s) a seeded search improves, and the
    params file it writes is the point it reports: run again, that file scores exactly the
    reported objective, and its gains are the reported knobs, not the start's."""
    out, report = tmp_path / "tuned.yaml", tmp_path / "tune.json"
    slow = ["--set", "control.ladrc.x.omega_c_rad_s=150", "--set",
            "control.ladrc.y.omega_c_rad_s=150"]
    assert main(["tune", *SHORT, *slow, "--case", "0", "--generations", "1", "--population",
                 "2", "--workers", "1", "-o", str(out), "--json", str(report)]) == 0
    doc = json.loads(report.read_text())
    assert doc["objective_value"] < doc["start_objective_value"]
    tuned = load_experiment(out)
    assert tuned.control.ladrc.x.omega_c_rad_s == doc["knobs"]["omega_c [rad/s]"] != 150.0
    assert tuned.control.ladrc.y.omega_c_rad_s == doc["knobs"]["omega_c [rad/s]"]
    again = Objective(dict(tuned.values), "M3", ("0",))
    assert again.score(again.case_scores({})) == doc["objective_value"]
