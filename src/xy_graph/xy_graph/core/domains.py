"""Which ROS domain a run may use: one that nobody on this machine uses (no rclpy import).

A DDS participant of domain ``d`` binds UDP ports of ``7400 + 250 d`` to ``7400 + 250 d + 249``
(the RTPS well-known ports: discovery and user traffic, ``+10 + 2 i`` and ``+11 + 2 i`` for
participant ``i``), so ``/proc/net/udp`` tells whether any process on this machine, ours or
not, is on a domain. Ids outside what ROS 2 accepts on Linux (0-101, 215-232:
:data:`VALID_DOMAINS`) are refused before anything starts. Two launchers that pick at the
same moment are kept apart by a lock file per domain (``/tmp/xy-contour-domains/<d>.lock``,
``flock``: one folder for the whole machine, whatever ``TMPDIR`` says), held for the whole
run: the launcher hands the lock's file descriptor to every process of the run, so the
domain stays locked until the last of them is gone, even if the launcher itself dies.

A Fast DDS process killed by SIGKILL leaves its shared-memory files in ``/dev/shm``
(``fastrtps_<id>``, ``fastrtps_<id>_el``, ``sem.fastrtps_<id>_mutex``). :func:`clean_shm`
removes those of one run only: the segments the run's processes mapped (read from
``/proc/<pid>/maps`` of those alive when the fault is seen: every participant maps its peers'
segments, so the live ones name the dead one's too) and the port files of the run's domain,
each only when no live process maps it any more; ``fastdds shm clean`` instead removes every
unused segment of the machine.
"""

from __future__ import annotations

import fcntl
import os
import random
import time
from collections.abc import Iterable
from pathlib import Path

from xy_interfaces_py.errors import InputError

#: The domains a launcher picks from (0 is the default every other ROS program uses).
DOMAINS = range(1, 101)
#: The domain ids ROS 2 accepts on Linux (the RTPS port mapping of Fast DDS and the
#: ephemeral port range leave these; rcl refuses others or a participant fails to start).
VALID_DOMAINS = (range(0, 102), range(215, 233))
#: The folder of the domains' lock files: fixed, so that every launcher on the machine sees
#: the same locks (``TMPDIR`` differs between users and sessions).
LOCK_DIR = Path("/tmp/xy-contour-domains")


def check_domain(domain: object, source: str = "ROS_DOMAIN_ID") -> int:
    """``domain`` as a domain id ROS 2 accepts (InputError with a line otherwise)."""
    try:
        value = int(str(domain).strip())
    except ValueError:
        raise InputError(f"{source} must be an integer domain id (0-101 or 215-232), got "
                         f"{domain!r}") from None
    if str(value) != str(domain).strip() or not any(value in r for r in VALID_DOMAINS):
        raise InputError(f"{source} {domain} is outside what ROS 2 accepts on Linux (0-101, "
                         "215-232)")
    return value


def ports_of(domain: int) -> range:
    """The UDP ports a participant of ``domain`` binds (RTPS port mapping)."""
    base = 7400 + 250 * domain
    return range(base, base + 250)


def bound_udp_ports(tables: Iterable[str] = ("/proc/net/udp", "/proc/net/udp6")) -> set[int]:
    """The local UDP ports bound on this machine (empty where /proc is not readable)."""
    ports: set[int] = set()
    for table in tables:
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            if len(fields) > 1 and ":" in fields[1]:
                ports.add(int(fields[1].rsplit(":", 1)[1], 16))
    return ports


def in_use(domain: int, ports: set[int] | None = None) -> bool:
    """Whether some process on this machine has a DDS participant on ``domain``."""
    bound = bound_udp_ports() if ports is None else ports
    return any(p in bound for p in ports_of(domain))


class DomainLease:
    """The lock of one domain, held until :meth:`release` (or the process's end)."""

    def __init__(self, domain: int) -> None:
        self.domain = domain
        if not LOCK_DIR.is_dir():
            LOCK_DIR.mkdir(parents=True, exist_ok=True)
            try:  # every user's launchers share it (as /tmp itself)
                os.chmod(LOCK_DIR, 0o1777)
            except OSError:
                pass
        path = LOCK_DIR / f"{domain}.lock"
        self._fd: int | None = os.open(path, os.O_CREAT | os.O_RDWR, 0o666)
        try:
            os.fchmod(self._fd, 0o666)
        except OSError:
            pass  # (another user's file: it is theirs to set)
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(self._fd)
            self._fd = None
            raise

    def fileno(self) -> int:
        """The lock's file descriptor (hand it to the run's processes: the lock holds while
        any of them has it open)."""
        if self._fd is None:
            raise ValueError("the lease was released")
        return self._fd

    def release(self) -> None:
        """Close this process's descriptor (the lock goes once no process of the run holds
        one)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def lease(domain: int | None = None) -> DomainLease:
    """The lease of a free domain: ``domain`` if given (InputError with a line if a
    participant or another run of this project is on it), else the first free one of
    :data:`DOMAINS` in a random order."""
    ports = bound_udp_ports()
    if domain is not None:
        domain = check_domain(domain, "the domain id")
        if in_use(domain, ports):
            raise InputError(f"ROS_DOMAIN_ID {domain} is in use on this machine (a DDS "
                             "participant has its ports): name another, or none to get a "
                             "free one")
        try:
            return DomainLease(domain)
        except OSError:
            raise InputError(f"ROS_DOMAIN_ID {domain} is taken by another run of xy-contour "
                             f"({LOCK_DIR / f'{domain}.lock'}): name another, or none to get "
                             "a free one") from None
    candidates = [d for d in DOMAINS if not in_use(d, ports)]
    random.SystemRandom().shuffle(candidates)
    for candidate in candidates:
        try:
            return DomainLease(candidate)
        except OSError:
            continue
    raise InputError(f"no free ROS domain in {DOMAINS.start}-{DOMAINS.stop - 1} on this "
                     "machine")


SHM_DIR = Path("/dev/shm")
_PREFIX = "fastrtps_"


def mapped_shm(pids: Iterable[int | str] | None = None, proc: Path = Path("/proc")
               ) -> set[str]:
    """The names of the ``/dev/shm`` files that the processes ``pids`` (default: every live
    process whose maps are readable) map."""
    maps = (proc.glob("[0-9]*/maps") if pids is None
            else (proc / str(pid) / "maps" for pid in pids))
    names: set[str] = set()
    for path in maps:
        try:
            text = path.read_text()
        except OSError:
            continue
        for line in text.splitlines():
            at = line.find(str(SHM_DIR) + "/")
            if at >= 0:
                names.add(line[at + len(str(SHM_DIR)) + 1:].removesuffix(" (deleted)"))
    return names


def _others(proc: Path = Path("/proc")) -> list[str]:
    """The pids of every process but this one."""
    me = str(os.getpid())
    return [p.name for p in proc.glob("[0-9]*") if p.name != me]


def _segment(name: str) -> str | None:
    """The Fast DDS segment a ``/dev/shm`` file belongs to (``fastrtps_<id>``), or None."""
    if name.startswith("sem." + _PREFIX) and name.endswith("_mutex"):
        return name[len("sem."):-len("_mutex")]
    if name.startswith(_PREFIX):
        return name.removesuffix("_el")
    return None


def _unmapped(shm: Path, mapped: set[str] | None) -> list[tuple[Path, str]]:
    """``(file, its segment)`` of every Fast DDS file of ``shm`` whose segment no live
    process other than this one maps (``mapped``: default, read now); a segment counts as
    mapped when any of its files is. (Not this process's own mappings: a process keeps its
    peers' segments mapped after its participant closed, until it exits, and the launcher
    cleans after closing its own.)"""
    busy = {_segment(n) for n in (mapped_shm(_others()) if mapped is None else mapped)}
    try:
        entries = list(shm.iterdir())
    except OSError:
        return []
    found = []
    for entry in entries:
        segment = _segment(entry.name)
        if segment is not None and segment not in busy:
            found.append((entry, segment))
    return found


def clean_shm(domain: int, segments: Iterable[str], shm: Path = SHM_DIR,
              mapped: set[str] | None = None) -> list[str]:
    """Remove the shared-memory files a killed run on ``domain`` left: those of
    ``segments`` (what its processes mapped, :func:`mapped_shm`) and the domain's port
    files, unless a live process other than this one maps them (``mapped``: default, read
    now). Returns the names removed."""
    ours = {s for s in map(_segment, segments) if s is not None}
    ours |= {f"{_PREFIX}port{p}" for p in ports_of(domain)}
    removed: list[str] = []
    for entry, segment in _unmapped(shm, mapped):
        if segment in ours:
            try:
                entry.unlink()
            except OSError:
                continue
            removed.append(entry.name)
    return sorted(removed)


def stale_shm(since: float, settle_s: float = 5.0, shm: Path = SHM_DIR,
              mapped: set[str] | None = None, now: float | None = None) -> list[str]:
    """The Fast DDS files of ``shm`` that no live process maps (:func:`_unmapped`),
    changed since the time ``since`` (``time.time()``) but not in the last ``settle_s``
    seconds (a participant that is starting makes its files and then maps them): what
    processes killed since then left behind."""
    until = (time.time() if now is None else now) - settle_s
    stale: list[str] = []
    for entry, _ in _unmapped(shm, mapped):
        try:
            changed = entry.stat().st_mtime
        except OSError:
            continue
        if since <= changed <= until:
            stale.append(entry.name)
    return sorted(stale)


#: Fast DDS ports numbered below this are the host's, not a domain's (see :func:`host_port`).
HOST_PORTS_BELOW = 7400


def host_port(name: str) -> str | None:
    """The port a ``/dev/shm`` file of one of the host's Fast DDS ports is of
    (``fastrtps_port7000``, its ``_el`` and its semaphore: ``"7000"``), else None. Besides the
    ports of its domain (:func:`ports_of`) every participant on the machine has one of the
    host's, numbered from 7000, the lowest one free, whatever its domain (probed: two
    participants of domains 57 and 91 beside a run of seven each had 7007, one after the
    other): a killed participant's is taken over by the next one to start on the machine,
    which may live on long after the run."""
    rest = name.removeprefix("sem.")
    if not rest.startswith(_PREFIX + "port"):
        return None
    digits = rest.removeprefix(_PREFIX + "port").split("_")[0]
    return digits if digits.isdigit() and int(digits) < HOST_PORTS_BELOW else None


#: How long a reaper waits for the run's processes to let go of their shared memory.
REAP_WAIT_S = 30.0


def reap(domain: int, segments: Iterable[str], wait_s: float = REAP_WAIT_S,
         poll_s: float = 0.05) -> list[str]:
    """:func:`clean_shm` once no live process maps any of ``segments`` (the run's processes
    are gone) or ``wait_s`` passed, whichever comes first (what is still mapped then is left
    alone). One reaper per domain at a time (a lock file beside the domain's): a second
    waits its turn, then removes what of its own list is left (each node of a run names what
    it mapped, and a node maps only the ports of the peers it writes to). Returns the names
    removed."""
    names = {n for n in segments if _segment(n) is not None}
    # (not waited for: a host port a participant of another run took over stays mapped)
    waited = {n for n in names if host_port(n) is None}
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    fd = os.open(LOCK_DIR / f"{domain}.reap", os.O_CREAT | os.O_RDWR, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)  # (bounded: a reaper ends within its wait_s)
        deadline = time.monotonic() + wait_s
        while waited & mapped_shm(_others()) and time.monotonic() < deadline:
            time.sleep(poll_s)
        return clean_shm(domain, names)
    finally:
        os.close(fd)


def start_reaper(domain: int, segments: Iterable[str]) -> None:
    """:func:`reap` in a process of its own, outside this one's session (it outlives this
    process: the files are let go only when the last process of the run has exited), with
    no descriptor of this process (the domain's lock goes with the run's last process)."""
    import subprocess
    import sys

    subprocess.Popen([sys.executable, "-m", __name__, str(domain), *sorted(segments)],
                     stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                     stderr=subprocess.DEVNULL, start_new_session=True, close_fds=True)


class StandBy:
    """A reaper that stands by while this process ends: should the process die (a bounded end
    that ran out, :class:`~xy_graph.core.exit_bound.ExitBound`) before it removed the run's
    files itself, the reaper removes them (:func:`reap` of ``segments``) once it is gone.
    It holds the domain's lock (``lease_fd``) meanwhile: the domain is free again only when
    the files are. :meth:`dismiss` once the process has removed them itself: the reaper
    ends unused (killed: nothing of it runs any more once this returns)."""

    def __init__(self, domain: int, segments: Iterable[str], lease_fd: int) -> None:
        import subprocess
        import sys

        # the end of a pipe only this process writes to: the reaper reads its end of file
        # when this process is gone, however it went (the descriptor is not inherited)
        done, self._alive = os.pipe()
        try:
            self._reaper = subprocess.Popen(
                [sys.executable, "-m", __name__, "--after", str(done), str(domain),
                 *sorted(segments)],
                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL, start_new_session=True,
                pass_fds=(done, lease_fd))
        except BaseException:
            os.close(self._alive)
            raise
        finally:
            os.close(done)

    def dismiss(self) -> None:
        self._reaper.kill()
        self._reaper.wait()
        os.close(self._alive)


def _main(argv: list[str]) -> None:
    """``python -m xy_graph.core.domains [--after FD] DOMAIN SEGMENT...``: :func:`reap`,
    with ``--after`` once the descriptor ``FD`` reads its end of file (:class:`StandBy`)."""
    if argv[:1] == ["--after"]:
        fd = int(argv[1])
        while os.read(fd, 1):
            pass
        argv = argv[2:]
    reap(check_domain(argv[0]), argv[1:])


if __name__ == "__main__":
    import sys

    _main(sys.argv[1:])
