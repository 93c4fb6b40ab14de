"""Mutation run: put one small fault at a time into the code and see whether a test fails.

Run on purpose, not in CI (an hour or more on two cores)::

    .venv/bin/python benchmarks/mutation.py faults              # the named faults (FAULTS)
    .venv/bin/python benchmarks/mutation.py list [--scope S]     # the mutants, counted
    .venv/bin/python benchmarks/mutation.py coverage             # which test runs which line
    .venv/bin/python benchmarks/mutation.py run [--scope S ...] [--workers 2] [--json OUT]

A *mutant* is the source with one token changed (``<`` for ``<=``, ``and`` for ``or``, ``+``
for ``-``, a number plus one, ``not`` dropped, a call statement or a ``raise`` replaced by
``pass``...; :func:`mutants`). Each is written into a scratch copy of ``src/`` and
``tests/`` (the working tree is never touched), and the tests that execute its line run
against it (``PYTHONPATH`` puts the scratch packages before the installed ones; no bytecode
is written, so a mutant of the same size in the same second is never served from a stale
``.pyc``). A failing test *kills* the mutant; a run past its time bound (three times the
tests' own time, plus start-up) kills it too, as a hang; a mutant no test fails *survives*
and is printed with its file, line and change. A survivor that cannot be told apart from the
original by any test (the same behaviour) is *equivalent*: it is listed in
:data:`EQUIVALENT` with the reason, and left out of the kill rate.

Which tests run a line comes from one coverage run of the suite with a context per test
(``coverage``; kept in ``results/mutation/`` with the source digest it was made for, redone
when the source changed). Tests that start processes do not report coverage from inside
those processes: the scopes below hold code the in-process tests run.

Everything runs with ``NUMBA_DISABLE_JIT=1``: the fast engine's kernels are then the very
Python functions, interpreted (the same arithmetic: the compiled kernels are proved bit-equal
to them by ``tests/test_engine.py``). A mutant then reaches both engines at once, no mutant
waits for a compilation, and numba's on-disk cache, which is keyed by each kernel's own file
and not by the kernels it calls, can never serve machine code of another mutant.

``faults`` applies each fault of :data:`FAULTS` (a hand-written change and the tests aimed
at it) the same way and says which test failed.
"""

from __future__ import annotations

import argparse
import ast
import collections
import dataclasses
import fnmatch
import functools
import hashlib
import io
import json
import math
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tokenize
import xml.etree.ElementTree as ElementTree
from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SRC = Path("src")
PACKAGES = ("xy_interfaces_py", "xy_graph", "xy_plant_sim", "xy_contour_control")
RESULTS = ROOT / "results" / "mutation"
#: The tree mutated and tested: the working tree, or the snapshot a run took of it at its start
#: (so that the working tree may change while a run goes on).
TREE = ROOT
CC = "src/xy_contour_control/xy_contour_control/"
PS = "src/xy_plant_sim/xy_plant_sim/"
IF = "src/xy_interfaces_py/xy_interfaces_py/"
GR = "src/xy_graph/xy_graph/"

#: What a scope mutates: file globs, or ``(file, function names)`` for a part of a file.
SCOPES: dict[str, list[str | tuple[str, tuple[str, ...]]]] = {
    "core": [CC + "core/*.py", PS + "core/*.py"],
    "integrity": [IF + "stepping.py", GR + "core/integrity.py", GR + "core/phases.py",
                  GR + "core/watchdog.py",
                  (GR + "ros/node.py", ("take", "_other_run", "_decoded", "placed",
                                        "placed_window", "foreign", "reject", "taking"))],
    "scoring": [CC + "tools/scoring.py"],
    "recover": [CC + "tools/recover.py", CC + "tools/bag_reader.py"],
    "config": [IF + "config.py", IF + "parameters.py", IF + "checks.py"],
}

#: Test files never used to judge a mutant: they start processes whose coverage the run
#: does not see (their in-process lines are covered by the in-process tests too) or take
#: minutes; the named faults may still name them.
SLOW_TESTS = ("tests/test_stops.py", "tests/test_processes.py", "tests/test_faults.py")


@dataclasses.dataclass(frozen=True)
class Mutant:
    """One change: ``text[start:end]`` of ``path`` becomes ``replacement``."""

    path: str
    line: int
    start: int  # offsets into the file's text
    end: int
    original: str
    replacement: str
    source_line: str
    column: int = -1  # of the change in its line (the stripped line), -1 unknown

    @property
    def key(self) -> str:
        """An identity that survives edits elsewhere in the file (for :data:`EQUIVALENT`)."""
        return f"{self.path}: {self.source_line.strip()} | {self.original} -> {self.replacement}"

    @property
    def key_at(self) -> str:
        """:attr:`key` and the column: one of several equal changes on a line."""
        return f"{self.key} @{self.column}"

    def describe(self) -> str:
        return (f"{self.path}:{self.line}:{self.column}: {self.original!r} -> "
                f"{self.replacement!r}   "
                f"({self.source_line.strip()})")


# --- the mutants of a file -------------------------------------------------------------------

COMPARE = {ast.Lt: ("<", "<="), ast.LtE: ("<=", "<"), ast.Gt: (">", ">="),
           ast.GtE: (">=", ">"), ast.Eq: ("==", "!="), ast.NotEq: ("!=", "=="),
           ast.Is: ("is", "is not"), ast.IsNot: ("is not", "is"), ast.In: ("in", "not in"),
           ast.NotIn: ("not in", "in")}
BINARY = {ast.Add: ("+", "-"), ast.Sub: ("-", "+"), ast.Mult: ("*", "/"), ast.Div: ("/", "*"),
          ast.FloorDiv: ("//", "/"), ast.Mod: ("%", "//"), ast.Pow: ("**", "*"),
          ast.BitOr: ("|", "&"), ast.BitAnd: ("&", "|"), ast.LShift: ("<<", ">>"),
          ast.RShift: (">>", "<<"), ast.BitXor: ("^", "|")}
BOOLEAN = {ast.And: ("and", "or"), ast.Or: ("or", "and")}


class _Offsets:
    """Line/column to offsets in a file's text (ast columns are UTF-8 byte offsets)."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.lines = text.splitlines(keepends=True)
        self.starts = [0]
        for line in self.lines:
            self.starts.append(self.starts[-1] + len(line))

    def at(self, line: int, byte_col: int) -> int:
        prefix = self.lines[line - 1].encode("utf-8")[:byte_col].decode("utf-8")
        return self.starts[line - 1] + len(prefix)


def _tokens(text: str, start: int, end: int, offsets: _Offsets) -> Iterator[tuple[str, int, int]]:
    """``(string, start, end)`` of the operator and name tokens in ``text[start:end]``."""
    segment = text[start:end]
    try:
        for tok in tokenize.generate_tokens(io.StringIO(segment).readline):
            if tok.type in (tokenize.OP, tokenize.NAME):
                line_start = sum(len(li) for li in segment.splitlines(keepends=True)[
                    :tok.start[0] - 1])
                a = start + line_start + tok.start[1]
                yield tok.string, a, a + len(tok.string)
    except (tokenize.TokenError, IndentationError):
        return


def _skipped_lines(text: str) -> set[int]:
    """Lines marked ``# no mutate`` (none are, today: equivalents are listed instead)."""
    return {i for i, line in enumerate(text.splitlines(), 1) if "# no mutate" in line}


def mutants(path: str, functions: Sequence[str] | None = None) -> list[Mutant]:
    """Every mutant of the file ``path`` (relative to the repository), or of the functions
    named ``functions`` in it."""
    text = (TREE / path).read_text(encoding="utf-8")
    tree = ast.parse(text)
    off = _Offsets(text)
    skip_lines = _skipped_lines(text)
    out: list[Mutant] = []
    skipped: set[int] = set()  # ids of nodes under a docstring, annotation, f-string...

    def hide(node: ast.AST) -> None:
        for sub in ast.walk(node):
            skipped.add(id(sub))

    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(
                    getattr(body[0], "value", None), ast.Constant):
                hide(body[0])
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for dec in node.decorator_list:
                hide(dec)
            if node.returns is not None:
                hide(node.returns)
            for arg in (*node.args.args, *node.args.kwonlyargs, *node.args.posonlyargs,
                        *(a for a in (node.args.vararg, node.args.kwarg) if a)):
                if arg.annotation is not None:
                    hide(arg.annotation)
        if isinstance(node, ast.AnnAssign):
            hide(node.annotation)
        if isinstance(node, ast.JoinedStr):
            hide(node)
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and \
                node.test.id == "TYPE_CHECKING":
            hide(node)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and \
                node.func.attr in ("debug", "info", "warning", "error") and isinstance(
                    node.func.value, ast.Call):  # self.get_logger().info(...): the log only
            hide(node)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and \
                node.func.id == "print":
            hide(node)
        if isinstance(node, ast.If) and isinstance(node.test, ast.Compare) and isinstance(
                node.test.left, ast.Name) and node.test.left.id == "__name__":
            hide(node)

    if functions is not None:
        wanted: set[int] = set()
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and \
                    node.name in functions:
                for sub in ast.walk(node):
                    wanted.add(id(sub))
        allowed = wanted
    else:
        allowed = None

    def add(node_line: int, a: int, b: int, replacement: str) -> None:
        if node_line in skip_lines:
            return
        line = off.lines[node_line - 1]
        indent = len(line) - len(line.lstrip())
        column = a - off.at(node_line, 0) - indent
        out.append(Mutant(path, node_line, a, b, text[a:b], replacement, line.rstrip("\n"),
                          column))

    def operator_between(left: ast.AST, right: ast.AST, token: str) -> tuple[int, int] | None:
        a = off.at(left.end_lineno, left.end_col_offset)  # type: ignore[arg-type]
        b = off.at(right.lineno, right.col_offset)
        words = token.split()
        found = list(_tokens(text, a, b, off))
        for i in range(len(found) - len(words) + 1):
            if [f[0] for f in found[i:i + len(words)]] == words:
                return found[i][1], found[i + len(words) - 1][2]
        return None

    for node in ast.walk(tree):
        if id(node) in skipped or (allowed is not None and id(node) not in allowed):
            continue
        if isinstance(node, ast.Compare):
            left = node.left
            for op, right in zip(node.ops, node.comparators, strict=True):
                token, new = COMPARE[type(op)]
                span = operator_between(left, right, token)
                if span:
                    add(node.lineno, *span, new)
                left = right
        elif isinstance(node, ast.BinOp) and type(node.op) in BINARY:
            token, new = BINARY[type(node.op)]
            span = operator_between(node.left, node.right, token)
            if span:
                add(node.lineno, *span, new)
        elif isinstance(node, ast.AugAssign) and type(node.op) in BINARY:
            token, new = BINARY[type(node.op)]
            span = operator_between(node.target, node.value, token + "=")
            if span:
                add(node.lineno, *span, new + "=")
        elif isinstance(node, ast.BoolOp):
            token, new = BOOLEAN[type(node.op)]
            for left, right in zip(node.values, node.values[1:], strict=False):
                span = operator_between(left, right, token)
                if span:
                    add(node.lineno, *span, new)
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.Not, ast.USub)):
            a = off.at(node.lineno, node.col_offset)
            b = off.at(node.operand.lineno, node.operand.col_offset)
            add(node.lineno, a, b, "")
        elif isinstance(node, ast.Constant) and not isinstance(node.value, str) and \
                node.lineno == node.end_lineno:
            a = off.at(node.lineno, node.col_offset)
            b = off.at(node.end_lineno, node.end_col_offset)  # type: ignore[arg-type]
            value = node.value
            if value is True or value is False:
                add(node.lineno, a, b, str(not value))
            elif isinstance(value, int):
                add(node.lineno, a, b, str(value + 1))
            elif isinstance(value, float):
                add(node.lineno, a, b, repr(value * 2.0) if value != 0.0 else "1.0")
        elif isinstance(node, (ast.Break, ast.Continue)):
            a = off.at(node.lineno, node.col_offset)
            b = off.at(node.end_lineno, node.end_col_offset)  # type: ignore[arg-type]
            add(node.lineno, a, b, "continue" if isinstance(node, ast.Break) else "break")
        elif isinstance(node, ast.Raise) or (
                isinstance(node, ast.Expr) and isinstance(node.value, ast.Call)
                and id(node.value) not in skipped):
            a = off.at(node.lineno, node.col_offset)
            b = off.at(node.end_lineno, node.end_col_offset)  # type: ignore[arg-type]
            add(node.lineno, a, b, "pass")
    out.sort(key=lambda m: (m.start, m.end, m.replacement))
    return out


def scope_files(scope: str) -> list[tuple[str, tuple[str, ...] | None]]:
    """The files of a scope (relative paths), each with the functions mutated (None: all)."""
    out: list[tuple[str, tuple[str, ...] | None]] = []
    for entry in SCOPES[scope]:
        pattern, functions = (entry, None) if isinstance(entry, str) else entry
        for path in sorted(TREE.glob(pattern)):
            rel = str(path.relative_to(TREE))
            if not path.name.startswith("__"):
                out.append((rel, functions))
    return out


def scope_mutants(scopes: Iterable[str]) -> dict[str, list[Mutant]]:
    return {scope: [m for path, fns in scope_files(scope) for m in mutants(path, fns)]
            for scope in scopes}


# --- the equivalent mutants, each with its reason -----------------------------------------
#: ``Mutant.key -> why no test can tell it from the original``.
EQUIVALENT: dict[str, str] = {}


def _equivalent(path: str, source: str, changes: Iterable[tuple[str, str] | tuple[str, str, int]],
                why: str) -> None:
    """``changes``: ``(original, replacement)`` wherever on the line, or with the column
    (in the stripped line) of one of them."""
    for change in changes:
        at = f" @{change[2]}" if len(change) == 3 else ""  # type: ignore[misc]
        EQUIVALENT[f"{path}: {source} | {change[0]} -> {change[1]}{at}"] = why


#: ``(source line, original, replacement) -> why`` for every file.
EQUIVALENT_ANYWHERE: dict[tuple[str, str, str], str] = {
    ("assert self.run is not None and self._gate is not None", "and", "or"):
        "an assertion for the type checker: where it stands (after `taking`, or once "
        "configured) both are set, so 'or' holds as 'and' does",
    ("@dataclass(frozen=True)", "True", "False"):
        "frozen only refuses assignment to a value's fields, and no code assigns to them "
        "(it builds a new value instead: a run-time gain change makes new gains); the "
        "program behaves the same",
}


def equivalence(mutant: Mutant) -> str | None:
    """Why ``mutant`` is equivalent to the original, if it is."""
    if mutant.column < 0:  # an earlier run's record, without the column: any of the line's
        found = next((why for key, why in EQUIVALENT.items()
                      if key.rsplit(" @", 1)[0] == mutant.key), None)
        if found:
            return found
    return EQUIVALENT.get(mutant.key_at) or EQUIVALENT.get(mutant.key) or EQUIVALENT_ANYWHERE.get(
        (mutant.source_line.strip(), mutant.original, mutant.replacement))


_NONFINITE = ("the sum is a one-operation test for a non-finite input: a NaN or an infinity "
              "among the inputs makes any sum or difference of them non-finite, and with "
              "every input finite both paths give the same outputs (the guard's filter "
              "passes finite values through and records them as good, as the fast path does)")
for _path, _line in ((CC + "core/cascade.py", "check = ref_p + meas_p + comp_v + ref_v + ref_a"),
                     (CC + "core/ladrc.py",
                      "check = ref_p + ref_v + ref_a + meas_p + comp_p + comp_a")):
    _equivalent(_path, _line, [("+", "-")], _NONFINITE)
    _equivalent(_path, "if check - check != 0.0:", [("-", "+"), ("0.0", "1.0")],
                _NONFINITE + "; 'check + check != 0' or '!= 1' only send finite inputs "
                "down the filter's path too")
_equivalent(CC + "core/engine.py", "check = rp + rv + ra + meas + cp + ca", [("+", "-")],
            _NONFINITE)
_equivalent(CC + "core/engine.py", "check = rp + meas + cv + rv + ra", [("+", "-")],
            _NONFINITE)
_equivalent(CC + "core/engine.py",
            "NO_EVENT = (0.0, 0.0, 0.0, math.inf, math.nan, math.inf, 0.0, 0.0)",
            [("0.0", "1.0")], "the row that pads a batch's event table never starts: its "
            "state's start time is infinite, so no field of it is ever read")
_equivalent(CC + "core/engine.py",
            'scalars = np.array([1.0 if config.experiment.controller == "M3" else 0.0,',
            [("1.0", "2.0", 20)], "a flag: read only as zero or not")
_HELD = ("the held tangent is read only while the reference stands still (|v*| = 0), and "
         "every trajectory the loader accepts starts moving (the clover and the circle at "
         "once, a line's speed is > 0): its first value is never read")
_equivalent(CC + "core/engine.py", "coupling[0], coupling[1], scalars[5], scalars[6], "
            "scalars[7], scalars[8],", [("0", "1", 9)], _HELD)
_equivalent(CC + "core/engine.py", "self.coupling[:, 0] = 1.0  # the held tangent before the "
            "first |v*| > 0", [("0", "1", 17), ("1.0", "2.0", 22)], _HELD)
_equivalent(CC + "core/engine.py", "coupling[2] = (head + 1) % delay", [("+", "-", 20)],
            "a ring read before it is written at the same slot gives the value of `delay` "
            "steps before whichever way it turns")
_equivalent(CC + "core/coupling.py", "nonnegative(name, getattr(gains, name))",
            [("nonnegative(name, getattr(gains, name))", "pass")],
            "a CouplingGains refuses a negative gain when it is built (its section's checks), "
            "so the law never gets one")
_equivalent(CC + "core/ladrc.py", 'positive("omega_o", gains.omega_o)',
            [('positive("omega_o", gains.omega_o)', "pass")],
            "the observer's gains are derived in the constructor too "
            "(tuning.leso_gains_discrete), which refuses the same omega_o by the same name")
_ROUTH = CC + "core/routh.py"
_SCALING = ("the frequency scaling s = sigma s' balances the coefficients for the arithmetic "
            "only: any positive sigma leaves every sign of the table, and the rows are "
            "reported rescaled by sigma's powers, the same to rounding")
_equivalent(_ROUTH, "tail = next((abs(v) for v in reversed(c) if v != 0.0), 1.0)",
            [("1.0", "2.0")], _SCALING + " (and this default is never taken: c[0] != 0)")
_equivalent(_ROUTH, "sigma = (tail / abs(c[0])) ** (1.0 / last) if last else 1.0",
            [("/", "*", 14)], _SCALING)
_equivalent(_ROUTH, "if (first[i] > 0) != (first[i - 1] > 0):", [(">", ">=")],
            "no first-column entry is exactly 0: a zero there is replaced by eps, a zero row by "
            "the derivative row, whose first entry is above[0] * power != 0")
_AFTER = ("what the last step applied is read only after a step (the simulator, the plant "
          "node's truth): the value before the first step is never read")
_equivalent(PS + "core/plant.py", "self.load_force_n = (0.0, 0.0)  # load forces applied "
            "during the last step", [("0.0", "1.0")], _AFTER)
_equivalent(PS + "core/plant.py", "self.added_mass_kg = (0.0, 0.0)", [("0.0", "1.0")], _AFTER)
_equivalent(PS + "core/pmlsm.py", "self.force_n = 0.0  # motor force applied during the last "
            "step", [("0.0", "1.0")], _AFTER)
_equivalent(PS + "core/pmlsm.py", "if static > coulomb:", [(">", ">=")],
            "at static == coulomb the Stribeck term adds (static - coulomb) * ... = 0")
_equivalent(PS + "core/pmlsm.py", "if force_cmd > peak:", [(">", ">=")],
            "at equality the clamp sets the value it has")
_equivalent(PS + "core/pmlsm.py", "elif force_cmd < -peak:", [("<", "<=")],
            "at equality the clamp sets the value it has")
_equivalent(PS + "core/pmlsm.py", "1.0 if electrical else 0.0, float(substeps), "
            "params.force_constant_n_per_a,", [("1.0", "2.0")],
            "a flag: read only as == 0.0 or not")
_equivalent(PS + "core/disturbance.py", 'return [[0.0 if e.axis == "x" else 1.0, '
            'float(KINDS.index(e.kind)), e.value, e.start_time_s,', [("1.0", "2.0")],
            "the axis code is read only as == 0.0 (X) or not (Y)")
_equivalent(GR + "core/watchdog.py", "self._progress = 0", [("0", "1")],
            "overwritten at the first tick once stepping (the run's start is unknown until "
            "then), before it is compared")
_CEAM = CC + "core/ceam.py"
_equivalent(_CEAM, "f_w = np.array([kp, track * kd, track, kp, 0, 1.0, 0]) / b0   "
            "# F from inputs", [("0", "1", 43)],
            "the column of the velocity compensation, which M3's coupling vector leaves at 0 "
            "(coupling_vectors: (C_c m, 0, C_c C)): it multiplies 0")
for _col in (35, 50):
    _equivalent(_CEAM, "bm[1] = [cg.kvp * cg.kp / m, 0, 0, 0, cg.kvp / m, 0, 1.0 / m]",
                [("0", "1", _col)], "the column of the position or acceleration "
                "compensation of the cascade, which M2's coupling vector leaves at 0 "
                "(coupling_vectors: (0, C_c C, 0)): it multiplies 0")
for _col in (23, 39, 59, 75):
    _equivalent(_CEAM, 'return {"x": np.array([0, g.cc * g.cx, 0]), "y": np.array([0, '
                'g.cc * g.cy, 0])}', [("0", "1", _col)],
                "the position and acceleration parts of M2's coupling vector meet the "
                "cascade's columns for them, which are 0 (the cascade takes only a velocity "
                "offset)")
_equivalent(_CEAM, "o, k = offset[ax], parts[ax][0].shape[0]", [("0", "1")],
            "A is square and B has A's rows: shape[1] of A and shape[0] of B are shape[0]")
_equivalent(_CEAM, "s = 1e-9", [("1e-9", "2e-09")],
            "the final value at s -> 0 evaluated at s = 1e-9 rad/s or 2e-9: the responses are "
            "smooth there, the value moves by about 1e-9 of itself")
_LIM = CC + "core/limits.py"
_equivalent(_LIM, "FOLLOWING, TRAVEL, SATURATION, CONTOUR = 1, 2, 3, 4", [("4", "5", 50)],
            "the codes are names: any distinct non-zero values below 10 do (5 is distinct)")
_equivalent(_LIM, "return 0, saturated, 0.0, 0.0", [("0.0", "1.0")],
            "the value and the limit of code 0 (within) are never read")
_equivalent(_LIM, "if allowed < min_ferror:", [("<", "<=")],
            "at equality allowed is min_ferror either way")
_equivalent(CC + "core/routh.py", "size = max(abs(v) for v in new) or 1.0",
            [("or", "and"), ("1.0", "2.0")],
            "the derivative row's first entry is above[0] * power with above[0] != 0 (a zero "
            "is replaced by eps before) and power >= 1: its size is never 0 ('or 2.0' never "
            "taken); 'and 1.0' leaves that row unnormalised (entries of at most the degree, "
            "20) and its scale 1: the reported row, entry times scale, is the same to "
            "rounding")
_equivalent(CC + "core/cascade.py", "if error > 0.0:", [(">", ">=")],
            "at error == 0 the integrator adds kvk * dt * 0: nothing")
_equivalent(CC + "core/cascade.py", "if error < 0.0:", [("<", "<=")],
            "at error == 0 the integrator adds kvk * dt * 0: nothing")
_CLASS_DEFAULT = ("the class's own default of an axis field is never read: both axes' "
                  "sections give every field its value (the plant's from AXIS_TABLE, the "
                  "controllers' masses from it too), and nothing builds the class without them")
for _source in (
        'mass_kg: float = _positive(0.0, "moving mass (mover and its load, Table 2)", "kg")',
        'continuous_force_n: float = _positive(0.0, "continuous force (Table 2)", "N")',
        'peak_force_n: float = _positive(0.0, "peak force, the saturation of the force command "',
        'resistance_ohm: float = _positive(0.0, "stator resistance (Table 2)", "ohm")',
        'inductance_h: float = _positive(0.0, "inductance (Table 2)", "H")',
        'emf_constant_v_s_per_m: float = _positive(0.0, "back-EMF constant (Table 2)", "V s/m")',
        'rated_current_a: float = _positive(0.0, "rated current (Table 2)", "A")',
        'pole_pitch_m: float = _positive(0.0, "pole pitch (Table 2)", "m")',
        'force_constant_n_per_a: float = _positive(0.0,'
        ' "force constant; Y: EMF-based value, see "',
        'viscous_n_s_per_m: float = _nonnegative(0.0, "viscous friction coefficient B (assumed)",',
        'coulomb_n: float = _nonnegative(0.0, "Coulomb friction force (assumed)", "N")',
        'static_n: float = _nonnegative(0.0,'
        ' "static (Stribeck peak) friction; = coulomb_n turns "',
        'stribeck_velocity_mps: float = _positive(0.0, "Stribeck velocity", "m/s")',
        'friction_smoothing_mps: float = _positive(0.0,'
        ' "tanh regularisation velocity of Coulomb "',
        'nominal_mass_kg: float = _positive(0.0, "moving mass the controllers assume (M in the "',
):
    _equivalent(IF + "config.py", _source, [("0.0", "1.0")], _CLASS_DEFAULT)
for _source in ("mx: float = 0.0", "my: float = 0.0"):
    _equivalent(IF + "config.py", _source, [("0.0", "1.0")],
                "the APC gains of the base class, which M1's and M2's gains keep: only M3 reads "
                "them (its own section declares them), M1's and M2's laws have no APC")
_equivalent(IF + "parameters.py",
            "close = difflib.get_close_matches(name, self._specs.keys(), n=1)",
            [("1", "2", 62)], "only the best match is read (close[0]), and it is the first of "
            "two as of one")
_equivalent(CC + "tools/scoring.py",
            'law = CouplingLaw("M1", CouplingGains(0.0, 0.0, 0.0))', [("0.0", "1.0")],
            "M1's law compensates nothing: its factors are zero whatever the gains, and the "
            "estimate (4), all the scorer reads of it, holds no gain")

_CRC_CHECKED = ("the chunk's data is checked against its CRC by the reader itself right after "
                "it is decompressed (for every compression, with the same exception), so the "
                "library's own check of it repeats one that has passed")
_equivalent(CC + "tools/bag_reader.py",
            "stream, length = get_chunk_data_stream(chunk, validate_crc=True)",
            [("True", "False")], _CRC_CHECKED)
for _source in ("yield from _as_blocks(breakup_chunk(chunk, validate_crc=True))",
                "out = list(_as_blocks(breakup_chunk(chunk, validate_crc=True)))"):
    _equivalent(CC + "tools/bag_reader.py", _source, [("True", "False")], _CRC_CHECKED)
_equivalent(CC + "tools/bag_reader.py",
            "publish_time=int(record.log_time[i]), sequence=0)", [("0", "1")],
            "no reader of the project reads a message record's sequence (recover writes its "
            "own), so what the bulk path puts there is never seen")

_CONTOUR = CC + "core/contour.py"
_equivalent(_CONTOUR, "for _ in range(64):", [("64", "65")],
            "Newton's method from a seed within a few samples of the foot (the predecessor's "
            "foot, or one of the nearest samples) converges in a handful of iterations and "
            "breaks out at the 1e-6 spacing test: a 65th iteration is never reached")
_equivalent(_CONTOUR, "break", [("break", "continue")],
            "with h <= 0 nothing before the test has changed the state and nothing after it "
            "runs: continuing repeats the same test with the same d and j until the loop ends, "
            "which leaves what breaking leaves")
_equivalent(_CONTOUR, "compiled(nearest_feet, parallel=True)(table.dense, table.spacing_s, "
            "periodic, seeds,", [("True", "False")],
            "the points are independent: run on one core or shared among them, every point's "
            "foot is the same function of the same inputs")
_equivalent(CC + "core/routh.py", "if abs(above[0]) < eps:", [("<", "<=")],
            "an entry equal to eps is replaced by eps: the table is the same; only a note "
            "would differ, for a first-column entry of exactly 1e-9 after scaling")
_SAFE_SIDE = ("the doubtful-point test is sound whichever sample the local search ends at "
              "(a point closer to a sample than half that sample's clearance has its nearest "
              "foot within the sample's exclusion arc), so this change only sends more points "
              "to the global search, or gives it more seeds, and the global search finds the "
              "same foot: the same distances, slower")
_equivalent(_CONTOUR, "GLOBAL_SEEDS = 16", [("16", "17")], _SAFE_SIDE)
_equivalent(_CONTOUR, "n = dense.shape[0]", [("0", "1")], _SAFE_SIDE)
_equivalent(_CONTOUR, "return np.asarray(dist[np.arange(len(at)), first] - 0.5 * step)",
            [("0.5", "1.0"), ("*", "/")], "a lower clearance bound (by half a coarse step "
            "more, or by far more): " + _SAFE_SIDE)
_equivalent(_CONTOUR, "outside = along > exclusion - step", [(">", ">=")],
            "a coarse sample exactly at the shrunk arc's edge counted outside it: the bound "
            "can only drop (one more candidate for the minimum): " + _SAFE_SIDE)
_equivalent(_CONTOUR, "limit = 1024.0 * spacing_s  # a step moves at most this far (20 ms on "
            "the clover)", [("1024.0", "2048.0")],
            "the clamp changes the path of Newton's iteration, not its fixed point; from seeds "
            "within a few samples of the foot no step comes near 1,024 samples, and a seed that "
            "far would need 64 clamped steps to run out, which a doubtful point's global search "
            "then corrects")
_RECENTRE = ("where the Taylor model is re-centred: it changes the sample the model expands "
             "about within 1.5 spacings of the foot, where the model's error is |jerk| (1.5 "
             "spacing)^3 / 6, 3e-15 m on the clover: the distance differs by rounding only")
_equivalent(_CONTOUR, "if abs(d) > 0.75 * spacing_s:  # (not at 0.5: no ping-pong between two "
            "samples)", [(">", ">="), ("0.75", "1.5")], _RECENTRE)
_equivalent(_CONTOUR, "shift = int(math.floor(d / spacing_s + 0.5))", [("0.5", "1.0")], _RECENTRE)
_equivalent(_CONTOUR, "return repeats if repeats else float(np.max(t)) + 1.0", [("1.0", "2.0")],
            "the dense table of a curve that does not repeat runs 1 s (or 2 s) past the last "
            "point's time; a point's foot lies within a step's travel of its own time, so the "
            "table's tail beyond that is never reached")
_equivalent(_CONTOUR, "flat, fx, fy = out.reshape(-1), rows_x.reshape(-1), rows_y.reshape(-1)",
            [("1", "2")], "numpy (2.4.6, pinned) takes any negative size as the one to infer: "
            "reshape(-2) is reshape(-1)")
_equivalent(_CONTOUR, "iterations: int = 6) -> Array:", [("6", "7")],
            "the direct method (the tests' oracle) has converged to rounding after 6 Newton "
            "iterations from its coarse seeds; a 7th moves no foot")
_equivalent(_CONTOUR, "tau = tau - np.clip(step, -1e-2, 1e-2)", [("1e-2", "0.02")],
            "the direct method's seeds are within a coarse grid step of the foot, so no Newton "
            "step comes near the 10 ms clamp, let alone 20 ms")
_equivalent(CC + "core/engine.py", "if not p.scalars[0]:", [("0", "1")],
            "the cascade's 'no previous reading yet' (NaN) and a previous reading of 0 give the "
            "same first velocity when the first reading is 0 m, and it is on every run the "
            "configuration describes: every trajectory starts at the origin, where the plant "
            "starts at rest")
_equivalent(GR + "ros/node.py", "return False", [("False", "True")],
            "after a refused value the caller computes: compute() acts only on a step whose "
            "every input is held, and a refused value adds none, so it finds nothing new to do")
_equivalent(CC + "tools/bag_reader.py",
            "table = np.asarray(messages, dtype=np.int64).reshape(-1, 4)", [("-", ""), ("1", "2")],
            "_block is called for one message outside a chunk at a time: one row, which "
            "reshape(1, 4) and numpy's reshape(-2, 4) give alike")
_equivalent(CC + "tools/bag_reader.py",
            'raise struct.error("a message index runs past the end of the file")',
            [('raise struct.error("a message index runs past the end of the file")', "pass")],
            "a message index cut by the end of the file: without the raise the next record's "
            "read meets the end instead, and the reading ends the same way (truncated, 'the "
            "file ends early')")
_PERIOD_NS = "if not (ns > 0 and abs(ns - self.period_s * 1e9) < 1e-3):"
_equivalent(IF + "config.py", _PERIOD_NS, [(">", ">=", 11)],
            "ns is 0 only for a period below 0.5 ns, which the period's own bound (at least "
            "1e-6 s) refuses before this check runs")
_equivalent(IF + "config.py", _PERIOD_NS, [("<", "<=", 49)],
            "the bound is a tolerance for the product's rounding (below 1e-6 ns for periods up "
            "to the 0.01 s maximum); only a period whose product lies exactly 1e-3 ns off a "
            "whole number, to the last bit, would be accepted instead of refused")


# --- the named faults ------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Fault:
    """A hand-written fault: ``old`` (unique in ``path``) becomes ``new``; ``tests`` are the
    tests aimed at it."""

    name: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]


FAULTS: list[Fault] = [
    Fault("look-ahead bound one step wider", IF + "stepping.py",
          "step > self.next_step + ahead:", "step > self.next_step + ahead + 1:",
          ("tests/test_contract.py",)),
    Fault("following-error limit doubled", CC + "core/limits.py",
          "if abs(error) > allowed:", "if abs(error) > 2.0 * allowed:",
          ("tests/test_limits.py",)),
    Fault("contour limit one-sided", CC + "core/limits.py",
          "return eps - eps == 0.0 and abs(eps) > limit",
          "return eps - eps == 0.0 and eps > limit", ("tests/test_limits.py",)),
    Fault("min and max following error swapped in the fast engine", CC + "core/engine.py",
          "scalars[11], scalars[12], scalars[13],", "scalars[12], scalars[11], scalars[13],",
          ("tests/test_limits.py",)),
    Fault("no run-end marker scores complete", CC + "tools/scoring.py",
          '        findings[Finding.NO_MARKER] = "no run-end marker"\n'
          "        reasons.append(findings[Finding.NO_MARKER])", "        pass",
          ("tests/test_bags.py::test_every_status_and_reason_of_the_scorer",)),
    Fault("rejected messages not reported", CC + "tools/scoring.py",
          'for counts, what in ((rebuilt.rejected, "unusable message(s)"),',
          'for counts, what in (({}, "unusable message(s)"),',
          ("tests/test_bags.py::test_every_status_and_reason_of_the_scorer",)),
    Fault("the last messages before the damage dropped", CC + "tools/recover.py",
          "    problem = reading.problem or", "    kept = kept[:-100]\n"
          "    problem = reading.problem or",
          ("tests/test_bags.py::test_recover_makes_a_complete_bag_of_a_cut_one",)),
    Fault("omega_o T accepted up to 1.5", IF + "config.py",
          "if not (omega_o * period <= MAX_OBSERVER_BANDWIDTH_PERIOD):",
          "if not (omega_o * period <= 1.5 * MAX_OBSERVER_BANDWIDTH_PERIOD):",
          ("tests/test_config.py",)),
    Fault("real-time command age always 0", PS + "ros/plant_node.py",
          "contract.Applied((jx, jy), (fx, fy)", "contract.Applied((k, k), (fx, fy)",
          ("tests/test_realtime.py",)),
    Fault("another run's message accepted once stepping", GR + "ros/node.py",
          "        if run != self.run_id:\n            self._other_run(topic, run)",
          "        if run != self.run_id and not self.run.stepping:\n"
          "            self._other_run(topic, run)", ("tests/test_integrity.py",)),
    Fault("the read-only flag dropped", GR + "ros/parameters.py",
          "read_only=spec.name not in RUNTIME_WRITABLE,", "read_only=False,",
          ("tests/test_parameters.py",)),
    Fault("an in-use domain read as free (its last port)", GR + "core/domains.py",
          "return any(p in bound for p in ports_of(domain))",
          "return any(p in bound for p in ports_of(domain)[:-1])",
          ("tests/test_domains.py",)),
    Fault("the tuner writes its starting gains", CC + "tools/tune.py",
          "if not (best <= start):", "if True:", ("tests/test_tune.py",)),
]


# --- running tests against a scratch copy ------------------------------------------------


class Scratch:
    """A copy of ``src/`` and ``tests/`` in a temporary folder, with the environment that
    makes Python import it (and no bytecode)."""

    def __init__(self, label: str) -> None:
        self.root = Path(tempfile.mkdtemp(prefix=f"xyc-mutation-{label}-"))
        ignore = shutil.ignore_patterns("__pycache__", "build", "*.egg-info", ".hypothesis")
        shutil.copytree(TREE / "src", self.root / "src", ignore=ignore)
        shutil.copytree(TREE / "tests", self.root / "tests", ignore=ignore)
        shutil.copy(TREE / "pyproject.toml", self.root / "pyproject.toml")
        self.env = dict(os.environ)
        self.env.update(
            PYTHONPATH=os.pathsep.join(str(self.root / SRC / p) for p in PACKAGES),
            PYTHONDONTWRITEBYTECODE="1", NUMBA_DISABLE_JIT="1",
            ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", HOME=str(self.root),
            ROS_LOG_DIR=str(self.root / "ros_log"), MPLBACKEND="Agg")
        self.env.pop("ROS_DOMAIN_ID", None)

    def write(self, path: str, text: str) -> None:
        (self.root / path).write_text(text, encoding="utf-8")

    def pytest(self, tests: Sequence[str], timeout_s: float, extra: Sequence[str] = (),
               first: bool = True) -> tuple[str, str]:
        """``("passed" | "failed" | "timeout", the last lines)`` of pytest on ``tests``
        (stopping at the first failure if ``first``)."""
        cmd = [sys.executable, "-m", "pytest", *(["-x"] if first else []), "-q", "-p",
               "no:cacheprovider", *extra, *tests]
        proc = subprocess.Popen(cmd, cwd=self.root, env=self.env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True, start_new_session=True)
        try:
            out, _ = proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, _ = proc.communicate()
            return "timeout", (out or "")[-4000:]
        return ("passed" if proc.returncode == 0 else "failed"), out[-20000:]

    def remove(self) -> None:
        shutil.rmtree(self.root, ignore_errors=True)


def _digest(paths: Iterable[Path]) -> str:
    digest = hashlib.sha256()
    for path in paths:
        digest.update(str(path.relative_to(TREE)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


@dataclasses.dataclass
class CoverageMap:
    """Which tests ran each line (``"path:line" -> test ids``), the lines run only when a
    module was imported (by every test that uses it: module-level definitions), each test's
    time and whether it passed on the unmutated code (with the JIT off)."""

    lines: dict[str, list[str]]
    seconds: dict[str, float]
    passed: dict[str, bool]
    imported: set[str] = dataclasses.field(default_factory=set)
    _reach: dict[str, dict[str, int]] = dataclasses.field(default_factory=dict)

    def tests_for(self, mutant: Mutant) -> list[str]:
        key = f"{mutant.path}:{mutant.line}"
        found = self.lines.get(key)
        if mutant.line in _import_time_lines(mutant.path) or (
                found is None and key in self.imported):
            # every test that runs the module: the line ran when the module was imported,
            # inside whichever test imported it first (or in none)
            prefix = f"{mutant.path}:"
            found = [t for k, tests in self.lines.items() if k.startswith(prefix)
                     for t in tests]
            # and the module's own tests that read only what its import made (a table of
            # its declarations, compared with an agreed copy, runs none of its lines)
            own = f"tests/test_{Path(mutant.path).stem}.py::"
            found += [t for t in self.passed if t.startswith(own)]
        tests = [t for t in found or [] if self.passed.get(t, False)
                 and not t.startswith(SLOW_TESTS)]
        # the module's own test file first (``test_<module>.py``: a line run at import is
        # reached by every test, and only its own say what its values must be), then the
        # cheapest per line of the mutated file: a test that runs most of the file before
        # the many that pass through one line of it (every configuration load runs the
        # stability gate)
        reach = self.reach(mutant.path)
        own = f"tests/test_{Path(mutant.path).stem}.py::"  # (its own test file first)
        return sorted(set(tests), key=lambda t: (
            not t.startswith(own), (self.seconds.get(t, 0.0) + 0.01) / reach.get(t, 1), t))

    def reach(self, path: str) -> dict[str, int]:
        """How many lines of ``path`` each test runs."""
        if path not in self._reach:
            counts: dict[str, int] = {}
            prefix = f"{path}:"
            for key, tests in self.lines.items():
                if key.startswith(prefix):
                    for test in tests:
                        counts[test] = counts.get(test, 0) + 1
            self._reach[path] = counts
        return self._reach[path]


@functools.cache
def _import_time_lines(path: str) -> frozenset[int]:
    """The lines of ``path`` that run when it is imported: its top-level statements and
    those of its classes' bodies, but not what is inside a function."""
    tree = ast.parse((TREE / path).read_text(encoding="utf-8"))
    found: set[int] = set()

    def walk(body: list[ast.stmt]) -> None:
        for node in body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for dec in node.decorator_list:
                    found.update(range(dec.lineno, (dec.end_lineno or dec.lineno) + 1))
                for default in (*node.args.defaults, *node.args.kw_defaults):
                    if default is not None:
                        found.update(range(default.lineno, (default.end_lineno or 0) + 1))
                continue
            if isinstance(node, ast.ClassDef):
                for dec in node.decorator_list:
                    found.update(range(dec.lineno, (dec.end_lineno or dec.lineno) + 1))
                walk(node.body)
                continue
            found.update(range(node.lineno, (node.end_lineno or node.lineno) + 1))

    walk(tree.body)
    return frozenset(found)


def _cover_file(scratch: Scratch, test_file: str, out: Path) -> dict[str, Any]:
    """One test file under coverage, a context per test: its lines, times and results."""
    name = Path(test_file).stem
    junit, data = scratch.root / f"{name}.junit.xml", scratch.root / f"{name}.coverage"
    rc = scratch.root / f"{name}.coveragerc"
    rc.write_text(f"[run]\ndata_file = {data}\nsource = {scratch.root / 'src'}\n")
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
           f"--basetemp={scratch.root / ('tmp_' + name)}", f"--cov={scratch.root / 'src'}",
           f"--cov-config={rc}", "--cov-context=test", "--cov-report=", f"--junitxml={junit}",
           test_file]
    started = time.monotonic()
    done = subprocess.run(cmd, cwd=scratch.root, env=scratch.env, capture_output=True,
                          text=True, check=False)
    import coverage

    lines: dict[str, set[str]] = {}
    imported: set[str] = set()
    sources: dict[str, str] = {}
    prefix = str(scratch.root) + os.sep
    if data.exists():
        cdata = coverage.CoverageData(basename=str(data))
        cdata.read()
        for file in cdata.measured_files():
            rel = file[len(prefix):] if file.startswith(prefix) else file
            if os.path.isfile(file):
                sources[rel] = _digest_file(Path(file))
            for line, contexts in (cdata.contexts_by_lineno(file) or {}).items():
                for ctx in contexts:
                    test = ctx.rsplit("|", 1)[0]
                    if test:
                        lines.setdefault(f"{rel}:{line}", set()).add(test)
                    else:
                        imported.add(f"{rel}:{line}")
    seconds: dict[str, float] = {}
    passed: dict[str, bool] = {}
    if junit.exists():
        for case in ElementTree.parse(junit).getroot().iter("testcase"):
            file = case.get("classname", "").replace(".", "/") + ".py"
            test = f"{file}::{case.get('name')}"
            seconds[test] = float(case.get("time", "0"))
            passed[test] = not any(child.tag in ("failure", "error", "skipped")
                                   for child in case)
    doc: dict[str, Any] = {"lines": {k: sorted(v) for k, v in lines.items()},
                              "imported": sorted(imported), "seconds": seconds,
                              "passed": passed, "sources": sources}
    failing = sorted(t for t, ok in passed.items() if not ok)
    print(f"coverage: {test_file}: {len(passed)} tests in {time.monotonic() - started:.0f} s"
          + (f", not passing with the JIT off: {', '.join(failing)}" if failing else "")
          + ("" if junit.exists() else f" (pytest failed: {done.stdout[-500:]})"),
          file=sys.stderr)
    out.write_text(json.dumps(doc))
    return doc


def _digest_file(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def _still_valid(doc: dict[str, Any]) -> bool:
    """Whether a test file's coverage still holds: every source file it ran is unchanged."""
    for rel, digest in doc.get("sources", {}).items():
        path = TREE / rel
        if not path.is_file() or _digest_file(path) != digest:
            return False
    return "sources" in doc


def build_coverage(workers: int) -> CoverageMap:
    """The coverage map, one test file at a time (but :data:`SLOW_TESTS`), ``workers`` at
    once; each file's part is kept under ``results/mutation/coverage/`` and redone only when
    that file, the tests' shared files or a source file it ran changed."""
    folder = RESULTS / "coverage"
    folder.mkdir(parents=True, exist_ok=True)
    shared = _digest([TREE / "tests" / "conftest.py",
                      *sorted((TREE / "tests" / "tools").glob("*.py")),
                      *sorted(p for p in (TREE / "tests" / "fixtures").rglob("*")
                              if p.is_file())])
    files = [str(p.relative_to(TREE)) for p in sorted((TREE / "tests").glob("test_*.py"))
             if not str(p.relative_to(TREE)).startswith(SLOW_TESTS)]
    keys = {f: _digest([TREE / f]) + shared for f in files}
    parts: dict[str, dict[str, Any]] = {}
    todo = []
    for f in files:
        cached = folder / f"{Path(f).stem}.json"
        key = folder / f"{Path(f).stem}.key"
        if cached.exists() and key.exists() and key.read_text() == keys[f]:
            doc = json.loads(cached.read_text())
            if _still_valid(doc):
                parts[f] = doc
                continue
        todo.append(f)
    if todo:
        print(f"coverage: {len(todo)} of {len(files)} test files to run under coverage "
              "(a context per test, the JIT off)", file=sys.stderr)
        scratch = Scratch("coverage")
        try:
            def run(f: str) -> tuple[str, dict[str, Any]]:
                doc = _cover_file(scratch, f, folder / f"{Path(f).stem}.json")
                (folder / f"{Path(f).stem}.key").write_text(keys[f])
                return f, doc

            with ThreadPoolExecutor(workers) as pool:
                parts.update(pool.map(run, todo))
        finally:
            scratch.remove()
    merged = CoverageMap({}, {}, {})
    for doc in parts.values():
        for line, tests in doc["lines"].items():
            merged.lines.setdefault(line, []).extend(tests)
        merged.imported.update(doc.get("imported", []))
        merged.seconds.update(doc["seconds"])
        merged.passed.update(doc["passed"])
    merged.imported -= set(merged.lines)
    return merged


# --- running mutants -------------------------------------------------------------------------

STARTUP_S = 30.0


@dataclasses.dataclass
class Result:
    mutant: Mutant
    outcome: str  # killed, timeout, survived, uncovered, equivalent
    tests: int
    detail: str = ""


def run_mutants(batch: Sequence[Mutant], cover: CoverageMap, workers: int,
                log: Path | None = None, budget_s: float = math.inf) -> list[Result]:
    """Every mutant of ``batch`` against the tests that run its line, the cheapest per line of
    the file they run first (:meth:`CoverageMap.tests_for`), up
    to ``budget_s`` of their own time (a mutant that passes them but not all of its covering
    tests is *unjudged*), ``workers`` scratch copies at a time."""
    scratches = [Scratch(f"w{i}") for i in range(workers)]
    free = list(range(workers))
    originals: dict[str, str] = {}
    results: list[Result] = []
    started = time.monotonic()
    done = [0]

    def one(mutant: Mutant) -> Result:
        covering = cover.tests_for(mutant)
        if not covering:
            return Result(mutant, "uncovered", 0)
        tests, spent = [], 0.0
        for test in covering:  # in that order, as many as the budget takes
            if tests and spent + cover.seconds.get(test, 1.0) > budget_s:
                continue
            tests.append(test)
            spent += cover.seconds.get(test, 1.0)
        worker = free.pop()
        scratch = scratches[worker]
        try:
            text = originals.setdefault(mutant.path, (TREE / mutant.path).read_text("utf-8"))
            scratch.write(mutant.path, text[:mutant.start] + mutant.replacement
                          + text[mutant.end:])
            bound = STARTUP_S + 3.0 * sum(cover.seconds.get(t, 1.0) for t in tests)
            outcome, out = scratch.pytest(tests, bound)
            scratch.write(mutant.path, text)
        finally:
            free.append(worker)
        verdict = {"failed": "killed", "timeout": "timeout", "passed": "survived"}[outcome]
        if verdict == "survived" and len(tests) < len(covering):
            verdict = "unjudged"  # passed the tests within the budget; the rest not run
        if verdict in ("survived", "unjudged") and equivalence(mutant):
            verdict = "equivalent"
        last = out.strip().splitlines()[-1] if out.strip() else ""
        return Result(mutant, verdict, len(tests), f"{last} ({len(tests)} of "
                      f"{len(covering)} covering tests)")

    try:
        with ThreadPoolExecutor(workers) as pool:
            for result in pool.map(one, batch):
                results.append(result)
                done[0] += 1
                if log is not None:
                    with log.open("a") as stream:
                        stream.write(json.dumps(_result_doc(result)) + "\n")
                if result.outcome in ("survived", "unjudged"):
                    print(f"  {result.outcome}: {result.mutant.describe()}", file=sys.stderr)
                if done[0] % 20 == 0 or done[0] == len(batch):
                    elapsed = time.monotonic() - started
                    print(f"mutation: {done[0]}/{len(batch)} mutants, {elapsed / 60:.1f} min",
                          file=sys.stderr)
    finally:
        for scratch in scratches:
            scratch.remove()
    return results


def _result_doc(result: Result) -> dict[str, object]:
    m = result.mutant
    return {"path": m.path, "line": m.line, "original": m.original,
            "replacement": m.replacement, "source": m.source_line.strip(),
            "column": m.column, "outcome": result.outcome, "tests": result.tests,
            "detail": result.detail,
            "file_sha256": _digest_file(TREE / m.path)}


def summarise(by_scope: dict[str, list[Result]]) -> str:
    kinds = ("killed", "timeout", "survived", "unjudged", "uncovered", "equivalent")
    lines = [f"{'scope':10} {'mutants':>8} " + " ".join(f"{k:>10}" for k in kinds)
             + f" {'kill rate':>10}"]
    for scope, results in by_scope.items():
        count = {k: sum(r.outcome == k for r in results) for k in kinds}
        judged = len(results) - count["equivalent"]
        rate = (count["killed"] + count["timeout"]) / judged if judged else 1.0
        lines.append(f"{scope:10} {len(results):8} " + " ".join(f"{count[k]:10}" for k in kinds)
                     + f" {rate:10.1%}")
    lines.append("kill rate: (killed + timeout) / (mutants - equivalent); a survivor passed "
                 "every test that runs its line, an unjudged one the fastest within the budget")
    for scope, results in by_scope.items():
        left = [r for r in results if r.outcome in ("survived", "unjudged", "uncovered")]
        if left:
            lines.append(f"\n{scope}: survivors ({len(left)})")
            lines.extend(f"  {r.outcome:9} {r.mutant.describe()}" for r in left)
    return "\n".join(lines)


# --- the command line ------------------------------------------------------------------------

def cmd_list(args: argparse.Namespace) -> int:
    for scope, found in scope_mutants(args.scope or list(SCOPES)).items():
        print(f"{scope}: {len(found)} mutants")
        if args.verbose:
            for m in found:
                print("  " + m.describe())
    return 0


def snapshot() -> Scratch:
    """Take a copy of the working tree and mutate and test that copy from now on."""
    global TREE
    copy = Scratch("snapshot")
    TREE = copy.root
    return copy


def cmd_coverage(args: argparse.Namespace) -> int:
    frozen = snapshot()
    try:
        cover = build_coverage(args.workers)
    finally:
        frozen.remove()
    print(f"coverage map: {len(cover.lines)} lines, {len(cover.seconds)} tests "
          f"({sum(not p for p in cover.passed.values())} not passing with the JIT off)")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    frozen = snapshot()
    try:
        return _run(args, build_coverage(args.workers))
    finally:
        frozen.remove()


def _run(args: argparse.Namespace, cover: CoverageMap) -> int:
    by_scope: dict[str, list[Result]] = {}
    log = RESULTS / "mutants.jsonl"
    RESULTS.mkdir(parents=True, exist_ok=True)
    log.write_text("")
    again: collections.Counter[tuple[str, int, str, str, str]] | None = None
    if args.rerun:
        text = Path(args.rerun).read_text()
        docs = ([json.loads(line) for line in text.splitlines() if line.strip()]
                if args.rerun.endswith(".jsonl") else
                [r for results in json.loads(text).values() for r in results])
        again = collections.Counter(
            (r["path"], r["line"], r["source"], r["original"], r["replacement"]) for r in docs
            if r["outcome"] in ("survived", "unjudged", "uncovered"))
    for scope, found in scope_mutants(args.scope or list(SCOPES)).items():
        if args.path:
            found = [m for m in found if any(fnmatch.fnmatch(m.path, p) for p in args.path)]
        if again is not None:  # as many of each line's change as the earlier run left
            left = collections.Counter(again)
            chosen = []
            for m in found:
                key = (m.path, m.line, m.source_line.strip(), m.original, m.replacement)
                if left[key] > 0 and not equivalence(m):
                    left[key] -= 1
                    chosen.append(m)
            found = chosen
        if args.sample and args.sample < len(found):
            print(f"mutation: {scope}: a sample of {args.sample} of its {len(found)} mutants "
                  f"(seed {args.seed})", file=sys.stderr)
            found = sorted(random.Random(args.seed).sample(found, args.sample),
                           key=lambda m: (m.path, m.start, m.replacement))
        print(f"mutation: {scope}: {len(found)} mutants", file=sys.stderr)
        by_scope[scope] = run_mutants(found, cover, args.workers, log, args.budget)
    report = summarise(by_scope)
    print(report)
    if args.json:
        Path(args.json).write_text(json.dumps(
            {scope: [_result_doc(r) for r in results] for scope, results in by_scope.items()},
            indent=1))
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    """The summary of one run's ``--json`` file and of the reruns after it: a rerun's
    verdicts replace the earlier ones of the mutants it ran; the equivalent mutants are
    judged again from :data:`EQUIVALENT` as it is now."""
    merged: dict[str, dict[tuple[Any, ...], list[dict[str, Any]]]] = {}
    for name in args.json:
        for scope, docs in json.loads(Path(name).read_text()).items():
            earlier = merged.setdefault(scope, {})
            later: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
            for doc in docs:
                key = (doc["path"], doc["line"], doc["source"], doc["original"],
                       doc["replacement"])
                later.setdefault(key, []).append(doc)
            for key, new in later.items():
                if key not in earlier:
                    earlier[key] = new
                    continue
                # one for one, in order: the rerun ran as many of each line's change as the
                # run left (fewer: the equivalent ones it skipped keep their verdict)
                old = earlier[key]
                replaced = [d for d in old if d["outcome"] in ("killed", "timeout")]
                rest = [d for d in old if d["outcome"] not in ("killed", "timeout")]
                earlier[key] = replaced + new[:len(rest)] + rest[len(new):]
    by_scope: dict[str, list[Result]] = {}
    for scope, groups in merged.items():
        results = by_scope.setdefault(scope, [])
        for docs in groups.values():
            for doc in docs:
                mutant = Mutant(doc["path"], doc["line"], 0, 0, doc["original"],
                                doc["replacement"], doc["source"], doc.get("column", -1))
                outcome = doc["outcome"]
                if outcome in ("survived", "unjudged", "uncovered") and equivalence(mutant):
                    outcome = "equivalent"
                results.append(Result(mutant, outcome, doc["tests"], doc["detail"]))
        results.sort(key=lambda r: (r.mutant.path, r.mutant.line))
    print(summarise(by_scope))
    if args.why:
        for scope, results in by_scope.items():
            same = [r for r in results if r.outcome == "equivalent"]
            if same:
                print(f"\n{scope}: equivalent ({len(same)})")
                for r in same:
                    print(f"  {r.mutant.describe()}\n      {equivalence(r.mutant)}")
    return 0


def cmd_faults(args: argparse.Namespace) -> int:
    scratch = Scratch("faults")
    failures = 0
    try:
        for fault in FAULTS:
            if args.name and fault.name not in args.name:
                continue
            text = (TREE / fault.path).read_text("utf-8")
            if text.count(fault.old) != 1:
                print(f"{fault.name}: the text to change is not once in {fault.path}")
                failures += 1
                continue
            scratch.write(fault.path, text.replace(fault.old, fault.new))
            outcome, out = scratch.pytest(list(fault.tests), 900.0, first=False)
            scratch.write(fault.path, text)
            failed = [line.split(" ", 1)[1].split(" - ")[0] for line in out.splitlines()
                      if line.startswith("FAILED ")]
            caught = outcome != "passed"
            failures += not caught
            print(f"{'caught' if caught else 'MISSED'}: {fault.name}: "
                  f"{', '.join(failed) or outcome}")
    finally:
        scratch.remove()
    return 1 if failures else 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="verb", required=True)
    p = sub.add_parser("list", help="count (and with -v list) the mutants")
    p.add_argument("--scope", action="append", choices=list(SCOPES))
    p.add_argument("-v", "--verbose", action="store_true")
    p.set_defaults(run=cmd_list)
    p = sub.add_parser("coverage", help="which test runs which line (cached)")
    p.add_argument("--workers", type=int, default=2)
    p.set_defaults(run=cmd_coverage)
    p = sub.add_parser("run", help="run the mutants")
    p.add_argument("--scope", action="append", choices=list(SCOPES))
    p.add_argument("--path", action="append", help="only files matching this glob")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--json", help="every mutant's outcome, as JSON")
    p.add_argument("--rerun", metavar="JSON", help="only the survivors (and unjudged and "
                   "uncovered) of an earlier run's --json file or mutants.jsonl log")
    p.add_argument("--budget", type=float, default=math.inf, metavar="S",
                   help="the covering tests' own time a mutant gets at most (the cheapest per "
                   "line of the mutated file first; default: all of them)")
    p.add_argument("--sample", type=int, metavar="N", help="a seeded random sample of N of "
                   "each scope's mutants (its kill rate estimates the scope's)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(run=cmd_run)
    p = sub.add_parser("report", help="the summary of a run's --json file and its reruns")
    p.add_argument("json", nargs="+", help="the run's file first, then each rerun's")
    p.add_argument("--why", action="store_true", help="each equivalent mutant's reason")
    p.set_defaults(run=cmd_report)
    p = sub.add_parser("faults", help="the named faults, one at a time")
    p.add_argument("name", nargs="*")
    p.set_defaults(run=cmd_faults)
    args = parser.parse_args(argv)
    return int(args.run(args))


if __name__ == "__main__":
    sys.exit(main())
