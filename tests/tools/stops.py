"""The rows of the README's stop and fault tables, each a function that runs its scenario
against real processes and checks what the row promises (AssertionError if it does not):
the tests run each row once (``tests/test_stops.py``), ``benchmarks/stress_stops.py`` runs
them N times, beside a CPU-bound process if asked, and counts.

A row returns an :class:`Outcome`: the seconds from the fault to its detection (the
launcher's exit, or the detecting line) and, where the row is about a bag, the steps the bag
keeps against the steps the plant made. Every wait has a hard deadline.
"""

from __future__ import annotations

import contextlib
import fcntl
import io
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
VENV_BIN = Path(sys.executable).parent
INJECT = Path(__file__).parent / "inject.py"
DEADLINE_S = 120.0
#: The nodes' default watchdog (graph.timeout_s): a fault must be caught before it
WATCHDOG_S = 10.0
#: graph.timeout_s of the frozen-recorder row (above a cold start's first step)
FROZEN_WATCHDOG_S = 5.0
CLOSE_S = 10.0
#: The length of the message-fault rows' runs [s] (ended by the fault at about 0.2 s)
FAULT_RUN_S = 5.0
#: The time a killed launcher's run may take, once its last node is gone, to remove its
#: shared memory (a reaper's start and a poll)
REAPED_S = 5.0
#: graph.close_timeout_s of the hang-at-exit rows
HANG_CLOSE_S = 4.0


def env_for(domain_id: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               AMENT_PREFIX_PATH=sys.prefix)
    return env


class Graph:
    """``xyc graph`` in its own process, its stderr read line by line with the steady time
    each line came."""

    def __init__(self, bag: Path, domain_id: int, *extra: str, duration: float = 1.0,
                 script: bool = False) -> None:
        """``script``: through ``scripts/run_experiment.sh`` (its own free domain) instead."""
        self.lines: list[tuple[float, str]] = []
        run = (["bash", str(ROOT / "scripts" / "run_experiment.sh")] if script else
               [str(VENV_BIN / "xyc"), "graph", "--domain-id", str(domain_id)])
        self.proc = subprocess.Popen(
            [*run, "--duration", str(duration), "--set", "experiment.window_start_s=0.05",
             "--bag", str(bag), *extra],
            env=env_for(domain_id), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.lines.append((time.monotonic(), line))

    def wait(self) -> int:
        try:
            code = self.proc.wait(timeout=DEADLINE_S)
        except subprocess.TimeoutExpired:
            # where the launcher hung, from its fault handler, then the end of its log
            os.kill(self.proc.pid, signal.SIGQUIT)
            time.sleep(2.0)
            self.proc.kill()
            self.proc.wait(timeout=10)
            self._reader.join(timeout=10)
            raise AssertionError(f"the launcher did not exit within {DEADLINE_S:g} s; its "
                                 f"log ends:\n{self.stderr[-12000:]}") from None
        self._reader.join(timeout=10)
        return code

    def wait_for(self, words: str, timeout_s: float = 60.0) -> None:
        """Until a line with ``words`` came (the graph holds its domain from the start, so a
        foreign participant must come after it: else the graph refuses the busy domain)."""
        deadline = time.monotonic() + timeout_s
        while self.first(words) is None:
            assert time.monotonic() < deadline and self.proc.poll() is None, self.stderr
            time.sleep(0.05)

    def first(self, words: str) -> float | None:
        return next((t for t, line in self.lines if words in line), None)

    @property
    def stderr(self) -> str:
        return "".join(line for _, line in self.lines)

    def children(self) -> list[int]:
        found = subprocess.run(["pgrep", "-P", str(self.proc.pid)], capture_output=True,
                               text=True)
        return [int(p) for p in found.stdout.split()]


def inject(domain_id: int, *args: str, graph: Graph | None = None) -> tuple[float, str]:
    done = subprocess.run([sys.executable, str(INJECT), *args], env=env_for(domain_id),
                          capture_output=True, text=True, timeout=DEADLINE_S)
    assert done.returncode == 0, done.stdout + done.stderr + (graph.stderr if graph else "")
    line = next(li for li in done.stdout.splitlines() if li.startswith("injected"))
    return float(line.split()[1]), done.stderr


def score(bag: Path, tmp_path: Path) -> tuple[int, dict[str, object], str]:
    """``xyc score BAG --json``: its exit code, the metrics, what it printed to stderr (its
    ``main`` in this process, the same code as the ``xyc`` script without a second
    interpreter's start: the rows are about the bag, not about the scorer's start-up)."""
    from xy_contour_control.tools.cli import main

    out = tmp_path / "score.json"
    out.unlink(missing_ok=True)
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        rc = main(["score", str(bag), "--json", str(out)])
    return rc, json.loads(out.read_text()) if out.exists() else {}, err.getvalue()


def m2_run_held(bag: Path, domain_id: int) -> tuple[Graph, int]:
    """An M2 ``xyc graph`` of 3,000 steps (``--compare-offline``) whose plant is held
    (SIGSTOP, under a watchdog of half the deadline) from step 900: the graph and the
    plant's pid (SIGCONT it when done). A user's calls on a live run take seconds here (a
    newcomer's discovery), so without the hold the run could end before the last one."""
    graph = Graph(bag, domain_id, "--controller", "M2", "--compare-offline",
                  "--set", f"graph.timeout_s={DEADLINE_S / 2:g}", duration=0.3)
    graph.wait_for("recorder: 900/", timeout_s=DEADLINE_S)
    plant = victim("plant_node --ros-args", graph)
    os.kill(plant, signal.SIGSTOP)
    return graph, plant


def victim(pattern: str, graph: Graph) -> int:
    """The pid of the node process of ``graph`` whose command line matches ``pattern``."""
    found = subprocess.run(["pgrep", "-P", str(graph.proc.pid), "-f", pattern],
                           capture_output=True, text=True)
    pids = found.stdout.split()
    assert pids, f"no process {pattern!r} under the graph"
    return int(pids[0])


def exits(stderr: str) -> dict[str, int]:
    """Each node's exit code from ``xyc graph``'s last line."""
    return {name: int(code) for name, code in re.findall(r"(\w+) exited (\d+)", stderr)}


def progress(stderr: str, node: str = r"\w+") -> list[int]:
    """The steps the nodes' run-end lines name (``... at step N``: N steps done)."""
    found = re.findall(rf"\[{node}\]: {node}: .* (?:at|after) step (\d+)", stderr)
    assert found, stderr
    return [int(f) for f in found]


#: The task flag of a thread that has begun to exit (``PF_EXITING``, field 9 of its stat).
PF_EXITING = 0x4


def alive(pids: list[int], exiting: bool = True) -> list[int]:
    """The processes of ``pids`` still alive: some thread of theirs is not yet a zombie (the
    leader of a process with threads is a zombie while its other threads still exit, and
    they hold its files, a domain lock among them, until the last is gone). With
    ``exiting=False``, only those with a thread that has not begun to exit: a process that is
    one of those at some moment was one at every moment before, files and all."""
    out = []
    for pid in pids:
        fields = []
        for task in Path(f"/proc/{pid}/task").glob("*/stat"):
            try:
                fields.append(task.read_text().rsplit(")", 1)[1].split())
            except OSError:
                continue
        if any(f[0] not in ("Z", "X") and (exiting or not int(f[6]) & PF_EXITING)
               for f in fields):
            out.append(pid)
    return out


@dataclass
class Outcome:
    """What a row measured: seconds from the fault to its detection, the steps the bag keeps
    and the steps the plant made (None where the row is not about them)."""

    detect_s: float | None = None
    kept: int | None = None
    made: int | None = None


def _shm_left(domain_id: int) -> list[str]:
    from xy_graph.core.domains import ports_of

    ports = {f"fastrtps_port{p}" for p in ports_of(domain_id)}
    return [p.name for p in Path("/dev/shm").glob("fastrtps_port*")
            if p.name.removesuffix("_el") in ports]


def run_shm(pids: list[int]) -> set[str]:
    """The Fast DDS files in /dev/shm that the processes ``pids`` map now."""
    from xy_graph.core.domains import mapped_shm

    return {name for name in mapped_shm(pids) if "fastrtps_" in name}


def still_there(names: set[str]) -> list[str]:
    """Those of ``names`` still in /dev/shm, but for a port of the host's that a live process
    maps (:func:`xy_graph.core.domains.host_port`): a killed node's is taken over by the next
    participant that starts on the machine, in any domain, and is then that one's, not a
    leftover of the run."""
    from xy_graph.core.domains import SHM_DIR, host_port, mapped_shm

    there = [name for name in names if (SHM_DIR / name).exists()]
    if any(host_port(name) for name in there):
        taken = {host_port(name) for name in mapped_shm()} - {None}
        there = [name for name in there if host_port(name) not in taken]
    return sorted(there)


def domain_free(domain: int, within_s: float) -> bool:
    """Whether the lock of ``domain`` is free (no process of a run holds it) within
    ``within_s``."""
    from xy_graph.core.domains import LOCK_DIR

    fd = os.open(LOCK_DIR / f"{domain}.lock", os.O_RDWR)
    try:
        until = time.monotonic() + within_s
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                if time.monotonic() > until:
                    return False
                time.sleep(0.02)
                continue
            fcntl.flock(fd, fcntl.LOCK_UN)
            return True
    finally:
        os.close(fd)


def kill_mid_run(bag: Path, domain_id: int, pattern: str) -> tuple[Graph, int, float]:
    """A 3 s run of one process per node; SIGKILL of the node matching ``pattern`` once a
    tenth is done: the graph, its exit code and the seconds from the kill to its end. Once
    the launcher has exited, none of the shared-memory files the victim mapped is left (its
    own segment, its peers' and the port files: the others remove theirs as they exit, the
    launcher the killed one's)."""
    graph = Graph(bag, domain_id, duration=3.0)  # the default 10 s watchdog
    graph.wait_for("recorder: ", timeout_s=DEADLINE_S)  # a tenth of the run done
    pid = victim(pattern, graph)
    shm = run_shm([pid])
    assert any(not name.startswith("sem.") for name in shm), shm
    os.kill(pid, signal.SIGKILL)
    killed = time.monotonic()
    code = graph.wait()
    took = time.monotonic() - killed
    # (once the domain is free: a reaper stands by a launcher's bounded end, holding it)
    assert domain_free(domain_id, within_s=REAPED_S), graph.stderr
    left = still_there(shm)
    assert not left, f"the run left shared memory behind: {left}; its log:\n{graph.stderr}"
    return graph, code, took


# --- the rows ----------------------------------------------------------------------------------

def kill_coupling(tmp_path: Path, domain_id: int) -> Outcome:
    """SIGKILL of the coupling node mid-run (one process per node): the launcher sees it,
    tells the others (peer lost); every other process exits 4 within a second or two, the
    bag is closed and scores `aborted` with "peer lost", and the killed process's
    shared-memory files of this domain are gone."""
    graph, code, took = kill_mid_run(tmp_path / "bag", domain_id, "coupling_node --ros-args")
    assert code == 4, graph.stderr
    codes = exits(graph.stderr)
    assert codes.pop("coupling_node") == 137, graph.stderr
    assert codes and set(codes.values()) == {4}, graph.stderr
    assert took < WATCHDOG_S, (took, graph.stderr)  # the launcher's signal, not the watchdog
    assert "Traceback" not in graph.stderr
    assert "xyc: error: run aborted by" in graph.stderr, graph.stderr
    rc, result, _ = score(tmp_path / "bag", tmp_path)
    assert rc == 6 and result["status"] == "aborted", result
    assert "peer lost" in str(result["reason"])
    kept = int(result["steps_scored"])  # type: ignore[call-overload]
    assert 1000 <= kept < int(result["steps_expected"])  # type: ignore[call-overload]
    left = _shm_left(domain_id)
    assert not left, left
    made = min(progress(graph.stderr, "(?:plant|axis_x|axis_y)"))
    assert kept >= made - 1, (kept, made)  # what the live nodes sent is in
    return Outcome(took, kept, made)


def kill_recorder(tmp_path: Path, domain_id: int) -> Outcome:
    """SIGKILL of the recorder: the others are told the recorder is gone and exit 4 at once
    (nobody waits for a bag that no one will close); the unclosed .mcap holds every step
    but at most the loss bound (the plant's window, the acknowledgement interval and one
    chunk) and `xyc bag recover` makes a complete, indexed bag of it that scores
    `truncated` and opens in rosbags."""
    from xy_contour_control.ros.bag_writer import CHUNK_BYTES
    from xy_contour_control.ros.recorder_node import ACK_EVERY

    bag = tmp_path / "bag"
    graph, code, took = kill_mid_run(bag, domain_id, "recorder --ros-args")
    assert code == 4 and took < CLOSE_S, graph.stderr
    assert "xyc bag recover" in graph.stderr and "Traceback" not in graph.stderr
    assert "xyc: error: run truncated by recorder" in graph.stderr, graph.stderr
    codes = exits(graph.stderr)
    assert codes.pop("recorder") == 137 and set(codes.values()) == {4}, graph.stderr
    mcap = bag / "bag.mcap"
    assert mcap.is_file() and not (bag / "metadata.yaml").exists()
    plant = progress(graph.stderr, "plant")[0]
    out = tmp_path / "recovered"
    done = subprocess.run([str(VENV_BIN / "xyc"), "bag", "recover", str(mcap), "--out",
                           str(out)], capture_output=True, text=True, timeout=DEADLINE_S)
    assert done.returncode == 0, done.stderr
    assert "the file ends early" in done.stdout
    rc, result, _ = score(out, tmp_path)
    assert rc == 6 and result["status"] == "truncated", result
    kept = int(result["steps_scored"])  # type: ignore[call-overload]
    chunk_steps = CHUNK_BYTES // 500  # a step is about 1,000 bytes before compression
    bound = 1000 + ACK_EVERY + chunk_steps  # graph.recorder_window_steps's default
    assert plant - bound <= kept <= plant, (plant, kept, bound)
    from rosbags.highlevel import AnyReader

    with AnyReader([out]) as reader:
        count = sum(1 for _ in reader.messages())
    assert f"recovered {count} messages" in done.stdout
    return Outcome(took, kept, plant)


def freeze_recorder(tmp_path: Path, domain_id: int) -> Outcome:
    """SIGSTOP of the recorder for longer than the watchdog: the plant stops at its window,
    the others end the run (peer lost: no progress) and wait for the bag; after SIGCONT the
    recorder records what the peers sent while it was frozen before it closes: the bag
    holds every step the plant made."""
    bag = tmp_path / "bag"
    graph = Graph(bag, domain_id, "--set", f"graph.timeout_s={FROZEN_WATCHDOG_S}",
                  duration=3.0)
    graph.wait_for("recorder: ", timeout_s=DEADLINE_S)
    pid = victim("recorder --ros-args", graph)
    os.kill(pid, signal.SIGSTOP)
    stopped = time.monotonic()
    time.sleep(FROZEN_WATCHDOG_S + 2.0)
    os.kill(pid, signal.SIGCONT)
    code = graph.wait()
    assert code == 4, graph.stderr
    assert set(exits(graph.stderr).values()) == {4}, graph.stderr
    rc, result, _ = score(bag, tmp_path)
    assert rc == 6 and result["status"] == "aborted", result
    assert f"no progress for {FROZEN_WATCHDOG_S:g} s" in str(result["reason"])
    detected = graph.first(f"no progress for {FROZEN_WATCHDOG_S:g} s")
    # every node that steps said where it stood: each sent this many steps
    made = min(progress(graph.stderr, "(?:plant|axis_x|axis_y|coupling_node)"))
    kept = int(result["steps_scored"])  # type: ignore[call-overload]
    assert kept >= made, (kept, made, graph.stderr)
    # the resumed recorder subscribed again through a second participant (a writer's
    # shared-memory port can be lost to a frozen listener: recorder_node.Rescue), and what
    # came twice is in the bag once
    assert "subscribed again through a second DDS participant" in graph.stderr, graph.stderr
    assert not copies(bag), copies(bag)[:10]
    return Outcome(None if detected is None else detected - stopped, kept, made)


def copies(bag: Path) -> list[tuple[str, int]]:
    """The (topic, log time) pairs of the stepped topics that ``bag`` holds more than once
    (a step's message is recorded once)."""
    from collections import Counter

    from mcap.reader import make_reader

    from xy_interfaces_py import contract

    stepped = {*contract.PER_STEP_TOPICS, contract.REFERENCE}
    with open(bag / "bag.mcap", "rb") as f:
        seen = Counter((channel.topic, message.log_time)
                       for _, channel, message in make_reader(f).iter_messages()
                       if channel.topic in stepped)
    return sorted(key for key, n in seen.items() if n > 1)


def stop_run(sig: int) -> Callable[[Path, int], Outcome]:
    def row(tmp_path: Path, domain_id: int) -> Outcome:
        """SIGINT/SIGTERM of a run (one process per node): it stops at once, the launcher
        exits 128 + the signal, every node too, and the bag is closed and scores `aborted`
        "stopped by a signal"."""
        bag = tmp_path / "bag"
        graph = Graph(bag, domain_id, duration=3.0)
        graph.wait_for("recorder: ", timeout_s=DEADLINE_S)
        graph.proc.send_signal(sig)
        sent = time.monotonic()
        code = graph.wait()
        took = time.monotonic() - sent
        assert code == 128 + sig, graph.stderr
        assert "Traceback" not in graph.stderr
        codes = exits(graph.stderr)
        assert len(codes) == 6 and set(codes.values()) == {128 + sig}, graph.stderr
        rc, result, _ = score(bag, tmp_path)
        assert rc == 6 and result["status"] == "aborted", result
        assert "stopped by a signal" in str(result["reason"]), result
        return Outcome(took, int(result["steps_scored"]), None)  # type: ignore[call-overload]
    return row


def hang_at_exit(script: bool) -> Callable[[Path, int], Outcome]:
    def row(tmp_path: Path, domain_id: int) -> Outcome:
        """A node that does not exit once the run is over (SIGSTOP of the trajectory node
        after it streamed the whole reference): the launcher waits the close bound past the
        first clean exit, kills it with a warning, and the run is what it was: complete,
        exit 0."""
        bag = tmp_path / "bag"
        # (a close bound of 4 s, not the default 10 s: the row waits it out once)
        graph = Graph(bag, domain_id, "--set", f"graph.close_timeout_s={HANG_CLOSE_S}",
                      duration=0.3, script=script)
        graph.wait_for("recorder: 2700/3000", timeout_s=DEADLINE_S)  # the reference is out
        os.kill(victim("trajectory_node --ros-args", graph), signal.SIGSTOP)
        frozen = time.monotonic()
        code = graph.wait()
        assert code == 0, graph.stderr
        warned = graph.first(f"did not exit within {HANG_CLOSE_S + 1.5:g} s")  # (the bound)
        assert warned is not None and "Traceback" not in graph.stderr, graph.stderr
        rc, result, _ = score(bag, tmp_path)
        assert rc == 0 and result["status"] == "complete", result
        return Outcome(warned - frozen, int(result["steps_scored"]),  # type: ignore[call-overload]
                       int(result["steps_expected"]))  # type: ignore[call-overload]
    return row


def kill_launcher(tmp_path: Path, domain_id: int) -> Outcome:
    """SIGKILL of the `xyc graph` launcher mid-run: every node sees its launcher gone and
    ends the run as aborted ("its launcher is gone"); they all exit within the close bound,
    the bag is closed, the domain stays locked until the last of them is gone, and nothing
    of the run is left behind."""
    from xy_graph.core.domains import LOCK_DIR

    bag = tmp_path / "bag"
    graph = Graph(bag, domain_id, duration=3.0)
    graph.wait_for("recorder: ", timeout_s=DEADLINE_S)
    nodes = graph.children()
    assert len(nodes) == 6, nodes
    # the run's shared memory, the launcher's own among it (every participant maps its peers')
    shm = run_shm(nodes)
    assert any(not name.startswith("sem.") for name in shm), shm
    graph.proc.kill()
    killed = time.monotonic()
    graph.proc.wait()
    lock = os.open(LOCK_DIR / f"{domain_id}.lock", os.O_RDWR)
    try:
        held = 0
        while time.monotonic() - killed < DEADLINE_S:
            try:  # while a node of the run lives, the domain is not free
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                held += 1
                time.sleep(0.05)
                continue
            fcntl.flock(lock, fcntl.LOCK_UN)
            # free: no node may be alive *after* this probe (one that is, short of its exit,
            # was so at the probe too, the lock in its hands: a process seen alive before the
            # probe may have ended in between, so that order would prove nothing)
            assert not alive(nodes, exiting=False), \
                "the domain was free while nodes of the run lived"
            break
        took = time.monotonic() - killed
        while alive(nodes) and time.monotonic() - killed < DEADLINE_S:
            time.sleep(0.01)  # (the last threads of an exit under way)
        assert not alive(nodes), "nodes outlived their launcher"
        assert held, "the domain was free as soon as the launcher was gone"
        # (removed by a reaper the nodes leave behind, once the last of them is gone)
        gone = time.monotonic()
        while (left := still_there(shm)) and \
                time.monotonic() - gone < REAPED_S:
            time.sleep(0.05)
        assert not left, f"the run left shared memory behind: {left}"
    finally:
        os.close(lock)
    assert took < WATCHDOG_S + CLOSE_S, took
    rc, result, _ = score(bag, tmp_path)
    assert rc == 6 and result["status"] == "aborted", result
    assert "its launcher is gone" in str(result["reason"]), result
    return Outcome(took, int(result["steps_scored"]), None)  # type: ignore[call-overload]


def hup_launcher(tmp_path: Path, domain_id: int) -> Outcome:
    """SIGHUP of the launcher (its terminal closed): a clean stop, as SIGTERM: every node
    stops, the bag is closed and scores `aborted`, the launcher exits 129 with one line."""
    bag = tmp_path / "bag"
    graph = Graph(bag, domain_id, duration=3.0)
    graph.wait_for("recorder: ", timeout_s=DEADLINE_S)
    nodes = graph.children()
    graph.proc.send_signal(signal.SIGHUP)
    sent = time.monotonic()
    code = graph.wait()
    took = time.monotonic() - sent
    assert code == 129, graph.stderr
    assert "xyc: error: stopped by SIGHUP" in graph.stderr, graph.stderr
    assert not alive(nodes), "nodes outlived their launcher"
    rc, result, _ = score(bag, tmp_path)
    assert rc == 6 and result["status"] == "aborted", result
    return Outcome(took, int(result["steps_scored"]), None)  # type: ignore[call-overload]


def term_recorder(tmp_path: Path, domain_id: int) -> Outcome:
    """SIGTERM of the recorder mid-run: it ends the run (its own aborted marker, sent to the
    others) and closes the bag; a signal to one node is a failed run for the others: they
    exit 4, the recorder 143, the launcher 4."""
    bag = tmp_path / "bag"
    graph = Graph(bag, domain_id, duration=3.0)
    graph.wait_for("recorder: ", timeout_s=DEADLINE_S)
    os.kill(victim("recorder --ros-args", graph), signal.SIGTERM)
    sent = time.monotonic()
    code = graph.wait()
    took = time.monotonic() - sent
    assert code == 4, graph.stderr
    codes = exits(graph.stderr)
    assert len(codes) == 6, graph.stderr  # (every node exited on its own: none was killed)
    assert codes.pop("recorder") == 143 and set(codes.values()) == {4}, graph.stderr
    assert took < CLOSE_S, (took, graph.stderr)  # at once, not at a bound
    rc, result, _ = score(bag, tmp_path)
    assert rc == 6 and result["status"] == "aborted", result
    assert "recorder: stopped by a signal" in str(result["reason"]), result
    return Outcome(took, int(result["steps_scored"]), None)  # type: ignore[call-overload]


def limit_trip(tmp_path: Path, domain_id: int) -> Outcome:
    """A safety limit (the contour error) in a run of one process per node: the run ends
    `tripped` at the tripping step with the values, every process exits 4, and the
    launcher's last line says tripped and who."""
    bag = tmp_path / "bag"
    graph = Graph(bag, domain_id, "--set", "limits.contour_error_m=2e-7", duration=0.3)
    code = graph.wait()
    assert code == 4, graph.stderr
    assert "xyc: error: run tripped by coupling_node: limits tripped at step" in graph.stderr
    assert set(exits(graph.stderr).values()) == {4}, graph.stderr
    rc, result, _ = score(bag, tmp_path)
    assert rc == 6 and result["status"] == "tripped", result
    return Outcome(None, int(result["steps_scored"]), None)  # type: ignore[call-overload]


def message_fault(args: list[str], words: str, single: bool) -> Callable[[Path, int], Outcome]:
    def row(tmp_path: Path, domain_id: int) -> Outcome:
        """A foreign or unusable message injected into a running graph: the run ends on
        the named fault (not the watchdog), exit 4, the bag `aborted` with it."""
        bag = tmp_path / "bag"
        # a run far longer than the injector's start and discovery (the fault ends it at
        # once, so its length costs nothing): a 1 s run in one process is over in 3 s, and a
        # loaded machine can take longer than that to start a participant and match it
        graph = Graph(bag, domain_id, *(["--single-process"] if single else []),
                      duration=FAULT_RUN_S)
        graph.wait_for("ready: stepping")
        last = round(FAULT_RUN_S / 1e-4) - 1
        injected, _ = inject(domain_id, *(a.format(last=last) for a in args), "--after",
                             "2000", graph=graph)
        code = graph.wait()
        assert code == 4, graph.stderr  # the run ended on a fault
        assert "Traceback" not in graph.stderr
        detected = graph.first(words)
        assert detected is not None, graph.stderr
        assert detected - injected < WATCHDOG_S
        scored, result, err = score(bag, tmp_path)
        assert "Traceback" not in err
        assert scored == 6 and result["status"] == "aborted", (scored, result, err)
        assert words in str(result["reason"])
        kept = int(result["steps_scored"])  # type: ignore[call-overload]
        assert 0 < kept < int(result["steps_expected"])  # type: ignore[call-overload]
        return Outcome(detected - injected, kept, None)
    return row


# (id, injector arguments, words of the fault in the run's reason)
MESSAGE_FAULTS = [
    ("foreign-command", ["/xy/x/command", "--values", "1e6,0,0,0"],
     "foreign writer on /xy/x/command"),
    ("forged-duplicate-command", ["/xy/x/command", "--run", "own", "--offset", "0",
                                  "--values", "1e6,0,0,0"], "/xy/x/command"),
    # (20,000 steps past the newest state the injector saw, within the 50,000-step run: once
    # in 20 quiet runs a state stamped 1,000 steps ahead reached the coupling node only after
    # the run had passed that step, about 0.85 s after it was sent, and was rejected as a step
    # already used; a new writer's first message can be that late)
    ("state-ahead", ["/xy/state", "--run", "own", "--offset", "20000",
                     "--values", "0.001,0.0"], "further ahead than the protocol"),
    ("state-at-the-last-step", ["/xy/state", "--run", "own", "--at", "{last}",
                                "--values", "0.5,0.5"], "further ahead than the protocol"),
    ("off-grid-command", ["/xy/y/command", "--run", "own", "--offset", "1",
                          "--off-grid", "7"], "not on the 100000 ns step grid"),
    ("empty-effort", ["/xy/x/command", "--run", "own", "--offset", "1", "--values", ""],
     "effort holds 0 values, not 4"),
    ("empty-position", ["/xy/state", "--run", "own", "--offset", "1", "--values", ""],
     "position holds 0 values, not 2"),
    ("negative-stamp", ["/xy/state", "--run", "own", "--offset", "-10000000",
                        "--values", "0.001,0.0"], "before step 0"),
    ("incompatible-qos", ["/xy/x/command", "--best-effort"],
     "incompatible QoS with a peer on /xy/x/command"),
]
_FAULT = {name: (args, words) for name, args, words in MESSAGE_FAULTS}


def lone_node(tmp_path: Path, domain_id: int) -> Outcome:
    """A plant started alone ends at its start-up deadline (2 s here), naming who is
    missing, exit 4."""
    started = time.monotonic()
    plant = subprocess.run(
        [str(VENV_BIN / "python"), "-m", "xy_plant_sim.ros.plant_node", "--ros-args", "-p",
         "graph.startup_timeout_s:=2.0"],
        env=env_for(domain_id), capture_output=True, text=True, timeout=DEADLINE_S)
    took = time.monotonic() - started
    assert plant.returncode == 4, plant.stderr
    assert "did not start within 2 s" in plant.stderr and "axis_x" in plant.stderr
    assert "Traceback" not in plant.stderr
    return Outcome(took, None, None)


@contextlib.contextmanager
def node_processes(tmp_path: Path, domain_id: int, duration: float, timeout_s: float,
                   plant_alone_s: float = 0.0) -> Iterator[tuple[dict[str, subprocess.Popen[str]],
                                                                 Path]]:
    """Every node of the graph as ``ros2 run`` starts it (on its own: no launcher), on a
    ``duration`` s experiment with ``graph.timeout_s``, the plant first (alone for
    ``plant_alone_s``): the processes by name and the bag; whatever still runs at the end
    is killed."""
    from xy_graph.ros.launcher import command_line
    from xy_interfaces_py.topology import GRAPH

    env = {**env_for(domain_id), "PYTHONFAULTHANDLER": "1"}  # (SIGABRT: every thread's stack)
    params = tmp_path / "experiment.yaml"
    subprocess.run([str(VENV_BIN / "xyc"), "config", "--duration", str(duration), "--set",
                    f"graph.run_id=r{os.getpid()}{int(time.time() * 1000) % 10**6}", "-o",
                    str(params)], env=env, check=True, timeout=60)
    bag = tmp_path / "bag"
    procs: dict[str, subprocess.Popen[str]] = {}
    try:
        for node in sorted(GRAPH, key=lambda n: n.name != "plant"):
            args = [*command_line(node, str(params), bag), "-p",
                    f"graph.timeout_s:={timeout_s}"]
            procs[node.name] = subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL,
                                                stderr=subprocess.PIPE, text=True)
            if node.name == "plant":
                time.sleep(plant_alone_s)
        yield procs, bag
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()


def finish(label: str, proc: subprocess.Popen[str]) -> str:
    """A node process's stderr once it exited; one still there after the deadline fails the
    row with its stderr and every thread's stack (SIGABRT to its fault handler)."""
    try:
        return proc.communicate(timeout=DEADLINE_S)[1]
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGABRT)
        _, err = proc.communicate(timeout=10)
        raise AssertionError(f"{label} did not exit within {DEADLINE_S:g} s:\n{err}") from None


def slow_start(tmp_path: Path, domain_id: int) -> Outcome:
    """The watchdog (``graph.timeout_s``) times the run from its start, not from the node's
    birth: a plant started well before its peers (longer than its watchdog: 2.5 s against
    1 s) still runs the whole experiment once they come (the start-up has its own
    deadline): every node exits 0, the bag is complete."""
    from xy_contour_control.tools.scoring import score_bag

    with node_processes(tmp_path, domain_id, 0.5, 1.0, plant_alone_s=2.5) as (procs, bag):
        for label, proc in procs.items():
            err = finish(label, proc)
            assert proc.returncode == 0, (label, err)
        scored = score_bag(bag).result
        assert scored["status"] == "complete", scored["reason"]
        return Outcome(None, scored["steps_scored"], scored["steps_expected"])


def dead_peer(tmp_path: Path, domain_id: int) -> Outcome:
    """Without a launcher (each node started on its own): SIGKILL of one axis mid-run; the
    others stop on their steady-clock watchdog (2 s here), every one of them exits 4, the
    run-end marker says aborted and why, the recorder closes the bag."""
    from xy_contour_control.tools.scoring import score_bag
    from xy_graph.core.domains import clean_shm, mapped_shm

    segments: set[str] = set()
    try:
        with node_processes(tmp_path, domain_id, 2.0, 2.0) as (procs, bag):
            recorder = procs["recorder"]
            assert recorder.stderr is not None
            seen = []
            for line in recorder.stderr:
                seen.append(line)
                if line.startswith("recorder:"):
                    break
            assert seen and seen[-1].startswith("recorder:"), seen  # under way when killed
            segments = mapped_shm(p.pid for n, p in procs.items() if n != "axis_y")
            procs["axis_y"].kill()
            killed = time.monotonic()
            procs["axis_y"].wait(timeout=10)
            finish("recorder", recorder)
            took = time.monotonic() - killed
            for label, proc in procs.items():
                if label != "axis_y":
                    err = finish(label, proc)
                    assert proc.returncode == 4, (label, proc.returncode, err)  # every node alike
            scored = score_bag(bag).result
            assert scored["status"] == "aborted", (scored["status"], scored["reason"])
            assert "no progress for 2 s" in scored["reason"]
            assert 0 < scored["steps_scored"] < scored["steps_expected"]
            return Outcome(took, scored["steps_scored"], None)
    finally:  # the killed process's shared memory, this run's only
        clean_shm(domain_id, segments)


@dataclass(frozen=True)
class Row:
    """``elsewhere``: a test of its own runs the row (``tests/test_faults.py``'s message
    faults), so ``tests/test_stops.py`` does not run it again."""

    name: str
    title: str
    run: Callable[[Path, int], Outcome]
    elsewhere: bool = False


ROWS: tuple[Row, ...] = (
    Row("kill-coupling", "SIGKILL of the coupling node mid-run", kill_coupling),
    Row("kill-recorder", "SIGKILL of the recorder mid-run", kill_recorder),
    Row("freeze-recorder", "SIGSTOP of the recorder beyond the watchdog", freeze_recorder),
    Row("sigint", "SIGINT of a run", stop_run(signal.SIGINT)),
    Row("sigterm", "SIGTERM of a run", stop_run(signal.SIGTERM)),
    Row("term-recorder", "SIGTERM of the recorder mid-run", term_recorder),
    Row("kill-launcher", "SIGKILL of the launcher mid-run", kill_launcher),
    Row("hup-launcher", "SIGHUP of the launcher mid-run", hup_launcher),
    Row("hang-at-exit", "a node that hangs at its exit (xyc graph)", hang_at_exit(False)),
    Row("hang-at-exit-script", "a node that hangs at its exit (run_experiment.sh)",
        hang_at_exit(True)),
    Row("limit-trip", "a safety limit", limit_trip),
    Row("foreign-message", "a foreign writer mid-run",
        message_fault(*_FAULT["foreign-command"], single=False), elsewhere=True),
    Row("unusable-message", "an unusable message mid-run (a state too far ahead)",
        message_fault(*_FAULT["state-ahead"], single=False), elsewhere=True),
    Row("qos-mismatch", "a QoS mismatch with a peer",
        message_fault(*_FAULT["incompatible-qos"], single=True), elsewhere=True),
    Row("lone-node", "a lone node", lone_node),
    Row("slow-start", "a node that starts long before its peers", slow_start),
    Row("dead-peer", "a dead peer without a launcher (the watchdog)", dead_peer),
)
