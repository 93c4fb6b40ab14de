"""A user changing gains of a live run, as ``ros2 param set`` does: waits for the parameter
services of every node it changes (and, with ``--after``, until the run's /xy/state reaches
that step), then sends each change (all its parameters at once, through the node's
``set_parameters_atomically`` service) and prints one JSON line per change.

    python set_param.py [--after STEP] NODE:NAME=VALUE[,NAME=VALUE...] ...

A VALUE is read as YAML (``300.0`` a float, ``abc`` a string).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import rclpy
import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from xy_interfaces_py import contract


def reached(node: Node, step: int, deadline: float) -> bool:
    """Whether the run's /xy/state reaches ``step`` before ``deadline`` (steady time)."""
    seen: list[JointState] = []
    newest = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
    node.create_subscription(JointState, contract.STATE, seen.append, newest)
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        if seen:
            stamp = seen[-1].header.stamp
            if (stamp.sec * 10**9 + stamp.nanosec) // 100_000 >= step:
                return True
    return False


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--after", type=int, default=None)
    parser.add_argument("--wait", type=float, default=60.0)
    parser.add_argument("changes", nargs="+")
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node("param_user")
    deadline = time.monotonic() + args.wait
    changes: list[tuple[str, AsyncParameterClient, list[Parameter]]] = []
    clients: dict[str, AsyncParameterClient] = {}
    for item in args.changes:
        target, _, assignments = item.partition(":")
        params = []
        for assignment in assignments.split(","):
            name, _, text = assignment.partition("=")
            params.append(Parameter(name, value=yaml.safe_load(text)))
        if target not in clients:
            clients[target] = AsyncParameterClient(node, target)
            if not clients[target].wait_for_services(
                    timeout_sec=max(deadline - time.monotonic(), 0.0)):
                print(json.dumps({"item": item, "error": "no parameter service"}), flush=True)
                return 1
        changes.append((item, clients[target], params))
    if args.after is not None and not reached(node, args.after, deadline):
        print(json.dumps({"error": "the run never reached the step"}), flush=True)
        return 1
    for item, client, params in changes:
        future = client.set_parameters_atomically(params)
        rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
        result = future.result()
        if result is None:
            print(json.dumps({"item": item, "error": "no answer"}), flush=True)
            return 1
        print(json.dumps({"item": item, "successful": result.result.successful,
                          "reason": result.result.reason}), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
