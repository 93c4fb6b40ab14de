"""The environment every ROS process of the project runs with (no rclpy import)."""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import MutableMapping


def writable_dir(path: str) -> bool:
    """Whether the folder ``path`` is there and writable, or could be made: its nearest
    existing ancestor is a writable folder (nothing is created)."""
    probe = os.path.abspath(path)
    while not os.path.exists(probe):
        parent = os.path.dirname(probe)
        if parent == probe:
            return False
        probe = parent
    return os.path.isdir(probe) and os.access(probe, os.W_OK | os.X_OK)


#: The project's Fast DDS profiles (see the file: the run-end markers' heartbeat).
PROFILES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                        "fastdds.xml")


def ensure_ros_environment(environ: MutableMapping[str, str] | None = None
                           ) -> MutableMapping[str, str]:
    """Fill what the ROS 2 wheels need and the project's loopback rule, where unset:
    ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, ``AMENT_PREFIX_PATH`` = this environment's
    prefix, the project's Fast DDS profiles (:data:`PROFILES`, unless a profiles file is
    named already), and a log directory (``ROS_LOG_DIR``, in the temporary folder) when
    neither it nor ``ROS_HOME`` is set and ``HOME`` is unset or its ``.ros/log`` cannot be
    written (rcl would refuse to start with a traceback). Changes ``os.environ`` unless a
    mapping is given; returns it."""
    env: MutableMapping[str, str] = os.environ if environ is None else environ
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if not (env.get("FASTRTPS_DEFAULT_PROFILES_FILE")
            or env.get("FASTDDS_DEFAULT_PROFILES_FILE")):
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = PROFILES
    if not env.get("AMENT_PREFIX_PATH"):
        env["AMENT_PREFIX_PATH"] = sys.prefix
    if not env.get("ROS_LOG_DIR") and not env.get("ROS_HOME"):
        home = env.get("HOME", "")
        if not home or not writable_dir(os.path.join(home, ".ros", "log")):
            env["ROS_LOG_DIR"] = os.path.join(tempfile.gettempdir(), "xyc_ros_log")
    return env


def check_ros_environment(environ: MutableMapping[str, str] | None = None,
                          domain: bool = True) -> None:
    """Refuse (InputError, one line) what rcl would refuse with a traceback, before it reads
    it: a ``ROS_DOMAIN_ID`` that is set but not a domain id ROS 2 accepts (``abc``, ``-5``,
    ``300``), a ``ROS_LOG_DIR`` (or ``ROS_HOME``) set to a folder that cannot be made or
    written. ``domain``: check ``ROS_DOMAIN_ID`` (a launcher that picks its own does not
    use it)."""
    from xy_interfaces_py.errors import InputError

    from .domains import check_domain

    env = os.environ if environ is None else environ
    if domain and env.get("ROS_DOMAIN_ID", "").strip():
        check_domain(env["ROS_DOMAIN_ID"])
    name = "ROS_LOG_DIR" if env.get("ROS_LOG_DIR") else "ROS_HOME"  # (rcl's order)
    if env.get(name):
        folder = env[name] if name == "ROS_LOG_DIR" else os.path.join(env[name], "log")
        if not writable_dir(folder):
            raise InputError(f"{name} {env[name]}: ROS writes its logs in {folder}, which "
                             "cannot be made or written; set it to a writable folder")


def ros_environment(domain_id: int) -> dict[str, str]:
    """This process's environment for a ROS child process on ``domain_id``, loopback only."""
    env = dict(ensure_ros_environment(dict(os.environ)))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    return env
