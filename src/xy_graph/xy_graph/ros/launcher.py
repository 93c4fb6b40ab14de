"""The launcher: one run of the node graph, every node in this process or one process per node,
its nodes' lifecycle managed as a lifecycle manager does (imports rclpy).

It takes the nodes from :data:`xy_interfaces_py.topology.GRAPH`, leases a ROS domain nobody on
this machine uses (:mod:`xy_graph.core.domains`: a given one is refused if it is in use or
outside what ROS accepts), draws the run's identity (``graph.run_id``, which every node checks
on every message), starts the nodes with ``graph.autostart`` off, configures every node, then
activates every node (a node that fails to configure ends the run before it starts: the
others are shut down, the launcher exits with the refusal's code), watches the run to its
end, and maps what happened to one exit code and one honest last line
(:class:`RunFailed`: the run's real status, who ended it and why).

One process per node (:func:`run_multi_process`): each node is started as ``ros2 run`` would
(``<prefix>/lib/<package>/<executable>`` through the ament index) with the run's params file
and the node's own arguments; the launcher talks to their lifecycle services
(``/<node>/change_state``) and listens to ``/xy/run_end`` with a node of its own. The params
file has no name on disk (an unlinked file handed to the processes as ``/dev/fd/N``) and the
domain's lock is held by every process of the run, so that nothing is left behind and the
domain stays locked if the launcher is killed; the nodes themselves end the run when their
launcher is gone (their parent changed). When a process dies, the others are told at once
(:data:`~xy_graph.ros.node.PEER_LOST_SIGNAL`, or the recorder's
:data:`~xy_graph.ros.node.RECORDER_LOST_SIGNAL`); every wait is bounded by the graph's
parameters (``graph.startup_timeout_s``, ``graph.close_timeout_s``); a process that does not
exit in time is killed, and the shared-memory files of the run's killed processes are
removed.

Every ROS process runs with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``.
"""

from __future__ import annotations

import importlib
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from xy_interfaces_py import contract
from xy_interfaces_py.config import GRAPH_PARAMETERS, ExperimentConfig
from xy_interfaces_py.errors import InputError, Interrupted, XycError
from xy_interfaces_py.parameters import dump_params_file
from xy_interfaces_py.topology import GRAPH, RECORDER, GraphNode

from ..core.domains import DomainLease, StandBy, clean_shm, lease, mapped_shm
from ..core.environment import ros_environment

#: How long a process is given to print its stacks [s]
STACKS_S = 0.3
#: How often the launcher looks at its processes [s].
POLL_S = 0.05
#: The signals that stop a run cleanly (the launcher's exit code is 128 + the signal).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: How long the launcher waits for a node's answer to a lifecycle request before it asks
#: the node for its state [s]: DDS can lose a service's answer (or the request) when the two
#: ends have not yet matched each other both ways; the state says which happened.
ANSWER_S = 2.0
#: A transition's label -> the states a node may take it from, and the state it ends in
#: (lifecycle_msgs' labels).
TRANSITIONS = {"configure": (("unconfigured",), "inactive"),
               "activate": (("inactive",), "active"),
               "shutdown": (("unconfigured", "inactive", "active"), "finalized")}


class RunFailed(XycError):
    """A run that ended otherwise than complete: ``status`` (``aborted``, ``tripped`` or
    ``truncated``), the node that ended it (``by``) and the reason; the exit code is 4, or
    the code of a node that refused to start (2, 3) or of a bag that could not be written
    (5)."""

    exit_code = 4

    def __init__(self, status: str, by: str, reason: str, exit_code: int = 4) -> None:
        self.status, self.by, self.reason = status, by, reason
        self.exit_code = exit_code
        who = f" by {by}" if by else ""
        super().__init__(f"run {status}{who}: {reason}")


def _say_domain(domain: int) -> None:
    print(f"graph: ROS_DOMAIN_ID={domain} (ROS_DOMAIN_ID={domain} xyc node list, xyc param, "
          "xyc topic reach the run)", file=sys.stderr, flush=True)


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


def _resolved(graph: Mapping[str, object] | None) -> dict[str, Any]:
    return GRAPH_PARAMETERS.resolve(dict(graph or {}))


def bag_bound_s(graph: Mapping[str, object] | None) -> float:
    """How long the others of a run may take, once one process failed or the run ended, to
    end the run, drain the bag and exit: the close timeout and the stop's grace time, plus a
    second."""
    return float(_resolved(graph)["graph.close_timeout_s"]) + 1.5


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


def node_class(spec: GraphNode) -> Callable[..., Any]:
    """The class of a node of :data:`GRAPH` (imported here: it imports rclpy)."""
    module, name = spec.node_class.split(":")
    found: Callable[..., Any] = getattr(importlib.import_module(module), name)
    return found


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


def command_line(spec: GraphNode, params: str, bag: str | Path) -> list[str]:
    """How ``ros2 run`` would start one node of the graph with the run's params file."""
    args = [str(executable(spec.package, spec.executable)), "--ros-args", "--params-file",
            params, *spec.ros_arguments()]
    if spec.name == RECORDER:
        args += ["-p", f"bag.path:={bag}"]
    return args


# --- what a run ended with ---------------------------------------------------------------------

@dataclass
class Ending:
    """The first run-end marker of the run (not a follow-up): status, reason, who sent it."""

    status: str
    reason: str
    by: str


def first_ending(markers: Sequence[contract.RunEnd]) -> Ending | None:
    """The marker that ended the run: the first that is not a follow-up (else the first)."""
    firsts = [m for m in markers if contract.FOLLOWS_KEY not in dict(m.values)]
    chosen = next(iter(firsts or markers), None)
    return None if chosen is None else Ending(chosen.status, chosen.reason, chosen.node)


def failure_of(ending: Ending | None, exits: Mapping[str, int], bag: Path,
               first: tuple[str, int] | None) -> RunFailed | None:
    """The honest account of a run, from its first run-end marker and the processes' exit
    codes (``first``: the process that failed first, if one did); None for a complete run.

    * a node that refused to start (exit 2, 3, 5 before the run) keeps its code;
    * the recorder died without closing the bag: ``truncated`` (the bag says so too);
    * a bag that could not be written (the recorder exited 5): the marker's status, exit 5;
    * else the marker's status (``tripped`` only for a safety limit) and who sent it."""
    listed = ", ".join(f"{n} exited {c}" for n, c in exits.items())
    unclosed = bag / f"{bag.name}.mcap"
    recorder = exits.get(RECORDER, 0)
    if ending is None and first is not None and first[1] in (2, 3, 5):
        return RunFailed("aborted", first[0], f"the run did not start: {first[0]} refused "
                         f"with exit {first[1]} (its line above; {listed})", first[1])
    if unclosed.is_file() and not (bag / "metadata.yaml").exists() and recorder != 5:
        return RunFailed("truncated", RECORDER, f"the recorder exited {recorder} before it "
                         f"closed the bag ({listed}); `xyc score {unclosed}` scores what "
                         f"survived, `xyc bag recover {unclosed} --out DIR` writes a complete "
                         "bag of it")
    code = 5 if recorder == 5 else 4
    if ending is not None and ending.status != contract.RUN_COMPLETE:
        return RunFailed(ending.status, ending.by, f"{ending.reason} ({listed})", code)
    if first is not None or any(c != 0 for c in exits.values()):
        name, exit_code = first or next((n, c) for n, c in exits.items() if c != 0)
        return RunFailed("aborted", name, f"{name} exited {exit_code} and no run-end marker "
                         f"came ({listed})", code)
    if ending is None:
        return RunFailed("aborted", "", f"the run ended with no run-end marker ({listed})")
    return None


# --- every node in this process --------------------------------------------------------------

def run_single_process(config: ExperimentConfig, bag: str | Path,
                       domain_id: int | None = None, recorder_progress: bool = True,
                       graph: Mapping[str, object] | None = None,
                       bounded: bool = False) -> Path:
    """Every node in this process, on one EventsExecutor, in a context of its own; ``graph``:
    ``graph.*`` values for every node (:func:`graph_values`). The lifecycle: every node
    configured, then every node activated; a refusal shuts the others down. ``bounded``:
    the process ends after the run (see :func:`close_bounded`)."""
    import rclpy
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from .node import StopFlag, spin_nodes

    domain = lease(domain_id)
    _say_domain(domain.domain)
    os.environ.update(ros_environment(domain.domain))
    context = rclpy.Context()
    rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
    values = {**config.values, **graph_values(graph), "graph.autostart": False}
    overrides = parameter_overrides(values)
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
            nodes.append(node_class(spec)(**kwargs))
        for node in nodes:
            if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                for other in nodes:
                    other.trigger_shutdown()
                assert node.error is not None
                raise node.error
        for node in nodes:
            node.trigger_activate()
        spin_nodes(nodes, stop)
        if stop():
            sig = getattr(stop, "signal", signal.SIGINT)
            raise _interrupted(sig, bag)
        ending = own_ending(nodes)
        errors = [n.error for n in nodes if n.error is not None]
        if ending is not None and ending.status != contract.RUN_COMPLETE:
            raise RunFailed(ending.status, ending.by, ending.reason,
                            errors[0].exit_code if errors else 4)
    finally:
        for node in nodes:
            node.close_outputs()  # (the run written before anything may end the process)

        def close() -> None:
            for node in nodes:
                node.destroy_node()
            rclpy.try_shutdown(context=context)

        close_bounded(close, bounded, domain)
        if isinstance(stop, StopFlag):
            stop.restore()
        domain.release()
    return Path(bag)


def own_ending(nodes: Sequence[Any]) -> Ending | None:
    """The end of an in-process run: the earliest a node ended itself (the others took theirs
    from its marker)."""
    own = [(n.run.ending, n.get_name()) for n in nodes
           if n.run is not None and n.run.ending is not None and not n.run.ending.by]
    if not own:
        return None
    end, name = min(own, key=lambda item: item[0].at_s)
    return Ending(end.status, end.reason, name)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def close_bounded(close: Callable[[], None], bounded: bool, domain: DomainLease,
                  segments: Iterable[str] = ()) -> None:
    """``close()``: this process's DDS participants deleted and rclpy shut down. With
    ``bounded`` (the launcher is the process's program: ``xyc graph``) it may take
    :data:`~xy_graph.ros.node.DELETE_S` at most, as a node's end may
    (:class:`~xy_graph.core.exit_bound.ExitBound`): the launcher's participant is deleted
    by the same call that once hung in a node keeping the GIL, and the launcher once did
    not exit in 120 s after its SIGTERM (a stop row under load). Past the bound the process
    ends with the code of how the run ended (the error on its way out, else 0), its
    threads' stacks in its log; a reaper stands by meanwhile (:class:`StandBy`, holding the
    ``domain``): what the run left in ``/dev/shm`` (``segments``, and whatever this process
    maps, which the close may open anew) is then removed once the process is gone, before
    the domain is free again."""
    if not bounded:
        close()
        return
    from ..core.exit_bound import ExitBound
    from .node import DELETE_S

    error = sys.exc_info()[1]
    code = (0 if error is None else 130 if isinstance(error, KeyboardInterrupt)
            else int(getattr(error, "exit_code", 1)))
    names = {*segments, *mapped_shm([os.getpid()])}  # (the reaper keeps Fast DDS's only)
    try:
        standby: StandBy | None = StandBy(domain.domain, names, domain.fileno())
    except OSError as exc:  # (no process to spare: the end is bounded all the same)
        print(f"graph: warning: no reaper to stand by the end: {exc}", file=sys.stderr)
        standby = None
    with ExitBound(DELETE_S, code):
        close()
    if standby is not None:
        standby.dismiss()


def _interrupted(sig: int, bag: str | Path, exits: Mapping[str, int] | None = None
                 ) -> Interrupted:
    listed = f" ({', '.join(f'{n} exited {c}' for n, c in exits.items())})" if exits else ""
    error = Interrupted(f"stopped by {signal.Signals(sig).name}; bag {bag} closed with an "
                        f"aborted run-end marker{listed}")
    error.exit_code = 128 + sig
    return error


# --- one process per node --------------------------------------------------------------------

class _Processes:
    """The run's node processes, by name."""

    def __init__(self) -> None:
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.killed: set[str] = set()

    def start(self, name: str, cmd: list[str], env: Mapping[str, str],
              keep: Sequence[int]) -> None:
        self.procs[name] = subprocess.Popen(cmd, env=dict(env), pass_fds=tuple(keep))

    def alive(self) -> list[str]:
        return [n for n, p in self.procs.items() if p.poll() is None]

    def exits(self) -> dict[str, int]:
        return {n: _code(p.returncode) for n, p in self.procs.items() if p.poll() is not None}

    def failed(self) -> tuple[str, int] | None:
        """The first process found to have ended with a non-zero code (not one killed
        here at its exit)."""
        for name, proc in self.procs.items():
            if proc.poll() not in (None, 0) and name not in self.killed:
                return name, _code(proc.returncode)
        return None

    def signal(self, sig: int, names: Sequence[str] | None = None) -> None:
        for name in self.alive() if names is None else names:
            try:
                self.procs[name].send_signal(sig)
            except ProcessLookupError:
                pass

    def wait_all(self, until: float) -> None:
        while self.alive() and time.monotonic() < until:
            time.sleep(POLL_S / 2)

    def dump_stacks(self, names: Sequence[str], why: str) -> None:
        """Say that ``names`` are still running (``why``) and have them print every thread's
        stack (:data:`~xy_graph.ros.node.STACKS_SIGNAL`): where a process hung is then in
        the run's log."""
        from .node import STACKS_SIGNAL

        if not names:
            return
        print(f"graph: warning: {', '.join(names)} still running {why}; their threads' "
              "stacks follow", file=sys.stderr, flush=True)
        self.signal(STACKS_SIGNAL, names)
        time.sleep(STACKS_S)

    def kill_left(self) -> list[str]:
        """SIGKILL what is still running (returns their names), its stacks printed first."""
        left = self.alive()
        self.dump_stacks(left, "at the end of their bound: killing them")
        for name in left:
            self.procs[name].kill()
            self.procs[name].wait()
            self.killed.add(name)
        return left


def _code(returncode: int | None) -> int:
    """A process's exit code as a shell reports it (killed by signal N: 128 + N)."""
    if returncode is None:
        return 0
    return 128 - returncode if returncode < 0 else returncode


class _Manager:
    """The launcher's own node: the lifecycle services' client of every node of the run and
    a listener of its run-end markers."""

    def __init__(self, domain: int, run_id: str) -> None:
        import rclpy
        from lifecycle_msgs.srv import ChangeState, GetState
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        from xy_interfaces_py.ros import messages

        self.context = rclpy.Context()
        rclpy.init(args=[], context=self.context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(f"xyc_launcher_{run_id}", context=self.context,
                                      start_parameter_services=False)
        self.run_id = run_id
        self.clients = {spec.name: self.node.create_client(ChangeState,
                                                           f"/{spec.name}/change_state")
                        for spec in GRAPH}
        self.state_clients = {spec.name: self.node.create_client(GetState,
                                                                 f"/{spec.name}/get_state")
                              for spec in GRAPH}
        self.markers: list[contract.RunEnd] = []
        #: per node :meth:`change_all` left unfinished: where it was at
        self.waiting: dict[str, str] = {}
        self.node.create_subscription(messages.message_type(contract.RUN_END),
                                      contract.RUN_END, self._on_run_end,
                                      messages.qos_for(contract.RUN_END))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _on_run_end(self, msg: Any) -> None:
        if contract.run_of(msg) == self.run_id:
            try:
                self.markers.append(contract.read_run_end(msg))
            except XycError:
                pass

    def spin(self, seconds: float) -> None:
        self.executor.spin_once(timeout_sec=seconds)

    def change_all(self, label: str, procs: _Processes, deadline: float,
                   names: Sequence[str] | None = None, stop_on_death: bool = True
                   ) -> dict[str, bool]:
        """Ask every live node (of ``names``) for the lifecycle transition ``label``
        (``configure``, ``activate``, ``shutdown``: the one of that name from the state it
        is in), after waiting for its service; each one's success: a node that died or did
        not answer by ``deadline`` is False, and so is every node still waiting when a
        process of the run died (``stop_on_death``: the run will not start). A node that has
        not answered within :data:`ANSWER_S` is asked for its state: in the transition's end
        state it took the transition (its answer was lost), in a state it starts from it
        never had the request (asked again), else it is still at it (waited for)."""
        from lifecycle_msgs.srv import ChangeState, GetState

        sources, goal = TRANSITIONS[label]
        pending = {n: c for n, c in self.clients.items() if n in procs.alive()
                   and (names is None or n in names)}
        asked: dict[str, list[tuple[Any, float]]] = {}  # (requests not answered, when sent)
        sent: dict[str, int] = {}  # (how many requests each node was sent)
        asking: dict[str, tuple[Any, float]] = {}  # (a question for its state, when asked)
        judging: set[str] = set()  # (a request failed: the state says whether it refused)
        said: dict[str, str] = {}  # (the last state each node said it was in)
        results = {n: False for n in self.clients if names is None or n in names}

        def request(name: str) -> None:
            message = ChangeState.Request()
            message.transition.label = label
            asked.setdefault(name, []).append((self.clients[name].call_async(message),
                                               time.monotonic()))
            sent[name] = sent.get(name, 0) + 1

        def finish(name: str, success: bool) -> None:
            results[name] = success
            asked.pop(name, None)
            asking.pop(name, None)

        def ask(name: str) -> None:
            asking[name] = (self.state_clients[name].call_async(GetState.Request()),
                            time.monotonic())

        while True:
            now = time.monotonic()
            for name, client in list(pending.items()):
                if name not in procs.alive():
                    del pending[name]
                elif client.service_is_ready():
                    request(name)
                    del pending[name]
            for name, requests in list(asked.items()):
                if name not in procs.alive():
                    finish(name, False)
                    continue
                for entry in [r for r in requests if r[0].done()]:
                    requests.remove(entry)
                    answer = entry[0].result()
                    if answer is not None and answer.success:
                        finish(name, True)
                        break
                    if sent[name] == 1:  # (the node's refusal)
                        finish(name, False)
                        break
                    judging.add(name)  # (a refusal, or the answer to a request sent twice)
                    ask(name)
                else:
                    question = asking.get(name)
                    last = max([at for _, at in requests]
                               + ([question[1]] if question is not None else []), default=0.0)
                    if now - last > ANSWER_S:  # (no answer, or no answer to the question)
                        ask(name)
            for name, (question, _) in list(asking.items()):
                if not question.done():
                    continue
                del asking[name]
                state = question.result()
                at = state.current_state.label if state is not None else ""
                said[name] = at
                if at == goal:  # (it took the transition: an answer was lost)
                    finish(name, True)
                elif at in sources and name in judging:  # (it failed a request: refused)
                    finish(name, False)
                elif at in sources:  # (it never had the request)
                    request(name)
                elif at in ("finalized", "unknown"):  # (it will not take it)
                    finish(name, False)
                elif not asked.get(name):  # (still at it, no request left to answer)
                    ask(name)
            if not (pending or asked) or time.monotonic() > deadline or (
                    stop_on_death and procs.failed()):
                # (what each node not done was at: for the line that names it)
                self.waiting = {**{n: "its lifecycle service never seen" for n in pending},
                                **{n: f"{sent[n]} request(s) unanswered"
                                   + (f", its state {said[n]!r}" if n in said else "")
                                   for n in asked}}
                return results
            self.spin(POLL_S)

    def ready(self, name: str) -> bool:
        """Whether the node's lifecycle service is there."""
        return bool(self.clients[name].service_is_ready())

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _params_fd(text: str) -> int:
    """An unnamed file holding ``text`` (nothing on disk to leave behind): its descriptor,
    which the node processes read as ``/dev/fd/<fd>``."""
    stream = tempfile.TemporaryFile()  # (O_TMPFILE where the kernel has it, else unlinked)
    stream.write(text.encode("utf-8"))
    stream.flush()
    fd = os.dup(stream.fileno())
    stream.close()
    return fd


def run_multi_process(config: ExperimentConfig, bag: str | Path, domain_id: int | None = None,
                      timeout_s: float = 3600.0, graph: Mapping[str, object] | None = None,
                      bounded: bool = False) -> Path:
    """One process per node, each started the way ``ros2 run`` would start it, with the
    run's params file; their lifecycle managed from here (see the module docstring).
    ``bounded``: the process ends after the run (see :func:`close_bounded`)."""
    from .node import LAUNCHER_ENV, PEER_LOST_SIGNAL, RECORDER_LOST_SIGNAL

    bag = Path(bag)
    values = {**config.values, **graph_values(graph), "graph.autostart": False}
    resolved = _resolved({k: v for k, v in values.items() if k.startswith("graph.")})
    run_id = str(values["graph.run_id"])
    bound = bag_bound_s(resolved)
    domain: DomainLease = lease(domain_id)
    _say_domain(domain.domain)
    env = {**ros_environment(domain.domain), LAUNCHER_ENV: str(os.getpid())}
    params = _params_fd(dump_params_file(values))
    procs = _Processes()
    segments: set[str] = set()
    manager: _Manager | None = None
    first: tuple[str, int] | None = None
    stopped: list[int] = []

    def on_signal(signum: int, frame: Any) -> None:
        stopped.append(signum)
        raise KeyboardInterrupt

    previous = ({sig: signal.signal(sig, on_signal) for sig in STOP_SIGNALS}
                if _main_thread() else {})
    try:
        for spec in GRAPH:  # (every process first: no fork after rclpy is initialised)
            procs.start(spec.name, command_line(spec, f"/dev/fd/{params}", bag), env,
                        (domain.fileno(), params))
        manager = _Manager(domain.domain, run_id)
        try:
            first = _start(manager, procs, resolved)
            refused = first is not None  # (the run did not start: a refusal keeps its code)
            if first is None:
                first = _watch(manager, procs, time.monotonic() + timeout_s, bound, segments)
            if first is not None:
                segments |= mapped_shm(p.pid for n, p in procs.procs.items()
                                       if n in procs.alive())
                print(f"graph: {first[0]} exited {first[1]}; ending the run", file=sys.stderr)
                procs.signal(RECORDER_LOST_SIGNAL if first[0] == RECORDER
                             else PEER_LOST_SIGNAL)
                until = time.monotonic() + bound
                while procs.alive() and time.monotonic() < until:
                    manager.spin(POLL_S)
                procs.dump_stacks(procs.alive(), f"{bound:g} s after {first[0]} exited: "
                                  "stopping them")
        except KeyboardInterrupt:
            sig = stopped[0] if stopped else signal.SIGINT
            procs.signal(signal.SIGINT if sig == signal.SIGINT else signal.SIGTERM)
            procs.wait_all(time.monotonic() + bound)
            procs.kill_left()
            raise _interrupted(sig, bag, procs.exits()) from None
        procs.signal(signal.SIGINT)
        procs.wait_all(time.monotonic() + 10.0)
        for _ in range(5):  # the last markers still on the wire
            manager.spin(0.01)
        exits = {n: c for n, c in procs.exits().items() if n not in procs.killed}
        # (a run that did not start has no ending: the markers are the shutdown's)
        failure = failure_of(None if refused else first_ending(manager.markers), exits, bag,
                             first)
        if failure is not None:
            raise failure
    finally:
        segments |= mapped_shm(p.pid for n, p in procs.procs.items() if n in procs.alive())
        procs.kill_left()
        # the run's files, this run's only: a killed process's, and every node's participant
        # (a node under a launcher exits without deleting it: LockstepNode.destroy_node);
        # first while the launcher's own participant lives (should the bound of its close
        # end the process: after a SIGKILLed peer a deletion may take seconds), then again
        # for what its close opened anew
        clean_shm(domain.domain, segments)
        if manager is not None:
            # (and every participant's that spoke to the launcher: one a node made after
            # the fault, the recorder's second, is in no list of the nodes')
            segments |= mapped_shm([os.getpid()])  # (clean_shm keeps Fast DDS's only)
            close_bounded(manager.close, bounded, domain, segments)
            clean_shm(domain.domain, segments)
        os.close(params)
        domain.release()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return bag


def _start(manager: _Manager, procs: _Processes, graph: Mapping[str, Any]
           ) -> tuple[str, int] | None:
    """Configure every node, then activate every node (as a lifecycle manager does), within
    ``graph.startup_timeout_s``. A node that refuses (or dies) ends the run before it
    starts: the others are shut down; returns ``(name, exit code)`` of the one that failed
    (a refusal's own code: 2 configuration, 3 input, 5 bag), else None."""
    timeout = float(graph["graph.startup_timeout_s"])
    deadline = time.monotonic() + timeout
    for label in ("configure", "activate"):
        refused = [n for n, ok in manager.change_all(label, procs, deadline).items() if not ok]
        if not refused:
            continue
        died = procs.failed()  # (a process that died at start is the one to name)
        if time.monotonic() > deadline:
            print(f"graph: {', '.join(refused)} did not {label} within {timeout:g} s"
                  + "".join(f"; {n}: {manager.waiting[n]}" for n in refused
                            if n in manager.waiting), file=sys.stderr)
        # the run will not start: a node with its lifecycle up is shut down (it ends the run
        # it was in), one still starting is stopped (it has not joined any)
        starting = [n for n in procs.alive() if not manager.ready(n)]
        procs.signal(signal.SIGTERM, starting)
        manager.change_all("shutdown", procs, time.monotonic() + 5.0,
                           [n for n in procs.alive() if n not in starting],
                           stop_on_death=False)
        procs.wait_all(time.monotonic() + 10.0)
        if died is not None:
            return died
        exits = procs.exits()
        coded = [n for n in refused if exits.get(n) in (2, 3, 5)]
        name = (coded or refused)[0]
        return name, exits.get(name, 4) or 4
    return None


#: How often the launcher notes the shared memory its run's processes map [s]
SHM_SNAPSHOT_S = 0.5


def _watch(manager: _Manager, procs: _Processes, deadline: float, bound: float,
           segments: set[str]) -> tuple[str, int] | None:
    """Wait until every process ended (None) or one failed: its name and exit code. Once
    one ended well (the run is over and its bag closed), the others have ``bound`` seconds
    to follow; one that hangs at its exit is killed with a warning (a hung recorder is a
    failure: its bag may not be closed)."""
    ended_at: float | None = None
    seen_at = -math.inf
    while procs.alive():
        now = time.monotonic()
        if now - seen_at >= SHM_SNAPSHOT_S:
            # the run's shared memory, kept up to date: a process killed later is no longer
            # mapped by its peers once they saw it go, so its files are named from here
            segments |= mapped_shm(procs.procs[n].pid for n in procs.alive())
            seen_at = now
        if now > deadline:
            return "graph", 4
        failed = procs.failed()
        if failed is not None:
            return failed
        if ended_at is None and any(c == 0 for c in procs.exits().values()):
            ended_at = now
        elif ended_at is not None and now - ended_at > bound:
            procs.dump_stacks(procs.alive(), f"{bound:g} s after the run's end")
            for name in procs.alive():
                print(f"graph: warning: {name} did not exit within {bound:g} s of the "
                      "run's end: killed it (the run was over)", file=sys.stderr)
                segments |= mapped_shm([procs.procs[name].pid])
                procs.procs[name].kill()
                procs.procs[name].wait()
                if name == RECORDER:
                    return name, _code(procs.procs[name].returncode)
                procs.killed.add(name)
        manager.spin(POLL_S)
    return procs.failed()
