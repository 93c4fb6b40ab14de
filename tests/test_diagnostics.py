"""``/diagnostics``: what every node reports, its levels, and that the bag holds it."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from xy_contour_control.tools.bag_reader import read_bag
from xy_graph.core.diagnostics import ERROR, OK, WARN, Reading, report
from xy_graph.ros.launcher import RunFailed, run_single_process
from xy_interfaces_py import contract
from xy_interfaces_py.topology import GRAPH

from .conftest import short_config


def _report(readings=(), **kwargs):  # type: ignore[no-untyped-def]
    args = dict(node="axis_x", run_id="r1", phase="stepping", step=500, steps=1000,
                rate=812.4, rejected=0, watchdog_margin_s=9.9, watchdog_s=10.0)
    args.update(kwargs)
    return report(readings=readings, **args)  # type: ignore[arg-type]


def test_a_node_that_steps_within_its_limits_is_ok() -> None:
    r = _report([Reading("following_error", -3e-6, 2e-3, 1e6, "um")])
    assert r.level == OK and r.name == "xy_contour/axis_x" and r.hardware_id == "r1"
    assert r.message == "step 500 of 1000, 812 steps/s"
    values = dict(r.values)
    assert values["following_error_um"] == "-3" and values["following_error_limit_um"] == "2000"
    assert values["phase"] == "stepping" and values["rate_steps_per_s"] == "812.4"


@pytest.mark.parametrize("fraction, level", [(0.79, OK), (0.8, WARN), (0.99, WARN),
                                             (1.5, WARN)])
def test_a_reading_near_its_limit_warns(fraction: float, level: int) -> None:
    r = _report([Reading("contour_error", fraction * 1e-3, 1e-3, 1e6, "um"),
                 Reading("bag_bytes", 10**9)])
    assert r.level == level
    if level == WARN:
        assert r.message == f"contour error at {fraction:.0%} of its limit"


def test_a_reading_that_is_not_finite_warns() -> None:
    r = _report([Reading("contour_error", math.nan, 1e-3, 1e6, "um")])
    assert r.level == WARN and r.message == "contour error not finite"


def test_a_watchdog_near_its_deadline_warns_only_while_stepping() -> None:
    assert _report(watchdog_margin_s=4.0).level == WARN
    assert "no progress for 6.0 s" in _report(watchdog_margin_s=4.0).message
    assert _report(watchdog_margin_s=4.0, phase="handshake").level == OK


def test_a_run_ended_on_a_fault_is_an_error_with_its_reason() -> None:
    r = _report(status="tripped", failure="contour error 1.2 um beyond the limit 0.2 um")
    assert r.level == ERROR and r.message.startswith("contour error 1.2 um")
    assert dict(r.values)["run_status"] == "tripped"
    assert "watchdog_margin_s" not in dict(r.values)
    done = _report(status="complete")
    assert done.level == OK and done.message == "run complete at step 500"


def _statuses(bag: Path) -> list[tuple[int, object]]:
    recorded = read_bag(bag)
    return [(t, s) for t, msg in zip(recorded.log_times[contract.DIAGNOSTICS],
                                     recorded.messages[contract.DIAGNOSTICS])
            for s in msg.status]


def test_every_node_reports_on_diagnostics_and_the_bag_holds_it(tmp_path: Path,
                                                                domain_id: int) -> None:
    """A run with a report every 20 ms: every node of the topology reports, with its own
    readings, stamped on the run's step grid. (A complete run's bag closes at its last
    step: the reports the nodes make after it are not in it.)"""
    config = short_config(0.1)
    bag = run_single_process(config, tmp_path / "bag", domain_id, recorder_progress=False,
                             graph={"graph.diagnostics_period_s": 0.02})
    statuses = _statuses(bag)
    names = {str(s.name) for _, s in statuses}  # type: ignore[attr-defined]
    assert names == {f"xy_contour/{n.name}" for n in GRAPH}
    own = {"axis_x": "following_error_um", "axis_y": "following_error_limit_um",
           "coupling_node": "contour_error_um", "recorder": "bag_bytes",
           "plant": "steps_ahead_of_recorder"}
    for t, s in statuses:
        values = dict((kv.key, kv.value) for kv in s.values)  # type: ignore[attr-defined]
        assert {"phase", "step", "steps", "rate_steps_per_s", "messages_rejected"} <= set(values)
        assert values["steps"] == str(config.experiment.steps)
        assert t % config.experiment.period_ns == 0 and 0 <= t < 0.1e9
        node = str(s.name).removeprefix("xy_contour/")  # type: ignore[attr-defined]
        if node in own:
            assert own[node] in values, (node, values)
        assert s.level in (OK, WARN), (node, s.message)  # type: ignore[attr-defined]
    stepping = [dict((kv.key, kv.value) for kv in s.values) for _, s in statuses  # type: ignore[attr-defined]
                if s.name == "xy_contour/plant"]  # type: ignore[attr-defined]
    assert any(v["phase"] == "stepping" and float(v["rate_steps_per_s"]) > 0 for v in stepping)


def test_a_trip_is_an_error_on_diagnostics_with_the_trip_line(tmp_path: Path,
                                                             domain_id: int) -> None:
    config = short_config(0.05, **{"limits.contour_error_m": 2e-7})
    with pytest.raises(RunFailed) as failed:
        run_single_process(config, tmp_path / "bag", domain_id, recorder_progress=False,
                           graph={"graph.diagnostics_period_s": 0.02})
    errors = [s for _, s in _statuses(tmp_path / "bag")
              if s.level == ERROR]  # type: ignore[attr-defined]
    assert {str(s.name) for s in errors} >= {"xy_contour/coupling_node"}  # type: ignore[attr-defined]
    assert all(s.message == failed.value.reason for s in errors), (  # type: ignore[attr-defined]
        [s.message for s in errors], failed.value.reason)  # type: ignore[attr-defined]
