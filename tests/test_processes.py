"""A few tests with real node processes, started the way a user starts them."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from xy_contour_control.core.simulator import simulate
from xy_contour_control.core.trace import TRACE_COLUMNS
from xy_contour_control.tools.bag_reader import read_bag
from xy_contour_control.tools.rebuild import trace_from_bag
from xy_contour_control.tools.scoring import score_bag
from xy_graph.ros.launcher import executable
from xy_interfaces_py import contract
from xy_interfaces_py.topology import GRAPH

from .tools.stops import run_shm, still_there

#: Every test here starts processes or runs against the wall clock: the slow tier.
pytestmark = [pytest.mark.slow, pytest.mark.alone]

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent


def env_for(domain_id: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               AMENT_PREFIX_PATH=sys.prefix)
    return env


def test_run_experiment_script_records_and_scores(tmp_path: Path, domain_id: int) -> None:
    bag = tmp_path / "bag"
    done = subprocess.run(
        ["bash", str(ROOT / "scripts" / "run_experiment.sh"), "--bag", str(bag),
         "--controller", "M2", "--duration", "0.04", "--set", "experiment.window_start_s=0.01",
         "--set", "experiment.coupling_delay_steps=1"],
        env=env_for(domain_id), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "contour error [um]" in done.stdout
    trace = trace_from_bag(bag)
    offline = simulate(trace.config)
    for name in TRACE_COLUMNS:
        assert np.array_equal(trace.data[name], offline.data[name]), name


def test_xyc_graph_multi_process_compares_with_offline(tmp_path: Path, domain_id: int) -> None:
    done = subprocess.run(
        [str(VENV_BIN / "xyc"), "graph", "--controller", "M3", "--duration", "0.03",
         "--set", "experiment.window_start_s=0.01", "--bag", str(tmp_path / "bag"),
         "--domain-id", str(domain_id), "--compare-offline"],
        env=env_for(domain_id), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "equals xyc sim's, every sample of every signal" in done.stdout


def test_sigint_stops_the_run_and_closes_the_bag(tmp_path: Path, domain_id: int) -> None:
    bag = tmp_path / "bag"
    proc = subprocess.Popen(
        [str(VENV_BIN / "xyc"), "graph", "--single-process", "--duration", "3",
         "--bag", str(bag), "--domain-id", str(domain_id)],
        env=env_for(domain_id), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    for line in proc.stderr:  # wait until the run is under way
        if line.startswith("recorder:"):
            break
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "stopped by a signal" in err and "Traceback" not in err
    recorded = read_bag(bag)  # closed: the summary is there and every message decodes
    markers = recorded.messages[contract.RUN_END]  # each node's, drained before the close
    assert markers and all({kv.key: kv.value for kv in m.status[0].values}["status"]
                           == "aborted" for m in markers)
    assert len(recorded.messages[contract.STATE]) > 100
    # scored as what happened: aborted by the signal (a step left half done is not corruption)
    scored = score_bag(bag).result
    assert scored["status"] == "aborted" and "stopped by a signal" in scored["reason"], scored


def test_topic_list_and_echo_on_a_live_graph(tmp_path: Path, domain_id: int) -> None:
    env = env_for(domain_id)
    graph = subprocess.Popen(
        [str(VENV_BIN / "xyc"), "graph", "--single-process", "--duration", "4",
         "--bag", str(tmp_path / "bag"), "--domain-id", str(domain_id)],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        assert graph.stderr is not None
        for line in graph.stderr:
            if line.startswith("recorder:"):
                break
        for _ in range(3):  # discovery on a loaded machine can take a while
            listed = subprocess.run([str(VENV_BIN / "xyc"), "topic", "list", "--wait", "3"],
                                    env=env, capture_output=True, text=True, timeout=60)
            assert listed.returncode == 0, listed.stderr
            if contract.STATE in listed.stdout:
                break
        assert f"{contract.STATE} [sensor_msgs/msg/JointState]" in listed.stdout
        assert f"{contract.CLOCK} [rosgraph_msgs/msg/Clock]" in listed.stdout
        echoed = subprocess.run([str(VENV_BIN / "xyc"), "topic", "echo", contract.STATE,
                                 "--once", "--wait", "20"], env=env, capture_output=True,
                                text=True, timeout=60)
        assert echoed.returncode == 0, echoed.stderr
        assert "name: [x, y]" in echoed.stdout and echoed.stdout.count("---") == 1
        missing = subprocess.run([str(VENV_BIN / "xyc"), "topic", "echo", "/nope", "--wait",
                                  "1"], env=env, capture_output=True, text=True, timeout=60)
        assert missing.returncode == 3 and "no publisher of /nope" in missing.stderr
    finally:
        graph.send_signal(signal.SIGINT)
        graph.communicate(timeout=60)


def test_a_hand_started_node_is_driven_through_the_standard_lifecycle_services(
        tmp_path: Path, domain_id: int) -> None:
    """A trajectory node started by hand with ``graph.autostart:=false`` waits unconfigured;
    from another process its standard lifecycle services take it through configure and
    activate (``/trajectory_node/get_state`` says so at each step, the transitions are
    published on ``/trajectory_node/transition_event``), and a shutdown ends it: the run it
    had joined ends aborted with the reason, exit 4, and the shared memory that only it
    mapped (its DDS participant's) is gone with it."""
    import rclpy
    from lifecycle_msgs.msg import TransitionEvent
    from lifecycle_msgs.srv import ChangeState, GetState
    from rclpy.executors import SingleThreadedExecutor

    from xy_graph.ros.node import STACKS_SIGNAL

    spec = next(n for n in GRAPH if n.name == "trajectory_node")
    proc = subprocess.Popen(
        [str(executable(spec.package, spec.executable)), "--ros-args", "-p",
         "graph.autostart:=false", "-p", "graph.run_id:=rhand", "-p", "graph.recorder:=false"],
        env=env_for(domain_id), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    own: set[str] = set()  # its participant's segment, before this process has one to map
    deadline = time.monotonic() + 60
    while not own and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
        own = {name for name in run_shm([proc.pid]) if not name.startswith("fastrtps_port")}
    assert own, "the node maps no segment of its own"
    context = rclpy.Context()
    rclpy.init(args=[], context=context, domain_id=domain_id)
    node = rclpy.create_node("lifecycle_tool", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    events: list[tuple[str, str]] = []
    node.create_subscription(TransitionEvent, "/trajectory_node/transition_event",
                             lambda e: events.append((e.start_state.label,
                                                      e.goal_state.label)), 10)
    get_state = node.create_client(GetState, "/trajectory_node/get_state")
    change = node.create_client(ChangeState, "/trajectory_node/change_state")

    def call(client: object, request: object) -> object:
        future = client.call_async(request)  # type: ignore[attr-defined]
        deadline = time.monotonic() + 30
        while not future.done() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert future.done(), "no answer"
        return future.result()

    def state() -> str:
        return call(get_state, GetState.Request()).current_state.label  # type: ignore

    def transition(label: str) -> bool:
        request = ChangeState.Request()
        request.transition.label = label
        return call(change, request).success  # type: ignore[attr-defined, no-any-return]

    try:
        assert get_state.wait_for_service(timeout_sec=60), proc.stderr
        assert state() == "unconfigured"
        proc.send_signal(STACKS_SIGNAL)  # every thread's stack, and the node goes on
        assert state() == "unconfigured"
        assert transition("configure") and state() == "inactive"
        assert transition("activate") and state() == "active"
        assert transition("shutdown") and state() == "finalized"
        for _ in range(20):
            executor.spin_once(timeout_sec=0.05)
        assert ("configuring", "inactive") in events and ("activating", "active") in events
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 4, err
        assert "shut down by its lifecycle manager" in err and "Traceback" not in err
        assert "(most recent call first)" in err and "in spin_nodes" in err, err
        assert still_there(own) == [], "the node's participant was not deleted at its exit"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
