"""The environment every ROS process of the project runs with (no rclpy import)."""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import MutableMapping


def ensure_ros_environment(environ: MutableMapping[str, str] | None = None
                           ) -> MutableMapping[str, str]:
    """Fill what the ROS 2 wheels need and the project's loopback rule, where unset:
    ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, ``AMENT_PREFIX_PATH`` = this environment's
    prefix, and a log directory (``ROS_LOG_DIR``) when there is no ``HOME``. Changes
    ``os.environ`` unless a mapping is given; returns it."""
    env: MutableMapping[str, str] = os.environ if environ is None else environ
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if not env.get("AMENT_PREFIX_PATH"):
        env["AMENT_PREFIX_PATH"] = sys.prefix
    if not env.get("HOME") and not env.get("ROS_LOG_DIR"):
        env["ROS_LOG_DIR"] = os.path.join(tempfile.gettempdir(), "xyc_ros_log")
    return env


def check_ros_environment(environ: MutableMapping[str, str] | None = None) -> None:
    """Refuse (InputError, one line) a ``ROS_DOMAIN_ID`` that is set but not a domain id ROS 2
    accepts (``abc``, ``-5``, ``300``), before rcl reads it (rcl's own refusal is a
    traceback)."""
    from .domains import check_domain

    env = os.environ if environ is None else environ
    if env.get("ROS_DOMAIN_ID", "").strip():
        check_domain(env["ROS_DOMAIN_ID"])


def ros_environment(domain_id: int) -> dict[str, str]:
    """This process's environment for a ROS child process on ``domain_id``, loopback only."""
    env = dict(ensure_ros_environment(dict(os.environ)))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    return env
