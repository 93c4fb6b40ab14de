"""What every node of the lockstep graph shares (imports rclpy).

* the experiment's parameters, declared from :data:`xy_interfaces_py.experiment.PARAMETERS` with
  descriptors (description, unit, range, read-only) and checked exactly as the offline
  simulator checks them; a parameter nobody declares is refused;
* the start-up handshake: a node announces itself on ``/xy/ready`` once each of its
  subscriptions has a publisher; the plant starts stepping when every expected node did. It
  polls on the steady clock: with ``use_sim_time`` a timer would not fire before ``/clock``;
* the watchdog: once stepping, a node whose progress stalls for ``graph.timeout_s`` of steady
  time trips (peers died, sim time stopped) and ends the run as aborted;
* the end: a node is finished when the run ended and the recorder closed the bag (or, without a
  recorder, a short grace time after the run end), so that its last messages reach the bag.
"""

from __future__ import annotations

import math
import signal
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String

from . import contract, ros
from .errors import ConfigError, SafetyTrip, XycError
from .experiment import EVENT_FIELDS, EVENT_PREFIX, PARAMETERS, load_values
from .parameters import ParamSpec, ParamValue

#: Node-level parameters of the graph (not part of the experiment).
GRAPH_PARAMETERS = (
    ParamSpec("graph.timeout_s", 10.0, "steady time without progress before a trip", "s", 0.0,
              exclusive_minimum=True, read_only=True),
    ParamSpec("graph.recorder", True, "a recorder is part of the graph", read_only=True),
    ParamSpec("graph.expect", ["trajectory_node", "coupling_node", "axis_x", "axis_y",
                               "recorder"],
              "nodes the plant waits for before it starts stepping", read_only=True),
    ParamSpec("graph.lookahead_steps", 64, "steps the trajectory streams ahead of the plant",
              "", 1, 1000, read_only=True),
    ParamSpec("graph.recorder_window_steps", 1000,
              "steps the plant may run ahead of the recorder", "", 10, 3000, read_only=True),
)
_INF = float("inf")
GRACE_S = 0.5


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """A ROS parameter descriptor from a spec (types are checked by the spec, so dynamic)."""
    unit = f" [{spec.unit}]" if spec.unit else ""
    desc = ParameterDescriptor(name=spec.name, description=spec.description + unit,
                               additional_constraints=spec.expected(), read_only=True,
                               dynamic_typing=True)
    if spec.kind is float and (spec.minimum is not None or spec.maximum is not None):
        low = -_INF if spec.minimum is None else float(spec.minimum)
        high = _INF if spec.maximum is None else float(spec.maximum)
        desc.floating_point_range = [FloatingPointRange(from_value=low, to_value=high, step=0.0)]
    elif spec.kind is int and spec.minimum is not None:
        high = 2 ** 62 if spec.maximum is None else int(spec.maximum)
        desc.integer_range = [IntegerRange(from_value=int(spec.minimum), to_value=high, step=1)]
    return desc


def _declare(node: Node, spec: ParamSpec) -> object:
    """Declare one parameter; rclpy's own refusals (range, type) become a ConfigError."""
    from rclpy.exceptions import ParameterException

    try:
        if spec.default == []:  # an empty list has no type of its own: say it
            desc = descriptor(spec)
            desc.dynamic_typing = False
            param = node.declare_parameter(spec.name, Parameter.Type.STRING_ARRAY, desc)
        else:
            param = node.declare_parameter(spec.name, spec.default, descriptor(spec))
    except (ParameterException, TypeError, ValueError):
        overrides = getattr(node, "_parameter_overrides", {})
        given = overrides[spec.name].value if spec.name in overrides else None
        raise ConfigError(spec.name, spec.expected(), given) from None
    return param.value


def declare_parameters(node: Node, extra: Sequence[ParamSpec] = ()
                       ) -> tuple[dict[str, ParamValue], dict[str, ParamValue]]:
    """Declare and check the experiment's and the graph's parameters.

    Returns ``(experiment values, node values)``; raises ConfigError for a bad or unknown one.
    """
    raw: dict[str, object] = {}
    for spec in PARAMETERS:
        value = _declare(node, spec)
        if value is not None:
            raw[spec.name] = value
    names: list[str] = list(raw.get("disturbance.events") or [])  # type: ignore[call-overload]
    for name in names:
        for field in EVENT_FIELDS:
            full = f"{EVENT_PREFIX}{name}.{field}"
            value = node.declare_parameter(
                full, None, ParameterDescriptor(name=full, dynamic_typing=True,
                                                read_only=True)).value
            if value is not None:
                raw[full] = value
    local: dict[str, ParamValue] = {}
    for spec in (*GRAPH_PARAMETERS, *extra):
        value = _declare(node, spec)
        local[spec.name] = spec.default if value is None else spec.check(value)
    overrides = getattr(node, "_parameter_overrides", {})
    for name, param in overrides.items():
        if name != "use_sim_time" and not node.has_parameter(name):
            raise ConfigError(name, "a parameter of the experiment or of this node",
                              param.value)
    return load_values(None, raw), local


class LockstepNode(Node):
    """Base class of the graph's nodes; see the module docstring."""

    def __init__(self, name: str, extra: Sequence[ParamSpec] = (), **kwargs: Any) -> None:
        overrides = kwargs.pop("parameter_overrides", [])
        if not any(p.name == "use_sim_time" for p in overrides):
            overrides = [*overrides, Parameter("use_sim_time", Parameter.Type.BOOL, True)]
        super().__init__(name, parameter_overrides=overrides, **kwargs)
        self.values, self.local = declare_parameters(self, extra)
        self.period_s = float(self.values["experiment.period_s"])  # type: ignore[arg-type]
        self.period_ns = contract.period_ns(self.period_s)
        self.steps = max(1, int(round(float(self.values["experiment.duration_s"])  # type: ignore
                                      / self.period_s)))
        self.timeout_s = float(self.local["graph.timeout_s"])  # type: ignore[arg-type]
        self.with_recorder = bool(self.local["graph.recorder"])
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.progress = 0
        self.finished = False
        self.failure: str | None = None
        self.run_status: str | None = None
        self._ready_sent = False
        self._run_end_at: float | None = None
        self._last_progress = (0, time.monotonic())
        self.ready_pub = self.create_publisher(String, contract.READY, ros.LATCHED_QOS)
        self.run_end_pub = self.create_publisher(ros.MESSAGE_TYPES[
            contract.RECORDED_TOPICS[contract.RUN_END]], contract.RUN_END, ros.LATCHED_QOS)
        self.create_subscription(ros.MESSAGE_TYPES[contract.RECORDED_TOPICS[contract.RUN_END]],
                                 contract.RUN_END, self._on_run_end, ros.LATCHED_QOS)
        self.create_subscription(String, contract.RECORDER_DONE, self._on_recorder_done,
                                 ros.LATCHED_QOS)
        self._inputs: list[Any] = []
        self.create_timer(0.02, self._housekeeping, clock=self.steady)

    # --- hooks -------------------------------------------------------------------------
    def watch(self, subscription: Any) -> Any:
        """Register a subscription the handshake waits for (returns it)."""
        self._inputs.append(subscription)
        return subscription

    def handshake_done(self) -> bool:
        """Whether this node may announce itself: every watched input has a publisher."""
        return all(sub.get_publisher_count() > 0 for sub in self._inputs)

    @property
    def ready_name(self) -> str:
        """The name this node announces on ``/xy/ready`` (what ``graph.expect`` lists)."""
        return self.get_name()

    def started(self) -> bool:
        """Whether the run is under way (the watchdog runs only then)."""
        return self.progress > 0

    # --- internals ------------------------------------------------------------------------
    def _housekeeping(self) -> None:
        now = time.monotonic()
        if not self._ready_sent and self.handshake_done():
            self._ready_sent = True
            self.ready_pub.publish(String(data=self.ready_name))
        if self.run_status is None and self.started():
            progress, since = self._last_progress
            if self.progress != progress:
                self._last_progress = (self.progress, now)
            elif now - since > self.timeout_s:
                self.abort(f"{self.get_name()}: no progress for {self.timeout_s:g} s "
                           f"(steady clock) after step {self.progress}")
        if self._run_end_at is not None and not self.finished:
            if not self.with_recorder and now - self._run_end_at > GRACE_S:
                self.finished = True
            elif now - self._run_end_at > self.timeout_s:
                self.get_logger().error("the recorder did not close the bag in time")
                self.finished = True

    def _on_run_end(self, msg: Any) -> None:
        if self.run_status is None:
            values = {kv.key: kv.value for kv in msg.status[0].values}
            self.run_status = values.get("status", contract.RUN_ABORTED)
            self._run_end_at = time.monotonic()

    def _on_recorder_done(self, msg: String) -> None:
        self.finished = True  # the bag is closed: nothing this node sends can be recorded

    def end_run(self, status: str, reason: str, step: int) -> None:
        """Publish the run-end marker (once)."""
        if self.run_status is not None:
            return
        self.run_end_pub.publish(ros.run_end(max(step, 0), self.period_ns, status, reason,
                                             self.steps))
        self.run_status = status
        self._run_end_at = time.monotonic()

    def on_stop(self) -> None:
        """A signal asked the process to stop: end the run as aborted."""
        self.abort(f"{self.get_name()}: stopped by a signal at step {self.progress}")
        self.finished = True

    def abort(self, reason: str) -> None:
        """End the run as aborted: the safe action of every trip in the simulation is to stop
        stepping (the plant holds no force: it is not advanced any more)."""
        self.failure = reason
        self.get_logger().error(reason)
        self.end_run(contract.RUN_ABORTED, reason, self.progress)


def share_time_source(nodes: Sequence[Node]) -> None:
    """Nodes in one process need one ``/clock`` subscription, not one each: detach the time
    sources of all but the first node and drive every node's clock from the first one. Each
    node keeps ``use_sim_time: true`` and a sim-time clock. (This uses rclpy's per-node
    ``_time_source``; without it, the nodes simply keep their own subscriptions.)"""
    source = getattr(nodes[0], "_time_source", None) if nodes else None
    if source is None or not source.ros_time_is_active:
        return
    for node in nodes[1:]:
        own = getattr(node, "_time_source", None)
        if own is None or not own.ros_time_is_active:
            continue
        own.detach_node()
        source.attach_clock(node.get_clock())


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
            for node in nodes:
                node.on_stop()
            deadline.append(time.monotonic() + GRACE_S)
        elif deadline and time.monotonic() > deadline[0]:
            done.set_result(False)

    timer = nodes[0].create_timer(0.02, check, clock=nodes[0].steady)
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


def main_for(make_nodes: Callable[[], Sequence[LockstepNode]],
             args: Sequence[str] | None = None) -> int:
    """Console-script body: init rclpy, build the node(s), spin, map errors to one line."""
    argv = list(sys.argv if args is None else args)
    contract.ensure_ros_environment()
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


def finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)
