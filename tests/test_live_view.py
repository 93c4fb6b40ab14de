"""The live view (``xyc graph --live-view``): a Foxglove WebSocket client, headless, during a
real run; the layout the project ships."""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from xy_contour_control.ros.bag_writer import BagWriter
from xy_interfaces_py import contract

from .tools.foxglove_client import Client

XYC = str(Path(sys.executable).with_name("xyc"))
SHORT = ["--duration", "0.5", "--set", "experiment.window_start_s=0"]


def _messages(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    """Every message of the bag by topic, in the file's order: (log time, bytes)."""
    from mcap.reader import make_reader

    out: dict[str, list[tuple[int, bytes]]] = {}
    with open(next(bag.glob("*.mcap")), "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((message.log_time, message.data))
    return out


def _graph(bag: Path, *extra: str) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([XYC, "graph", "--single-process", "--bag", str(bag), *SHORT,
                             *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)


def _port(proc: subprocess.Popen[str], deadline: float) -> tuple[int, list[str]]:
    """The port the run prints, and the lines before it."""
    lines: list[str] = []
    assert proc.stderr is not None
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if not line:
            break
        lines.append(line)
        found = re.search(r"live view on ws://127\.0\.0\.1:(\d+)", line)
        if found:
            return int(found.group(1)), lines
    pytest.fail(f"no live-view line: {''.join(lines)}")


@pytest.mark.slow
@pytest.mark.alone
def test_a_client_gets_every_channel_and_the_bag_is_the_same_with_clients_coming_and_going(
        tmp_path: Path) -> None:
    """Client A subscribes before the run steps and stays; client B comes mid-run and
    leaves mid-run. Every recorded topic is a channel with the bag's schema; every payload
    a client got is the bag's message at the same log time, byte for byte; the timeline
    follows sim time; and the bag holds, topic by topic, the same messages as a run without
    the live view (the same run id; the reports on /diagnostics aside: wall-time rates)."""
    run = ["--set", "graph.run_id=rliveview0001"]
    deadline = time.monotonic() + 120.0
    proc = _graph(tmp_path / "live", "--live-view", "0", *run)
    try:
        port, _ = _port(proc, deadline)
        a = Client(f"ws://127.0.0.1:{port}")
        assert a.subscribed.wait(30.0)
        while a.count(contract.STATE) < 1000 and time.monotonic() < deadline:
            time.sleep(0.01)
        b = Client(f"ws://127.0.0.1:{port}", stop_after=200)
        _, err = proc.communicate(timeout=max(deadline - time.monotonic(), 1.0))
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    a.thread.join(30.0)
    b.thread.join(30.0)
    assert not a.received.error and not b.received.error, (a.received.error, b.received.error)
    bag = _messages(tmp_path / "live")
    schemas = BagWriter.topic_schemas()
    advertised = {c["topic"]: c for c in a.received.channels.values()}
    assert set(advertised) == set(contract.RECORDED_TOPICS)
    for topic, channel in advertised.items():
        assert (channel["encoding"], channel["schemaName"], channel["schemaEncoding"],
                channel["schema"]) == ("cdr", *schemas[topic]), topic
    for client in (a, b):
        for topic, got in client.received.messages.items():
            recorded = set(bag[topic])
            assert all(m in recorded for m in got), topic
    stepped = (*contract.PER_STEP_TOPICS, contract.REFERENCE, contract.DIAGNOSTICS)
    assert all(a.count(t) > 0 for t in stepped), {t: a.count(t) for t in stepped}
    assert a.received.closed_by_server  # (the run ended: the server went with it)
    # B came after step 1,000 and left after 200 steps, before the end
    b_state = b.received.messages[contract.STATE]
    assert len(b_state) == 200 and b_state[0][0] > 0
    assert b_state[-1][0] < bag[contract.STATE][-1][0]
    times = a.received.times
    assert times and times == sorted(times) and times[-1] <= bag[contract.CLOCK][-1][0]

    proc = _graph(tmp_path / "plain", *run)
    _, err = proc.communicate(timeout=120.0)
    assert proc.returncode == 0, err
    plain = _messages(tmp_path / "plain")
    assert set(plain) == set(bag)
    for topic in plain:
        if topic != contract.DIAGNOSTICS:
            assert plain[topic] == bag[topic], topic


@pytest.mark.slow
@pytest.mark.alone
def test_the_view_can_serve_every_nth_step_of_the_per_step_topics(tmp_path: Path) -> None:
    """``graph.live_view_every_steps=10``: a per-step topic's messages of every tenth step
    only, the reference and the reports every one; the bag every message."""
    deadline = time.monotonic() + 120.0
    proc = _graph(tmp_path / "bag", "--live-view", "0", "--set",
                  "graph.live_view_every_steps=10", "--set", "graph.diagnostics_period_s=0.05")
    try:
        port, _ = _port(proc, deadline)
        client = Client(f"ws://127.0.0.1:{port}")
        _, err = proc.communicate(timeout=max(deadline - time.monotonic(), 1.0))
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    client.thread.join(30.0)
    bag = _messages(tmp_path / "bag")
    got = client.received.messages
    period = 100_000
    for topic in contract.PER_STEP_TOPICS:
        assert got[topic] and all(t % (10 * period) == 0 for t, _ in got[topic]), topic
        served = [m for m in bag[topic] if m[0] % (10 * period) == 0]
        assert got[topic] == served[len(served) - len(got[topic]):], topic
    for topic in (contract.REFERENCE, contract.DIAGNOSTICS):
        assert got[topic] and set(got[topic]) <= set(bag[topic])
    reference = got[contract.REFERENCE]
    assert reference == bag[contract.REFERENCE][len(bag[contract.REFERENCE]) - len(reference):]


def test_a_port_that_is_taken_is_one_line_and_exit_3_before_the_run(tmp_path: Path) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        done = subprocess.run([XYC, "graph", "--live-view", str(port), "--bag",
                               str(tmp_path / "bag"), *SHORT], capture_output=True, text=True,
                              timeout=60)
    assert done.returncode == 3
    assert done.stderr.splitlines()[-1] == (f"xyc: error: live view: cannot serve on "
                                            f"127.0.0.1:{port}: Address already in use")
    assert "graph:" not in done.stderr and not (tmp_path / "bag").exists()


@pytest.mark.parametrize("port", ["65536", "-1", "80.5", "http"])
def test_a_port_out_of_range_is_refused_in_one_line(tmp_path: Path, port: str) -> None:
    done = subprocess.run([XYC, "graph", "--live-view", port, "--bag", str(tmp_path / "b"),
                           *SHORT], capture_output=True, text=True, timeout=60)
    assert done.returncode in (2, 3) and len(done.stderr.splitlines()) == 1, done.stderr
    assert "--live-view" in done.stderr or "argument" in done.stderr


@pytest.mark.slow
def test_the_recorder_refuses_a_taken_port_before_the_run_with_exit_3(tmp_path: Path) -> None:
    """Taken after `xyc graph` looked (the recorder's own check): the run does not start,
    every process ends, exit 3, no bag."""
    from xy_graph.ros.launcher import RunFailed, run_single_process

    from .conftest import short_config

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(Exception) as refused:
            run_single_process(short_config(0.01), tmp_path / "bag", recorder_progress=False,
                               graph={"graph.live_view_port": port})
    assert getattr(refused.value, "exit_code", None) == 3, refused.value
    assert "Address already in use" in str(refused.value)
    assert not isinstance(refused.value, RunFailed) or refused.value.exit_code == 3
    assert not (tmp_path / "bag").exists()


@pytest.mark.slow
@pytest.mark.alone
def test_a_refusal_at_configure_keeps_its_code_across_processes(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """One process per node, the recorder refusing a taken port at configure: the others
    were configured and send shutdown markers, but the run did not start, and the launcher
    says so with the recorder's code (it said "run aborted", exit 4, before)."""
    from xy_graph.ros.launcher import RunFailed, run_multi_process

    from .conftest import short_config

    monkeypatch.setenv("AMENT_PREFIX_PATH", sys.prefix)
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(RunFailed) as refused:
            run_multi_process(short_config(0.01), tmp_path / "bag",
                              graph={"graph.live_view_port": port})
    assert refused.value.exit_code == 3 and refused.value.by == "recorder"
    assert "the run did not start: recorder refused with exit 3" in str(refused.value)
    assert not (tmp_path / "bag").exists()


def test_the_shipped_layout_is_the_layout_apis_and_names_real_fields() -> None:
    """The file in the package is what the SDK's layout API makes of
    :func:`foxglove_layout`, and every message path in it is a recorded topic and a field
    of its type."""
    from trajectory_msgs.msg import JointTrajectoryPoint

    from xy_contour_control.tools.layout import foxglove_layout, layout_json, layout_path
    from xy_interfaces_py.ros import messages

    assert layout_path().read_text() == layout_json()
    assert foxglove_layout().to_json() == layout_path().read_text().strip()
    document = json.loads(layout_path().read_text())
    paths: list[str] = []

    def walk(node: object) -> None:
        if isinstance(node, dict):
            for key, value in node.items():
                if key in ("value", "xValuePath", "topicPath", "topicToRender"):
                    paths.append(str(value))
                walk(value)
        elif isinstance(node, list):
            for item in node:
                walk(item)

    walk(document)
    assert len(paths) >= 8
    for path in paths:
        topic, _, fields = path.partition(".")
        assert topic in contract.RECORDED_TOPICS, path
        msg = messages.message_type(topic)()
        for part in filter(None, fields.split(".")):
            name = part.split("[")[0]
            assert hasattr(msg, name), path
            msg = JointTrajectoryPoint() if name == "points" else getattr(msg, name)
