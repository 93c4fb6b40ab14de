"""Reading what a user names, bounded in time and memory (no rclpy, no numpy).

Every file the project reads on a user's word (a params file, a sweep file, a tuned-gain
file, a bag's ``metadata.yaml``) goes through :func:`read_text`, and every YAML text (those
files, ``--set`` and ``-p`` values, a bag's ``/xy/config``) through :func:`load_yaml`:

* **regular files only**: a FIFO, a device, a socket or a directory is refused before it is
  opened for reading (and the file is opened non-blocking, so that one swapped in between
  cannot block the reader either);
* **a size limit** per kind of file, named in the error (:data:`PARAMS_LIMIT_BYTES` for
  params files: a full one of this project is about 15 kB);
* **UTF-8** or refused;
* **YAML within budgets**: at most :data:`MAX_DEPTH` levels of nesting, at most
  :data:`MAX_ALIASES` aliases and :data:`MAX_NODES` nodes once every alias is expanded (an
  "alias bomb" of nine levels of ten anchors is a billion nodes: refused from its few hundred
  bytes), checked on the parser's event stream before anything is built; parsed with libyaml
  where PyYAML has it (about five times faster than the pure-Python parser).

A refusal is an :class:`~xy_interfaces_py.errors.InputError` (exit 3) naming the file (or
what the text was) and the limit.
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path
from typing import Any

import yaml

from .errors import InputError

#: The most a params file (or a tuned-gain file, a bag's metadata) may hold [bytes]
PARAMS_LIMIT_BYTES = 1 << 20
#: The most a YAML text given on a command line or in a message may hold [bytes]
TEXT_LIMIT_BYTES = 1 << 20
#: The deepest nesting of mappings and sequences a YAML document may have
MAX_DEPTH = 32
#: The most aliases (``*name``) a YAML document may use
MAX_ALIASES = 64
#: The most nodes a YAML document may have once its aliases are expanded
MAX_NODES = 200_000

_KINDS = {
    stat.S_IFIFO: "a FIFO", stat.S_IFCHR: "a character device", stat.S_IFBLK: "a block device",
    stat.S_IFSOCK: "a socket", stat.S_IFDIR: "a directory",
}


def _kind(mode: int) -> str:
    return _KINDS.get(stat.S_IFMT(mode), "not a regular file")


def _megabytes(n: int) -> str:
    """A size for a reader: bytes, kB or MB."""
    if n < 10_000:
        return f"{n:,} bytes"
    return f"{n / 1e3:.3g} kB" if n < 1_000_000 else f"{n / 1e6:.3g} MB"


def read_bytes(path: str | Path, what: str, limit_bytes: int) -> bytes:
    """The bytes of the regular file ``path`` (``what`` it is, for the errors: "params
    file"), at most ``limit_bytes``; InputError for anything else."""
    path = Path(path)
    try:
        before = os.stat(path)
    except OSError as exc:
        raise InputError(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(before.st_mode):
        raise InputError(f"{what} {path} is {_kind(before.st_mode)}, not a regular file")
    if before.st_size > limit_bytes:
        raise InputError(f"{what} {path} holds {_megabytes(before.st_size)}, more than the "
                         f"{_megabytes(limit_bytes)} a {what} may hold")
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise InputError(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    try:
        now = os.fstat(fd)
        if not stat.S_ISREG(now.st_mode):  # (swapped for something else since the stat)
            raise InputError(f"{what} {path} is {_kind(now.st_mode)}, not a regular file")
        chunks = []
        size = 0
        while True:
            chunk = os.read(fd, min(1 << 16, limit_bytes + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
            if size > limit_bytes:  # (it grew since the stat)
                raise InputError(f"{what} {path} holds more than the "
                                 f"{_megabytes(limit_bytes)} a {what} may hold")
    except OSError as exc:
        raise InputError(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    return b"".join(chunks)


def read_text(path: str | Path, what: str, limit_bytes: int = PARAMS_LIMIT_BYTES) -> str:
    """:func:`read_bytes` decoded as UTF-8 (InputError if it is not)."""
    data = read_bytes(path, what, limit_bytes)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{what} {path} is not UTF-8 text (a binary file?): byte "
                         f"{exc.start}") from None


_BASE: type[Any] = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _Loader(_BASE):
    """YAML as ROS 2 reads a params file: every number a number, ``1e-6`` and ``1.0e12``
    included (YAML 1.1, PyYAML's dialect, reads those as text; YAML 1.2 and rcl do not)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^[-+]?(?:[0-9][0-9_]*\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                   |[0-9][0-9_]*[eE][-+]?[0-9]+
                   |\.[0-9_]+(?:[eE][-+]?[0-9]+)?)$""", re.X),
    list("-+0123456789."))

_OPEN = (yaml.MappingStartEvent, yaml.SequenceStartEvent)
_CLOSE = (yaml.MappingEndEvent, yaml.SequenceEndEvent)


def check_yaml(text: str, what: str) -> None:
    """Refuse (InputError) a YAML text beyond the budgets (see the module docstring), from
    its event stream: nothing is built. Syntax errors are left to the parse."""
    depth = aliases = 0
    # every anchor's expanded size, so that an alias costs what it stands for
    sizes: dict[str, int] = {}
    open_: list[tuple[str | None, int]] = []  # (anchor, nodes so far) of each open node
    total = 0
    for event in yaml.parse(text, Loader=_Loader):
        if isinstance(event, _OPEN):
            depth += 1
            if depth > MAX_DEPTH:
                raise InputError(f"{what} nests deeper than {MAX_DEPTH} levels")
            open_.append((event.anchor, total))
            total += 1
        elif isinstance(event, _CLOSE):
            depth -= 1
            anchor, start = open_.pop()
            if anchor is not None:
                sizes[anchor] = total - start
        elif isinstance(event, yaml.ScalarEvent):
            total += 1
            if event.anchor is not None:
                sizes[event.anchor] = 1
        elif isinstance(event, yaml.AliasEvent):
            aliases += 1
            if aliases > MAX_ALIASES:
                raise InputError(f"{what} uses more than {MAX_ALIASES} YAML aliases")
            total += sizes.get(event.anchor or "", 1)
        if total > MAX_NODES:
            raise InputError(f"{what} holds more than {MAX_NODES:,} YAML nodes once its "
                             "aliases are expanded")


def load_yaml(text: str, what: str = "YAML text", limit_bytes: int = TEXT_LIMIT_BYTES) -> Any:
    """Parse YAML text the way ROS 2 does (see :class:`_Loader`), within the budgets:
    InputError beyond them (``what`` the text is, for the error), ``yaml.YAMLError`` for a
    text that is not YAML."""
    if len(text) > limit_bytes:
        raise InputError(f"{what} holds {_megabytes(len(text))}, more than the "
                         f"{_megabytes(limit_bytes)} it may hold")
    check_yaml(text, what)
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader (libyaml's if any)


def load_json(text: str, what: str) -> Any:
    """Parse JSON text (``what`` it is, for the errors): InputError naming the line and column
    of a syntax error, or the nesting, instead of ``ValueError``/``RecursionError``."""
    import json

    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{what} is not valid JSON at line {exc.lineno} column "
                         f"{exc.colno}: {exc.msg}") from None
    except RecursionError:
        raise InputError(f"{what} nests too deep to be read") from None


class Maybe:
    """In a :func:`check_shape` mapping: a key that may be missing."""

    def __init__(self, shape: Any) -> None:
        self.shape = shape


class Each:
    """In :func:`check_shape`: a mapping of any text keys, each value of ``shape``."""

    def __init__(self, shape: Any) -> None:
        self.shape = shape


_NAMES = {dict: "a mapping", list: "a list", str: "text", int: "an integer",
          float: "a number", bool: "true or false", type(None): "null"}


def _expected(shape: Any) -> str:
    if isinstance(shape, tuple):
        return " or ".join(_expected(s) for s in shape)
    if isinstance(shape, (dict, Each)):
        return "a mapping"
    if isinstance(shape, list):
        return "a list"
    if isinstance(shape, frozenset):
        return "one of " + ", ".join(sorted(map(repr, shape)))
    return _NAMES.get(shape, getattr(shape, "__name__", str(shape)))


def _matches(value: Any, shape: Any) -> bool:
    if isinstance(shape, tuple):
        return any(_matches(value, s) for s in shape)
    if isinstance(shape, (dict, Each)):
        return isinstance(value, dict)
    if isinstance(shape, list):
        return isinstance(value, list)
    if isinstance(shape, frozenset):
        return isinstance(value, str) and value in shape
    if shape is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if shape is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, shape)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def check_shape(value: Any, shape: Any, where: str) -> None:
    """Raise InputError naming the first field of ``value`` that is not of ``shape`` (``where``
    it is: "points[3].metrics"). A shape is a type (``float``: any number, ``int``: an integer,
    neither a bool), a tuple of shapes (any of them), a frozenset of allowed texts, a list
    ``[item]``, a mapping ``{key: shape}`` (every key required unless :class:`Maybe`;
    others allowed) or :class:`Each` (any keys)."""
    stack = [(value, shape, where)]
    while stack:
        value, shape, where = stack.pop()
        if isinstance(shape, tuple):  # (a union: the first branch that fits is walked)
            fitting = [s for s in shape if _matches(value, s)]
            if not fitting:
                raise InputError(f"{where}: expected {_expected(shape)}, got {_short(value)}")
            shape = fitting[0]
        if not _matches(value, shape):
            raise InputError(f"{where}: expected {_expected(shape)}, got {_short(value)}")
        if isinstance(shape, dict):
            for key in reversed(list(shape)):
                sub = shape[key]
                optional = isinstance(sub, Maybe)
                if key not in value:
                    if optional:
                        continue
                    raise InputError(f"{where}: the field {key!r} is missing")
                stack.append((value[key], sub.shape if optional else sub, f"{where}.{key}"))
        elif isinstance(shape, Each):
            for key in reversed(list(value)):
                stack.append((value[key], shape.shape, f"{where}.{key}"))
        elif isinstance(shape, list):
            for i in reversed(range(len(value))):
                stack.append((value[i], shape[0], f"{where}[{i}]"))
