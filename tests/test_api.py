"""The Python API (``import xy_contour_control as xyc``): each call gives what its ``xyc`` verb
gives, to the last bit; results as typed objects, tables as DataFrames and Datasets."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

import xy_contour_control as xyc
from xy_contour_control.core.trace import TRACE_COLUMNS
from xy_contour_control.tools.cli import main
from xy_interfaces_py.errors import ConfigError, InputError, XycError

SHORT = {"duration": 0.05, "overrides": {"experiment.window_start_s": 0.01}}
SHORT_ARGS = ["--duration", "0.05", "--set", "experiment.window_start_s=0.01"]
WITHOUT_NUMBA = Path(__file__).parent / "tools" / "without_numba"


def _cli_json(tmp_path: Path, *argv: str) -> Any:
    out = tmp_path / f"cli{len(list(tmp_path.iterdir()))}.json"
    assert main([*argv, "--json", str(out)]) == 0
    return json.loads(out.read_text())


def test_the_package_exports_the_api() -> None:
    assert set(xyc.__all__) <= set(dir(xyc))
    for name in xyc.__all__:
        assert getattr(xyc, name) is not None
    with pytest.raises(AttributeError):
        xyc.nothing_of_the_kind  # noqa: B018


def test_simulate_gives_xyc_sims_metrics(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                         ) -> None:
    for controller, case in (("M1", "0"), ("M2", "1"), ("M3", "2")):
        run = xyc.simulate(controller=controller, case=case, **SHORT)
        expected = _cli_json(tmp_path, "sim", "--controller", controller, "--case", case,
                             *SHORT_ARGS)
        assert run.metrics.document == expected
        assert run.metrics["contour_error_um"] == expected["contour_error_um"]
        assert run.metrics.eps_true_rms_um == expected["contour_error_um"]["true"]["rms"]
        assert run.metrics.fy_change_rms_n == expected["force_n"]["y"]["change_rms"]
        assert run.config.experiment.controller == controller
    printed = capsys.readouterr().out
    assert str(run.metrics).splitlines()[0] in printed  # (str is what xyc sim prints)


def test_the_trace_frame_is_the_trace_csv_with_units(tmp_path: Path) -> None:
    run = xyc.simulate(controller="M3", case="1", trace=True, **SHORT)
    frame = run.frame()
    assert list(frame.columns) == [*TRACE_COLUMNS, "eps_true"]
    assert frame.index.name == "step" and len(frame) == run.config.experiment.steps
    assert set(frame.attrs["units"]) == set(frame.columns)
    assert frame.attrs["units"]["cmd_x"] == "N" and frame.attrs["units"]["x_state2"] == "m/s^2"
    assert xyc.simulate(controller="M2", **SHORT, trace=True).units["x_state1"] == "N"
    assert main(["sim", "--controller", "M3", "--case", "1", *SHORT_ARGS, "--trace",
                 str(tmp_path / "t.csv")]) == 0
    csv = pd.read_csv(tmp_path / "t.csv")
    assert list(csv.columns) == list(frame.columns)
    assert np.array_equal(csv.to_numpy(), frame.to_numpy(), equal_nan=True)
    with pytest.raises(InputError, match="trace=True"):
        xyc.simulate(**SHORT).frame()


def test_both_engines_from_python_give_the_same_bits() -> None:
    fast = xyc.simulate(controller="M2", case="1", **SHORT)
    reference = xyc.simulate(controller="M2", case="1", engine="reference", **SHORT)
    assert fast.metrics.document == reference.metrics.document


def test_configure_from_a_file_options_overrides_and_a_preset(tmp_path: Path) -> None:
    params = tmp_path / "p.yaml"
    assert main(["config", "--set", "plant.y.mass_kg=5.0", "-o", str(params)]) == 0
    config = xyc.configure(params, controller="M2", case=1,
                           overrides={"plant.x.mass_kg": 22.0})
    assert config.values["plant.y.mass_kg"] == 5.0 and config.values["plant.x.mass_kg"] == 22.0
    assert config.experiment.controller == "M2" and config.experiment.case == "1"
    scaled = xyc.configure(preset="y-mass", at=1.5)
    assert scaled.values["plant.y.mass_kg"] == pytest.approx(6.0)
    assert scaled.values["control.y.nominal_mass_kg"] == 4.0  # (the plant only)
    with pytest.raises(InputError, match="not one of its points"):
        xyc.configure(preset="y-mass", at=7.0)
    with pytest.raises(ConfigError, match="plant.x.mass_kg"):
        xyc.configure(overrides={"plant.x.mass_kg": -1.0})
    with pytest.raises(InputError, match="not both"):
        xyc.simulate(config, controller="M3")
    unstable = {"control.m2.cx": 20000.0, "control.m2.cy": 20000.0}
    with pytest.raises(ConfigError, match="Routh"):  # the CEAM gate, unless it is turned off
        xyc.configure(controller="M2", overrides=unstable)
    kept = xyc.configure(controller="M2", overrides=unstable, gate=False)
    assert xyc.ceam(kept, controllers="M2")["M2"]["routh"]["verdict"] == "unstable"


def test_a_grid_sweep_from_python_equals_xyc_sweep_point_for_point(tmp_path: Path) -> None:
    vary = {"plant.y.mass_kg": "3:5:3", "experiment.coupling_delay_steps": [0, 2]}
    done = xyc.sweep(vary=vary, controllers=["M2", "M3"], cases="0,1", workers=1, **SHORT)
    assert done.total == 2 * 2 * 3 * 2 and done.counts["ok"] == done.total
    frame = done.frame()
    assert len(frame) == done.total and list(frame["index"]) == list(range(done.total))
    out = tmp_path / "s.json"
    assert main(["sweep", *SHORT_ARGS, "--controller", "M2,M3", "--case", "0,1", "--vary",
                 "plant.y.mass_kg=3:5:3", "--vary", "experiment.coupling_delay_steps=0,2",
                 "--workers", "1", "--json", str(out)]) == 0
    points = json.loads(out.read_text())["points"]
    assert len(points) == len(frame)
    for point, (_, row) in zip(points, frame.iterrows()):
        assert (row["variant"], row["case"], row["status"]) == (
            point["variant"], point["case"], point["status"])
        assert row["plant.y.mass_kg"] == point["parameters"]["plant.y.mass_kg"]
        m = point["metrics"]
        for section in ("contour_error_um", "axis_error_um", "force_n"):
            for key, value in xyc.Metrics(m).flat().items():
                assert row[key] == value, key
            assert section in m
        assert row["contour_error_um.true.rms"] == m["contour_error_um"]["true"]["rms"]
    data = done.dataset()
    assert set(data.sizes) == {"plant.y.mass_kg", "experiment.coupling_delay_steps",
                               "variant", "case"}
    assert data.sizes["plant.y.mass_kg"] == 3 and list(data["variant"].values) == ["M2", "M3"]
    picked = data["contour_error_um.true.rms"].sel(
        {"plant.y.mass_kg": 4.0, "experiment.coupling_delay_steps": 2, "variant": "M3",
         "case": "1"}).item()
    match = [p for p in points if p["variant"] == "M3" and p["case"] == "1"
             and p["parameters"]["plant.y.mass_kg"] == 4.0
             and p["parameters"]["experiment.coupling_delay_steps"] == 2]
    assert picked == match[0]["metrics"]["contour_error_um"]["true"]["rms"]
    assert done.path is not None and not done.path.exists()  # (a temporary file, read)


def test_a_sweep_kept_in_a_file_reads_back_and_a_sample_has_no_grid(tmp_path: Path) -> None:
    out = tmp_path / "study" / "sample.json"
    done = xyc.sweep(sample=4, ranges={"control.m2.cc": (0.5, 1.5)}, controllers="M2",
                     out=out, workers=1, **SHORT)
    assert out.exists() and len(done.frame()) == 4
    assert [p["index"] for p in done.points()] == [0, 1, 2, 3]
    assert done.frame()["control.m2.cc"].between(0.5, 1.5).all()
    with pytest.raises(InputError, match="grid"):
        done.dataset()
    with pytest.raises(InputError, match="exists"):
        xyc.sweep(sample=4, ranges={"control.m2.cc": (0.5, 1.5)}, out=out, **SHORT)
    again = xyc.sweep(sample=4, ranges={"control.m2.cc": "0.5:1.5"}, controllers="M2",
                      out=out, resume=True, workers=1, **SHORT)
    assert again.frame().equals(done.frame())


@pytest.mark.parametrize("kwargs, error, words", [
    ({"vary": {"plant.y.mass_kg": "1:2:2"}, "preset": "y-mass"}, InputError, "do not mix"),
    ({"sample": 3}, InputError, "needs ranges"),
    ({"ranges": {"control.m2.cc": (0, 1)}}, InputError, "sample=N"),
    ({"vary": {"plant.y.mas_kg": "1:2:2"}}, ConfigError, "did you mean"),
    ({"vary": {"plant.y.mass_kg": 3.0}}, InputError, "START:STOP:N"),
    ({"ranges": {"control.m2.cc": (1, 0)}, "sample": 2}, InputError, "HIGH must be above"),
    ({"controllers": ["M9"]}, InputError, "controllers"),
])
def test_bad_sweeps_from_python_raise_the_clis_errors(kwargs: dict[str, Any], error: type,
                                                      words: str) -> None:
    with pytest.raises(error, match=words) as caught:
        xyc.sweep(workers=1, **SHORT, **kwargs)
    assert isinstance(caught.value, XycError) and "\n" not in str(caught.value)


def test_to_parquet_without_pyarrow_is_one_line(tmp_path: Path, monkeypatch: Any) -> None:
    done = xyc.sweep(vary={"control.m2.cc": [0.5, 1.0]}, controllers="M2", workers=1, **SHORT)
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    with pytest.raises(InputError, match="pyarrow"):
        done.to_parquet(tmp_path / "s.parquet")


def test_score_compare_and_plot_from_python(tmp_path: Path) -> None:
    from xy_contour_control.tools.scoring import score_bag

    good = Path(__file__).parent / "fixtures" / "bag_0_1_m2_case2_delay1"
    run = xyc.score(good)
    assert run.status == "complete" and run.metrics.document == score_bag(good).result
    assert run.frame()["eps_true"].notna().all()
    table = xyc.compare([good, good])
    assert list(table["bag"]) == [str(good)] * 2 and (table["status"] == "complete").all()
    assert table.loc[0, "eps_true_rms_um"] == run.metrics.eps_true_rms_um
    paths = xyc.plot([run, xyc.simulate(controller="M3", trace=True, **SHORT)],
                     tmp_path / "plots")
    assert paths and all(Path(p).exists() for p in paths)
    with pytest.raises(InputError, match="trace"):
        xyc.plot([xyc.simulate(**SHORT)], tmp_path / "plots")


def test_table3_and_ceam_from_python(tmp_path: Path) -> None:
    table = xyc.table3(**SHORT)
    assert list(zip(table["controller"], table["case"])) == [
        (c, k) for k in ("0", "1", "2") for c in ("M1", "M2", "M3")]
    expected = _cli_json(tmp_path, "table3", *SHORT_ARGS)
    assert table.attrs["metrics"] == expected
    assert (table["paper_eps_rms_um"] > 0).all()
    reports = xyc.ceam()
    assert set(reports) == {"M1", "M2", "M3"}
    assert reports == _cli_json(tmp_path, "ceam")["controllers"]
    assert set(xyc.ceam(controllers="M3")) == {"M3"}


def test_tune_from_python_gives_a_configuration_that_runs(tmp_path: Path) -> None:
    tuned = xyc.tune(controller="M2", cases="0", generations=1, population=2,
                     time_budget_s=60, workers=1, **SHORT)
    assert tuned.objective <= tuned.start_objective
    assert set(tuned.knobs) and tuned.config.experiment.controller == "M2"
    assert set(tuned.frame()["run"]) == {"start", "tuned"}
    path = tuned.write(tmp_path / "tuned.yaml")
    again = xyc.simulate(xyc.configure(path, **SHORT))
    assert again.metrics.eps_true_rms_um == tuned.runs["tuned"][0]["metrics"][
        "contour_error_um"]["true"]["rms"]
    assert tuned.document()["schema"] == "xyc.tune/1"


@pytest.mark.slow
def test_a_sweep_on_a_dask_client_passed_in_equals_a_local_one() -> None:
    from distributed import Client, LocalCluster

    vary = {"control.m2.cc": [0.5, 1.0, 1.5]}
    local = xyc.sweep(vary=vary, controllers="M2", workers=1, **SHORT).frame()
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        remote = xyc.sweep(vary=vary, controllers="M2", client=client, **SHORT).frame()
        assert client.status == "running"  # (the caller's client is left open)
    pd.testing.assert_frame_equal(local, remote)


def test_the_api_reference_path_runs_without_numba(tmp_path: Path) -> None:
    code = ("import xy_contour_control as x\n"
            "r = x.simulate(engine='reference', trajectory='line', duration=0.05, "
            "overrides={'experiment.window_start_s': 0.0}, trace=True)\n"
            "import json, sys\n"
            "assert 'numba' not in sys.modules\n"
            "print(json.dumps(r.metrics.document))\n")
    env = {**os.environ, "PYTHONPATH": f"{WITHOUT_NUMBA}:{os.environ.get('PYTHONPATH', '')}"}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=240, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    with_numba = xyc.simulate(trajectory="line", duration=0.05,
                              overrides={"experiment.window_start_s": 0.0})
    assert json.loads(done.stdout) == with_numba.metrics.document
    assert math.isfinite(with_numba.metrics.eps_true_rms_um)


def test_calibrate_from_python_equals_xyc_tune_fit(tmp_path: Path) -> None:
    base = xyc.simulate(controller="M1", **SHORT).metrics.eps_est_rms_um
    target = 1.3 * base
    found = xyc.calibrate(controller="M1", cases="0", fit={"eps_est_rms_um": target},
                          free={"plant.encoder_resolution_m": (1e-7, 8e-6)}, generations=2,
                          population=3, workers=1, time_budget_s=600, **SHORT)
    expected = _cli_json(tmp_path, "tune", *SHORT_ARGS, "--controller", "M1", "--case", "0",
                         "--fit", f"eps_est_rms_um={target!r}", "--free",
                         "plant.encoder_resolution_m=1e-7:8e-6", "--generations", "2",
                         "--population", "3", "--workers", "1", "-o",
                         str(tmp_path / "c.yaml"))
    assert found.document() == expected
    frame = found.frame()
    assert len(frame) == 9 and set(frame["controller"]) == {"M1", "M2", "M3"}
    written = xyc.configure(found.write(tmp_path / "mine.yaml"))
    assert written.values["plant.encoder_resolution_m"] == found.parameters[
        "plant.encoder_resolution_m"]
    with pytest.raises(InputError, match="both"):
        xyc.calibrate(fit={"eps_est_rms_um": 1.0}, free={}, **SHORT)
