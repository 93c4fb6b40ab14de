"""The lockstep node runtime: what every node of the graph is (imports rclpy).

Every node is a managed node (``rclpy.lifecycle``): it starts ``unconfigured``;
``configure`` loads and checks its parameters (the control nodes' loader adds the CEAM
stability gate; the recorder creates its bag) and makes its publishers, subscriptions and
core objects; ``activate`` starts its part of the run; ``deactivate`` and ``shutdown`` end
the run (as aborted, unless it ended already). The standard lifecycle services and topic
(``/<node>/change_state``, ``/<node>/get_state``, ``/<node>/transition_event``) work, so a
lifecycle manager (the launcher, :mod:`.launcher`) or a user's tools drive a node; a node
started on its own (``graph.autostart``, the default) configures and activates itself.
Inside ``active`` the run follows :class:`~xy_graph.core.phases.Phase` (handshake, ready,
stepping, ended, draining, finished):

* the start-up handshake: a node announces itself on ``/xy/ready`` once each of its
  subscriptions has a publisher; the plant starts stepping when every expected node did. It
  polls on the steady clock: with ``use_sim_time`` a timer would not fire before ``/clock``;
* the watchdog (:mod:`xy_graph.core.watchdog`): once stepping, a node whose progress stalls
  for ``graph.timeout_s`` of steady time (peers died, sim time stopped) ends the run as
  aborted; before the first step, ``graph.startup_timeout_s`` from the node's start does the
  same, naming who is missing; a node started by a launcher also ends the run when that
  launcher is gone;
* integrity (:mod:`xy_graph.core.integrity`, :meth:`LockstepNode.take`): a message of another
  run (its ``header.frame_id`` is not ``graph.run_id``) ends the run: before stepping as "the
  domain is in use by another run", once stepping as a foreign writer; a message this run's
  protocol cannot use (unreadable, a step already used, a second one for a step, a stamp too
  far ahead) is rejected, counted and logged, never used, and ends the run past
  ``graph.max_rejected``; at the handshake, a second writer on a data topic the node reads or
  writes (graph introspection) makes it refuse to start; a QoS mismatch with a peer
  (rclpy's incompatible-QoS events) ends the run;
* run-time changes: the gains a node owns (:meth:`LockstepNode.writable`, a part of
  :data:`~xy_interfaces_py.config.RUNTIME_WRITABLE`) may be set while the run goes
  (``set_parameters``, ``set_parameters_atomically``); a call is checked as a whole, as the
  configuration is at load (types, ranges, the core objects' checks, the CEAM stability gate
  of the whole configuration), and refused with the reason, or accepted and applied at the
  node's next step (:meth:`LockstepNode.apply_changes`): the outputs of that step on use the
  new values, and the change is published on ``/xy/parameter_changes`` stamped at that step
  (recorded; every other node of the run updates its copy of the configuration from it);
* health: a node reports on ``/diagnostics`` every ``graph.diagnostics_period_s`` of steady
  time from activation and once when the run ended (:meth:`LockstepNode.readings`, the levels
  of :mod:`xy_graph.core.diagnostics`);
* the end: a node is finished when the run ended and the recorder closed the bag (or, without a
  recorder, a short grace time after the run end), so that its last messages reach the bag.

A node class implements :meth:`LockstepNode.setup_run` and the public hooks, never the
internals.
"""

from __future__ import annotations

import faulthandler
import math
import os
import signal
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from xy_interfaces_py import cdr, contract
from xy_interfaces_py.config import (
    GRAPH_PARAMETERS,
    PARAMETERS,
    ExperimentConfig,
    GraphParams,
    build,
    load_config,
)
from xy_interfaces_py.errors import ConfigError, InputError, MessageError, SafetyTrip, XycError
from xy_interfaces_py.parameters import ParamSpec
from xy_interfaces_py.ros import messages

from ..core.diagnostics import Reading, report
from ..core.domains import check_domain, mapped_shm, start_reaper
from ..core.environment import check_ros_environment, ensure_ros_environment
from ..core.exit_bound import ExitBound
from ..core.integrity import IntegrityGate, Verdict
from ..core.phases import Phase, Run
from ..core.watchdog import Alarm, Watchdog
from .parameters import current_values, declare_experiment, declare_local, refuse_undeclared
from .rclpy_adapter import clock_from_stamps

GRACE_S = 0.5
#: The signal a launcher sends the processes of a run when one of them ended unexpectedly
#: (a crash, SIGKILL): they end the run as aborted, "peer lost", and exit 4 once the
#: recorder closed the bag.
PEER_LOST_SIGNAL = signal.SIGUSR1
#: The same when the one that ended is the recorder: nobody waits for the bag to close.
RECORDER_LOST_SIGNAL = signal.SIGUSR2
LOST_SIGNALS = (PEER_LOST_SIGNAL, RECORDER_LOST_SIGNAL)
#: Every thread's Python stack to stderr, and go on (the launcher sends it to a process that
#: outlived its bound before it stops or kills it: where it hung is then in the run's log)
STACKS_SIGNAL = signal.SIGQUIT
TICK_S = 0.02
#: A gap between two ticks longer than this means the process itself did not run.
STALL_S = 1.0
#: How long the DDS participants' deletion and rclpy's shutdown may take as a process ends
#: [s] (milliseconds when it goes well; see :meth:`LockstepNode.destroy_node` and
#: :func:`main_for`)
DELETE_S = 2.0
#: The topics with exactly one writer in a run (the topology's).
SINGLE_WRITER = (*contract.PER_STEP_TOPICS, contract.REFERENCE)
#: The environment variable a launcher sets to its pid in the processes it starts: each
#: watches that it is still its parent (a node never outlives its launcher unsupervised).
LAUNCHER_ENV = "XYC_LAUNCHER_PID"

#: Builds the typed configuration from the declared raw values (checks everything).
Loader = Callable[[Mapping[str, object]], ExperimentConfig]


def load_interfaces_config(raw: Mapping[str, object]) -> ExperimentConfig:
    """The checks of :func:`xy_interfaces_py.config.load_config` (no control-core gate)."""
    return load_config(None, raw)


class BytesPublisher:
    """A publisher of a per-step topic: it sends a message view (or an rclpy message) as the
    CDR bytes :mod:`xy_interfaces_py.cdr` encodes (rclpy's ``publish`` of ``bytes``: no
    message object is walked); everything else is the rclpy publisher's."""

    def __init__(self, publisher: Any, encode: Callable[[Any], bytes]) -> None:
        self._publisher, self._encode = publisher, encode
        self._send = publisher.publish

    def publish(self, msg: Any) -> None:
        self._send(msg if isinstance(msg, bytes) else self._encode(msg))

    def __getattr__(self, name: str) -> Any:
        return getattr(self._publisher, name)


class LockstepNode(LifecycleNode):
    """Base class of the graph's nodes: a managed (lifecycle) node; see the module docstring.

    After ``configure``, ``self.config`` is the run's typed configuration (``self.experiment``
    its experiment section: period, steps, delay), ``self.graph`` the node's ``graph.*``
    parameters, ``self.local`` the values of the node's ``extra`` parameters by name, and
    ``self.run`` the run's :class:`~xy_graph.core.phases.Run`. ``node_name`` (keyword)
    renames the node, as ``-r __node:=...`` does on the command line.

    A node class implements :meth:`setup_run` (its core objects, publishers and
    subscriptions) and the public hooks (:meth:`on_tick`, :meth:`handshake_done`,
    :meth:`before_ready`, :meth:`missing`, :meth:`run_ended`, :meth:`on_stop`,
    :meth:`writable`, :meth:`retune`); it reports its progress with :meth:`progressed`."""

    #: whether the node answers another node's run end with a follow-up marker (see
    #: :meth:`stood`); the recorder does not: it publishes nothing it records
    follows_run_end = True
    #: whether the node itself closes the bag (the recorder): it then finishes when it has
    #: closed it, instead of waiting for the recorder
    closes_the_bag = False

    def __init__(self, name: str, extra: Sequence[ParamSpec] = (),
                 loader: Loader = load_interfaces_config, **kwargs: Any) -> None:
        name = kwargs.pop("node_name", name)
        overrides = kwargs.pop("parameter_overrides", [])
        if not any(p.name == "use_sim_time" for p in overrides):
            overrides = [*overrides, Parameter("use_sim_time", Parameter.Type.BOOL, True)]
        super().__init__(name, parameter_overrides=overrides, **kwargs)
        self._raw = declare_experiment(self)
        self._local = declare_local(self, (*GRAPH_PARAMETERS, *extra))
        refuse_undeclared(self)
        self._extra = tuple(extra)
        self._loader = loader
        #: configure (at start) and activate by itself, or wait for a lifecycle manager
        self.autostart = bool(self._local["graph.autostart"])
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        #: sets this node's sim-time clock to a stamp [ns] read off an input (no ``/clock``
        #: subscription per node: see :func:`.rclpy_adapter.clock_from_stamps`)
        self.set_sim_time = clock_from_stamps(self)
        #: why ``configure`` failed (the node then exits with its code)
        self.error: XycError | None = None
        self.run: Run | None = None
        self.progress = 0
        #: the launcher said the recorder is gone (:data:`RECORDER_LOST_SIGNAL`)
        self.recorder_lost = False
        #: the launcher said a process of the run is gone (either lost signal)
        self.peer_lost = False
        self._active = False
        self._announced = False
        self._done = False  # no run to finish (shut down before one, or refused)
        #: steady time the recorder said the bag is closed while this node had not yet
        #: heard how the run ended (its marker comes on another topic: late, if resent)
        self._closed_unheard_at: float | None = None
        #: steady time the recorder last said it recorded something (its acknowledgement):
        #: a node waiting for the bag waits ``graph.close_timeout_s`` from then at most
        self._recorder_seen_at = -math.inf
        self._watchdog: Watchdog | None = None
        self._gate: IntegrityGate | None = None
        self._inputs: list[Any] = []
        self._outputs: list[str] = []
        self._made: list[tuple[str, Any]] = []  # what setup made, to undo at cleanup
        self._usual: dict[str, Any] | None = None
        #: the launcher that started this process (its pid; 0: none): if it dies, the run
        #: ends (a node never outlives its launcher unsupervised)
        self._launcher = _launcher_pid()
        #: a change accepted and not applied yet: the new configuration, the values set
        self.pending_change: tuple[ExperimentConfig, dict[str, object]] | None = None
        #: the changes this node applied (:class:`~xy_interfaces_py.contract.ParameterChange`)
        self.changes: list[contract.ParameterChange] = []
        #: the ``/diagnostics`` writer (None: ``graph.diagnostics_period_s`` is 0), when the
        #: next report is due (steady) and where the last one stood (steady time, progress)
        self._diagnostics_pub: Any = None
        self._next_report_at = 0.0
        self._reported = (0.0, 0)
        self._reported_end = False
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_timer(TICK_S, self._tick, clock=self.steady)

    # --- the lifecycle ---------------------------------------------------------------------
    def start(self) -> bool:
        """``configure`` and ``activate`` (what a node started on its own does at once);
        False if configure failed (:attr:`error` says why)."""
        if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            return False
        return self.trigger_activate() == TransitionCallbackReturn.SUCCESS

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Load and check the parameters (the loader's checks: the CEAM gate for the control
        nodes), make the run and what the node needs for it (:meth:`setup_run`)."""
        try:
            self._configure()
        except XycError as exc:
            self.error = exc
            print(f"{self.get_name()}: error: {exc}", file=sys.stderr, flush=True)
            self._teardown()
            return TransitionCallbackReturn.FAILURE
        self.error = None
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """The run starts for this node: its handshake, then the lockstep."""
        self._watchdog = Watchdog(self.graph.timeout_s, self.graph.startup_timeout_s,
                                  time.monotonic(), STALL_S)
        self._active = True
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Leave the run: it ends as aborted unless it ended already."""
        self._active = False
        self.abort(f"{self.get_name()}: deactivated by its lifecycle manager at step "
                   f"{self.progress}")
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Undo configure: the run's publishers and subscriptions go."""
        self._teardown()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """The node is to exit: its run ends as aborted unless it ended already. A node that
        was never active (the run did not start) finishes at once: it sent nothing a bag
        would wait for."""
        active, self._active = self._active, False
        if self.run is None:
            self._done = True
            return TransitionCallbackReturn.SUCCESS
        self.abort(f"{self.get_name()}: shut down by its lifecycle manager at step "
                   f"{self.progress}")
        if not active:
            self.finish()
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.get_logger().error(f"a lifecycle transition failed from {state.label}")
        return TransitionCallbackReturn.SUCCESS

    def _configure(self) -> None:
        values = current_values(self, self._raw)
        self.config = self._loader(values)
        self.experiment = self.config.experiment
        self.graph = build(GraphParams, self._local, "graph.")
        self.local = {spec.name: self._local[spec.name] for spec in self._extra}
        self.run_id = self.graph.run_id
        self._period_ns = self.experiment.period_ns
        self._gate = IntegrityGate(self.run_id, self.graph.max_rejected, SINGLE_WRITER)
        self.run = Run()
        self.progress = 0
        self._announced = False
        self.ready_pub = self.publisher(contract.READY)
        self.run_end_pub = self.publisher(contract.RUN_END)
        if self.writable():
            self.change_pub = self.publisher(contract.PARAMETER_CHANGES)
        self.subscribe(contract.PARAMETER_CHANGES, self._on_parameter_change, watched=False)
        self._diagnostics_pub = None
        if self.graph.diagnostics_period_s > 0.0:
            self._diagnostics_pub = self.publisher(contract.DIAGNOSTICS)
            self._reported_end = False
        self.subscribe(contract.RUN_END, self._on_run_end, watched=False)
        self.subscribe(contract.RECORDER_DONE, self._on_recorder_done, watched=False)
        if not self.closes_the_bag:
            self._ack_frame = contract.frame_id_bytes(self.run_id)
            self.subscribe(contract.RECORDER_ACK, self._on_recorder_ack, raw=True,
                           watched=False)
        self.setup_run()

    def _teardown(self) -> None:
        for kind, entity in reversed(self._made):
            if kind == "sub":
                self.destroy_subscription(entity)
            else:
                self.destroy_publisher(entity)
        self._made.clear()
        self._inputs.clear()
        self._outputs.clear()
        self.run = None

    # --- hooks ---------------------------------------------------------------------------
    def setup_run(self) -> None:
        """Make the node's core objects, publishers and subscriptions (at configure)."""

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
        codec = cdr.CODECS.get(contract.RECORDED_TOPICS.get(topic, ""))
        if codec is not None and not raw:  # (a message view from the bytes: see .cdr)
            if self._usual is None:
                self._usual = contract.usual_messages(self.run_id, self._period_ns,
                                                      self.experiment.controller)
            sample = self._usual.get(topic)
            callback = self._decoded(topic, cdr.Expected(sample) if sample else codec[1],
                                     callback)
            raw = True
        sub = self.create_subscription(messages.message_type(topic), topic, callback,
                                       messages.qos_for(topic), raw=raw,
                                       event_callbacks=events)
        self._made.append(("sub", sub))
        return self.watch(sub) if watched else sub

    def _decoded(self, topic: str, decode: Callable[[bytes], Any],
                 callback: Callable[[Any], None]) -> Callable[[bytes], None]:
        """A raw subscription's callback: ``callback`` of the decoded message view; a
        message that cannot be decoded is another run's (by its frame id, if readable) or
        rejected, as :meth:`take` judges."""
        def on_bytes(data: bytes) -> None:
            try:
                msg = decode(data)
            except MessageError as exc:
                if self.taking:
                    run = contract.frame_id_of(data)
                    if run is not None and run != self.run_id:
                        self._other_run(topic, run)
                    else:
                        self.reject(topic, f"undecodable: {exc}")
                return
            callback(msg)
        return on_bytes

    def publisher(self, topic: str) -> Any:
        """A publisher of a topic of the contract with its type and QoS."""
        if topic in SINGLE_WRITER:
            self._outputs.append(topic)
        events = PublisherEventCallbacks(
            incompatible_qos=lambda info: self._incompatible(topic, info),
            use_default_callbacks=False)
        pub = self.create_publisher(messages.message_type(topic), topic,
                                    messages.qos_for(topic), event_callbacks=events)
        self._made.append(("pub", pub))
        codec = cdr.CODECS.get(contract.RECORDED_TOPICS.get(topic, ""))
        return pub if codec is None else BytesPublisher(pub, codec[0])

    def writable(self) -> frozenset[str]:
        """The parameters this node owns and lets a user change while the run goes (none by
        default); a node that has some overrides :meth:`retune` too."""
        return frozenset()

    def retune(self, config: ExperimentConfig) -> None:
        """Rebuild this node's core objects for a changed ``config``, keeping their state."""

    def progressed(self, progress: int) -> None:
        """This node has done ``progress`` steps (the run is under way for it)."""
        self.progress = progress
        run = self.run
        if run is not None and run.phase is Phase.READY:
            run.go(Phase.STEPPING)

    def begin_stepping(self) -> None:
        """The run is under way for this node although it has not done a step (the plant,
        which starts the stepping)."""
        if self.run is not None and self.run.phase is Phase.READY:
            self.run.go(Phase.STEPPING)

    def apply_changes(self, step: int) -> None:
        """Apply the accepted change (if any) before computing ``step`` (a step boundary):
        retune, record it on ``/xy/parameter_changes`` stamped ``step``, log it."""
        if self.pending_change is None:
            return
        config, values = self.pending_change
        self.pending_change = None
        self.config = config
        self.retune(config)
        change = contract.ParameterChange(step, self.get_name(),
                                          {k: repr(v) for k, v in values.items()})
        self.changes.append(change)
        self.change_pub.publish(messages.parameter_change(self._period_ns, change,
                                                          self.run_id))
        self.get_logger().info(f"from step {step} on: " + ", ".join(
            f"{k} = {v}" for k, v in change.values.items()))

    def _on_set_parameters(self, params: Sequence[Parameter]) -> Any:
        """Check a ``set_parameters`` call as a whole; accept it for the next step or refuse
        it with the reason (see the module docstring). Before configure nothing is owned
        yet: rclpy's own checks (read-only, types) are all there is, and configure reads the
        values then set."""
        from rcl_interfaces.msg import SetParametersResult

        if self.run is None:
            return SetParametersResult(successful=True)
        owned = self.writable()
        changes: dict[str, object] = {}
        try:
            for param in params:
                if param.name not in owned:
                    raise ConfigError(param.name, f"one of the gains {self.get_name()} may "
                                      f"change while the run goes ({', '.join(sorted(owned))})",
                                      param.value)
                changes[param.name] = PARAMETERS[param.name].check(param.value)
            if self.run.over:
                raise InputError("the run has ended: nothing changes any more")
            earlier = self.pending_change[1] if self.pending_change else {}
            merged = {**earlier, **changes}
            config = self._loader({**self.config.values, **merged})
        except XycError as exc:
            self.get_logger().warning(f"refused a parameter change: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        self.pending_change = (config, merged)
        return SetParametersResult(successful=True)

    def _on_parameter_change(self, msg: Any) -> None:
        """Another node of the run applied a change: keep this node's configuration the
        run's (the next check of a change of this node's judges the whole of it)."""
        change = self.take(contract.PARAMETER_CHANGES, msg, contract.read_parameter_change)
        if change is None or change.node == self.get_name():
            return
        from xy_interfaces_py.parameters import load_yaml

        try:
            values = {k: load_yaml(v) for k, v in change.values.items()}
            self.config = self._loader({**self.config.values, **values})
        except Exception as exc:  # noqa: BLE001 - a bad message must not stop the node
            self.reject(contract.PARAMETER_CHANGES, f"unusable parameter change: {exc}")

    def readings(self) -> list[Reading]:
        """What this node alone reports on ``/diagnostics`` since its last report (a hook:
        nothing here; see :mod:`xy_graph.core.diagnostics`)."""
        return []

    def _diagnose(self, now: float) -> None:
        """Publish this node's report on ``/diagnostics`` when one is due (every
        ``graph.diagnostics_period_s`` of steady time from activation, and once as soon as
        the run ended), stamped at the node's sim time."""
        run, pub = self.run, self._diagnostics_pub
        if run is None or pub is None or self._watchdog is None:
            return
        ended = run.over
        if (ended and self._reported_end) or (not ended and now < self._next_report_at):
            return
        self._reported_end = ended
        self._next_report_at = now + self.graph.diagnostics_period_s
        at, progress = self._reported
        rate = (self.progress - progress) / (now - at) if at and now > at else 0.0
        self._reported = (now, self.progress)
        status = run.status
        failure = None
        if ended and run.ending is not None and status != contract.RUN_COMPLETE:
            failure = run.ending.reason
        steps = self.experiment.steps
        try:
            readings = self.readings()
        except Exception as exc:  # noqa: BLE001 - a report must never stop the node
            readings = []
            self.get_logger().warning(f"diagnostics: {exc!r}")
        status_report = report(
            self.get_name(), self.run_id, run.phase.label, self.progress, steps, rate,
            sum(self.rejected.values()), self._watchdog.margin_s(now, run.stepping),
            self.graph.timeout_s if run.stepping else self.graph.startup_timeout_s,
            readings, status, failure)
        stamp = min(self.progress, steps - 1) * self._period_ns
        pub.publish(messages.diagnostics(stamp, self.run_id, [status_report]))

    def handshake_done(self) -> bool:
        """Whether this node may announce itself: every watched input has a publisher."""
        return all(sub.get_publisher_count() > 0 for sub in self._inputs)

    @property
    def announced(self) -> bool:
        """Whether this node passed its handshake and announced itself on ``/xy/ready``."""
        return self._announced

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

    # --- the integrity gate ----------------------------------------------------------------
    @property
    def taking(self) -> bool:
        """Whether the node takes messages: configured, and the run not over (once the run
        ended nothing is taken, judged or logged)."""
        return self.run is not None and not self.run.over

    def take(self, topic: str, msg: Any, read: Callable[[Any, int], Any]) -> Any:
        """``read(msg, period_ns)`` (a reader of the contract) if the message (one with a
        header) is of this run and readable, else None (rejected, counted; see
        :mod:`xy_graph.core.integrity`). Once the run ended nothing is taken."""
        state = self.run  # (self.taking, inlined: this runs for every message)
        if state is None or state.phase.over:
            return None
        run = msg.header.frame_id
        if run != self.run_id:
            self._other_run(topic, run)
            return None
        try:
            return read(msg, self._period_ns)
        except MessageError as exc:
            self.reject(topic, str(exc))
            return None

    def _other_run(self, topic: str, run: str) -> None:
        """A message of the run ``run`` came (the gate's verdict: foreign or not ours)."""
        assert self._gate is not None
        if self._gate.judge(topic, run) is Verdict.FOREIGN:
            self.foreign(topic, run)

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
        """A message of another run arrived on a topic only this run writes: end this run,
        naming it."""
        if not self.taking:
            return
        assert self.run is not None and self._gate is not None
        self.abort(self._gate.foreign_reason(
            self.get_name(), topic, run, self.run_id, self.run.stepping,
            self.context.get_domain_id(), self.writers(topic)))

    def reject(self, topic: str, reason: str) -> None:
        """Count a message this node cannot use; past ``graph.max_rejected`` end the run."""
        if self._gate is None:
            return
        past = self._gate.reject(topic)
        self.get_logger().warning(f"rejected a message on {topic}: {reason}")
        if past and self.taking:
            self.abort(f"{self.get_name()}: {self._gate.total} message(s) rejected (limit "
                       f"{self.graph.max_rejected}), the last on {topic} "
                       f"({self._gate.rejected[topic]} there): {reason}")

    @property
    def rejected(self) -> dict[str, int]:
        """Messages rejected, by topic."""
        return {} if self._gate is None else self._gate.rejected

    @property
    def ready_name(self) -> str:
        """The name this node announces on ``/xy/ready`` (what ``graph.expect`` lists)."""
        return self.get_name()

    # --- the run's end ---------------------------------------------------------------------
    @property
    def run_status(self) -> str | None:
        """The run's status once it ended (None while it goes, or before configure)."""
        return None if self.run is None else self.run.status

    @property
    def failure(self) -> str | None:
        """Why this node ended the run on a fault (None if it did not)."""
        return None if self.run is None else self.run.failure

    @property
    def finished(self) -> bool:
        """Whether the node has nothing more to do (the process may exit)."""
        return self._done or (self.run is not None and self.run.phase is Phase.FINISHED)

    def finish(self) -> None:
        """Nothing more to do: the run ended and its bag is closed (or will not be)."""
        if self.run is None:
            self._done = True
        elif self.run.over:
            self.run.finish()

    def on_tick(self) -> None:
        """Called every 20 ms of steady time while active, after the handshake and watchdog
        checks."""

    def on_stop(self, peer_lost: bool = False) -> None:
        """A signal asked the process to stop: end the run as aborted (``peer_lost``: the
        launcher saw another process of the run end, :data:`PEER_LOST_SIGNAL`). A run that
        ended already keeps its status and reason. A lost peer ends the run as any fault
        does (the node waits for the bag to close, ``graph.close_timeout_s`` at most); a
        stop by the user ends it now, and tells the others (the run-end marker)."""
        if self.run is None:
            self._done = True
            return
        if peer_lost:
            self.abort(f"{self.get_name()}: peer lost: another process of the run ended "
                       f"(its launcher said so) at step {self.progress}")
            return
        self.abort(f"{self.get_name()}: stopped by a signal at step {self.progress}")
        self.finish()

    def end_run(self, status: str, reason: str, step: int,
                values: tuple[tuple[str, str], ...] = (), failure: bool = False) -> None:
        """End the run (once) and publish the run-end marker, with further key-values
        ``values``."""
        run = self.run
        if run is None or not run.end(status, reason, step, time.monotonic(),
                                      failure=failure):
            return
        self.run_end_pub.publish(messages.run_end(max(step, 0), self.experiment.period_ns,
                                                  status, reason, self.experiment.steps,
                                                  self.run_id, self.get_name(), values))

    def abort(self, reason: str) -> None:
        """End the run as aborted: the safe action of every trip in the simulation is to stop
        stepping (the plant holds no force: it is not advanced any more)."""
        if not self.taking:
            return
        self.get_logger().error(reason)
        self.end_run(contract.RUN_ABORTED, reason, self.progress, failure=True)

    def trip(self, reason: str, step: int) -> None:
        """A safety limit tripped at ``step``: latch it, end the run as tripped (the safe
        action: the plant is not advanced any further)."""
        if not self.taking:
            return
        self.get_logger().error(reason)
        self.end_run(contract.RUN_TRIPPED, reason, step, failure=True)

    def destroy_node(self) -> None:
        """Destroy the node's publishers, subscriptions and services, the node itself and
        with the process's last node its DDS participant; unless its launcher said a process
        of the run is gone (:attr:`peer_lost`) or is gone itself: then nothing (see below).

        rclpy's ``LifecycleNode`` keeps its state machine, which holds the node's handle, after
        ``destroy_node``: the node and the participant were freed only by the garbage collector
        at the interpreter's exit. Freed here instead, in order, a node leaves nothing in
        ``/dev/shm``. After a peer was killed (SIGKILL), though, Fast DDS's deletion of the
        participant has crashed (exit 139, twice in about 100 runs), hung until the launcher
        stopped the node (exit 130, once) and taken some 20 s (once), first in the garbage
        collector and then here. So then the participant is left to the process's end
        (:func:`leave`): the launcher removes the run's shared memory once its processes are
        gone, and an orphaned node's reaper what it mapped. So are the node's subscriptions
        and services: their deletion after a SIGKILLed peer took longer than the bound of the
        process's end in four nodes of a run at once (a stop row under load; their stacks in
        ``destroy_subscription`` and ``destroy_service``). The deletion in order hung once too
        with no peer killed, keeping the GIL: a process's end is bounded in the C library for
        that (:func:`main_for`, :class:`~xy_graph.core.exit_bound.ExitBound`)."""
        if not self.may_delete_participant:
            return
        super().destroy_node()
        machine = getattr(self, "_state_machine", None)
        if machine is not None:
            machine.destroy_when_not_in_use()

    @property
    def may_delete_participant(self) -> bool:
        """Whether a DDS participant of this process may be deleted now (see
        :meth:`destroy_node`): not once the launcher said a process of the run is gone
        (:attr:`peer_lost`) or is gone itself."""
        return not self.peer_lost and not _orphaned()

    def close_outputs(self) -> None:
        """Before the process's bounded end (:func:`main_for`): close what the node writes
        outside DDS (the recorder: its bag), so that the run is written before anything can
        end the process. A hook: nothing here."""

    def flush_run_end(self) -> bool:
        """Before the process exits: wait (:data:`GRACE_S` at most) until every reader
        acknowledged this node's run-end markers, so that a marker lost on its way (a full
        shared-memory queue under load) is resent, not dropped with the writer; False if
        some reader did not acknowledge in time (one that died).

        Not when the launcher said a process of the run is gone (:attr:`peer_lost`): that
        reader never acknowledges, and the wait would only delay the exit by its whole bound;
        nobody needs the markers any more then (the launcher knows who failed, and the bag
        closed after the recorder had them, or there is no recorder)."""
        from rclpy.duration import Duration

        pub = getattr(self, "run_end_pub", None)
        if pub is None or self.peer_lost:
            return True
        try:
            return bool(pub.wait_for_all_acked(Duration(nanoseconds=int(GRACE_S * 1e9))))
        except Exception:  # noqa: BLE001 - a publisher already gone (cleaned up) waits for nothing
            return True

    def run_end_age_s(self) -> float | None:
        """Steady seconds since the run ended (None while it runs)."""
        if self.run is None or self.run.ending is None:
            return None
        return time.monotonic() - self.run.ending.at_s

    def run_ended(self, end: contract.RunEnd) -> None:
        """Called once when another node's run-end marker ended the run (a hook)."""

    def _on_run_end(self, msg: Any) -> None:
        if not self.taking or contract.run_of(msg) != self.run_id:
            return  # another run's end is not this run's
        try:
            end = contract.read_run_end(msg)
        except MessageError:
            end = contract.RunEnd(contract.RUN_ABORTED, "unreadable run-end marker", 0)
        assert self.run is not None
        self.run.end(end.status, end.reason, self.progress, time.monotonic(), by=end.node)
        if end.status != contract.RUN_COMPLETE:
            self.stood(end)
        self.run_ended(end)
        if self._closed_unheard_at is not None:  # the bag was closed before the marker came
            self.run.finish()

    def stood(self, end: contract.RunEnd) -> None:
        """Another node ended the run: say where this node stood, in the log and, when it
        publishes per step (:attr:`follows_run_end`), in a follow-up marker with the same
        status and reason stamped at this node's progress (``follows``: who ended it), so
        that the recorder knows what this node published before it closes the bag."""
        self.get_logger().warning(f"{self.get_name()}: the run ended {end.status} "
                                  f"({end.reason}); stopped at step {self.progress}")
        if self.follows_run_end:
            self.run_end_pub.publish(messages.run_end(
                max(self.progress, 0), self.experiment.period_ns, end.status, end.reason,
                self.experiment.steps, self.run_id, self.get_name(),
                ((contract.FOLLOWS_KEY, end.node),)))

    def _on_recorder_ack(self, data: bytes) -> None:
        """The recorder recorded something (its acknowledgement, also sent while it drains a
        backlog after the run end): a node waiting for the bag gives it more time."""
        if contract.of_run_cdr(data, self._ack_frame):
            self._recorder_seen_at = time.monotonic()

    def _on_recorder_done(self, msg: Any) -> None:
        if contract.read_tagged(msg)[0] == self.run_id and self.run is not None:
            # the bag is closed: nothing this node sends is recorded any more; the run has
            # ended (the recorder closes only then), but its marker may not have reached this
            # node yet (another topic; a lost sample is resent at the writer's next heartbeat):
            # it waits for it, so that its exit code says how the run ended
            if self.run.over:
                self.run.finish()
            elif self._closed_unheard_at is None:
                self._closed_unheard_at = time.monotonic()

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
        if topic == contract.DIAGNOSTICS:  # (another program's health reports: not the run's)
            self.get_logger().warning(f"incompatible QoS with a writer or reader of {topic} "
                                      f"(policy {getattr(info, 'last_policy_kind', '?')})")
            return
        self.abort(f"{self.get_name()}: incompatible QoS with a peer on {topic} (policy "
                   f"{getattr(info, 'last_policy_kind', '?')}, writers "
                   f"{self.writers(topic)})")

    def _tick(self) -> None:
        if self._launcher and os.getppid() != self._launcher:
            self._launcher_lost()
        run, watchdog = self.run, self._watchdog
        if run is None or watchdog is None:
            return
        now = time.monotonic()
        if self._active and run.phase is Phase.HANDSHAKE and self.handshake_done():
            second = self._second_writer()
            if second is not None:
                domain = self.context.get_domain_id()
                self.abort(f"{self.get_name()}: ROS_DOMAIN_ID {domain} is in use by another "
                           f"run ({second} already has writers {self.writers(second)}); this "
                           f"run refuses to start")
            else:
                self.before_ready()
                if not run.over:
                    run.go(Phase.READY)
                    self._announced = True
                    self.ready_pub.publish(messages.text(self.ready_name, self.run_id))
        if self._active and not run.over and self._closed_unheard_at is None:
            # (once the bag is closed the run is over: only its marker is still to come)
            alarm = watchdog.tick(now, run.stepping, self.progress)
            if alarm is Alarm.STARTUP:
                self.abort(f"{self.get_name()}: the run did not start within "
                           f"{self.graph.startup_timeout_s:g} s (steady clock): "
                           f"{self.missing()}")
            elif alarm is Alarm.STALLED:
                self.abort(f"{self.get_name()}: peer lost: no progress for "
                           f"{self.graph.timeout_s:g} s (steady clock) after step "
                           f"{self.progress}")
        if (self._closed_unheard_at is not None and not run.over
                and now - self._closed_unheard_at > self.graph.close_timeout_s):
            # the bag is closed and the run's end never came: a fault of the run (exit 4)
            reason = (f"{self.get_name()}: the recorder closed the bag but the run's end "
                      f"never reached this node at step {self.progress}")
            self.get_logger().error(reason)
            run.end(contract.RUN_ABORTED, reason, self.progress, now, failure=True)
            run.finish()
        if run.phase is Phase.ENDED and not self.closes_the_bag and run.ending is not None:
            # wait for the bag to close only where a recorder is there to close it, and not
            # longer than graph.close_timeout_s since the later of the run end and the
            # recorder's last sign that it records (a dead recorder closes nothing; one that
            # drains what it missed while frozen is still closing)
            waited = now - run.ending.at_s
            silent = now - max(run.ending.at_s, self._recorder_seen_at)
            recorder = (self.graph.recorder and not self.recorder_lost
                        and self.count_publishers(contract.RECORDER_DONE))
            if not recorder and waited > GRACE_S:
                run.finish()
            elif silent > self.graph.close_timeout_s:
                self.get_logger().error(f"the recorder did not close the bag: nothing from it "
                                        f"for {self.graph.close_timeout_s:g} s after the run "
                                        "end")
                run.finish()
        if self._active:
            self.on_tick()
        self._diagnose(now)

    def _launcher_lost(self) -> None:
        """The launcher that started this process is gone (its parent changed): the run
        ends as aborted; a node that had no run yet simply ends."""
        self._launcher = 0
        if self.taking:
            self.abort(f"{self.get_name()}: peer lost: its launcher is gone (the parent "
                       f"process ended) at step {self.progress}")
        elif self.run is None:
            self._done = True


def _launcher_pid() -> int:
    """The pid of the launcher that started this process (:data:`LAUNCHER_ENV`), if this
    process is still its child (else 0: no launcher to watch)."""
    try:
        pid = int(os.environ.get(LAUNCHER_ENV, "0"))
    except ValueError:
        return 0
    return pid if pid > 0 and os.getppid() == pid else 0


def _orphaned() -> bool:
    """Whether a launcher started this process and is gone (its parent changed)."""
    try:
        pid = int(os.environ.get(LAUNCHER_ENV, "0"))
    except ValueError:
        return False
    return pid > 0 and os.getppid() != pid


def spin_nodes(nodes: Sequence[LockstepNode], stop: Callable[[], bool] = lambda: False) -> None:
    """Spin ``nodes`` on one EventsExecutor until all are finished. When ``stop()`` turns
    true (a signal), every node's :meth:`LockstepNode.on_stop` runs and the spin ends after
    a short grace time that lets the run-end marker go out.

    The executor dispatches in C++ until a future completes; a steady 20 ms timer checks
    whether it should (the EventsExecutor does not see signals itself)."""
    from rclpy.experimental import EventsExecutor
    from rclpy.task import Future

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
            sig = getattr(stop, "signal", None)
            peer_lost = sig in LOST_SIGNALS
            for node in nodes:
                node.recorder_lost = sig == RECORDER_LOST_SIGNAL
                node.peer_lost = node.peer_lost or peer_lost
                node.on_stop(peer_lost)
            # a lost peer: the nodes finish as after any run end; a user's stop: a grace time
            deadline.append(time.monotonic() + (
                nodes[0].graph.close_timeout_s + GRACE_S if peer_lost else GRACE_S))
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
    """SIGINT/SIGTERM/SIGHUP (and :data:`LOST_SIGNALS`) set a flag instead of raising inside
    a callback."""

    def __init__(self) -> None:
        self.signal: int | None = None
        self._previous = {sig: signal.signal(sig, self._handle)
                          for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP,
                                      *LOST_SIGNALS)}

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
    from xy_interfaces_py.parameters import load_yaml, read_params_file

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
                    values[name] = load_yaml(text, f"-p {name}") if text.strip() else ""
                except XycError:
                    raise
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
        check_ros_environment()
        check_ros_arguments(argv)
    except XycError as exc:
        print(f"{argv[0].rsplit('/', 1)[-1]}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    faulthandler.register(STACKS_SIGNAL, all_threads=True)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopFlag()
    nodes: Sequence[LockstepNode] = ()
    code = 0
    try:
        nodes = make_nodes()
        for node in nodes:  # a node started on its own configures and activates at once
            if node.autostart and not node.start():
                assert node.error is not None  # (its line is out: on_configure printed it)
                code = node.error.exit_code
                return code
        spin_nodes(nodes, stop)
        code = run_exit_code(nodes, stop.signal)
    except XycError as exc:
        print(f"{argv[0].rsplit('/', 1)[-1]}: error: {exc}", file=sys.stderr)
        code = exc.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 130
    finally:
        for sig in LOST_SIGNALS:  # the run is over: a late peer-lost signal means nothing
            signal.signal(sig, signal.SIG_IGN)  # (and Python's exit would reset a handler)
        # a killed launcher's participant leaves its shared memory, and the port files of
        # every peer it wrote to stay marked in use: the launcher is not there to remove
        # them, and every process of the run maps them until it exits, so an orphaned node
        # leaves a reaper behind that removes them once the run's last process is gone
        # (the reaper waits for this process too: started first, a bounded end keeps it)
        if _orphaned():
            try:
                start_reaper(check_domain(os.environ.get("ROS_DOMAIN_ID", "0")),
                             mapped_shm([os.getpid()]))
            except (InputError, OSError):
                pass  # (no domain of ours, or no process to be had: nothing more to do)
        for node in nodes:
            node.flush_run_end()  # (bounded: GRACE_S)
            node.close_outputs()
        # the run is written: the DDS participants' deletion and rclpy's shutdown may take
        # DELETE_S at most, then the process ends with its code all the same (an error on its
        # way out with 1, as Python would end it); after a lost peer neither is done (see
        # LockstepNode.destroy_node): rclpy's shutdown then deletes the rosout writers the
        # nodes kept, and that waited past the bound on the killed peer as their other
        # entities' deletion did (a stop row under load)
        with ExitBound(DELETE_S, 1 if sys.exc_info()[0] else code):
            for node in nodes:
                node.destroy_node()
            if all(node.may_delete_participant for node in nodes):
                rclpy.try_shutdown()
    return code


def run_exit_code(nodes: Sequence[LockstepNode], stopped_by: int | None) -> int:
    """The exit code of a process of the run, the same for every node whoever detected the
    fault: 0 for a complete run, 128 + the signal when SIGINT/SIGTERM stopped it, the code of
    the refusal when a node could not be configured (2 configuration, 3 input, 5 bag), else
    4 (the run ended tripped or aborted: a fault, a lost peer)."""
    errors = [n.error for n in nodes if n.error is not None]
    if errors:
        return errors[0].exit_code
    if stopped_by is not None and stopped_by not in LOST_SIGNALS:
        return 128 + stopped_by
    if stopped_by is not None or any(n.failure for n in nodes) or any(
            n.run_status not in (None, contract.RUN_COMPLETE) for n in nodes):
        return SafetyTrip.exit_code
    return 0


def leave(code: int) -> None:
    """End the process now with ``code``, skipping the interpreter's teardown.

    By then the run is over and written: the bag closed, the nodes destroyed
    (:meth:`LockstepNode.destroy_node`), rclpy shut down. What is left is the interpreter's
    teardown: a garbage collector's pass over the rclpy objects still alive, and in it the
    DDS participant's deletion where the launcher left it. After a peer was killed (SIGKILL)
    that pass once hung (a node sat "Garbage-collecting" with no Python frame until its
    launcher stopped it: exit 130 instead of 4) and once crashed (exit 139). Nothing of the
    run is in it, so the process does not wait for it."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass  # (a closed or broken stream: nothing more can be said on it)
    os._exit(code)


def console_main(node_class: Callable[..., LockstepNode]) -> Callable[..., int]:
    """The console-script ``main`` of a one-node executable."""

    def main(args: Sequence[str] | None = None) -> int:
        code = main_for(lambda: [node_class()], args)
        if args is None:  # the console script: the process ends here
            leave(code)
        return code

    main.__doc__ = f"Run {node_class.__name__} until the run ends (console script)."
    return main
