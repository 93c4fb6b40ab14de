"""The lockstep node runtime: what every node of the graph shares (imports rclpy).

* the configuration: every experiment parameter declared (:mod:`.parameters`) and loaded into
  the typed :class:`~xy_interfaces_py.config.ExperimentConfig` by the loader the node is given
  (the control nodes pass the one ``xyc sim`` uses, with the CEAM gate), plus the node-level
  ``graph.*`` parameters (:class:`~xy_interfaces_py.config.GraphParams`);
* the start-up handshake: a node announces itself on ``/xy/ready`` once each of its
  subscriptions has a publisher; the plant starts stepping when every expected node did. It
  polls on the steady clock: with ``use_sim_time`` a timer would not fire before ``/clock``;
* the watchdog: once stepping, a node whose progress stalls for ``graph.timeout_s`` of steady
  time trips (peers died, sim time stopped) and ends the run as aborted; before the first
  step, ``graph.startup_timeout_s`` from the node's start does the same, naming who is
  missing;
* integrity (see :meth:`LockstepNode.take`): a message of another run (its
  ``header.frame_id`` is not ``graph.run_id``) ends the run: before stepping as "the domain is
  in use by another run", once stepping as a foreign writer; a message this run's protocol
  cannot use (unreadable, a step already used, a second one for a step, a stamp too far
  ahead) is rejected, counted and logged, never used, and ends the run past
  ``graph.max_rejected``; at the handshake, a second writer on a data topic the node reads or
  writes (graph introspection) makes it refuse to start; a QoS mismatch with a peer
  (rclpy's incompatible-QoS events) ends the run;
* the end: a node is finished when the run ended and the recorder closed the bag (or, without a
  recorder, a short grace time after the run end), so that its last messages reach the bag.

A node overrides the public hooks (:meth:`LockstepNode.on_tick`, :meth:`~LockstepNode.started`,
:meth:`~LockstepNode.handshake_done`, :meth:`~LockstepNode.on_stop`), never the internals.
"""

from __future__ import annotations

import signal
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from .. import contract
from ..config import (
    GRAPH_PARAMETERS,
    PARAMETERS,
    ExperimentConfig,
    GraphParams,
    build,
    load_config,
)
from ..errors import ConfigError, MessageError, SafetyTrip, XycError
from ..parameters import ParamSpec
from . import messages
from .environment import ensure_ros_environment
from .parameters import declare_experiment, declare_local, refuse_undeclared
from .rclpy_adapter import share_time_source

GRACE_S = 0.5
TICK_S = 0.02
#: The topics with exactly one writer in a run (the topology's).
SINGLE_WRITER = (*contract.PER_STEP_TOPICS, contract.REFERENCE)

#: Builds the typed configuration from the declared raw values (checks everything).
Loader = Callable[[Mapping[str, object]], ExperimentConfig]


def load_interfaces_config(raw: Mapping[str, object]) -> ExperimentConfig:
    """The checks of :func:`xy_interfaces_py.config.load_config` (no control-core gate)."""
    return load_config(None, raw)


class LockstepNode(Node):
    """Base class of the graph's nodes; see the module docstring.

    ``self.config`` is the run's typed configuration (``self.experiment`` its experiment
    section: period, steps, delay), ``self.graph`` the node's ``graph.*`` parameters,
    ``self.local`` the values of the node's ``extra`` parameters by name. ``node_name``
    (keyword) renames the node, as ``-r __node:=...`` does on the command line."""

    def __init__(self, name: str, extra: Sequence[ParamSpec] = (),
                 loader: Loader = load_interfaces_config, **kwargs: Any) -> None:
        name = kwargs.pop("node_name", name)
        overrides = kwargs.pop("parameter_overrides", [])
        if not any(p.name == "use_sim_time" for p in overrides):
            overrides = [*overrides, Parameter("use_sim_time", Parameter.Type.BOOL, True)]
        super().__init__(name, parameter_overrides=overrides, **kwargs)
        raw = declare_experiment(self)
        local = declare_local(self, (*GRAPH_PARAMETERS, *extra))
        refuse_undeclared(self)
        self.config = loader(raw)
        self.experiment = self.config.experiment
        self.graph = build(GraphParams, local, "graph.")
        self.local = {spec.name: local[spec.name] for spec in extra}
        self.run_id = self.graph.run_id
        self._period_ns = self.experiment.period_ns
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.progress = 0
        self.rejected: dict[str, int] = {}
        self._born = time.monotonic()
        self._outputs: list[str] = []
        self.finished = False
        self.failure: str | None = None
        self.run_status: str | None = None
        self._ready_sent = False
        self._run_end_at: float | None = None
        self._last_progress = (0, time.monotonic())
        self._inputs: list[Any] = []
        self.ready_pub = self.publisher(contract.READY)
        self.run_end_pub = self.publisher(contract.RUN_END)
        self.subscribe(contract.RUN_END, self._on_run_end, watched=False)
        self.subscribe(contract.RECORDER_DONE, self._on_recorder_done, watched=False)
        self.create_timer(TICK_S, self._tick, clock=self.steady)

    # --- hooks ---------------------------------------------------------------------------
    def watch(self, subscription: Any) -> Any:
        """Register a subscription the handshake waits for (returns it)."""
        self._inputs.append(subscription)
        return subscription

    def subscribe(self, topic: str, callback: Callable[[Any], None], raw: bool = False,
                  watched: bool = True) -> Any:
        """Subscribe to a topic of the contract with its type and QoS; ``watched``: the
        handshake waits for a publisher of it."""
        events = SubscriptionEventCallbacks(  # only ours: no default warnings beside them
            incompatible_qos=lambda info: self._incompatible(topic, info),
            use_default_callbacks=False)
        sub = self.create_subscription(messages.message_type(topic), topic, callback,
                                       messages.qos_for(topic), raw=raw,
                                       event_callbacks=events)
        return self.watch(sub) if watched else sub

    def publisher(self, topic: str) -> Any:
        """A publisher of a topic of the contract with its type and QoS."""
        if topic in SINGLE_WRITER:
            self._outputs.append(topic)
        events = PublisherEventCallbacks(
            incompatible_qos=lambda info: self._incompatible(topic, info),
            use_default_callbacks=False)
        return self.create_publisher(messages.message_type(topic), topic,
                                     messages.qos_for(topic), event_callbacks=events)

    def handshake_done(self) -> bool:
        """Whether this node may announce itself: every watched input has a publisher."""
        return all(sub.get_publisher_count() > 0 for sub in self._inputs)

    @property
    def announced(self) -> bool:
        """Whether this node passed its handshake and announced itself on ``/xy/ready``."""
        return self._ready_sent

    def before_ready(self) -> None:
        """Called once the handshake passed, just before the node announces itself (a node
        that publishes before the first step does it here, never earlier: a node that
        refuses to start must not have sent anything)."""

    def missing(self) -> str:
        """What this node still waits for (the start-up deadline's message)."""
        absent = [sub.topic_name for sub in self._inputs if sub.get_publisher_count() == 0]
        if absent:
            return "no writer on " + ", ".join(absent)
        return "the run's first step never came"

    def writers(self, topic: str) -> str:
        """The nodes that publish ``topic`` (graph introspection), for a fault's message."""
        try:
            infos = self.get_publishers_info_by_topic(topic)
        except Exception:  # noqa: BLE001 - introspection is best effort in a fault message
            return "unknown"
        names = sorted(f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos)
        return ", ".join(names) or "none"

    def take(self, topic: str, msg: Any, read: Callable[[Any, int], Any]) -> Any:
        """``read(msg, period_ns)`` (a reader of the contract) if the message (one with a
        header) is of this run and readable, else None (rejected, counted; see the module
        docstring). Once the run ended nothing is taken (nor judged, nor logged)."""
        if self.run_status is not None:
            return None
        run = msg.header.frame_id
        if run != self.run_id:
            if topic in SINGLE_WRITER:
                self.foreign(topic, run)
            return None  # another run's control message (ready, end) is not ours
        try:
            return read(msg, self._period_ns)
        except MessageError as exc:
            self.reject(topic, str(exc))
            return None

    def placed(self, topic: str, verdict: str | None, step: int) -> bool:
        """Whether a StepJoin took the value (else reject it with the verdict)."""
        if verdict is None:
            return True
        self.reject(topic, f"{verdict} (step {step})")
        return False

    def placed_window(self, topic: str, join: Any, name: str, first: int,
                      values: Sequence[Any]) -> bool:
        """:meth:`placed` for a window of values of steps ``first ..`` (a reference
        message): False at the first one refused."""
        for j, value in enumerate(values):
            if not self.placed(topic, join.put(name, first + j, value), first + j):
                return False
        return True

    def foreign(self, topic: str, run: str) -> None:
        """A message of another run arrived: end this run, naming it."""
        if self.run_status is not None:
            return
        domain = self.context.get_domain_id()
        if not self.started():
            self.abort(f"{self.get_name()}: ROS_DOMAIN_ID {domain} is in use by another run "
                       f"(a message of run '{run}' on {topic}, writers {self.writers(topic)}); "
                       f"this run ('{self.run_id}') refuses to start")
        else:
            self.abort(f"{self.get_name()}: foreign writer on {topic}: a message of run "
                       f"'{run}', not '{self.run_id}' (writers {self.writers(topic)})")

    def reject(self, topic: str, reason: str) -> None:
        """Count a message this node cannot use; past ``graph.max_rejected`` end the run."""
        count = self.rejected[topic] = self.rejected.get(topic, 0) + 1
        self.get_logger().warning(f"rejected a message on {topic}: {reason}")
        total = sum(self.rejected.values())
        if total > self.graph.max_rejected and self.run_status is None:
            self.abort(f"{self.get_name()}: {total} message(s) rejected (limit "
                       f"{self.graph.max_rejected}), the last on {topic} ({count} there): "
                       f"{reason}")

    @property
    def ready_name(self) -> str:
        """The name this node announces on ``/xy/ready`` (what ``graph.expect`` lists)."""
        return self.get_name()

    def started(self) -> bool:
        """Whether the run is under way (the watchdog runs only then)."""
        return self.progress > 0

    def on_tick(self) -> None:
        """Called every 20 ms of steady time, after the handshake and watchdog checks."""

    def on_stop(self) -> None:
        """A signal asked the process to stop: end the run as aborted."""
        self.abort(f"{self.get_name()}: stopped by a signal at step {self.progress}")
        self.finished = True

    def end_run(self, status: str, reason: str, step: int) -> None:
        """Publish the run-end marker (once)."""
        if self.run_status is not None:
            return
        self.run_end_pub.publish(messages.run_end(max(step, 0), self.experiment.period_ns,
                                                  status, reason, self.experiment.steps,
                                                  self.run_id))
        self.run_status = status
        self._run_end_at = time.monotonic()

    def abort(self, reason: str) -> None:
        """End the run as aborted: the safe action of every trip in the simulation is to stop
        stepping (the plant holds no force: it is not advanced any more)."""
        if self.failure is None:
            self.failure = reason
        self.get_logger().error(reason)
        self.end_run(contract.RUN_ABORTED, reason, self.progress)

    def trip(self, reason: str, step: int) -> None:
        """A safety limit tripped at ``step``: latch it, end the run as tripped (the safe
        action: the plant is not advanced any further)."""
        if self.run_status is not None:
            return
        self.failure = reason
        self.get_logger().error(reason)
        self.end_run(contract.RUN_TRIPPED, reason, step)

    def run_end_age_s(self) -> float | None:
        """Steady seconds since the run ended (None while it runs)."""
        return None if self._run_end_at is None else time.monotonic() - self._run_end_at

    # --- internals ------------------------------------------------------------------------
    def _second_writer(self) -> str | None:
        """A data topic this node reads or writes that has more writers than the run's."""
        for sub in self._inputs:
            if sub.topic_name in SINGLE_WRITER and sub.get_publisher_count() > 1:
                return sub.topic_name
        for topic in self._outputs:
            if self.count_publishers(topic) > 1:
                return topic
        return None

    def _incompatible(self, topic: str, info: Any) -> None:
        self.abort(f"{self.get_name()}: incompatible QoS with a peer on {topic} (policy "
                   f"{getattr(info, 'last_policy_kind', '?')}, writers "
                   f"{self.writers(topic)})")

    def _tick(self) -> None:
        now = time.monotonic()
        if not self._ready_sent and self.run_status is None and self.handshake_done():
            second = self._second_writer()
            if second is not None:
                domain = self.context.get_domain_id()
                self.abort(f"{self.get_name()}: ROS_DOMAIN_ID {domain} is in use by another "
                           f"run ({second} already has writers {self.writers(second)}); this "
                           f"run refuses to start")
            else:
                self._ready_sent = True
                self.before_ready()
                self.ready_pub.publish(messages.text(self.ready_name, self.run_id))
        if (self.run_status is None and not self.started()
                and now - self._born > self.graph.startup_timeout_s):
            self.abort(f"{self.get_name()}: the run did not start within "
                       f"{self.graph.startup_timeout_s:g} s (steady clock): {self.missing()}")
        if self.run_status is None and self.started():
            progress, since = self._last_progress
            if self.progress != progress:
                self._last_progress = (self.progress, now)
            elif now - since > self.graph.timeout_s:
                self.abort(f"{self.get_name()}: no progress for {self.graph.timeout_s:g} s "
                           f"(steady clock) after step {self.progress}")
        if self._run_end_at is not None and not self.finished:
            # wait for the bag to close only where a recorder is there to close it
            recorder = self.graph.recorder and self.count_publishers(contract.RECORDER_DONE)
            if not recorder and now - self._run_end_at > GRACE_S:
                self.finished = True
            elif now - self._run_end_at > self.graph.timeout_s:
                self.get_logger().error("the recorder did not close the bag in time")
                self.finished = True
        self.on_tick()

    def _on_run_end(self, msg: Any) -> None:
        if self.run_status is not None or contract.run_of(msg) != self.run_id:
            return  # another run's end is not this run's
        try:
            self.run_status = contract.read_run_end(msg).status
        except MessageError:
            self.run_status = contract.RUN_ABORTED
        self._run_end_at = time.monotonic()

    def _on_recorder_done(self, msg: Any) -> None:
        if contract.read_tagged(msg)[0] == self.run_id:
            self.finished = True  # the bag is closed: nothing this node sends is recorded


def spin_nodes(nodes: Sequence[LockstepNode], stop: Callable[[], bool] = lambda: False) -> None:
    """Spin ``nodes`` on one EventsExecutor until all are finished. When ``stop()`` turns
    true (a signal), every node's :meth:`LockstepNode.on_stop` runs and the spin ends after
    a short grace time that lets the run-end marker go out.

    The executor dispatches in C++ until a future completes; a steady 20 ms timer checks
    whether it should (the EventsExecutor does not see signals itself)."""
    from rclpy.experimental import EventsExecutor
    from rclpy.task import Future

    share_time_source(nodes)
    executor = EventsExecutor(context=nodes[0].context)
    for node in nodes:
        executor.add_node(node)
    done = Future()
    deadline: list[float] = []

    def check() -> None:
        if done.done():
            return
        if all(node.finished for node in nodes):
            done.set_result(True)
        elif not deadline and stop():
            for node in nodes:
                node.on_stop()
            deadline.append(time.monotonic() + GRACE_S)
        elif deadline and time.monotonic() > deadline[0]:
            done.set_result(False)

    timer = nodes[0].create_timer(TICK_S, check, clock=nodes[0].steady)
    try:
        while not done.done():  # with a timeout: the untimed call can block in rclpy 7.1
            executor.spin_until_future_complete(done, timeout_sec=0.5)
    finally:
        nodes[0].destroy_timer(timer)
        for node in nodes:
            executor.remove_node(node)
        executor.shutdown()


class StopFlag:
    """SIGINT/SIGTERM set a flag instead of raising inside a callback."""

    def __init__(self) -> None:
        self.signal: int | None = None
        self._previous = {sig: signal.signal(sig, self._handle)
                          for sig in (signal.SIGINT, signal.SIGTERM)}

    def restore(self) -> None:
        """Put the previous handlers back."""
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def _handle(self, signum: int, frame: Any) -> None:
        self.signal = signum

    def __call__(self) -> bool:
        return self.signal is not None


def check_ros_arguments(argv: Sequence[str]) -> None:
    """Check a node's command line the way the CLI checks its options, before rcl reads it:
    every ``--params-file`` must be a readable params file (YAML, UTF-8, the ``/**`` layout),
    every ``-p NAME:=VALUE`` well formed, and every value of a known parameter (the
    experiment's, ``graph.*``) must pass its spec, so that a wrongly typed ``-p`` is refused
    even where a params file sets the same parameter."""
    from ..parameters import load_yaml, read_params_file

    values: dict[str, object] = {}
    args = list(argv)
    if "--ros-args" not in args:
        return
    rest = args[args.index("--ros-args") + 1:]
    i = 0
    while i < len(rest):
        flag = rest[i]
        if flag in ("--params-file", "-p", "--param"):
            if i + 1 >= len(rest) or rest[i + 1].startswith("-"):
                raise ConfigError(flag, "an argument after it", None)
            arg = rest[i + 1]
            if flag == "--params-file":
                values.update(read_params_file(arg))
            else:
                name, sep, text = arg.partition(":=")
                if not sep or not name:
                    raise ConfigError(flag, "NAME:=VALUE", arg)
                try:
                    values[name] = load_yaml(text) if text.strip() else ""
                except Exception:  # noqa: BLE001 - any unparsable value is one refusal
                    raise ConfigError(name, "a YAML value", text) from None
            i += 2
            continue
        if flag == "--":
            break
        i += 1
    for name, value in values.items():
        for table in (PARAMETERS, GRAPH_PARAMETERS):
            if name in table:
                table[name].check(value)


def main_for(make_nodes: Callable[[], Sequence[LockstepNode]],
             args: Sequence[str] | None = None) -> int:
    """Console-script body: check the command line, init rclpy, build the node(s), spin, map
    errors to one line."""
    argv = list(sys.argv if args is None else args)
    ensure_ros_environment()
    try:
        check_ros_arguments(argv)
    except XycError as exc:
        print(f"{argv[0].rsplit('/', 1)[-1]}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopFlag()
    nodes: Sequence[LockstepNode] = ()
    code = 0
    try:
        nodes = make_nodes()
        spin_nodes(nodes, stop)
        failures = [n.failure for n in nodes if n.failure]
        if failures and not stop():
            code = SafetyTrip.exit_code
    except XycError as exc:
        print(f"{argv[0].rsplit('/', 1)[-1]}: error: {exc}", file=sys.stderr)
        code = exc.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 130
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    if stop() and code == 0:
        code = 128 + (stop.signal or 0)
    return code


def console_main(node_class: Callable[..., LockstepNode]) -> Callable[..., int]:
    """The console-script ``main`` of a one-node executable."""

    def main(args: Sequence[str] | None = None) -> int:
        return main_for(lambda: [node_class()], args)

    main.__doc__ = f"Run {node_class.__name__} until the run ends (console script)."
    return main
