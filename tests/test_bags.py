"""Scoring and inspection from the bag alone, over fixture files of every kind: good,
aborted, truncated, empty, not MCAP, CRC-damaged, a topic missing, NaN values."""

from __future__ import annotations

import math
import random
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from xy_contour_control.core.simulator import simulate
from xy_contour_control.tools.bag_reader import mcap_file, read_bag
from xy_contour_control.tools.cli import main
from xy_contour_control.tools.scoring import INCOMPLETE_EXIT, score_bag
from xy_graph.ros.launcher import run_single_process
from xy_interfaces_py import contract

from .conftest import short_config
from .tools.mcap_rewrite import rewrite


@pytest.fixture(scope="module")
def fixtures(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    from xy_interfaces_py.ros import messages

    root = tmp_path_factory.mktemp("bags")
    config = short_config(0.05, experiment__controller="M2")
    # (no domain named: the launcher leases a free one, locked against the other workers)
    good = run_single_process(config, root / "good", recorder_progress=False)
    out = {"good": good}
    data = mcap_file(good).read_bytes()
    (root / "truncated.mcap").write_bytes(data[: int(len(data) * 0.6)])
    out["truncated"] = root / "truncated.mcap"
    (root / "empty.mcap").write_bytes(b"")
    out["empty"] = root / "empty.mcap"
    (root / "random.mcap").write_bytes(random.Random(7).randbytes(5000))
    out["not_mcap"] = root / "random.mcap"
    crc = rewrite(good, root / "crc.mcap")
    damaged = bytearray(crc.read_bytes())
    damaged[int(len(damaged) * 0.7)] ^= 0xFF
    crc.write_bytes(bytes(damaged))
    out["crc_damaged"] = crc
    out["topic_missing"] = rewrite(
        good, root / "no_truth.mcap",
        lambda topic, t, d: None if topic == contract.TRUTH else d)
    period = config.experiment.period_ns

    def poison(topic: str, t: int, d: bytes) -> bytes:
        if topic == contract.STATE and t == 100 * period:
            msg = deserialize_message(d, JointState)
            msg.position = [math.nan, msg.position[1]]
            return serialize_message(msg)
        return d

    out["nan_values"] = rewrite(good, root / "nan.mcap", poison)
    from xy_contour_control.tools.bag_reader import read_bag
    from xy_contour_control.tools.rebuild import run_id_of

    run = run_id_of(read_bag(good))  # the marker of this run (another run's is ignored)
    assert run
    aborted_marker = serialize_message(messages.run_end(300, period, contract.RUN_ABORTED,
                                                        "x axis controller tripped", 500, run))

    def abort(topic: str, t: int, d: bytes) -> bytes | None:
        if topic == contract.RUN_END:
            return aborted_marker
        return None if t > 300 * period else d

    out["aborted"] = rewrite(good, root / "aborted.mcap", abort)
    tripped_marker = serialize_message(messages.run_end(
        300, period, contract.RUN_TRIPPED, "limits tripped at step 300: x following error "
        "12.500 um beyond the limit 10.000 um", 500, run, "axis_x"))

    def trip(topic: str, t: int, d: bytes) -> bytes | None:
        if topic == contract.RUN_END:
            return tripped_marker
        return None if t > 300 * period else d

    out["tripped"] = rewrite(good, root / "tripped.mcap", trip)
    out["no_marker"] = rewrite(good, root / "no_marker.mcap",
                               lambda topic, t, d: None if topic == contract.RUN_END else d)

    def extra_state(position: list[float]):  # type: ignore[no-untyped-def]
        def edit(topic: str, t: int, d: bytes) -> bytes | list[bytes]:
            if topic == contract.STATE and t == 100 * period:
                msg = deserialize_message(d, JointState)
                msg.position = position
                return [d, serialize_message(msg)]
            return d
        return edit

    # one message of the run no node could use (a state of one axis), beside step 100's own
    out["unusable"] = rewrite(good, root / "unusable.mcap", extra_state([0.5]))
    # a second state for step 100, after the first (which the nodes used)
    out["duplicate"] = rewrite(good, root / "duplicate.mcap", extra_state([0.5, 0.5]))
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    def clock_flood(topic: str, t: int, d: bytes) -> bytes | list[bytes]:
        if topic == contract.CLOCK and t == 100 * period:  # a foreign writer's clocks
            extra = []
            for offset in (7, period // 2, 0):  # off the grid, half a step, the same step
                msg = deserialize_message(d, Clock)
                total = t + offset
                msg.clock.sec, msg.clock.nanosec = divmod(total, 10**9)
                extra.append(serialize_message(msg))
            return [d, *extra]
        return d

    out["clock_flood"] = rewrite(good, root / "clock_flood.mcap", clock_flood)

    def other_config(topic: str, t: int, d: bytes) -> bytes:
        if topic == contract.CONFIG:  # the configuration claims M3; the commands are M2's
            msg = deserialize_message(d, String)
            assert "controller: M2" in msg.data
            msg.data = msg.data.replace("controller: M2", "controller: M3")
            return serialize_message(msg)
        return d

    out["other_config"] = rewrite(good, root / "other_config.mcap", other_config)

    def hostile_config(text: str):  # type: ignore[no-untyped-def]
        def edit(topic: str, t: int, d: bytes) -> bytes:
            if topic == contract.CONFIG:
                msg = deserialize_message(d, String)
                msg.data = text
                return serialize_message(msg)
            return d
        return edit

    bomb = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join(['*' + chr(97 + i)] * 10)}]\n"
        for i in range(8))
    out["config_bomb"] = rewrite(good, root / "config_bomb.mcap", hostile_config(bomb))
    out["config_deep"] = rewrite(good, root / "config_deep.mcap",
                                 hostile_config("x: " + "[" * 5000 + "]" * 5000 + "\n"))
    (root / "not_a_bag").mkdir()
    (root / "not_a_bag" / "notes.txt").write_text("hello")
    out["not_a_bag"] = root / "not_a_bag"
    out["missing"] = root / "nothing_here"
    return out


def test_good_bag_scores_like_the_offline_run(fixtures: dict[str, Path]) -> None:
    scored = score_bag(fixtures["good"])
    r = scored.result
    assert r["status"] == "complete" and r["reason"] == ""
    assert r["steps_scored"] == r["steps_expected"] == 500
    offline = simulate(scored.trace.config).metrics()
    for key in ("contour_error_um", "axis_error_um", "window_s", "controller", "case"):
        assert r[key] == offline[key], key
    assert r["config"]["experiment.controller"] == "M2"


@pytest.mark.parametrize("kind, status, words", [
    ("truncated", "truncated", "ends early"),
    ("crc_damaged", "corrupt", "CRC"),
    ("topic_missing", "corrupt", "/xy/plant/truth"),
    ("nan_values", "corrupt", "non-finite meas_x at step 100"),
    ("aborted", "aborted", "x axis controller tripped"),
])
def test_damaged_bags_score_what_survived(fixtures: dict[str, Path], kind: str, status: str,
                                          words: str) -> None:
    r = score_bag(fixtures[kind]).result
    assert r["status"] == status and words in r["reason"]
    c = r["contour_error_um"]["estimated"]
    assert math.isfinite(c["rms"]) and math.isfinite(c["max"])
    if kind in ("truncated", "nan_values", "aborted"):
        assert 0 < r["steps_scored"] < r["steps_expected"]
        assert f"{r['steps_scored']} of 500 steps scored" in r["reason"]
    if kind == "nan_values":
        assert r["steps_scored"] == 100


@pytest.mark.parametrize("kind, status, reason, scored", [
    ("no_marker", "truncated", "no run-end marker", 500),
    ("unusable", "complete", "1 unusable message(s) ignored (/xy/state: 1)", 500),
    ("duplicate", "corrupt", "1 second message(s) for a step ignored (/xy/state: 1)", 500),
    ("clock_flood", "corrupt", "2 unusable message(s) ignored (/clock: 2); 1 second "
     "message(s) for a step ignored (/clock: 1)", 500),
    ("other_config", "corrupt", "/xy/x/command carries M1, M2's state names ['x', "
     "'x/velocity_filtered', 'x/velocity_integrator', 'x/velocity_reference'], not M3's as "
     "/xy/config says; /xy/y/command carries M1, M2's state names ['y', "
     "'y/velocity_filtered', 'y/velocity_integrator', 'y/velocity_reference'], not M3's as "
     "/xy/config says", 500),
    ("tripped", "tripped", "limits tripped at step 300: x following error 12.500 um beyond "
     "the limit 10.000 um; 301 of 500 steps scored", 301),
    ("aborted", "aborted", "x axis controller tripped; 301 of 500 steps scored", 301),
])
def test_every_status_and_reason_of_the_scorer(fixtures: dict[str, Path], kind: str,
                                               status: str, reason: str, scored: int) -> None:
    """One fixture bag per status and reason: the status, the whole reason and the counts in
    it; what was scored is the good run's trace, step for step (a message beside a step's
    own never replaces it)."""
    r = score_bag(fixtures[kind])
    assert (r.result["status"], r.result["reason"], r.result["steps_scored"]) == (
        status, reason, scored), r.result
    good = score_bag(fixtures["good"]).trace.data
    for name in ("meas_x", "meas_y", "cmd_x", "eps_est"):
        np.testing.assert_array_equal(r.trace.data[name], good[name][:scored])


def test_the_marker_that_ended_the_run_wins_over_follow_ups(fixtures: dict[str, Path]) -> None:
    """A node that saw another end the run answers with a follow-up marker stamped where it
    stood; whatever order the bag holds them in, the scorer reads the one that ended it (and
    a follow-up alone when nothing else survived)."""
    from xy_contour_control.tools.scoring import run_end_of
    from xy_interfaces_py.ros import messages

    recorded = read_bag(fixtures["aborted"])
    (ended,) = recorded.messages[contract.RUN_END]
    run = ended.header.frame_id
    follow = messages.run_end(400, 100_000, contract.RUN_ABORTED, "x axis controller tripped",
                              500, run, "plant", ((contract.FOLLOWS_KEY, "axis_x"),))
    recorded.messages[contract.RUN_END] = [follow, ended]
    end = run_end_of(recorded)
    assert end is not None and contract.FOLLOWS_KEY not in dict(end.values)
    recorded.messages[contract.RUN_END] = [follow]
    end = run_end_of(recorded)
    assert end is not None and end.node == "plant" and dict(end.values)["follows"] == "axis_x"
    # a marker of the run it cannot read (no status) is passed over, not the end of the search
    unreadable = messages.run_end(300, 100_000, contract.RUN_ABORTED, "", 500, run)
    unreadable.status = []
    recorded.messages[contract.RUN_END] = [unreadable, ended]
    end = run_end_of(recorded)
    assert end is not None and end.reason == "x axis controller tripped", end


def test_a_run_that_ended_before_its_first_step_is_aborted_not_corrupt(
        fixtures: dict[str, Path], tmp_path: Path) -> None:
    """A run whose watchdog ended it at step 0 (the plant never got step 0's commands): the
    truth (sent with state 1) and the outputs of step 0 were not all due, so their absence
    is what happened, not damage: `aborted` with the marker's reason."""
    from rclpy.serialization import serialize_message

    from xy_contour_control.tools.rebuild import run_id_of
    from xy_interfaces_py.ros import messages

    run = run_id_of(read_bag(fixtures["good"]))
    reason = "plant: peer lost: no progress for 2 s (steady clock) after step 0"
    marker = serialize_message(messages.run_end(0, 100_000, contract.RUN_ABORTED, reason, 500,
                                                run, "plant"))

    def at_step_0(topic: str, t: int, d: bytes) -> bytes | None:
        if topic == contract.RUN_END:
            return marker
        if topic in (contract.TRUTH, contract.COMMAND["y"]):
            return None
        return d if t == 0 or topic in (contract.REFERENCE, contract.CONFIG) else None

    bag = rewrite(fixtures["good"], tmp_path / "step0.mcap", at_step_0)
    r = score_bag(bag).result
    assert r["status"] == "aborted" and reason in r["reason"], r["reason"]
    assert "before its first step: no /xy/plant/truth, /xy/y/command" in r["reason"]
    assert r["steps_scored"] == 1


@pytest.mark.parametrize("kind, words", [
    ("empty", "empty"), ("not_mcap", "not an MCAP file"), ("not_a_bag", "not a bag"),
    ("missing", "no bag at"),
])
def test_unreadable_inputs_are_one_line_exit_5(fixtures: dict[str, Path], kind: str,
                                               words: str, capsys) -> None:  # type: ignore
    for argv in (["score"], ["bag", "info"], ["compare"], ["plot", "--out", "/tmp/xyc_p"]):
        args = [*argv[:1], *argv[1:2]] if argv[0] == "bag" else argv[:1]
        args += [str(fixtures[kind])] + (argv[1:] if argv[0] == "plot" else [])
        code = main(args)
        err = capsys.readouterr().err
        assert code == 5, (argv, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and words in lines[0] and "Traceback" not in err


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["good", "truncated", "crc_damaged", "topic_missing",
                                  "nan_values", "aborted"])
def test_every_reader_handles_every_scorable_fixture(fixtures: dict[str, Path], kind: str,
                                                     tmp_path: Path, capsys) -> None:  # type: ignore
    expected = 0 if kind == "good" else INCOMPLETE_EXIT
    bag = str(fixtures[kind])
    assert main(["score", bag, "--json", str(tmp_path / "m.json")]) == expected
    assert main(["compare", str(fixtures["good"]), bag]) == expected
    assert main(["bag", "info", bag]) == 0
    assert main(["bag", "echo", bag, contract.STATE, "--limit", "3"]) == 0
    assert main(["plot", bag, "--out", str(tmp_path / "plots")]) == 0
    out = capsys.readouterr()
    assert "Traceback" not in out.err
    assert len(list((tmp_path / "plots").glob("*.png"))) == 5


def test_bag_info_and_echo(fixtures: dict[str, Path], capsys) -> None:  # type: ignore
    assert main(["bag", "info", str(fixtures["good"])]) == 0
    info = capsys.readouterr().out
    assert "Status:           complete" in info
    assert f"Topic: {contract.STATE} | Type: sensor_msgs/msg/JointState | Count: 500" in info
    assert main(["bag", "echo", str(fixtures["good"]), contract.COMMAND["x"], "--limit",
                 "2", "--csv"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith("log_time_ns,header.stamp.sec,header.stamp.nanosec")
    assert len(lines) == 3
    assert main(["bag", "echo", str(fixtures["good"]), "/nope"]) == 3
    assert "not in" in capsys.readouterr().err


def test_bag_echo_of_the_config_is_yaml_that_parses_back(fixtures: dict[str, Path],
                                                        capsys: Any) -> None:
    from xy_contour_control.tools.bag_reader import read_bag

    assert main(["bag", "echo", str(fixtures["good"]), contract.CONFIG]) == 0
    out = capsys.readouterr().out
    message = next(yaml.safe_load_all(out))  # (a stream of documents, one per message)
    recorded = read_bag(fixtures["good"]).messages[contract.CONFIG][0]
    assert message == {"data": recorded.data}
    assert "data: |" in out  # (a block a reader can read, not one quoted line)
    params = yaml.safe_load(message["data"])["/**"]["ros__parameters"]
    assert params["experiment"]["case"] == "0"


_LEAF = (st.none() | st.booleans() | st.integers(-2**63, 2**64) | st.floats()
         | st.text(max_size=30) | st.sampled_from(["true", "null", "1e-05", "a: b", "- x",
                                                  "#c", "x\ny\n", " x\n  y", "x\n\n",
                                                  "[a, b]", "'q'", "~", ""]))
_PLAIN = st.recursive(_LEAF, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(
    st.from_regex(r"[a-z_][a-z0-9_]{0,8}", fullmatch=True), inner, min_size=1, max_size=4),
    max_leaves=12)


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(st.from_regex(r"[a-z_][a-z0-9_]{0,8}", fullmatch=True), _PLAIN,
                       min_size=1, max_size=5))
def test_echoed_messages_read_back_as_they_were(message: dict[str, Any]) -> None:
    from xy_contour_control.tools.inspection import yaml_text

    back = yaml.safe_load(yaml_text(message) + "\n")  # (as printed: a line each)

    def same(a: Any, b: Any) -> bool:
        if isinstance(a, float) and math.isnan(a):
            return isinstance(b, float) and math.isnan(b)
        if isinstance(a, dict):
            return isinstance(b, dict) and a.keys() == b.keys() and all(
                same(a[k], b[k]) for k in a)
        if isinstance(a, list):
            return isinstance(b, list) and len(a) == len(b) and all(map(same, a, b))
        return type(a) is type(b) and a == b

    assert same(message, back), (message, yaml_text(message), back)
    assert same(message, next(yaml.safe_load_all(yaml_text(message) + "\n---\n")))


def test_compare_puts_runs_side_by_side(fixtures: dict[str, Path], tmp_path: Path,
                                        capsys) -> None:  # type: ignore[no-untyped-def]
    other = tmp_path / "copy"
    shutil.copytree(fixtures["good"], other)
    assert main(["compare", str(fixtures["good"]), str(other)]) == 0
    out = capsys.readouterr().out
    assert out.count("M2 case 0") == 2 and "     0.0     0.0" in out


FIXTURES = Path(__file__).parent / "fixtures"


def test_a_bag_recorded_before_the_floor_plan_still_scores(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """``fixtures/bag_0_1_m2_case2_delay1``: 300 steps of M2, Case 2 (the weights land at
    10 ms), coupling delay 1, recorded by the single-process graph of version 0.1 before the
    code was reorganised. It still scores complete, to the offline run's trace, bit for bit.

    One law changed since, on purpose: the path speed ``|v*|`` of the coupling law is now
    ``sqrt(vx^2 + vy^2)`` (exactly rounded everywhere) where 0.1 used CPython's
    ``math.hypot``; the offline run here uses 0.1's formula, so that everything else is held
    to the last bit."""
    import math

    from xy_contour_control.core import coupling
    from xy_contour_control.core.trace import TRACE_COLUMNS
    from xy_contour_control.tools.rebuild import trace_from_bag

    def law_of_0_1(cos_t, sin_t, kpx, kvx, kax, kpy, kvy, kay, estimate, kind, c0, c1, t,  # type: ignore[no-untyped-def]
                   rx, ry, vx, vy, ax, ay, mx, my):
        assert estimate == coupling.TANGENT  # (0.1 knew only (4); its bag asks for nothing)
        speed = math.hypot(vx, vy)  # the one difference from coupling.coupling_law
        if speed > 0.0:
            cos_t, sin_t = vx / speed, vy / speed
        eps = -sin_t * (rx - mx) + cos_t * (ry - my)
        nx, ny = -sin_t * eps, cos_t * eps
        return eps, cos_t, sin_t, kpx * nx, kvx * nx, kax * nx, kpy * ny, kvy * ny, kay * ny

    monkeypatch.setattr(coupling, "coupling_law", law_of_0_1)

    bag = FIXTURES / "bag_0_1_m2_case2_delay1"
    scored = score_bag(bag)
    assert scored.result["status"] == "complete" and scored.result["steps_scored"] == 300
    config = scored.trace.config
    assert (config.experiment.controller, config.experiment.case,
            config.experiment.coupling_delay_steps) == ("M2", "2", 1)
    offline = simulate(config, engine="reference")
    recorded = trace_from_bag(bag)
    for name in TRACE_COLUMNS:
        assert np.array_equal(recorded.data[name], offline.data[name]), name


@pytest.mark.slow
def test_a_bag_cut_anywhere_reads_in_one_line_or_scores(fixtures: dict[str, Path],
                                                        tmp_path: Path, capsys) -> None:  # type: ignore
    """30 random cut points and 15 in the last kilobytes (inside the summary and the footer,
    where a record runs past the end): score, bag info and bag echo either read what
    survived (exit 0 or 6) or refuse in one line (exit 5; 3 for echo when the topic asked
    for is not in what survived); never a traceback."""
    data = mcap_file(fixtures["good"]).read_bytes()
    rng = random.Random(11)
    cuts = sorted({rng.randrange(len(MAGIC_AND_HEADER), len(data)) for _ in range(30)}
                  | {len(data) - rng.randrange(1, 3000) for _ in range(15)})
    for cut in cuts:
        path = tmp_path / f"cut_{cut}.mcap"
        path.write_bytes(data[:cut])
        for argv in (["score", str(path)], ["bag", "info", str(path)],
                     ["bag", "echo", str(path), contract.STATE, "--limit", "1"]):
            code = main(argv)
            err = capsys.readouterr().err
            if code == 3:  # bag echo of a topic the cut bag no longer holds: a user's input
                assert argv[1] == "echo" and "is not in" in err, err
            else:
                assert code in (0, 5, INCOMPLETE_EXIT), (cut, argv, err)
            assert "Traceback" not in err
            if code == 5:
                assert len(err.strip().splitlines()) == 1, err


MAGIC_AND_HEADER = b"\x89MCAP0\r\n" + b"\0" * 16


@pytest.mark.parametrize("files, words", [
    ("[missing.mcap]", "names 'missing.mcap' as the bag's file"),
    ("[.]", "names '.' as the bag's file"),
    ("[7]", "names 7 as the bag's file"),
    ("oops", "names 'oops' as the bag's file"),
])
def test_a_metadata_file_naming_no_file_is_one_line(fixtures: dict[str, Path], tmp_path: Path,
                                                    files: str, words: str, capsys) -> None:  # type: ignore
    bag = tmp_path / "bag"
    shutil.copytree(fixtures["good"], bag)
    meta = bag / "metadata.yaml"
    text = meta.read_text()
    start = text.index("relative_file_paths:")
    end = text.index("\n", text.index("\n", start) + 1)
    meta.write_text(text[:start] + f"relative_file_paths: {files}" + text[end:])
    assert main(["score", str(bag)]) == 5
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_a_bag_asking_for_a_huge_run_scores_within_the_bag(fixtures: dict[str, Path],
                                                          tmp_path: Path) -> None:
    """A bag whose configuration asks for 1e9 s (10^13 steps), as a long `xyc graph` stopped
    early leaves: scoring allocates by what the bag holds, not by what the config claims."""
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import String

    def longer(topic: str, t: int, d: bytes) -> bytes:
        if topic == contract.CONFIG:
            msg = deserialize_message(d, String)
            msg.data = msg.data.replace("duration_s: 0.05", "duration_s: 1.0e9")
            assert "1.0e9" in msg.data
            return serialize_message(msg)
        return d

    bag = rewrite(fixtures["good"], tmp_path / "long.mcap", longer)
    r = score_bag(bag).result
    assert r["steps_expected"] == 10**13 and r["steps_scored"] == 500
    assert r["status"] == "truncated"


def test_an_offline_run_too_long_for_memory_is_refused_in_one_line(capsys) -> None:  # type: ignore
    assert main(["sim", "--duration", "1e9"]) == 3
    err = capsys.readouterr().err
    assert "10,000,000,000,000 steps" in err and "GB are available" in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("cut", [pytest.param(0.3, marks=pytest.mark.slow), 0.6,
                                 pytest.param(0.9, marks=pytest.mark.slow), 0.999])
def test_recover_makes_a_complete_bag_of_a_cut_one(fixtures: dict[str, Path], tmp_path: Path,
                                                   cut: float, capsys) -> None:  # type: ignore
    """A bag cut anywhere: `xyc bag recover` writes a complete, indexed bag of what precedes
    the cut (summary, footer, metadata.yaml with the run's id) that scores `truncated` (the
    run end was cut off) or, cut inside the summary, `complete`, its steps equal to the
    original's; a bag with a bad chunk CRC recovers up to it; it says how many messages it
    kept."""
    from xy_contour_control.tools.rebuild import run_id_of

    data = mcap_file(fixtures["good"]).read_bytes()
    cut_file = tmp_path / "cut.mcap"
    cut_file.write_bytes(data[:int(len(data) * cut)])
    for source, problem in ((cut_file, "the file ends early"),
                            (fixtures["crc_damaged"], "CRC check failed")):
        out = tmp_path / f"rec_{source.stem}"
        code = main(["bag", "recover", str(source), "--out", str(out)])
        printed = capsys.readouterr()
        if code == 5:  # cut before the run's /xy/config: nothing to recover, one line
            assert "nothing to recover" in printed.err and source == cut_file
            continue
        assert code == 0 and problem in printed.out, printed
        recovered = read_bag(out)
        assert recovered.ending == "complete"
        # every message a plain read finds before the damage is kept, and nothing else
        damaged = read_bag(source)
        assert {t: len(m) for t, m in recovered.messages.items()} == {
            t: len(m) for t, m in damaged.messages.items()}
        assert recovered.log_times == damaged.log_times
        total = sum(len(m) for m in damaged.messages.values())
        assert (f"recovered {total} messages ({len(damaged.messages[contract.STATE])} steps "
                f"of {contract.STATE})") in printed.out, printed.out
        meta = yaml.safe_load((out / "metadata.yaml").read_text())
        assert meta["rosbag2_bagfile_information"]["custom_data"]["xy_contour.run_id"] == (
            run_id_of(read_bag(fixtures["good"])))
        scored = score_bag(out)
        assert scored.result["steps_scored"] == score_bag(source).result["steps_scored"]
        original = score_bag(fixtures["good"]).trace.data
        n = scored.result["steps_scored"]
        status = scored.result["status"]  # truncated or better: complete when all survived
        assert n > 0 and (status == "truncated" or (
            status == "complete" and n == scored.result["steps_expected"])), scored.result
        np.testing.assert_array_equal(scored.trace.data["meas_x"], original["meas_x"][:n])
        assert main(["bag", "recover", str(source), "--out", str(out)]) == 3  # exists
        assert "exists already" in capsys.readouterr().err


def _every_reader_in_one_line(bag: Path, out: Path, capsys: Any) -> None:
    """Every reader verb on ``bag`` scores, prints, recovers or refuses in one line with its
    documented code; never an exception."""
    for argv, codes in ((["score", str(bag)], {0, 5, 6}), (["bag", "info", str(bag)], {0, 5}),
                        (["bag", "echo", str(bag), contract.STATE, "--limit", "2"], {0, 3, 5}),
                        (["bag", "recover", str(bag), "--out", str(out)], {0, 5})):
        code = main(argv)
        err = capsys.readouterr().err
        assert code in codes, (argv, code, err)
        assert "Traceback" not in err
        if code not in (0, INCOMPLETE_EXIT):  # a refusal: one line (6 is a score)
            assert len(err.strip().splitlines()) == 1, (argv, err)


@pytest.mark.slow
@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(flips=st.lists(st.tuples(st.floats(0.0, 1.0, exclude_max=True),
                                st.integers(0, 7)), min_size=1, max_size=3))
def test_bit_flips_anywhere_give_one_line_or_a_score(fixtures: dict[str, Path], tmp_path: Path,
                                                     capsys, flips) -> None:  # type: ignore
    """1 to 3 flipped bits anywhere in a bag (40 examples): every reader verb scores,
    prints, recovers or refuses in one line with its documented code; never an exception."""
    data = bytearray(mcap_file(fixtures["good"]).read_bytes())
    for where, bit in flips:
        data[int(where * len(data))] ^= 1 << bit
    bag = tmp_path / "flipped.mcap"
    bag.write_bytes(bytes(data))
    out = tmp_path / "rec"
    shutil.rmtree(out, ignore_errors=True)
    _every_reader_in_one_line(bag, out, capsys)


@pytest.mark.parametrize("top", [0x7F, 0x01, 0x00])
def test_a_chunk_whose_data_length_is_damaged_gives_one_line_or_a_score(
        fixtures: dict[str, Path], tmp_path: Path, capsys, top: int) -> None:  # type: ignore
    """The first chunk's data length with its top byte set (2^63 - 1 and up: an impossible
    read, OverflowError or MemoryError inside mcap; found by the bit-flip test once, on one
    session's fixture bag): every reader verb scores, prints, recovers or refuses in one
    line, never an exception. (A top byte of 0: the length unchanged, the bag whole.)"""
    import struct as packing

    data = bytearray(mcap_file(fixtures["good"]).read_bytes())
    at = 8  # (past the magic: records of opcode, length, content)
    while data[at] != 0x06:  # the first chunk
        at += 9 + packing.unpack_from("<Q", data, at + 1)[0]
    field = at + 9 + 8 + 8 + 8 + 4  # start, end, uncompressed size, CRC
    field += 4 + packing.unpack_from("<I", data, field)[0]  # the compression's name
    data[field + 7] = top  # (the most significant byte of the records' length)
    bag = tmp_path / "long_chunk.mcap"
    bag.write_bytes(bytes(data))
    out = tmp_path / "rec"
    _every_reader_in_one_line(bag, out, capsys)
    if top == 0x00:
        assert main(["score", str(bag)]) == 0


def test_the_lean_message_path_writes_the_libraries_bytes() -> None:
    """The recorder's ``add_message`` (one struct call a record) leaves the file the mcap
    library's own writer makes, byte for byte: chunks of several channels, times out of
    order, sequences, a message larger than a chunk, the summary and its statistics."""
    import io
    import random

    from xy_contour_control.ros.bag_writer import mcap_writer

    rng = random.Random(7)
    messages = [(rng.choice((1, 2, 3)), rng.randrange(0, 10**9), rng.randbytes(rng.choice(
        (0, 1, 84, 200, 70_000))), i) for i in range(3000)]
    files = []
    for lean in (False, True):
        stream = io.BytesIO()
        writer = mcap_writer(stream, lean=lean)
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
        for topic in ("/a", "/b", "/c"):
            writer.register_channel(topic, "cdr", schema, {"k": topic})
        for channel, time_ns, data, sequence in messages:
            writer.add_message(channel, time_ns, data, time_ns + 1, sequence)
        writer.finish()
        files.append(stream.getvalue())
    assert len(files[0]) > 100_000
    assert files[1] == files[0]


def test_the_lean_message_path_only_with_the_mcap_it_was_written_for(monkeypatch: Any) -> None:
    """The lean ``add_message`` writes mcap 1.6.0's private state: with any other version
    installed the writer is the library's own, untouched."""
    import io

    from xy_contour_control.ros import bag_writer

    assert bag_writer.lean_writes()  # (the pinned version is the installed one)
    lean = bag_writer.mcap_writer(io.BytesIO())
    assert lean.add_message.__func__ is bag_writer._lean_add_message
    monkeypatch.setattr("importlib.metadata.version", lambda name: "1.7.0")
    own = bag_writer.mcap_writer(io.BytesIO())
    assert "add_message" not in vars(own)


@pytest.mark.parametrize("step", [0, 1])
def test_a_non_finite_value_at_the_first_steps(fixtures: dict[str, Path], tmp_path: Path,
                                               step: int) -> None:
    """A non-finite reading at step 0 leaves nothing to score (one BagError); at step 1 the
    one step before it is scored, `corrupt`."""
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    from xy_interfaces_py.errors import BagError

    def poison(topic: str, t: int, d: bytes) -> bytes:
        if topic == contract.STATE and t == step * 100_000:
            msg = deserialize_message(d, JointState)
            msg.position = [math.nan, msg.position[1]]
            return serialize_message(msg)
        return d

    bag = rewrite(fixtures["good"], tmp_path / "nan.mcap", poison)
    if step == 0:
        with pytest.raises(BagError, match="nothing to score: non-finite meas_x at step 0"):
            score_bag(bag)
        return
    r = score_bag(bag).result
    assert (r["status"], r["steps_scored"]) == ("corrupt", 1), r
    assert "non-finite meas_x at step 1" in r["reason"]


def test_a_run_that_ended_after_its_first_step_misses_what_was_due(
        fixtures: dict[str, Path], tmp_path: Path) -> None:
    """As the run ended before its first step, but one step later (two states: the plant
    made step 0): step 0's truth and commands were due, and their absence is damage:
    `corrupt`, the topics named."""
    from rclpy.serialization import serialize_message

    from xy_contour_control.tools.rebuild import run_id_of
    from xy_interfaces_py.ros import messages

    run = run_id_of(read_bag(fixtures["good"]))
    marker = serialize_message(messages.run_end(1, 100_000, contract.RUN_ABORTED,
                                                "plant: peer lost", 500, run, "plant"))

    def at_step_1(topic: str, t: int, d: bytes) -> bytes | None:
        if topic == contract.RUN_END:
            return marker
        if topic in (contract.TRUTH, contract.COMMAND["y"]):
            return None
        return d if t <= 100_000 or topic in (contract.REFERENCE, contract.CONFIG) else None

    r = score_bag(rewrite(fixtures["good"], tmp_path / "step1.mcap", at_step_1)).result
    assert r["status"] == "corrupt", r
    assert "topics missing: /xy/plant/truth, /xy/y/command" in r["reason"], r["reason"]


def test_the_damage_comes_first_in_the_reason(fixtures: dict[str, Path], tmp_path: Path) -> None:
    """A bag both cut short and holding a non-finite value: the cut outranks the value (the
    status is truncated), and the reason names every finding in rank order: the damage to
    the file first, then the value, the marker the cut took, then the count."""
    data = mcap_file(fixtures["nan_values"]).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.8)])
    r = score_bag(cut).result
    parts = r["reason"].split("; ")
    assert r["status"] == "truncated" and "ends early" in parts[0], r["reason"]
    assert parts[1].startswith("non-finite meas_x at step 100") and parts[2:] == [
        "no run-end marker", "100 of 500 steps scored"], r["reason"]
    assert r["findings"] == ["cut_file", "not_finite", "no_marker", "steps_missing"]


def test_a_damaged_chunk_comes_first_in_the_reason(fixtures: dict[str, Path],
                                                  tmp_path: Path) -> None:
    """A bag with a failed chunk CRC that also holds a non-finite value before the damage:
    corrupt, the reason names the damage to the file first, then the value."""
    crc = rewrite(fixtures["nan_values"], tmp_path / "nan_crc.mcap")
    damaged = bytearray(crc.read_bytes())
    damaged[int(len(damaged) * 0.7)] ^= 0xFF
    crc.write_bytes(bytes(damaged))
    r = score_bag(crc).result
    parts = r["reason"].split("; ")
    assert r["status"] == "corrupt" and "CRC" in parts[0], r["reason"]
    assert parts[1].startswith("non-finite meas_x at step 100"), r["reason"]


def test_the_realtime_figures_of_hand_built_records() -> None:
    """The ``realtime`` section from five hand-built records (a free-running plant at 1 kHz
    asked, 4 ms of wall time): the achieved rate is records over the last wall time, a
    deadline miss is a step late by more than a period (exactly one period is not), a late
    step applied an older command, ages are step minus the command's step (-1: none yet);
    without a marker the rate asked is the one achieved; no records, no division."""
    from xy_contour_control.tools.scoring import realtime_metrics

    applied = [contract.Applied((-1, -1), (0.0, 0.0), 0.0, 0.0),
               contract.Applied((1, 0), (1.0, 1.0), 0.0005, 0.001),
               contract.Applied((2, 2), (1.0, 1.0), 0.001, 0.002),
               contract.Applied((3, 2), (1.0, 1.0), 0.0015, 0.003),
               contract.Applied((4, 4), (1.0, 1.0), 0.0, 0.004)]
    marker = contract.RunEnd(contract.RUN_COMPLETE, "", 5, "plant",
                             (("realtime_rate_hz", "1000.0"),))
    r = realtime_metrics(applied, marker)
    assert (r["rate_hz"], r["achieved_hz"], r["wall_s"]) == (1000.0, 1250.0, 0.004)
    assert r["deadline_misses"] == 1
    assert r["late_steps"] == {"x": 1, "y": 3}
    ages_y = [1, 1, 0, 1, 0]  # k - command step: 0 - -1, 1 - 0, 2 - 2, 3 - 2, 4 - 4
    assert r["command_age_steps"]["y"]["mean"] == pytest.approx(np.mean(ages_y))
    assert r["command_age_steps"]["y"]["max"] == 1
    assert r["command_age_steps"]["x"] == {"mean": pytest.approx(0.2), "max": 1,
                                           "p99": pytest.approx(np.percentile([1, 0, 0, 0, 0],
                                                                              99))}
    assert realtime_metrics(applied, None)["rate_hz"] == 1250.0
    # a rate below one step a second: a miss is a step more than 2 s late
    slow = contract.RunEnd(contract.RUN_COMPLETE, "", 5, "plant", (("realtime_rate_hz", "0.5"),))
    late = [contract.Applied((k, k), (0.0, 0.0), late_s, 0.001 * k)
            for k, late_s in enumerate((0.0, 2.0, 2.5, 9.0))]
    assert realtime_metrics(late, slow)["deadline_misses"] == 2
    empty = realtime_metrics([], None)
    assert (empty["rate_hz"], empty["achieved_hz"], empty["wall_s"],
            empty["deadline_misses"]) == (0.0, 0.0, 0.0, 0)
    assert empty["command_age_steps"]["x"] == {"mean": 0.0, "p99": 0.0, "max": 0}


def eps_by_eq_4(data: dict[str, np.ndarray]) -> np.ndarray:
    """The contour error estimate (4)-(5) written out from the paper, step by step:
    ``eps = -sin(theta) e_x + cos(theta) e_y`` with ``e = r - p`` and ``theta`` the angle of the
    reference velocity (held where the reference stands still; 0 before it first moves)."""
    cos_t, sin_t = 1.0, 0.0
    out = np.empty(len(data["t"]))
    for k in range(len(out)):
        vx, vy = float(data["ref_vx"][k]), float(data["ref_vy"][k])
        speed = math.sqrt(vx * vx + vy * vy)
        if speed > 0.0:
            cos_t, sin_t = vx / speed, vy / speed
        out[k] = (-sin_t * (float(data["ref_x"][k]) - float(data["meas_x"][k]))
                  + cos_t * (float(data["ref_y"][k]) - float(data["meas_y"][k])))
    return out


def test_without_the_coupling_nodes_output_the_estimate_comes_from_eq_4(
        fixtures: dict[str, Path], tmp_path: Path) -> None:
    """A bag without ``/xy/compensation`` is corrupt (a topic of the run is missing), and
    what it scores is the estimate (4) recomputed from the reference and the encoder: the
    equation written out here, and the very values the coupling node had sent (M2 acts on
    the same estimate), so the contour figures do not change."""
    bag = rewrite(fixtures["good"], tmp_path / "no_compensation.mcap",
                  lambda topic, t, d: None if topic == contract.COMPENSATION else d)
    scored = score_bag(bag)
    assert (scored.result["status"], scored.result["reason"]) == (
        "corrupt", f"topics missing: {contract.COMPENSATION}"), scored.result
    data = scored.trace.data
    np.testing.assert_array_equal(data["eps_est"], eps_by_eq_4(data))
    good = score_bag(fixtures["good"])
    np.testing.assert_array_equal(data["eps_est"], good.trace.data["eps_est"])
    for name, value in good.result.items():
        if name.startswith("eps"):
            assert scored.result[name] == value, name


def test_a_parameter_change_is_scored_at_its_step_and_time(fixtures: dict[str, Path],
                                                           tmp_path: Path) -> None:
    """A change a node applied at step 100 (of a 0.1 ms period) is listed by the scorer at
    its step, its time (10 ms), its node and its values."""
    from rclpy.serialization import serialize_message

    from xy_contour_control.tools.rebuild import run_id_of
    from xy_interfaces_py.ros import messages

    good = fixtures["good"]
    period = score_bag(good).trace.config.experiment.period_ns
    change = contract.ParameterChange(100, "coupling_node", {"control.m2.cx": "300.0"})
    message = serialize_message(messages.parameter_change(period, change,
                                                          run_id_of(read_bag(good)) or ""))

    def add(topic: str, t: int, d: bytes) -> bytes | list[object]:
        if topic == contract.STATE and t == 100 * period:
            return [d, (contract.PARAMETER_CHANGES, message)]
        return d

    result = score_bag(rewrite(good, tmp_path / "changed.mcap", add)).result
    assert result["status"] == "complete", result
    assert result["parameter_changes"] == [{"step": 100, "t_s": pytest.approx(0.01, rel=1e-12),
                                            "node": "coupling_node",
                                            "values": {"control.m2.cx": "300.0"}}]
    assert "parameter_changes" not in score_bag(good).result


#: 200 steps of M2 run free at 500 steps/s in one process (``tests/fixtures/README.md``):
#: the plant stepped on the wall clock and recorded which command each step applied.
REALTIME = FIXTURES / "bag_realtime_m2_500hz"


def test_a_free_run_bag_keeps_its_books() -> None:
    """The recorded free run scores complete with every step's books in order (the checks of
    ``test_realtime.py``, on a bag made once, so that they run in the fast tier)."""
    from .test_realtime import check_bookkeeping

    result = check_bookkeeping(REALTIME)
    assert result["realtime"]["rate_hz"] == 500.0
    assert result["steps_scored"] == 200


def test_a_free_run_whose_controllers_sent_nothing_is_still_complete(tmp_path: Path) -> None:
    """In a free run the plant never waits: a coupling node and an X controller that sent
    nothing before the run ended are what happened, not damage. The run is complete, the
    reason names both topics, the estimate is (4) recomputed, the real-time figures are the
    run's. A coupling node whose last steps never came: its estimate where it was sent, (4)
    where it was not."""
    base = score_bag(REALTIME)
    silent = score_bag(rewrite(REALTIME, tmp_path / "silent.mcap", lambda topic, t, d: None
                               if topic in (contract.COMPENSATION, contract.COMMAND["x"])
                               else d)).result
    assert silent["status"] == "complete", silent
    assert silent["reason"] == (f"sent nothing before the run ended: {contract.COMPENSATION}, "
                                f"{contract.COMMAND['x']}"), silent
    assert silent["realtime"] == base.result["realtime"]
    period = base.trace.config.experiment.period_ns
    cut = rewrite(REALTIME, tmp_path / "cut.mcap", lambda topic, t, d: None
                  if topic == contract.COMPENSATION and t >= 150 * period else d)
    scored = score_bag(cut)
    assert scored.result["status"] == "complete", scored.result
    eps = scored.trace.data["eps_est"]
    np.testing.assert_array_equal(eps[:150], base.trace.data["eps_est"][:150])
    np.testing.assert_array_equal(eps[150:], eps_by_eq_4(scored.trace.data)[150:])
    # where the plant's own topics are missing, the run is damaged, free or not
    no_state = score_bag(rewrite(REALTIME, tmp_path / "no_truth.mcap", lambda topic, t, d: None
                                 if topic == contract.TRUTH else d)).result
    assert no_state["status"] == "corrupt" and contract.TRUTH in no_state["reason"], no_state


@pytest.mark.parametrize("kind, words", [("config_bomb", "aliases"),
                                         ("config_deep", "nests deeper")])
def test_a_hostile_configuration_in_a_bag_is_one_line(fixtures: dict[str, Path], capsys: Any,
                                                     kind: str, words: str) -> None:
    """A bag whose /xy/config is an alias bomb or nested 5,000 deep: ``xyc score`` refuses
    it in one line (exit 5) from the text's size, nothing expanded; ``xyc bag info`` lists
    the bag and says why it cannot be scored (exit 0, as for any unscorable bag)."""
    code = main(["score", str(fixtures[kind])])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 5 and len(err) == 1, err
    assert "/xy/config" in err[0] and words in err[0], err
    assert main(["bag", "info", str(fixtures[kind])]) == 0
    status = [line for line in capsys.readouterr().out.splitlines()
              if line.startswith("Status:")]
    assert len(status) == 1 and "unscorable" in status[0] and words in status[0], status


def _everything_scored(path: Path) -> Any:
    """A score's every output (the metrics JSON without the path, the trace's columns as
    bytes, the rebuild's books), or the one line of its refusal."""
    from xy_interfaces_py.errors import BagError

    try:
        scored = score_bag(path)
    except BagError as exc:
        return str(exc)
    result = {k: v for k, v in scored.result.items() if k != "bag"}
    rebuilt = scored.rebuilt
    columns = {k: np.asarray(v).tobytes() for k, v in scored.trace.data.items()}
    true = None if scored.trace.eps_true is None else np.asarray(scored.trace.eps_true).tobytes()
    return (result, columns, true, rebuilt.rejected, rebuilt.duplicates, rebuilt.missing_topics,
            rebuilt.contradictions, rebuilt.changes, rebuilt.applied, scored.recorded.ending,
            scored.recorded.problem)


def test_the_bulk_reader_scores_as_decoding_every_message(fixtures: dict[str, Path],
                                                          tmp_path: Path,
                                                          monkeypatch: Any) -> None:
    """The scorer reads the per-step topics in bulk (rows of the bag's bytes, a channel's
    first shape); decoding every message with the general decoder and reading it with the
    contract's readers must give the same verdict, reason, metrics, trace and books, to the
    last bit: on every fixture (other runs' messages, unusable ones, duplicates, a clock
    flood, non-finite values, damage), both hand-made bags, 12 cuts and 12 bit flips."""
    from xy_contour_control.tools import scoring

    data = mcap_file(fixtures["good"]).read_bytes()
    rng = random.Random(5)
    bags = [p for p in fixtures.values() if p.exists()] + [
        FIXTURES / "bag_0_1_m2_case2_delay1", REALTIME]
    for i in range(12):
        cut = tmp_path / f"cut{i}.mcap"
        cut.write_bytes(data[:rng.randrange(len(MAGIC_AND_HEADER), len(data))])
        flipped = bytearray(data)
        flipped[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
        (tmp_path / f"flip{i}.mcap").write_bytes(bytes(flipped))
        bags += [cut, tmp_path / f"flip{i}.mcap"]
    bulk = {p: _everything_scored(p) for p in bags}
    monkeypatch.setattr(scoring, "read_for_trace", read_bag)
    for path in bags:
        assert _everything_scored(path) == bulk[path], path
    assert sum(isinstance(v, tuple) and v[0]["status"] == "complete" for v in bulk.values()) >= 3


def test_the_per_step_topics_of_a_run_are_read_in_bulk(fixtures: dict[str, Path]) -> None:
    """Of a run's bag, every per-step message is read in bulk but the reference's last
    (a shorter window): a shape the bulk reader stopped recognising would cost the scorer
    its speed with no answer changing."""
    from xy_contour_control.tools.rebuild import read_for_trace

    recorded = read_for_trace(fixtures["good"])
    for topic in (*contract.PER_STEP_TOPICS, contract.REFERENCE):
        rows = recorded.columns[topic]
        assert rows.count == sum(len(part[1]) for part in rows.parts) + len(rows.decoded)
        assert len(rows.decoded) <= (1 if topic == contract.REFERENCE else 0), topic
        assert rows.count >= 500 // contract.REFERENCE_POINTS  # (a run of 500 steps)
    assert set(recorded.messages) >= {contract.CONFIG, contract.RUN_END}


def test_a_rebuild_lets_go_of_the_rows_it_took(fixtures: dict[str, Path]) -> None:
    """The trace rebuilt from rows read in bulk holds the bag's steps once: every topic's
    parts are let go as they are taken, and taking them again is an error, not a trace of
    empty topics."""
    from xy_contour_control.tools.rebuild import read_for_trace, rebuild

    recorded = read_for_trace(fixtures["good"])
    counts = {t: recorded.count(t) for t in recorded.columns}
    rebuilt = rebuild(recorded)
    assert len(rebuilt.trace.data["t"]) == rebuilt.steps_expected
    assert all(rows.parts is None for rows in recorded.columns.values()
               if rows.count), recorded.columns
    assert {t: recorded.count(t) for t in recorded.columns} == counts
    with pytest.raises(RuntimeError, match="taken already"):
        rebuild(recorded)


@pytest.mark.parametrize("found, status", [
    ({}, "complete"),
    ({"FOREIGN": ""}, "corrupt"),
    ({"RUN_ENDED": "tripped", "FOREIGN": "", "STEPS_MISSING": ""}, "tripped"),
    ({"RUN_ENDED": "aborted", "STEPS_MISSING": ""}, "aborted"),
    ({"CUT_FILE": "", "RUN_ENDED": "aborted"}, "truncated"),
    ({"CUT_FILE": "", "NOT_FINITE": ""}, "truncated"),
    ({"NOT_FINITE": "", "NO_MARKER": ""}, "corrupt"),
    ({"TOPICS_MISSING": "", "RUN_ENDED": "tripped"}, "corrupt"),
    ({"NO_MARKER": "", "STEPS_MISSING": "", "FOREIGN": ""}, "truncated"),
    ({"DAMAGED_FILE": "", "RUN_ENDED": "tripped"}, "corrupt"),
])
def test_the_status_is_the_first_findings(found: dict[str, str], status: str) -> None:
    """The status of a set of findings is the first's in rank order, whatever else is
    found (the run's own verdict only when nothing outranks it)."""
    from xy_contour_control.tools.scoring import Finding, status_of

    assert status_of({Finding[k]: v for k, v in found.items()}) == status
