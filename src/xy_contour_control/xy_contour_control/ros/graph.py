"""Start the node graph: every node in this process on one executor, or one process per node.

Both take the nodes from :data:`xy_interfaces_py.topology.GRAPH`, run in lockstep over topics
with sim time, record a bag and return its path. Every ROS process runs with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` on a domain nobody on this machine uses
(:mod:`xy_interfaces_py.domains`: the one given is refused if it is in use, else a free one is
picked and locked for the run), so that DDS stays on loopback and runs never meet. Every run
gets an identity (``graph.run_id``, drawn here unless given), which every node of the run
checks on every message.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from xy_interfaces_py.config import GRAPH_PARAMETERS, ExperimentConfig
from xy_interfaces_py.domains import DomainLease, clean_shm, lease, mapped_shm
from xy_interfaces_py.errors import InputError, Interrupted, SafetyTrip
from xy_interfaces_py.parameters import dump_params_file
from xy_interfaces_py.ros.environment import ros_environment
from xy_interfaces_py.topology import GRAPH, RECORDER, GraphNode


def new_run_id() -> str:
    """A fresh run identity: ``r`` and 12 hex digits (a letter first: YAML reads every
    spelling as text)."""
    return "r" + uuid.uuid4().hex[:12]


def graph_values(given: Mapping[str, object] | None = None) -> dict[str, object]:
    """The ``graph.*`` values of a run: ``given`` checked, and a fresh ``graph.run_id`` unless
    given."""
    values = dict(given or {})
    resolved = GRAPH_PARAMETERS.resolve(values)
    checked = {name: resolved[name] for name in values}
    if not checked.get("graph.run_id"):
        checked["graph.run_id"] = new_run_id()
    return checked


def executable(package: str, name: str) -> Path:
    """Where ``ros2 run <package> <name>`` finds the node: ``<prefix>/lib/<package>/<name>``."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = Path(get_package_prefix(package))
    except PackageNotFoundError:
        raise InputError(f"package {package} is not in the ament index (AMENT_PREFIX_PATH="
                         f"{os.environ.get('AMENT_PREFIX_PATH', '')}); run scripts/setup.sh"
                         ) from None
    path = prefix / "lib" / package / name
    if not os.access(path, os.X_OK):
        raise InputError(f"{path} is missing or not executable; run scripts/setup.sh")
    return path


def parameter_overrides(values: Mapping[str, object]) -> list[Any]:
    """rclpy parameters for in-process nodes from flat experiment values."""
    from rclpy.parameter import Parameter

    out = []
    for name, value in values.items():
        if value == []:
            continue  # an empty list has no ROS type; the declared default is empty anyway
        if isinstance(value, list):
            out.append(Parameter(name, Parameter.Type.STRING_ARRAY, list(value)))
        else:
            out.append(Parameter(name, value=value))
    return out


def _node_classes() -> dict[str, Callable[..., Any]]:
    """The node class of every executable of :data:`GRAPH` (imports rclpy)."""
    from xy_plant_sim.ros.plant_node import PlantNode

    from .axis_node import AxisNode
    from .coupling_node import CouplingNode
    from .recorder_node import RecorderNode
    from .trajectory_node import TrajectoryNode

    return {"plant_node": PlantNode, "axis_node": AxisNode, "coupling_node": CouplingNode,
            "recorder": RecorderNode, "trajectory_node": TrajectoryNode}


def run_single_process(config: ExperimentConfig, bag: str | Path,
                       domain_id: int | None = None, recorder_progress: bool = True,
                       graph: Mapping[str, object] | None = None) -> Path:
    """Every node in this process, on one EventsExecutor, in a context of its own; ``graph``:
    ``graph.*`` values for every node (:func:`graph_values`)."""
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from xy_interfaces_py.ros.runtime import StopFlag, spin_nodes

    domain = lease(domain_id)
    os.environ.update(ros_environment(domain.domain))
    classes = _node_classes()
    context = rclpy.Context()
    rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
    overrides = parameter_overrides({**config.values, **graph_values(graph)})
    nodes: list[Any] = []
    stop: Callable[[], bool] = StopFlag() if _main_thread() else (lambda: False)
    try:
        for spec in GRAPH:
            kwargs: dict[str, Any] = {
                "context": context, "node_name": spec.name,
                "parameter_overrides": [*overrides, *(Parameter(k, value=v)
                                                      for k, v in spec.parameters)]}
            if spec.name == RECORDER:
                kwargs.update(bag_path=str(bag), progress=recorder_progress)
            nodes.append(classes[spec.executable](**kwargs))
        spin_nodes(nodes, stop)
        if stop():
            raise Interrupted(f"stopped by a signal; bag {bag} closed with an aborted "
                              "run-end marker")
        failures = [n.failure for n in nodes if n.failure]
        if failures:
            raise SafetyTrip("graph", "; ".join(failures))
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
        if isinstance(stop, StopFlag):
            stop.restore()
        domain.release()
    return Path(bag)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def command_line(spec: GraphNode, params: Path, bag: str | Path) -> list[str]:
    """How ``ros2 run`` would start one node of the graph with the run's params file."""
    args = [str(executable(spec.package, spec.executable)), "--ros-args", "--params-file",
            str(params), *spec.ros_arguments()]
    if spec.name == RECORDER:
        args += ["-p", f"bag.path:={bag}"]
    return args


def run_multi_process(config: ExperimentConfig, bag: str | Path, domain_id: int | None = None,
                      timeout_s: float = 3600.0, graph: Mapping[str, object] | None = None
                      ) -> Path:
    """One process per node, each started the way ``ros2 run`` would start it, with the
    run's params file (the experiment and ``graph``'s values)."""
    segments: set[str] = set()
    domain: DomainLease = lease(domain_id)
    env = ros_environment(domain.domain)
    workdir = Path(tempfile.mkdtemp(prefix="xyc_graph_"))
    params = workdir / "experiment.yaml"
    params.write_text(dump_params_file({**config.values, **graph_values(graph)}))
    procs: list[tuple[str, subprocess.Popen[bytes]]] = []
    first: tuple[str, int] | None = None

    def terminate(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, terminate) if _main_thread() else None
    try:
        for spec in GRAPH:
            procs.append((spec.name, subprocess.Popen(command_line(spec, params, bag),
                                                      env=env)))
        deadline = time.monotonic() + timeout_s
        try:
            first = _wait_first_failure(procs, deadline, bag_bound_s(graph), segments)
            if first is not None:
                segments |= mapped_shm(p.pid for _, p in procs if p.poll() is None)
                _peer_lost(procs, first, bag_bound_s(graph))
        except KeyboardInterrupt:
            _stop(procs, signal.SIGINT)
            raise Interrupted(f"stopped by a signal; bag {bag} closed with an aborted "
                              "run-end marker") from None
        _stop(procs, signal.SIGINT)
        if first is not None:
            name, code = first
            exits = [f"{n} exited {_code(p.returncode)}" for n, p in procs]
            unclosed = Path(bag) / f"{Path(bag).name}.mcap"
            if unclosed.is_file() and not (Path(bag) / "metadata.yaml").exists():
                exits.append(f"the recorder did not close its bag: `xyc score {unclosed}` "
                             f"scores what survived, `xyc bag recover {unclosed} --out DIR` "
                             "writes a complete bag of it")
            raise failure_error(name, code, exits)
    finally:
        segments |= mapped_shm(p.pid for _, p in procs if p.poll() is None)
        _stop(procs, signal.SIGKILL)
        if any((p.returncode or 0) < 0 for _, p in procs):
            clean_shm(domain.domain, segments)  # a killed process's files, this run's only
        shutil.rmtree(workdir, ignore_errors=True)
        domain.release()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    return Path(bag)


def _code(returncode: int | None) -> int:
    """A process's exit code as a shell reports it (killed by signal N: 128 + N)."""
    if returncode is None:
        return 0
    return 128 - returncode if returncode < 0 else returncode


def bag_bound_s(graph: Mapping[str, object] | None) -> float:
    """How long the others of a run may take, once one process failed, to end the run, drain
    the bag and exit: the close timeout and the stop's grace time, plus a second."""
    values = GRAPH_PARAMETERS.resolve(dict(graph or {}))
    return float(values["graph.close_timeout_s"]) + 1.5  # type: ignore[arg-type]


def _wait_first_failure(procs: Sequence[tuple[str, subprocess.Popen[bytes]]],
                        deadline: float, bound_s: float, segments: set[str]
                        ) -> tuple[str, int] | None:
    """Wait until every process ended (None) or one failed: its name and exit code. Once
    one ended well (the run is over and its bag closed), the others have ``bound_s`` to
    follow; one that hangs at its exit is killed, with a warning (the bag is whole), its
    shared-memory segments added to ``segments``."""
    ended_at: float | None = None
    killed: set[str] = set()
    while [p.poll() for _, p in procs].count(None):
        now = time.monotonic()
        if now > deadline:
            raise SafetyTrip("graph", "the run did not end in time")
        failed = [(n, p) for n, p in procs if p.returncode not in (None, 0) and n not in killed]
        if failed:
            return failed[0][0], _code(failed[0][1].returncode)
        if ended_at is None and any(p.returncode == 0 for _, p in procs):
            ended_at = now
        elif ended_at is not None and now - ended_at > bound_s:
            for name, p in procs:
                if p.poll() is None:
                    print(f"graph: warning: {name} did not exit within {bound_s:g} s of the "
                          "run's end: killed it (the run was over)", file=sys.stderr)
                    segments |= mapped_shm([p.pid])
                    p.kill()
                    p.wait()
                    if name == RECORDER:  # its bag may not be closed: that is a failure
                        return name, _code(p.returncode)
                    killed.add(name)
        time.sleep(0.05)
    return next(((n, _code(p.returncode)) for n, p in procs
                 if p.returncode != 0 and n not in killed), None)


def _peer_lost(procs: Sequence[tuple[str, subprocess.Popen[bytes]]], first: tuple[str, int],
               bound_s: float) -> None:
    """One process of the run failed: tell the others (:data:`PEER_LOST_SIGNAL`: they end
    the run as aborted, "peer lost", unless it ended already, and the recorder drains and
    closes the bag; :data:`RECORDER_LOST_SIGNAL` when it was the recorder: nobody waits for
    the bag) and give them ``bound_s`` to exit."""
    from xy_interfaces_py.ros.runtime import PEER_LOST_SIGNAL, RECORDER_LOST_SIGNAL

    print(f"graph: {first[0]} exited {first[1]}; ending the run", file=sys.stderr)
    sig = RECORDER_LOST_SIGNAL if first[0] == RECORDER else PEER_LOST_SIGNAL
    for _, p in procs:
        if p.poll() is None:
            p.send_signal(sig)
    until = time.monotonic() + bound_s
    while time.monotonic() < until and [p.poll() for _, p in procs].count(None):
        time.sleep(0.02)


def failure_error(name: str, code: int, exits: Sequence[str]) -> Exception:
    """The error of a run whose process ``name`` failed first with ``code``: a refusal at
    start (2 config, 3 input, 5 bag) keeps its code, anything else is 4 (the run ended
    tripped, aborted or with a lost peer)."""
    from xy_interfaces_py.errors import BagError, XycError

    text = f"{name} exited {code} first ({', '.join(exits)})"
    classes: dict[int, type[XycError]] = {2: XycError, 3: InputError, 5: BagError}
    if code in classes:
        error = classes[code](text)
        error.exit_code = code
        return error
    return SafetyTrip("graph", text)


def _stop(procs: Sequence[tuple[str, subprocess.Popen[bytes]]], sig: int) -> None:
    """Send ``sig`` to the processes still running and wait for them."""
    alive = [p for _, p in procs if p.poll() is None]
    for p in alive:
        p.send_signal(sig)
    for p in alive:
        try:
            p.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
