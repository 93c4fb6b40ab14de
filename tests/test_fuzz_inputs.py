"""A fuzz harness for the entry points that read what a user names: params files (through
``load_experiment``, what ``xyc sim/graph --config`` call, and a node's command-line check),
sweep files (``--resume``) and command lines (``xyc``'s parser and its number types).
Valid inputs mutated (wrong types, missing and unknown keys, huge values, deep nesting, alias
bombs, bytes that are not UTF-8): each example either loads or is refused with a project
error (one line, an exit code), never another exception, within a deadline of 10 s (a hang
guard: a parse that expands a bomb or follows 5,000 levels would take minutes) and with the
process's peak memory during the example (reset before it) under 500 MB."""

from __future__ import annotations

import copy
import json
import resource
from datetime import timedelta
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from xy_interfaces_py.errors import XycError

EXAMPLES = 150
FUZZ = settings(max_examples=EXAMPLES, deadline=timedelta(seconds=10),
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow, HealthCheck.data_too_large])
#: What one example may add to the process's RSS at its peak [MB] (a few MB measured)
MEMORY_MB = 100

scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**30, 10**30),
                    st.floats(allow_nan=True, allow_infinity=True),
                    st.text(max_size=40))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=10), inner, max_size=5)),
    max_leaves=20)


def paths_of(tree: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every path to a node of a nested mapping/list."""
    out = [prefix]
    if isinstance(tree, dict):
        for key, value in tree.items():
            out += paths_of(value, (*prefix, key))
    elif isinstance(tree, list):
        for i, value in enumerate(tree):
            out += paths_of(value, (*prefix, i))
    return out


def put(tree: Any, path: tuple[Any, ...], value: Any) -> Any:
    if not path:
        return value
    node = tree
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value
    return tree


def drop(tree: Any, path: tuple[Any, ...]) -> Any:
    if not path:
        return None
    node = tree
    for part in path[:-1]:
        node = node[part]
    del node[path[-1]]
    return tree


def bomb(levels: int, width: int) -> str:
    lines = [f"a0: &a0 [{', '.join(['x'] * width)}]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * width)}]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


@st.composite
def mutated(draw: Any, valid: Any) -> bytes:
    """A valid document (as a tree) mutated one way, as the bytes of a file."""
    tree = copy.deepcopy(valid)
    kind = draw(st.sampled_from(["replace", "drop", "add", "deep", "bomb", "bytes", "huge",
                                 "alias", "as is"]))
    paths = paths_of(tree)
    if kind == "replace":
        tree = put(tree, draw(st.sampled_from(paths)), draw(values))
    elif kind == "drop":
        tree = drop(tree, draw(st.sampled_from(paths)))
    elif kind == "add":
        where = draw(st.sampled_from([p for p in paths if isinstance(
            _at(tree, p), dict)] or [()]))
        node = _at(tree, where)
        if isinstance(node, dict):
            node[draw(st.text(min_size=1, max_size=12))] = draw(values)
    elif kind == "deep":
        depth = draw(st.integers(1, 6000))
        tree = put(tree, draw(st.sampled_from(paths)), _nest(depth))
    text = yaml.safe_dump(tree, sort_keys=False) if kind != "as is" else yaml.safe_dump(valid)
    if kind == "bomb":
        text = bomb(draw(st.integers(2, 9)), draw(st.integers(2, 10))) + text
    elif kind == "alias":  # a few aliases, as a person might write (allowed)
        text = "shared: &s [1, 2, 3]\nagain: *s\n" + text
    elif kind == "huge":
        text += f"huge: {'x' * draw(st.integers(1_000, 3_000_000))}\n"
    data = text.encode()
    if kind == "bytes":
        at = draw(st.integers(0, len(data)))
        data = data[:at] + draw(st.binary(min_size=1, max_size=8)) + data[at:]
    return data


def _at(tree: Any, path: tuple[Any, ...]) -> Any:
    for part in path:
        tree = tree[part]
    return tree


def _nest(depth: int) -> Any:
    node: Any = []
    for _ in range(depth):
        node = [node]
    return node


def refused_or_loaded(call: Any) -> None:
    """``call()`` loads, or raises a project error with an exit code; nothing else."""
    try:
        call()
    except XycError as exc:
        assert exc.exit_code in (2, 3, 5), exc
        assert "\n" not in str(exc), str(exc)
    except RecursionError:  # (yaml.safe_dump of the mutation itself, never the reader)
        raise


CLEAR_REFS = Path("/proc/self/clear_refs")


def peak_reset() -> float | None:
    """Reset this process's peak RSS to its RSS now (Linux: ``5`` to ``clear_refs``) and
    return that, so that the next :func:`memory_ok` measures what one example took, not the
    worker's whole life (None where it cannot be reset: then nothing is measured)."""
    try:
        CLEAR_REFS.write_text("5")
    except OSError:
        return None
    return _status_mb("VmRSS:")


def _status_mb(field: str) -> float | None:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field):
            return int(line.split()[1]) / 1024
    return None


def peak_rss_mb() -> float:
    peak = _status_mb("VmHWM:")
    return peak if peak is not None else (
        resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)


def memory_ok(start_mb: float | None) -> None:
    """The example's peak (since :func:`peak_reset`, which returned ``start_mb``) at most
    :data:`MEMORY_MB` above the process's RSS then: the worker's own size depends on the
    tests it ran before (a fresh-clone CI failed an absolute bound of 500 MB at 520 and
    533 MB in a worker that had run other modules first; alone an example adds 4 MB at
    most)."""
    if start_mb is not None:
        took = peak_rss_mb() - start_mb
        assert took < MEMORY_MB, f"{took:.0f} MB (from {start_mb:.0f} MB)"


VALID_PARAMS: Any = None


def valid_params() -> Any:
    global VALID_PARAMS
    if VALID_PARAMS is None:
        from xy_interfaces_py.config import PARAMETERS
        from xy_interfaces_py.parameters import dump_params_file

        VALID_PARAMS = yaml.safe_load(dump_params_file(PARAMETERS.defaults()))
    return VALID_PARAMS


@FUZZ
@given(data=st.data())
def test_params_files(tmp_path: Path, data: Any) -> None:
    from xy_contour_control.core.experiment import load_experiment
    from xy_graph.ros.node import check_ros_arguments

    try:
        content = data.draw(mutated(valid_params()))
    except RecursionError:  # (the strategy could not even write the mutation)
        return
    path = tmp_path / "p.yaml"
    path.write_bytes(content)
    start = peak_reset()
    refused_or_loaded(lambda: load_experiment(path))
    refused_or_loaded(lambda: check_ros_arguments(["plant", "--ros-args", "--params-file",
                                                   str(path)]))
    memory_ok(start)


def valid_sweep() -> tuple[dict[str, Any], dict[str, Any], list[str]]:
    from xy_contour_control.tools import sweep
    from xy_interfaces_py.config import PARAMETERS

    base = {**PARAMETERS.defaults(), "experiment.duration_s": 0.2}
    point = {"index": 0, "variant": "M3", "controller": "M3", "case": "0",
             "coordinates": {"control.m3.kx": 1.0}, "parameters": {"control.m3.kx": 1.0},
             "status": "ok", "reason": "", "stable": True, "command": "xyc sim",
             "metrics": {"contour_error_um": {"estimated": {"rms": 1.0, "max": 2.0}},
                         "axis_error_um": {"x": {"rms": 1.0, "max": None}},
                         "force_n": {"x": {"rms": 1.0, "change_rms": 0.5}},
                         "schema": "xyc.metrics/1", "window_s": [0.1, 0.2]}}
    doc = {"schema": sweep.SCHEMA, "complete": True, "base": json.loads(json.dumps(base)),
           "varied": ["control.m3.kx"], "controllers": ["M3"], "cases": ["0"],
           "points": [point, {**point, "index": 1, "status": "unstable", "metrics": None,
                               "coordinates": {"control.m3.kx": 2.0},
                               "parameters": {"control.m3.kx": 2.0}}]}
    return doc, base, ["control.m3.kx"]


@FUZZ
@given(data=st.data())
def test_sweep_files(tmp_path: Path, data: Any) -> None:
    from xy_contour_control.tools import sweep

    doc, base, varied = valid_sweep()
    kind = data.draw(st.sampled_from(["replace", "drop", "deep", "bytes", "as is"]))
    tree = copy.deepcopy(doc)
    paths = paths_of(tree)
    if kind == "replace":
        tree = put(tree, data.draw(st.sampled_from(paths)), data.draw(values))
    elif kind == "drop":
        tree = drop(tree, data.draw(st.sampled_from(paths)))
    elif kind == "deep":
        tree = put(tree, data.draw(st.sampled_from(paths)), _nest(data.draw(
            st.integers(1, 900))))
    try:
        text = json.dumps(tree, allow_nan=True).encode()
    except (RecursionError, ValueError):
        return
    if kind == "bytes":
        at = data.draw(st.integers(0, len(text)))
        text = text[:at] + data.draw(st.binary(min_size=1, max_size=8)) + text[at:]
    path = tmp_path / "s.json"
    path.write_bytes(text)
    start = peak_reset()
    refused_or_loaded(lambda: sweep.read_previous(path, base, varied))
    if kind == "as is":
        assert len(sweep.read_previous(path, base, varied)) == 2
    memory_ok(start)


OPTIONS = ["--duration", "--wait", "--sample", "--seed", "--chunk", "--workers",
           "--connect-timeout", "--limit", "--time-budget", "--generations", "--population",
           "--noise-weight", "--realtime-rate", "--window", "--domain-id", "--set", "--vary",
           "--range", "--controller", "--case", "--fit"]
NUMBERS = st.one_of(st.sampled_from(["nan", "inf", "-inf", "1e308", "-0", "0", "1", "2.5",
                                     "1e9", "-5", "abc", "", " 3 ", "0x10", "1_000"]),
                    st.integers(-10**20, 10**20).map(str),
                    st.floats(allow_nan=True, allow_infinity=True).map(repr))
VERBS = [["sim"], ["sweep", "--json", "x.json"], ["tune", "-o", "t.yaml"], ["graph"],
         ["topic", "list"], ["topic", "echo", "/xy/state"], ["bag", "echo", "b", "/xy/state"],
         ["score", "b"]]


@FUZZ
@given(verb=st.sampled_from(VERBS),
       items=st.lists(st.tuples(st.sampled_from(OPTIONS), NUMBERS), max_size=4))
def test_command_lines(verb: list[str], items: list[tuple[str, str]]) -> None:
    """``xyc``'s parser with its number types: a Namespace, a one-line refusal (argparse's
    exit 2) or a project error; nothing runs."""
    from xy_contour_control.tools.cli import build_parser

    argv = [*verb]
    for option, value in items:
        argv += [option, value] + ([value] if option == "--window" else [])
    try:
        build_parser().parse_args(argv)
    except SystemExit as exc:
        assert exc.code == 2
    except XycError as exc:
        assert exc.exit_code == 3 and "\n" not in str(exc)


@pytest.mark.parametrize("levels, width", [(9, 10), (30, 2), (3, 1000)])
def test_the_bombs_the_harness_makes_are_refused_from_their_size(tmp_path: Path,
                                                                 levels: int,
                                                                 width: int) -> None:
    from xy_contour_control.core.experiment import load_experiment
    from xy_interfaces_py.errors import InputError

    path = tmp_path / "b.yaml"
    path.write_text(bomb(levels, width) + yaml.safe_dump(valid_params()))
    with pytest.raises(InputError, match="alias|nodes"):
        load_experiment(path)


@pytest.mark.slow
@settings(max_examples=8, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                                 HealthCheck.data_too_large])
@given(data=st.data())
def test_params_files_through_the_real_command_line(tmp_path: Path, data: Any) -> None:
    """A few of the mutated params files through ``xyc sim --config`` as a user runs it
    (a short run: the command line's length wins over the file's): exit 0, or one line and
    the exit code of a configuration (2) or input (3) error; never a traceback; a hard
    deadline of 60 s each."""
    import subprocess
    import sys

    try:
        content = data.draw(mutated(valid_params()))
    except RecursionError:
        return
    path = tmp_path / "p.yaml"
    path.write_bytes(content)
    done = subprocess.run(
        [str(Path(sys.executable).parent / "xyc"), "sim", "--config", str(path), "--duration",
         "0.05", "--set", "experiment.window_start_s=0.01"],
        capture_output=True, text=True, timeout=60)
    assert done.returncode in (0, 2, 3), done.stderr
    assert "Traceback" not in done.stderr, done.stderr
    if done.returncode:
        assert len(done.stderr.strip().splitlines()) == 1, done.stderr
