"""A foreign writer for the fault tests: waits until the run's /xy/state reaches a step, then
publishes one crafted message on a topic of the run's domain and prints when (steady clock).

    python inject.py TOPIC --after STEP [--run own|ID] [--offset N] [--off-grid NS]
                     [--values V,V,...] [--count K] [--best-effort]
"""

from __future__ import annotations

import argparse
import sys
import time

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from xy_interfaces_py import contract
from xy_interfaces_py.ros import messages


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("topic")
    parser.add_argument("--after", type=int, default=200)
    parser.add_argument("--run", default="", help="'own': the run's id, read off /xy/state")
    parser.add_argument("--offset", type=int, default=0, help="steps after the step seen")
    parser.add_argument("--off-grid", type=int, default=0, help="ns added to the stamp")
    parser.add_argument("--at", type=int, help="stamp this step (instead of an offset)")
    parser.add_argument("--values", default="1e6,0,0,0")
    parser.add_argument("--count", type=int, default=1)
    parser.add_argument("--best-effort", action="store_true")
    parser.add_argument("--wait", type=float, default=60.0)
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node("foreign_writer")
    seen: list[JointState] = []
    newest = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,  # no backlog: the newest
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
    node.create_subscription(JointState, contract.STATE, seen.append, newest)
    qos = messages.qos_for(args.topic)
    if args.best_effort:
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.VOLATILE)
    deadline = time.monotonic() + args.wait
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        if seen and seen[-1].header.stamp.sec * 10**9 + seen[-1].header.stamp.nanosec >= 0:
            last = seen[-1]
            period = 100_000  # the tests' period: 0.1 ms
            step = (last.header.stamp.sec * 10**9 + last.header.stamp.nanosec) // period
            if step >= args.after:
                break
    else:
        print("inject: the run never reached the step", flush=True)
        return 1
    # the writer appears only now (a writer there before the start makes the run refuse)
    created = time.monotonic()
    pub = node.create_publisher(messages.message_type(args.topic), args.topic, qos)
    if args.best_effort:  # the fault is the writer itself: its QoS does not match the run's
        print(f"injected {created:.6f} (an incompatible writer)", flush=True)
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        return 0
    while (pub.get_subscription_count() == 0 and not args.best_effort
           and time.monotonic() < deadline):  # (a best-effort writer never matches)
        rclpy.spin_once(node, timeout_sec=0.01)
    count = len(seen)
    while len(seen) < count + 2 and time.monotonic() < deadline:  # the newest step now
        rclpy.spin_once(node, timeout_sec=0.01)
    last = seen[-1]
    step = (last.header.stamp.sec * 10**9 + last.header.stamp.nanosec) // period
    msg = messages.joint_state(("x", "x/a", "x/b", "x/c"))
    msg.header.frame_id = last.header.frame_id if args.run == "own" else args.run
    if args.at is not None:
        step, args.offset = args.at, 0
    total = (step + args.offset) * period + args.off_grid
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(total, 10**9)
    values = [float(v) for v in args.values.split(",") if v]
    if args.topic == contract.STATE:
        msg.name = ["x", "y"]
        msg.position = values
    else:
        msg.effort = values
    for _ in range(args.count):
        pub.publish(msg)
    print(f"injected {time.monotonic():.6f} at step {step + args.offset}", flush=True)
    end = time.monotonic() + 2.0
    while time.monotonic() < end:  # stay matched so that the message is delivered
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
