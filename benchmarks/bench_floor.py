"""The middleware floor of the lockstep: the graph's message pattern with no work in the nodes.

Run on purpose, not as a test:  .venv/bin/python benchmarks/bench_floor.py [--steps N]

Five rclpy nodes exchange exactly the per-step messages of the topic contract, with its
message types and QoS (reliable, transient local, depth 4000), in lockstep, and do nothing
else: the plant publishes ``/clock``, ``/xy/state`` (k) and ``/xy/plant/truth`` (k - 1) once
both commands of step k - 1 are in; the coupling node answers each state with a compensation;
each axis node answers state + compensation of step k with its command; the recorder takes
every per-step topic as serialized bytes (written nowhere) and acknowledges every 50 steps, the
plant staying at most 1,000 steps ahead of it. Thirteen deliveries and six publishes a step, as
in ``xyc graph`` (the trajectory node's windowed references, one message per 16 steps, are
left out). The messages are the nodes' real ones: ``--typed`` publishes and takes message
objects as the nodes do; the default publishes pre-serialized bytes and takes raw bytes (the
cheapest rclpy allows).

It prints, for the nodes in separate processes and in one process on one EventsExecutor, the
steps/s from the first step to the last and each process's CPU per step: what any lockstep
graph with this topic contract can reach with rclpy and Fast DDS on this machine, whatever the
nodes compute. ``benchmarks/bench_graph.py`` gives the same figures for ``xyc graph``.
"""

from __future__ import annotations

import argparse
import json
import os
import struct
import subprocess
import sys
import time
from typing import Any

ROLES = ("recorder", "coupling", "axis_x", "axis_y", "plant")
WINDOW = 1000
ACK_EVERY = 50


def build(role: str, steps: int, typed: bool, context: Any, done: list[str],
          truth_window: int = 1) -> Any:
    """The node of ``role``; appends its role to ``done`` once it has seen the last step."""
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Header
    from trajectory_msgs.msg import JointTrajectory

    from xy_interfaces_py import contract
    from xy_interfaces_py.ros import messages

    period = 100_000
    node = Node(f"floor_{role}", context=context)
    qos = messages.STREAM_QOS
    samples = {
        contract.CLOCK: messages.clock(),
        contract.STATE: contract.write_state(messages.joint_state(contract.AXES, "r"), 0,
                                             period, (0.1, 0.2)),
        contract.TRUTH: contract.write_truth(
            messages.joint_state(contract.TRUTH_NAMES, "r"), 0, period,
            contract.AxisTruth(0.1, 0.0, 1.0, 0.0, 0.0), contract.AxisTruth(0.2, 0.0, 1.0, 0.0,
                                                                            0.0)),
        contract.COMPENSATION: contract.write_compensation(
            messages.trajectory(contract.COMPENSATION_NAMES, 1, "r"), 0, period, 0.0,
            contract.ZERO, contract.ZERO),
        **{contract.COMMAND[a]: contract.write_command(
            messages.joint_state(contract.command_names(a, "M3"), "r"), 0, period, 1.0,
            (0.0, 0.0, 0.0)) for a in contract.AXES},
    }
    types = {contract.CLOCK: Clock, contract.STATE: JointState, contract.TRUTH: JointState,
             contract.COMPENSATION: JointTrajectory,
             **{contract.COMMAND[a]: JointState for a in contract.AXES}}
    if not typed:
        from rclpy.serialization import serialize_message
        raw = {t: bytearray(serialize_message(m)) for t, m in samples.items()}

    def publisher(topic: str) -> Any:
        pub = node.create_publisher(types[topic], topic, qos)
        msg = samples[topic]
        stamp = msg.clock if topic == contract.CLOCK else msg.header.stamp
        if typed:
            def send(k: int) -> None:
                stamp.sec, stamp.nanosec = divmod(k * period, 1_000_000_000)
                pub.publish(msg)
        else:
            buffer = raw[topic]

            def send(k: int) -> None:
                struct.pack_into("<iI", buffer, 4, *divmod(k * period, 1_000_000_000))
                pub.publish(bytes(buffer))
        return send

    def subscribe(topic: str, on_step: Any, record: bool = False) -> None:
        if typed and not record:
            def take(msg: Any) -> None:
                s = msg.clock if topic == contract.CLOCK else msg.header.stamp
                on_step((s.sec * 1_000_000_000 + s.nanosec) // period)
            node.create_subscription(types[topic], topic, take, qos)
        else:
            def take_raw(data: bytes) -> None:
                sec, nsec = struct.unpack_from("<iI", data, 4)
                on_step((sec * 1_000_000_000 + nsec) // period)
            node.create_subscription(types[topic], topic, take_raw, qos, raw=True)

    if role == "plant":
        send = [publisher(t) for t in (contract.CLOCK, contract.STATE)]
        truth = publisher(contract.TRUTH)
        got = {a: -1 for a in contract.AXES}
        acked = [-1]
        at = [0]
        ack_pub = node.create_subscription(Header, contract.RECORDER_ACK,
                                           lambda m: (acked.__setitem__(0, m.stamp.sec),
                                                      advance()), qos)
        del ack_pub

        def advance() -> None:
            while (min(got.values()) >= at[0] and at[0] - acked[0] <= WINDOW
                   and at[0] < steps):
                if at[0] % truth_window == 0:
                    truth(at[0])
                at[0] += 1
                if at[0] == steps:
                    done.append(role)
                    return
                for s in send:
                    s(at[0])

        for a in contract.AXES:
            subscribe(contract.COMMAND[a],
                      lambda k, a=a: (got.__setitem__(a, max(got[a], k)), advance()))
        node.start = lambda: [s(0) for s in send]  # type: ignore[attr-defined]
    elif role == "coupling":
        comp = publisher(contract.COMPENSATION)

        def on_state(k: int) -> None:
            comp(k)
            if k == steps - 1:
                done.append(role)
        subscribe(contract.STATE, on_state)
    elif role.startswith("axis_"):
        axis = role[-1]
        cmd = publisher(contract.COMMAND[axis])
        have = {contract.STATE: -1, contract.COMPENSATION: -1}
        sent = [-1]

        def on_input(topic: str, k: int) -> None:
            have[topic] = max(have[topic], k)
            while sent[0] < min(have.values()):
                sent[0] += 1
                cmd(sent[0])
            if sent[0] == steps - 1:
                done.append(role)
        for t in have:
            subscribe(t, lambda k, t=t: on_input(t, k))
    else:
        ack = node.create_publisher(Header, contract.RECORDER_ACK, qos)
        counts = {t: 0 for t in samples}
        state_seen = [0]

        def on_record(topic: str, k: int) -> None:
            counts[topic] += truth_window if topic == contract.TRUTH else 1
            if topic == contract.STATE:
                state_seen[0] += 1
                if state_seen[0] % ACK_EVERY == 0:
                    ack.publish(Header(stamp=type(Header().stamp)(sec=k)))
            if all(c >= steps for c in counts.values()):
                done.append(role)
        for t in samples:
            subscribe(t, lambda k, t=t: on_record(t, k), record=True)
    return node


def matched(node: Any) -> bool:
    """Every publisher of the node has its readers and every subscription its writer."""
    return (all(p.get_subscription_count() > 0 for p in node.publishers)
            and all(s.get_publisher_count() > 0 for s in node.subscriptions))


def run_nodes(roles: list[str], steps: int, typed: bool, truth_window: int = 1
              ) -> dict[str, Any]:
    """Spin the nodes of ``roles`` in this process until each saw the last step."""
    import rclpy
    from rclpy.experimental import EventsExecutor

    context = rclpy.Context()
    rclpy.init(args=[], context=context)
    done: list[str] = []
    nodes = [build(r, steps, typed, context, done, truth_window) for r in roles]
    executor = EventsExecutor(context=context)
    for n in nodes:
        executor.add_node(n)
    deadline = time.monotonic() + 30
    while not all(matched(n) for n in nodes) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    end = time.monotonic() + 1.0
    while time.monotonic() < end:  # (every process matched: let discovery settle)
        executor.spin_once(timeout_sec=0.05)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    for n in nodes:
        if hasattr(n, "start"):
            n.start()
    deadline = time.monotonic() + 600
    while len(done) < len(roles) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    for n in nodes:
        n.destroy_node()
    rclpy.try_shutdown(context=context)
    return {"roles": roles, "cpu_s": cpu, "wall_s": wall, "done": len(done) == len(roles)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--typed", action="store_true", help="message objects, not bytes")
    parser.add_argument("--truth-window", type=int, default=1, metavar="N",
                        help="one truth message every N steps (what windowing it would save)")
    parser.add_argument("--role", choices=ROLES, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.role:
        print(json.dumps(run_nodes([args.role], args.steps, args.typed, args.truth_window)),
              flush=True)
        return 0
    import random

    from xy_graph.core.domains import lease
    from xy_graph.core.environment import ros_environment

    domain = lease(random.choice(range(1, 101)))
    os.environ.update(ros_environment(domain.domain))
    kind = "message objects" if args.typed else "serialized bytes"
    print(f"{os.cpu_count()} cores; {args.steps:,} steps; {kind}; 13 deliveries a step")
    try:
        cmd = [sys.executable, __file__, "--steps", str(args.steps), "--truth-window",
               str(args.truth_window)]
        if args.typed:
            cmd.append("--typed")
        procs = [subprocess.Popen([*cmd, "--role", r], stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True) for r in ROLES]
        results = []
        for role, proc in zip(ROLES, procs):
            out, err = proc.communicate()
            lines = out.strip().splitlines()
            if proc.returncode or not lines:
                raise SystemExit(f"{role} failed (exit {proc.returncode}): {err[-2000:]}")
            results.append(json.loads(lines[-1]))
        if not all(r["done"] for r in results):
            raise SystemExit("a node did not see the last step within 600 s")
        wall = max(r["wall_s"] for r in results if r["roles"] == ["plant"])
        total = sum(r["cpu_s"] for r in results)
        print(f"multi-process: {args.steps / wall:,.0f} steps/s, CPU "
              f"{1e6 * total / args.steps:,.0f} us/step in all")
        for r in results:
            print(f"  {r['roles'][0]:10} CPU {1e6 * r['cpu_s'] / args.steps:6.0f} us/step")
        single = run_nodes(list(ROLES), args.steps, args.typed, args.truth_window)
        print(f"single process: {args.steps / single['wall_s']:,.0f} steps/s, CPU "
              f"{1e6 * single['cpu_s'] / args.steps:,.0f} us/step")
    finally:
        domain.release()
    return 0


if __name__ == "__main__":
    sys.exit(main())
