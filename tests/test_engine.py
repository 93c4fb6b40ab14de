"""The fast engine equals the reference, bit for bit: traces, trips, batches, true contour."""

from __future__ import annotations

import itertools
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from xy_contour_control.core import contour, engine, experiment
from xy_contour_control.core.simulator import simulate
from xy_contour_control.core.trace import TRACE_COLUMNS
from xy_interfaces_py.config import load_config
from xy_interfaces_py.errors import ConfigError, InputError, SafetyTrip

from .conftest import short_config

#: Two user events: a force step that starts when X reaches 5 mm and lasts 50 ms, and a sine
#: on Y from 0.1 s (a position trigger, a time trigger, a duration, a phase).
USER_EVENTS = {
    "disturbance.events": ["kick", "shake"],
    "disturbance.event.kick.kind": "force_step", "disturbance.event.kick.axis": "x",
    "disturbance.event.kick.value": 5.0, "disturbance.event.kick.start_position_m": 0.005,
    "disturbance.event.kick.duration_s": 0.05,
    "disturbance.event.shake.kind": "force_sine", "disturbance.event.shake.axis": "y",
    "disturbance.event.shake.value": 3.0, "disturbance.event.shake.frequency_hz": 37.0,
    "disturbance.event.shake.phase_rad": 0.3, "disturbance.event.shake.start_time_s": 0.1}
VARIANTS = (("M1", "paper"), ("M2", "paper"), ("M3", "paper"), ("M3", "tracking"))
#: Limits far out of reach (to let a run go on to its input guard).
_HUGE = sys.float_info.max
NO_LIMITS = {"limits.following_error_m": _HUGE, "limits.min_following_error_m": _HUGE,
             "limits.contour_error_m": _HUGE, "limits.travel_m": _HUGE,
             "limits.saturation_s": 1e6}


def both(overrides: dict[str, object]) -> tuple[object, object]:
    """The fast and the reference engine's trace (or the trip each raised, as text)."""
    config = experiment.load_experiment(None, overrides)
    out: list[object] = []
    for name in ("fast", "reference"):
        try:
            out.append(simulate(config, engine=name))
        except SafetyTrip as trip:
            out.append(str(trip))
    return out[0], out[1]


def assert_same_trace(fast: object, reference: object) -> None:
    assert not isinstance(fast, str) and not isinstance(reference, str), (fast, reference)
    for name in TRACE_COLUMNS:
        assert np.array_equal(fast.data[name], reference.data[name]), name  # type: ignore


def scenario(variant: tuple[str, str], case: str, delay: int, model: str,
             user: bool) -> dict[str, object]:
    over: dict[str, object] = {
        "experiment.controller": variant[0], "control.ladrc.form": variant[1],
        "experiment.case": case, "experiment.coupling_delay_steps": delay,
        "plant.current_model": model, "experiment.duration_s": 0.3,
        "disturbance.case2_time_s": 0.15}
    return {**over, **(USER_EVENTS if user else {})}


MATRIX = list(itertools.product(VARIANTS, "012", (0, 1, 3), ("ideal", "electrical"),
                                (False, True)))


@pytest.mark.parametrize("variant", [
    v if v == ("M3", "paper") else pytest.param(v, marks=pytest.mark.slow) for v in VARIANTS],
    ids=lambda v: "-".join(v))
def test_fast_trace_equals_the_reference_bit_for_bit(variant: tuple[str, str]) -> None:
    """Every combination of case (0, 1, 2), cross-axis delay (0, 1, 3 steps), current model
    (ideal, electrical) and user events, for one controller: every column, every step."""
    for _, case, delay, model, user in (m for m in MATRIX if m[0] == variant):
        fast, reference = both(scenario(variant, case, delay, model, user))
        assert_same_trace(fast, reference)


SHORT_EVENTS = {**USER_EVENTS, "disturbance.event.kick.start_position_m": 0.0002,
                "disturbance.event.kick.duration_s": 0.01,
                "disturbance.event.shake.start_time_s": 0.01}


@pytest.mark.parametrize("model", ["ideal", "electrical"])
def test_short_runs_of_every_kind_agree_bit_for_bit(model: str) -> None:
    """The fast tier's version of the matrix above: 600 steps of each controller and law
    form with everything on at once (Case 2's weights landing at 20 ms, a 3-step cross-axis
    delay, both user events, Stribeck friction): every column, every step."""
    for variant in VARIANTS:
        fast, reference = both({
            "experiment.controller": variant[0], "control.ladrc.form": variant[1],
            "experiment.case": "2", "disturbance.case2_time_s": 0.02,
            "experiment.coupling_delay_steps": 3, "plant.current_model": model,
            "plant.x.static_n": 6.0, "experiment.duration_s": 0.06,
            "experiment.window_start_s": 0.01, **SHORT_EVENTS})
        assert_same_trace(fast, reference)


def test_stribeck_friction_and_a_long_delay_agree_too() -> None:
    fast, reference = both({"experiment.controller": "M2", "plant.x.static_n": 6.0,
                            "plant.y.static_n": 9.0, "experiment.coupling_delay_steps": 40,
                            "experiment.duration_s": 0.3})
    assert_same_trace(fast, reference)


@pytest.mark.parametrize("controller", ["M1", "M3"])
def test_a_trip_is_the_same_trip(controller: str) -> None:
    """A Y load ramping to infinity: the state goes non-finite, the guard holds 10 steps and
    trips; both engines raise the same SafetyTrip at the same step with the same values."""
    fast, reference = both({
        "experiment.controller": controller, "experiment.duration_s": 0.3, **NO_LIMITS,
        "disturbance.events": ["boom"], "disturbance.event.boom.kind": "force_ramp",
        "disturbance.event.boom.axis": "y", "disturbance.event.boom.value": 1e308,
        "disturbance.event.boom.start_time_s": 0.1})
    assert isinstance(fast, str) and "non-finite input for 11 consecutive steps" in fast
    assert fast == reference


@pytest.mark.parametrize("controller", ["M2", "M3"])
def test_a_held_bad_input_is_held_alike(controller: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Non-finite references for a few steps (a NaN X velocity at steps 1000-1003, an
    infinite Y acceleration at 2000-2001) are held by both engines' input guards, which
    replace every input of the step (references, reading, compensation) by the last good
    ones, without a trip: the same trace, bit for bit, finite, and not the run without them."""
    import xy_contour_control.core.engine as engine_module
    import xy_contour_control.core.simulator as simulator_module
    from xy_contour_control.core.trajectory import reference_table

    def damaged(*args: object) -> object:
        table = reference_table(*args)  # type: ignore[arg-type]
        table.vx[1000:1004] = math.nan
        table.ay[2000:2002] = math.inf
        return table

    over = {"experiment.controller": controller, "experiment.duration_s": 0.3}
    clean = simulate(experiment.load_experiment(None, over))
    monkeypatch.setattr(engine_module, "reference_table", damaged)
    monkeypatch.setattr(simulator_module, "reference_table", damaged)
    fast, reference = both(over)
    assert not isinstance(fast, str) and not isinstance(reference, str), (fast, reference)
    for name in TRACE_COLUMNS:  # (the damaged references are in the trace as they came)
        assert np.array_equal(fast.data[name], reference.data[name], equal_nan=True), name
    force = fast.data["cmd_x"]  # type: ignore[union-attr]
    assert np.all(np.isfinite(force))
    assert np.array_equal(force[:1000], clean.data["cmd_x"][:1000])
    assert not np.array_equal(force[1000:], clean.data["cmd_x"][1000:])


#: (overrides, words of the trip) for each limit
LIMIT_TRIPS = [
    ({"limits.min_following_error_m": 1e-5, "limits.following_error_m": 1e-5},
     "following error"),
    ({"limits.contour_error_m": 2e-7}, "contour error"),
    ({"experiment.controller": "M1", "limits.saturation_s": 2e-3, "disturbance.events": ["push"],
      "disturbance.event.push.kind": "force_step", "disturbance.event.push.axis": "x",
      "disturbance.event.push.value": 5000.0, "disturbance.event.push.start_time_s": 0.1,
      "limits.min_following_error_m": 1.0, "limits.following_error_m": 1.0,
      "limits.contour_error_m": 1.0}, "x force at the peak for 2.1 ms (limit 2.0 ms)"),
    ({"experiment.trajectory": "line", "trajectory.line.speed_mps": 0.05,
      "limits.travel_m": 0.0135, "disturbance.events": ["push"],
      "disturbance.event.push.kind": "force_step", "disturbance.event.push.axis": "x",
      "disturbance.event.push.value": 300.0, "disturbance.event.push.start_time_s": 0.25,
      "limits.min_following_error_m": 1.0, "limits.following_error_m": 1.0,
      "limits.contour_error_m": 1.0, "limits.saturation_s": 1e6},
     "x position 13504.5 um outside the soft limits +-13500.0 um"),
]


@pytest.mark.parametrize("overrides, words", LIMIT_TRIPS, ids=["following", "contour",
                                                               "saturation", "travel"])
def test_a_limit_trips_both_engines_at_the_same_step(overrides: dict[str, object],
                                                     words: str) -> None:
    """Every limit trips the fast and the reference engine at the same step with the same
    line (the run's metrics never cross a limit unseen)."""
    over = {"experiment.duration_s": 0.3, **overrides}
    fast, reference = both(over)
    assert isinstance(fast, str) and "limits tripped at step" in fast and words in fast, fast
    assert fast == reference


def test_a_trajectory_beyond_the_soft_limits_is_refused_when_loaded() -> None:
    with pytest.raises(ConfigError, match="limits.travel_m.*reach 12.990 mm"):
        experiment.load_experiment(None, {"experiment.trajectory": "line",
                                          "trajectory.line.speed_mps": 0.05,
                                          "experiment.duration_s": 0.3,
                                          "limits.travel_m": 0.01})


def test_an_unknown_engine_is_refused() -> None:
    config = experiment.load_experiment(None, {"experiment.duration_s": 0.3})
    with pytest.raises(ConfigError, match="fast or reference"):
        simulate(config, engine="turbo")


def test_a_batch_scores_every_scenario_as_its_own_run() -> None:
    """Scenarios of several trajectories, lengths, windows, controllers, delays and plants
    in one batch, one of them tripping: each outcome equals that scenario run alone by the
    reference engine (the metrics object compared whole, every float exact)."""
    base = {"experiment.duration_s": 0.4}
    variants = [
        {"experiment.controller": "M1", "plant.y.mass_kg": 11.0},
        {"experiment.controller": "M2", "experiment.case": "1",
         "experiment.coupling_delay_steps": 2},
        {"experiment.controller": "M3", "experiment.case": "2", "plant.x.coulomb_n": 2.0},
        {"experiment.controller": "M3", "experiment.trajectory": "circle"},
        {"experiment.controller": "M3", "experiment.window_start_s": 0.05},
        {"experiment.controller": "M2", "experiment.duration_s": 0.25,
         "plant.current_model": "electrical"},
        {"experiment.controller": "M3", "disturbance.events": ["boom"],
         "disturbance.event.boom.kind": "force_ramp", "disturbance.event.boom.axis": "x",
         "disturbance.event.boom.value": 1e308, "disturbance.event.boom.start_time_s": 0.1},
        {"experiment.controller": "M3", "control.ladrc.form": "tracking", **USER_EVENTS},
    ]
    configs = [load_config(None, {**base, **v}) for v in variants]
    outcomes = engine.run_batch(configs, group_size=2)
    assert len(outcomes) == len(configs)
    for config, outcome in zip(configs, outcomes):
        try:
            reference = simulate(config, engine="reference")
        except SafetyTrip as trip:
            assert outcome.metrics is None and str(outcome.trip) == str(trip)
            continue
        assert outcome.trip is None and outcome.metrics == reference.metrics()


def test_a_metrics_only_run_scores_like_the_full_one() -> None:
    config = experiment.load_experiment(None, {"experiment.duration_s": 0.5,
                                               "experiment.case": "2"})
    lean = simulate(config, full=False)
    assert set(lean.data) < set(TRACE_COLUMNS)
    assert lean.metrics() == simulate(config).metrics()


@pytest.mark.parametrize("overrides", [{}, {"experiment.controller": "M1"},
                                       {"experiment.trajectory": "circle"}],
                         ids=["clover-M3", "clover-M1", "circle"])
def test_true_contour_error_agrees_with_the_direct_method(overrides: dict[str, object]
                                                          ) -> None:
    """The compiled foot-point search against the k-d tree + Newton on the closed-form curve:
    on a run, and on points scattered 300 um around the whole path (the clover's centre
    crossing, where another branch is nearer, included). The bound, 1e-15 m, is rounding:
    the local model's own error is below 1e-15 m at the table's spacing."""
    config = experiment.load_experiment(None, {**overrides, "experiment.duration_s": 4.0})
    trajectory = experiment.trajectory(config)
    trace = simulate(config, full=False)
    t, px, py = trace.data["t"], trace.data["meas_x"], trace.data["meas_y"]
    rng = np.random.default_rng(7)
    tt = rng.uniform(0.0, 4.0, 20_000)
    s = trajectory.sample(tt)
    sx, sy = s.x + rng.normal(0.0, 3e-4, tt.size), s.y + rng.normal(0.0, 3e-4, tt.size)
    for times, xs, ys in ((t, px, py), (tt, sx, sy)):
        fast = contour.true_contour_error(trajectory, times, xs, ys)
        direct = contour.true_contour_error_newton(trajectory, times, xs, ys)
        assert np.max(np.abs(fast - direct)) < 1e-15
    # rows of runs at once give each row's own answer
    rows = contour.true_contour_error(trajectory, t, np.vstack([px, px[::-1]]),
                                      np.vstack([py, py[::-1]]))
    assert np.array_equal(rows[0], contour.true_contour_error(trajectory, t, px, py))
    assert np.array_equal(rows[1], contour.true_contour_error(trajectory, t, px[::-1],
                                                              py[::-1]))


def test_a_point_far_off_the_clover_finds_the_nearest_branch() -> None:
    """A point near the centre whose own reference time is on a far leaf: the search from
    its own time ends on that leaf; the clearance test sends it to the global search."""
    config = experiment.load_experiment(None, {})
    trajectory = experiment.trajectory(config)
    t = np.array([0.5, 1.5, 2.5])  # leaf tips
    px = np.array([3e-6, -2e-6, 1e-6])
    py = np.array([1e-6, 4e-6, -3e-6])
    fast = contour.true_contour_error(trajectory, t, px, py)
    assert np.all(np.abs(fast) < 5e-6)
    assert np.max(np.abs(fast - contour.true_contour_error_newton(trajectory, t, px, py))
                  ) < 1e-15
    assert math.isnan(contour.true_contour_error(trajectory, t[:1], np.array([math.nan]),
                                                 py[:1])[0])


@pytest.mark.slow
def test_xyc_sim_engines_print_the_same_metrics(tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = {}
    for name in ("fast", "reference"):
        path = tmp_path / f"{name}.json"
        subprocess.run([sys.executable, "-m", "xy_contour_control.tools.cli", "sim",
                        "--duration", "0.3", "--controller", "M2", "--engine", name,
                        "--json", str(path)], check=True, capture_output=True, timeout=120)
        out[name] = json.loads(path.read_text())
    assert out["fast"] == out["reference"]


WITHOUT_NUMBA = Path(__file__).parent / "tools" / "without_numba"


def _sim_without_numba(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    """``xyc sim ARGS`` in a process where importing numba fails, as where it is not
    installed."""
    env = {**os.environ, "PYTHONPATH": f"{WITHOUT_NUMBA}:{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.run([sys.executable, "-m", "xy_contour_control.tools.cli", "sim", *args],
                          capture_output=True, text=True, timeout=240, env=env, cwd=tmp_path)


@pytest.mark.parametrize("trajectory", [  # (a curve's table, interpreted: ~5 s for the circle)
    "line", pytest.param("circle", marks=pytest.mark.slow)])
def test_the_reference_engine_runs_without_numba_and_to_the_same_bits(
        tmp_path: Path, trajectory: str) -> None:
    args = ["--trajectory", trajectory, "--duration", "0.05", "--controller", "M3",
            "--set", "experiment.window_start_s=0", "--engine", "reference"]
    done = _sim_without_numba(tmp_path, *args, "--json", "without.json")
    assert done.returncode == 0, done.stderr
    assert "numba" not in done.stderr
    with_numba = subprocess.run([sys.executable, "-m", "xy_contour_control.tools.cli", "sim",
                                 *args, "--json", "with.json"], capture_output=True, text=True,
                                timeout=240, cwd=tmp_path, check=True)
    assert with_numba.stdout == done.stdout
    assert json.loads((tmp_path / "with.json").read_text()) == json.loads(
        (tmp_path / "without.json").read_text())


def test_the_fast_engine_without_numba_is_one_line(tmp_path: Path) -> None:
    done = _sim_without_numba(tmp_path, "--trajectory", "line", "--duration", "0.05",
                              "--set", "experiment.window_start_s=0")
    assert done.returncode == 1
    assert done.stderr.strip().splitlines()[-1].startswith(
        "xyc: error: the fast engine needs numba, which cannot be imported")
    assert "--engine reference" in done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.slow
def test_an_edit_of_a_called_kernel_reaches_the_compiled_caller(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """numba caches a function by its own file only; the kernels' cache is keyed by the
    files of every kernel a kernel calls: edit the callee's file alone and the caller,
    loaded from the cache in a new process, computes with the new callee."""
    pkg = tmp_path / "kpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "caller.py").write_text(
        "from xy_interfaces_py.kernels import kernel\nfrom .callee import f\n\n\n"
        "@kernel\ndef g(x: float) -> float:\n    return 2.0 * f(x)\n")
    run = [sys.executable, "-c", "from kpkg.caller import g\n"
           "from xy_interfaces_py.kernels import compiled\nprint(compiled(g)(1.0))"]
    env = {**os.environ, "PYTHONPATH": f"{tmp_path}:{os.environ.get('PYTHONPATH', '')}"}
    env.pop("NUMBA_DISABLE_JIT", None)
    env.pop("NUMBA_CACHE_DIR", None)
    for add, expected in (("1.0", "4.0"), ("1.0", "4.0"), ("5.0", "12.0")):
        (pkg / "callee.py").write_text(
            "from xy_interfaces_py.kernels import kernel\n\n\n"
            f"@kernel\ndef f(x: float) -> float:\n    return x + {add}\n")
        done = subprocess.run(run, capture_output=True, text=True, env=env, timeout=300)
        assert done.stdout.strip() == expected, done.stderr
    folders = sorted(p.name for p in (pkg / "__pycache__").glob("xyc-*"))
    assert len(folders) == 2 and all(len(f.rsplit("-", 1)[1]) == 16 for f in folders)


@pytest.mark.parametrize("kind", ["full", "metrics", "reference"])
def test_the_memory_check_refuses_one_byte_short_and_accepts_the_exact_figure(
        kind: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """A run is refused before anything is allocated when its trace would need more than
    ``MemAvailable``: at exactly what it needs it goes ahead, one byte less is refused with
    both figures."""
    config = short_config(0.01)
    need = config.experiment.steps * engine.BYTES_PER_STEP[kind]
    monkeypatch.setattr(engine, "available_memory_bytes", lambda: need)
    engine.check_memory(config, kind)
    monkeypatch.setattr(engine, "available_memory_bytes", lambda: need - 1)
    with pytest.raises(InputError, match=r"0\.01 s run is 100 steps: its trace needs about"):
        engine.check_memory(config, kind)
    monkeypatch.setattr(engine, "available_memory_bytes", lambda: None)
    engine.check_memory(config, kind)  # unknown: not refused


def test_the_memory_figure_per_step_covers_what_a_fast_run_holds() -> None:
    """``BYTES_PER_STEP`` against the arrays a fast run's trace really holds per step (its
    columns and the reference; scoring adds its own, so the figure is at least this)."""
    config = short_config(0.05)
    steps = config.experiment.steps
    for kind, full in (("full", True), ("metrics", False)):
        held = sum(np.asarray(v).nbytes for v in engine.simulate_fast(config, full=full)
                   .data.values() if np.ndim(v) == 1 and len(v) == steps)
        assert held <= engine.BYTES_PER_STEP[kind] * steps, kind


@pytest.mark.parametrize("name", ["reference", "fast"])
def test_progress_is_reported_as_the_run_goes(name: str) -> None:
    """The reference loop reports every twentieth of the run; the fast engine after each of
    its compiled segments; both end at ``(n, n)`` and never go back."""
    config = short_config(0.5)
    n = config.experiment.steps
    calls: list[tuple[int, int]] = []
    simulate(config, progress=lambda k, total: calls.append((k, total)), engine=name)
    if name == "reference":
        assert calls == [(k, n) for k in range(n // 20, n + 1, n // 20)]
    else:
        expected = list(range(engine.SEGMENT_STEPS, n, engine.SEGMENT_STEPS)) + [n]
        assert calls == [(k, n) for k in expected]


def _forced(config: object, values: dict[str, object]) -> object:
    """``config`` with ``values`` (dotted names) set past every check of the configuration
    (a copy, its frozen sections written in place): what only the core objects refuse."""
    import copy

    config = copy.deepcopy(config)
    for name, value in values.items():
        *path, leaf = name.split(".")
        section = config
        for part in path:
            section = getattr(section, part)
        object.__setattr__(section, leaf, value)
    return config


@pytest.mark.parametrize(("overrides", "forced"), [
    ({}, {}),
    ({"experiment.controller": "M1", "plant.x.mass_kg": 3.5}, {}),
    ({"limits.travel_m": 0.001}, {}),                                   # the travel check
    ({}, {"control.ladrc.x.omega_c_rad_s": 0.0}),                       # the x controller
    ({}, {"control.ladrc.y.xi": 0.0, "control.ladrc.x.form": "odd"}),   # x before y
    ({"limits.travel_m": 0.001}, {"plant.encoder_resolution_m": 0.0}),  # plant before travel
    ({"limits.travel_m": 0.001}, {"control.ladrc.x.xi": 0.0}),          # travel before axes
    ({"experiment.controller": "M2"}, {"experiment.controller": "M9",
                                       "control.cascade.y.kp": 0.0}),   # axes before law
], ids=lambda o: ",".join(o) or "-")
def test_a_checked_pack_is_check_objects_and_pack(overrides: dict[str, object],
                                                  forced: dict[str, object]) -> None:
    """A sweep's point builds its core objects once (``pack(config, checked=True)``): it
    refuses what ``check_objects`` refuses, with the same first refusal, and otherwise packs
    what ``pack`` packs."""
    config = _forced(load_config(None, overrides), forced)
    try:
        experiment.check_objects(config)  # type: ignore[arg-type]
    except ConfigError as exc:
        assert forced or "travel" in str(exc)
        with pytest.raises(ConfigError) as refused:
            engine.pack(config, checked=True)  # type: ignore[arg-type]
        assert str(refused.value) == str(exc)
        return
    assert not forced
    got = engine.pack(config, checked=True)  # type: ignore[arg-type]
    expected = engine.pack(config)  # type: ignore[arg-type]
    for name in ("axes", "laws", "scalars", "events", "event_state"):
        assert np.array_equal(getattr(got, name), getattr(expected, name)), name
    assert (got.delay, got.sources) == (expected.delay, expected.sources)


def test_the_compiled_engines_layouts_agree_with_the_trace_and_the_kernels() -> None:
    """The engine addresses its arrays by named indexes derived from the layouts: each index
    names what the layout says, the rows are the trace's columns, the law layouts are the law
    kernels' parameters, and a packed scenario holds each value where its name says."""
    import inspect

    from xy_contour_control.core.cascade import cascade_law
    from xy_contour_control.core.ladrc import ladrc_law
    from xy_contour_control.core.trace import RAW_COLUMNS
    from xy_plant_sim.core import pmlsm

    for law, kernel in ((engine.CASCADE_LAW, cascade_law), (engine.LADRC_LAW, ladrc_law)):
        names = [n for n in inspect.signature(kernel).parameters if n != "dt"]
        assert tuple(names[:len(law)]) == law
    assert engine.LAW_SIZE >= max(len(engine.CASCADE_LAW), len(engine.LADRC_LAW))
    raw = RAW_COLUMNS
    assert raw[engine.R_COMP:engine.R_COMP + 6] == tuple(
        f"comp_{c}" for c in engine.COMPENSATION)
    assert raw[engine.R_STATE:engine.R_STATE + 6] == tuple(
        f"{a}_state{i}" for a in "xy" for i in range(3))
    rows = {"R_MEAS_X": "meas_x", "R_MEAS_Y": "meas_y", "R_TRUE_X": "true_x",
            "R_TRUE_Y": "true_y", "R_VEL_X": "vel_x", "R_VEL_Y": "vel_y", "R_CMD_X": "cmd_x",
            "R_CMD_Y": "cmd_y", "R_EPS": "eps_est", "R_FORCE_X": "x_force_n",
            "R_FORCE_Y": "y_force_n", "R_LOAD_X": "x_load_n", "R_LOAD_Y": "y_load_n",
            "R_ADDED_X": "x_added_mass_kg", "R_ADDED_Y": "y_added_mass_kg"}
    for name, column in rows.items():
        assert raw[getattr(engine, name)] == column, name
    # every column of a full row is written by one of them
    written = {getattr(engine, n) for n in rows} | set(range(engine.R_COMP, engine.R_COMP + 6)) \
        | set(range(engine.R_STATE, engine.R_STATE + 6))
    assert written == set(range(len(raw)))
    assert [engine.METRIC_COLUMNS[i] for i in (engine.M_MEAS_X, engine.M_MEAS_Y,
                                                engine.M_CMD_X, engine.M_CMD_Y, engine.M_EPS)] \
        == ["meas_x", "meas_y", "cmd_x", "cmd_y", "eps_est"]
    assert engine.GUARD[engine.G_LAST:engine.G_LAST + 7] == engine.GUARD_INPUTS
    assert engine.GUARD[engine.G_TRIPPED:engine.G_TRIPPED + 7] == tuple(
        f"tripped_{n}" for n in engine.GUARD_INPUTS)
    assert engine.REFERENCE[engine.REF_V:engine.REF_V + 2] == ("vx", "vy")
    assert engine.REFERENCE[engine.REF_A:engine.REF_A + 2] == ("ax", "ay")
    # the codes a run returns decode to the trip they encode
    assert engine.DONE < engine.GUARD_TRIP < engine.GUARD_TRIP + 1 < engine.LIMIT
    assert engine.LIMIT_STRIDE > 1  # (room for both axes)
    # a packed scenario: each value where its name says
    config = load_config(None, {"experiment.controller": "M3",
                                "experiment.coupling_delay_steps": 3,
                                "limits.contour_error_m": 2e-3})
    packed = engine.pack(config)
    assert packed.scalars[engine.S_DELAY] == 3.0 and packed.scalars[engine.S_LADRC] == 1.0
    assert packed.scalars[engine.S_CONTOUR] == 2e-3
    assert packed.scalars[engine.S_PERIOD] == config.experiment.period_s
    law = dict(zip(engine.LADRC_LAW, packed.laws[1]))
    assert law["limit"] == config.plant.y.peak_force_n and law["tracking"] == 0.0
    axis = experiment.plant(config).axes[0]
    named = dict(zip(pmlsm.AXIS_CONSTANTS, axis.constants))
    assert named["mass_kg"] == config.plant.x.mass_kg == axis.constants[pmlsm.A_MASS]
    assert named["peak_force_n"] == axis.constants[pmlsm.A_PEAK]
    assert named["emf_constant"] == config.plant.x.emf_constant_v_s_per_m
    assert len(axis.constants) == len(pmlsm.AXIS_CONSTANTS)
    indexes = {v for n, v in vars(pmlsm).items() if n.startswith("A_") and isinstance(v, int)}
    assert indexes == set(range(len(pmlsm.AXIS_CONSTANTS)))  # (one name for each)
