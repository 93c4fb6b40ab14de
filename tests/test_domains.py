"""Which domain is in use: the RTPS port range of a domain, read off ``/proc/net/udp``
(fixture tables with known answers, and a real socket bound on loopback)."""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from xy_graph.core import domains
from xy_interfaces_py.errors import InputError

HEADER = ("  sl  local_address rem_address   st tx_queue rx_queue tr tm->when retrnsmt   uid "
          " timeout inode ref pointer drops\n")


def table(tmp_path: Path, ports: list[int], name: str = "udp") -> str:
    rows = "".join(f"  {i}: 0100007F:{port:04X} 00000000:0000 07 00000000:00000000 00:00000000 "
                   f"00000000     0        0 {1000 + i} 2 0000000000000000 0\n"
                   for i, port in enumerate(ports))
    path = tmp_path / name
    path.write_text(HEADER + rows)
    return str(path)


@contextlib.contextmanager
def mapped_elsewhere(path: Path) -> Iterator[None]:
    """While inside, another process maps ``path`` (as a live peer maps a segment)."""
    holder = subprocess.Popen(
        [sys.executable, "-c", "import mmap, sys\n"
         f"f = open({str(path)!r}, 'r+b')\n"
         "m = mmap.mmap(f.fileno(), 4096)\nprint('mapped', flush=True)\n"
         "sys.stdin.read()"], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "mapped\n"
        yield
    finally:
        holder.communicate(timeout=10)


def test_a_domain_holds_its_250_ports() -> None:
    assert domains.ports_of(0) == range(7400, 7650)
    assert domains.ports_of(3) == range(8150, 8400)


@pytest.mark.parametrize("domain", [1, 42, 100])
def test_a_domain_is_in_use_when_any_of_its_ports_is_bound(domain: int) -> None:
    first, last = domains.ports_of(domain)[0], domains.ports_of(domain)[-1]
    assert domains.in_use(domain, {first}) and domains.in_use(domain, {last})
    assert domains.in_use(domain, {first - 5, first + 117, last + 9})
    assert not domains.in_use(domain, {first - 1, last + 1})  # the neighbours' ports
    assert not domains.in_use(domain, set())


def test_the_bound_ports_are_read_from_the_kernel_tables(tmp_path: Path) -> None:
    udp = table(tmp_path, [7400, 8399, 53], "udp")
    udp6 = table(tmp_path, [9000], "udp6")
    assert domains.bound_udp_ports((udp, udp6)) == {7400, 8399, 53, 9000}
    assert domains.bound_udp_ports((str(tmp_path / "missing"),)) == set()
    ports = domains.bound_udp_ports((udp,))
    assert domains.in_use(0, ports) and domains.in_use(3, ports) and not domains.in_use(1, ports)


def test_a_socket_bound_on_loopback_makes_its_domain_busy() -> None:
    """A UDP socket on a port of a free domain (nothing is sent): the domain reads as in use
    and a lease of it is refused in one line; once closed, it is free again."""
    ports = domains.bound_udp_ports()
    domain = next(d for d in range(100, 0, -1) if not domains.in_use(d, ports))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(("127.0.0.1", domains.ports_of(domain)[-1]))
        assert domains.in_use(domain)
        with pytest.raises(InputError, match=f"ROS_DOMAIN_ID {domain} is in use"):
            domains.lease(domain)
    finally:
        sock.close()
    assert not domains.in_use(domain)


def test_a_reaper_waits_for_the_last_mapping_then_removes_the_runs_files() -> None:
    """What a killed launcher's run leaves is removed once no other process maps it: while
    another process maps a segment of it the reaper waits (here 0.3 s) and leaves it; once
    that one is gone the reaper removes the segment's files (``_el`` too) and nothing else,
    whatever the reaper's own process maps; a reaper waits while another of the same
    domain is at work."""
    import fcntl
    import mmap
    import os
    import secrets
    import threading
    import time

    tag = secrets.token_hex(8)
    ours = [f"fastrtps_{tag}", f"fastrtps_{tag}_el"]
    other = f"fastrtps_{secrets.token_hex(8)}"
    for name in (*ours, other):
        (domains.SHM_DIR / name).write_bytes(b"\0" * 4096)
    domain = 101  # (the reaper's lock is its own file, beside the domain's lease)
    try:
        with mapped_elsewhere(domains.SHM_DIR / ours[0]):  # (this one's own do not count)
            started = time.monotonic()
            assert domains.reap(domain, [ours[0]], wait_s=0.3) == []
            assert time.monotonic() - started >= 0.3
            assert all((domains.SHM_DIR / n).exists() for n in ours)
        with open(domains.SHM_DIR / ours[0], "r+b") as f, mmap.mmap(f.fileno(), 4096):
            # (this process's own mapping does not hold it: a process keeps its peers'
            # segments mapped after its participant closed)
            assert domains.reap(domain, [ours[0]]) == sorted(ours)
        domains.LOCK_DIR.mkdir(parents=True, exist_ok=True)
        busy = os.open(domains.LOCK_DIR / f"{domain}.reap", os.O_CREAT | os.O_RDWR)
        fcntl.flock(busy, fcntl.LOCK_EX)  # another reaper at work: this one waits its turn
        threading.Timer(0.3, os.close, (busy,)).start()
        started = time.monotonic()
        assert domains.reap(domain, [ours[0]]) == []  # (then nothing of its list is left)
        assert time.monotonic() - started >= 0.3
        assert not any((domains.SHM_DIR / n).exists() for n in ours)
        assert (domains.SHM_DIR / other).exists()
    finally:
        for name in (*ours, other):
            (domains.SHM_DIR / name).unlink(missing_ok=True)


def test_a_reaper_does_not_wait_for_a_host_port_another_run_took_over() -> None:
    """A host port (``fastrtps_port7000`` on: one per participant on the machine, whatever
    its domain) of a killed run may be taken over at once by a participant of another run,
    which maps it for as long as it lives: the reaper does not wait for it (here a wait of
    20 s it does not take), removes the run's segment, and leaves the port in use."""
    import secrets
    import time

    assert domains.host_port("fastrtps_port7003") == "7003"
    assert domains.host_port("sem.fastrtps_port7003_mutex") == "7003"
    assert domains.host_port("fastrtps_port7003_el") == "7003"
    assert domains.host_port("fastrtps_port7650") is None  # (domain 1's)
    assert domains.host_port(f"fastrtps_{secrets.token_hex(8)}") is None
    segment = f"fastrtps_{secrets.token_hex(8)}"
    port = "fastrtps_port7399"  # (the last host port: a run of 399 participants to reach it)
    assert not (domains.SHM_DIR / port).exists()
    for name in (segment, port):
        (domains.SHM_DIR / name).write_bytes(b"\0" * 4096)
    try:
        with mapped_elsewhere(domains.SHM_DIR / port):
            started = time.monotonic()
            assert domains.reap(102, [segment, port], wait_s=20.0) == [segment]
            assert time.monotonic() - started < 10.0  # (it did not wait the 20 s out)
            assert (domains.SHM_DIR / port).exists()
    finally:
        for name in (segment, port):
            (domains.SHM_DIR / name).unlink(missing_ok=True)


def test_the_files_killed_processes_left_are_the_unmapped_settled_ones_of_the_time(
        tmp_path: Path) -> None:
    """What the test session's end removes: Fast DDS files changed since the session began,
    that no process maps (a segment whose other file is mapped counts as mapped), and that
    settled (not made in the last seconds); never another program's file."""
    now = 10_000.0
    files = {"fastrtps_aa": 500.0, "fastrtps_aa_el": 500.0, "sem.fastrtps_aa_mutex": 500.0,
             "fastrtps_bb": 500.0, "fastrtps_bb_el": 500.0,  # (bb mapped through its _el)
             "fastrtps_old": 50.0,                             # (before the session)
             "fastrtps_new": now - 1.0,                        # (still starting)
             "fastrtps_port7411": 600.0, "other_program": 500.0}
    for name, changed in files.items():
        (tmp_path / name).write_bytes(b"")
        os.utime(tmp_path / name, (changed, changed))
    assert domains.stale_shm(100.0, 5.0, tmp_path, mapped={"fastrtps_bb_el"}, now=now) == [
        "fastrtps_aa", "fastrtps_aa_el", "fastrtps_port7411", "sem.fastrtps_aa_mutex"]
