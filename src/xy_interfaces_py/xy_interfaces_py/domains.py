"""Which ROS domain a run may use: one that nobody on this machine uses (no rclpy import).

A DDS participant of domain ``d`` binds UDP ports of ``7400 + 250 d`` to ``7400 + 250 d + 249``
(the RTPS well-known ports: discovery and user traffic, ``+10 + 2 i`` and ``+11 + 2 i`` for
participant ``i``), so ``/proc/net/udp`` tells whether any process on this machine, ours or
not, is on a domain. Two launchers that pick at the same moment are kept apart by a lock file
per domain (``<tmp>/xy-contour-domains/<d>.lock``, ``flock``), held for the whole run.

``python -m xy_interfaces_py.domains [DOMAIN]`` prints the domains free by their ports, in a
random order (the shell launcher takes the first whose lock it gets), or, given a domain,
exits 3 with a line when it is in use.

A Fast DDS process killed by SIGKILL leaves its shared-memory files in ``/dev/shm``
(``fastrtps_<id>``, ``fastrtps_<id>_el``, ``sem.fastrtps_<id>_mutex``). :func:`clean_shm`
removes those of one run only: the segments the run's processes mapped (read from
``/proc/<pid>/maps`` of those alive when the fault is seen: every participant maps its peers'
segments, so the live ones name the dead one's too) and the port files of the run's domain,
each only when no live process maps it any more; ``fastdds shm clean`` instead removes every
unused segment of the machine. From a shell: ``python -m xy_interfaces_py.domains --shm-of
PID...`` prints the segments, ``--clean-shm DOMAIN FILE`` removes those listed in ``FILE``.
"""

from __future__ import annotations

import fcntl
import os
import random
import sys
import tempfile
from collections.abc import Iterable
from pathlib import Path

from .errors import InputError

#: The domains a launcher picks from (ROS 2 allows 0-101 and 215-232 on Linux; 0 is the
#: default every other ROS program uses).
DOMAINS = range(1, 101)
LOCK_DIR = Path(tempfile.gettempdir()) / "xy-contour-domains"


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
        LOCK_DIR.mkdir(parents=True, exist_ok=True)
        self._fd: int | None = os.open(LOCK_DIR / f"{domain}.lock", os.O_CREAT | os.O_RDWR,
                                       0o666)
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(self._fd)
            self._fd = None
            raise

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def lease(domain: int | None = None) -> DomainLease:
    """The lease of a free domain: ``domain`` if given (InputError with a line if a
    participant or another run of this project is on it), else the first free one of
    :data:`DOMAINS` in a random order."""
    ports = bound_udp_ports()
    if domain is not None:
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


def _segment(name: str) -> str | None:
    """The Fast DDS segment a ``/dev/shm`` file belongs to (``fastrtps_<id>``), or None."""
    if name.startswith("sem." + _PREFIX) and name.endswith("_mutex"):
        return name[len("sem."):-len("_mutex")]
    if name.startswith(_PREFIX):
        return name.removesuffix("_el")
    return None


def clean_shm(domain: int, segments: Iterable[str], shm: Path = SHM_DIR,
              mapped: set[str] | None = None) -> list[str]:
    """Remove the shared-memory files a killed run on ``domain`` left: those of
    ``segments`` (what its processes mapped, :func:`mapped_shm`) and the domain's port
    files, unless a live process maps them (``mapped``: default, read now). Returns the
    names removed."""
    ours = {s for s in map(_segment, segments) if s is not None}
    ours |= {f"{_PREFIX}port{p}" for p in ports_of(domain)}
    busy = {_segment(n) for n in (mapped_shm() if mapped is None else mapped)}
    removed: list[str] = []
    try:
        entries = list(shm.iterdir())
    except OSError:
        return removed
    for entry in entries:
        segment = _segment(entry.name)
        if segment in ours and segment not in busy:
            try:
                entry.unlink()
            except OSError:
                continue
            removed.append(entry.name)
    return sorted(removed)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if args and args[0] == "--shm-of":
        print("\n".join(sorted(mapped_shm(a for a in args[1:] if a.isdigit()))))
        return 0
    if args and args[0] == "--clean-shm":
        try:
            domain, listed = int(args[1]), Path(args[2]).read_text().split()
        except (IndexError, ValueError, OSError):
            print("domains: usage: --clean-shm DOMAIN FILE", file=sys.stderr)
            return 2
        clean_shm(domain, listed)
        return 0
    ports = bound_udp_ports()
    if args:
        try:
            domain = int(args[0])
        except ValueError:
            print(f"domains: not a domain id: {args[0]!r}", file=sys.stderr)
            return 2
        if in_use(domain, ports):
            print(f"ROS_DOMAIN_ID {domain} is in use on this machine (a DDS participant has "
                  "its ports): name another, or none to get a free one", file=sys.stderr)
            return InputError.exit_code
        return 0
    candidates = [d for d in DOMAINS if not in_use(d, ports)]
    random.SystemRandom().shuffle(candidates)
    print(" ".join(map(str, candidates)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
