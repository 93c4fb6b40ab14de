"""Shared helpers: short experiments built from the packaged defaults."""

from __future__ import annotations

import itertools
import os

import pytest
from hypothesis import HealthCheck, settings

from xy_contour_control.core.experiment import load_experiment
from xy_interfaces_py.config import ExperimentConfig
from xy_interfaces_py.ros.environment import ensure_ros_environment

settings.register_profile("xyc", deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("xyc")


def short_config(duration_s: float = 0.5, **overrides: object) -> ExperimentConfig:
    """The default experiment, ``duration_s`` long, with dotted-name ``overrides``."""
    values: dict[str, object] = {"experiment.duration_s": duration_s,
                                 "experiment.window_start_s": min(0.2, duration_s / 4)}
    values.update({k.replace("__", "."): v for k, v in overrides.items()})
    return load_experiment(None, values)


@pytest.fixture
def make_config():  # type: ignore[no-untyped-def]
    return short_config


# --- ROS: loopback only, a domain of our own per test session --------------------------------
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
ensure_ros_environment()
_DOMAIN_BASE = 1 + (os.getpid() * 7) % 60
_domains = itertools.count()


@pytest.fixture
def domain_id() -> int:
    """A ROS domain id not used by any other test of this session (1-100), nor by any DDS
    participant on this machine."""
    from xy_interfaces_py.domains import in_use

    while True:
        domain = 1 + (_DOMAIN_BASE + next(_domains)) % 100
        if not in_use(domain):
            return domain


def have_rclpy() -> bool:
    try:
        import rclpy  # noqa: F401
    except ImportError:
        return False
    return True
