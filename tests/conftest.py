"""Shared helpers: short experiments built from the packaged defaults."""

from __future__ import annotations

import contextlib
import fcntl
import itertools
import os
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from xy_contour_control.core.experiment import load_experiment
from xy_graph.core.environment import ensure_ros_environment
from xy_interfaces_py.config import ExperimentConfig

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


# --- ROS: loopback only, a domain of our own per test ------------------------------------------
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
ensure_ros_environment()
#: When this session began (``time.time()``): its end looks for the shared memory that
#: processes killed since then left behind.
_SESSION_START = time.time()
_DOMAIN_BASE = 1 + (os.getpid() * 7) % 60
_domains = itertools.count()
_leases: dict[int, int] = {}  # domain: the descriptor holding its lock


_TEST_LOCKS = Path(tempfile.gettempdir()) / "xy-contour-test-domains"


def free_domain() -> int:
    """A ROS domain id (1-100) that no DDS participant on this machine uses and that no
    other test session running at the same time was given: each is locked (``flock``, in a
    folder of the tests' own: the launchers a test starts lease the same domain) until
    :func:`release_domain` or this session's end. Each call moves on to the next id, so a
    domain given back comes again only after the other 99."""
    from xy_graph.core.domains import in_use

    _TEST_LOCKS.mkdir(parents=True, exist_ok=True)
    for _ in range(1000):
        domain = 1 + (_DOMAIN_BASE + next(_domains)) % 100
        if in_use(domain):
            continue
        fd = os.open(_TEST_LOCKS / f"{domain}.lock", os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        _leases[domain] = fd
        return domain
    raise RuntimeError("no free ROS domain for the tests")


def release_domain(domain: int) -> None:
    """Give back a domain of :func:`free_domain` (a session taking more than 100 in turn,
    as ``benchmarks/stress_stops.py`` does, would else run out)."""
    fd = _leases.pop(domain, None)
    if fd is not None:
        os.close(fd)


@contextlib.contextmanager
def leased_domain() -> Iterator[int]:
    """A domain of :func:`free_domain`, given back on leaving."""
    domain = free_domain()
    try:
        yield domain
    finally:
        release_domain(domain)


@pytest.fixture
def domain_id() -> Iterator[int]:
    """A domain of this test's own (:func:`free_domain`) for the test's length."""
    with leased_domain() as domain:
        yield domain


def have_rclpy() -> bool:
    try:
        import rclpy  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.fixture
def ros_context() -> Iterator[object]:
    """An rclpy context of its own on a free domain, shut down after the test."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(args=[], context=context, domain_id=free_domain())
    yield context
    rclpy.try_shutdown(context=context)


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    """Once every test is done (in the controller, not in a worker): remove the Fast DDS
    files in /dev/shm that processes killed during the session left (a test that kills a
    node on purpose, which no launcher then cleans after), and say how many. Only files
    changed during the session, that no live process maps, and not in the last seconds
    (another session's participant that is starting)."""
    if hasattr(session.config, "workerinput"):
        return
    from xy_graph.core.domains import SHM_DIR, stale_shm

    removed = []
    for name in stale_shm(_SESSION_START):
        with contextlib.suppress(OSError):
            (SHM_DIR / name).unlink()
            removed.append(name)
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if removed and reporter is not None:
        reporter.write_line(f"tests: removed {len(removed)} Fast DDS file(s) that killed "
                            f"processes left in {SHM_DIR}")
