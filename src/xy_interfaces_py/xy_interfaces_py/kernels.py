"""Kernels compiled with numba: the fast engine's one way to turn core code into machine code.

A *kernel* is a core function written on plain floats, tuples and indexable sequences (no
objects, no ``None``), such as ``xy_contour_control.core.ladrc.ladrc_law`` or
``xy_plant_sim.core.pmlsm.axis_step``: the reference path calls it from Python, and
:func:`compiled` hands the very same function object's code to numba. There is no second
copy of the math to keep in step.

Kernels are marked with :func:`kernel`. numba compiles a function with its globals; a kernel
that calls another kernel names it as a global, so :func:`compiled` builds a clone of the
function whose globals map each such name to the compiled callee. Compilation is
``nopython`` and without ``fastmath``: IEEE 754 operations in the source order, no
contraction into fused multiply-adds, the same libm (``exp``, ``tanh``, ``sin``) as CPython,
so the compiled kernels round exactly as the interpreted ones (``tests/test_engine.py``
checks it on whole runs). A kernel may loop with ``prange`` (its module defines
``prange = range``): compiled with ``parallel=True`` the iterations are shared among the
cores.

numba is needed by the fast engine only. The code both engines share (the trace's derived
signals, the true contour error) asks for :func:`runnable`: compiled where numba imports,
else the kernel interpreted, so the reference engine and the scoring work without numba and
give the same bits (``tests/test_engine.py`` runs them with numba's import failing).

Compiled code is cached on disk (numba's ``cache=True``), so only the first run after a
change pays the compile time. numba keys a cached function by its own file only, not by the
kernels it calls: after an edit of ``ladrc.py`` alone it would load the engine's loop with
the old law compiled in (seen here: the fast engine kept the old forces while the reference
took the new ones). So each kernel's cache lives in a folder named by a digest of the files
of every kernel it calls, its own included (:func:`cache_folder`): a change to any of them
is a new folder, and the folders of the same kernel's older digests are removed.
"""

from __future__ import annotations

import hashlib
import inspect
import os
import shutil
import tempfile
import threading
import types
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

from .errors import XycError

_COMPILED: dict[tuple[Any, ...], Any] = {}
#: Held while a dispatcher is made: :func:`compiled` sets numba's cache folder for the time
#: it makes one, and a thread may load kernels ahead of their use (``xyc graph``).
_MAKING = threading.RLock()
F = TypeVar("F", bound=Callable[..., Any])
#: Why numba could not be imported, once it was tried and failed.
_MISSING: str | None = None


def kernel(fn: F) -> F:
    """Mark ``fn`` as a kernel (see the module docstring); returns it unchanged."""
    fn.__xyc_kernel__ = True  # type: ignore[attr-defined]
    return fn


def callees(fn: Callable[..., Any]) -> dict[str, Callable[..., Any]]:
    """The kernels ``fn`` names, by the global name it calls them by."""
    found = {}
    for name in fn.__code__.co_names:
        callee = fn.__globals__.get(name)
        if callable(callee) and getattr(callee, "__xyc_kernel__", False):
            found[name] = callee
    return found


def source_digest(fn: Callable[..., Any]) -> str:
    """A digest of the source files of ``fn`` and of every kernel it calls, transitively."""
    seen: set[Any] = set()
    files: set[str] = set()
    todo = [fn]
    while todo:
        f = todo.pop()
        if f in seen:
            continue
        seen.add(f)
        source = inspect.getsourcefile(f)
        if source:
            files.add(source)
        todo.extend(callees(f).values())
    digest = hashlib.sha256()
    for path in sorted(files):
        digest.update(path.encode())
        digest.update(Path(path).read_bytes())
    return digest.hexdigest()[:16]


def cache_folder(fn: Callable[..., Any],
                 bind: Mapping[str, Callable[..., Any]] | None = None) -> Path | None:
    """Where ``fn``'s compiled code is cached: ``xyc-<name>-<digest>`` (:func:`source_digest`)
    under ``NUMBA_CACHE_DIR`` if the user set one, else under the module's ``__pycache__``,
    else under the temporary folder (the first of them that can be written); the same
    kernel's folders of other digests are removed. None: nowhere writable (no cache)."""
    name = f"xyc-{fn.__module__}.{fn.__qualname__}" + "".join(
        f"+{k}={v.__module__}.{v.__qualname__}" for k, v in sorted((bind or {}).items()))
    source = inspect.getsourcefile(fn)
    roots = [os.environ.get("NUMBA_CACHE_DIR", ""),
             str(Path(source).parent / "__pycache__") if source else "",
             os.path.join(tempfile.gettempdir(), "xyc-numba-cache")]
    for root in filter(None, roots):
        try:
            Path(root).mkdir(parents=True, exist_ok=True)
        except OSError:
            continue
        if not os.access(root, os.W_OK):
            continue
        digest = source_digest(fn)
        if bind:  # (and the bound kernels' files)
            digest = hashlib.sha256("".join([digest, *(source_digest(v) for _, v in sorted(
                bind.items()))]).encode()).hexdigest()[:16]
        folder = Path(root) / f"{name}-{digest}"
        for old in Path(root).glob(f"{name}-*"):
            if old != folder:
                shutil.rmtree(old, ignore_errors=True)
        return folder
    return None


def compiled(fn: Callable[..., Any], bind: Mapping[str, Callable[..., Any]] | None = None,
             **options: Any) -> Any:
    """The numba dispatcher of the kernel ``fn``, whose calls to other kernels go to their
    compiled versions (memoised: one dispatcher per kernel, binding and options), cached on
    disk in :func:`cache_folder`. ``bind``: kernels that replace the kernels of those global
    names, in ``fn`` and in every kernel it calls (a plug-in's law in the engine's loop)."""
    binding = tuple(sorted((bind or {}).items()))
    key = (fn, binding, tuple(sorted(options.items())))
    if key in _COMPILED:
        return _COMPILED[key]
    with _MAKING:  # (reentrant: a kernel's callees are made inside)
        if key not in _COMPILED:
            _COMPILED[key] = _dispatcher(fn, dict(binding), options)
    return _COMPILED[key]


class NumbaMissing(XycError):
    """A kernel was to be compiled and numba cannot be imported."""


def runnable(fn: Callable[..., Any], **options: Any) -> Any:
    """:func:`compiled` ``fn`` where numba is installed, else ``fn`` itself, interpreted: the
    same bits, slower (see the module docstring). For the code both engines share (the trace's
    derived signals, the true contour error), so that the reference engine and the scoring run
    where numba is not installed; the fast engine asks for :func:`compiled` and is refused."""
    try:
        return compiled(fn, **options)
    except NumbaMissing:
        return fn


def _dispatcher(fn: Callable[..., Any], bind: dict[str, Callable[..., Any]],
                options: dict[str, Any]) -> Any:
    global _MISSING
    if _MISSING is not None:  # (tried once: an import that failed fails again)
        raise NumbaMissing(_MISSING)
    try:
        import numba
    except ImportError as exc:
        _MISSING = (f"the fast engine needs numba, which cannot be imported ({exc}); install "
                    "it (scripts/setup.sh does), or use --engine reference")
        raise NumbaMissing(_MISSING) from None

    namespace = dict(fn.__globals__)
    namespace["prange"] = numba.prange  # a kernel's parallel loop (``range`` when interpreted)
    for name, callee in callees(fn).items():
        namespace[name] = compiled(bind.get(name, callee), bind or None)
    clone = types.FunctionType(fn.__code__, namespace, fn.__name__, fn.__defaults__,
                               fn.__closure__)
    clone.__qualname__, clone.__module__ = fn.__qualname__, fn.__module__
    clone.__doc__ = fn.__doc__
    folder = cache_folder(fn, bind)
    # numba picks the cache folder when the dispatcher is made: NUMBA_CACHE_DIR's setting
    config: Any = numba.config
    previous = config.CACHE_DIR
    config.CACHE_DIR = str(folder) if folder is not None else previous
    try:
        dispatcher = numba.njit(cache=folder is not None, **options)(clone)
    finally:
        config.CACHE_DIR = previous
    return dispatcher
