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
checks it on whole runs). Compiled code is cached on disk beside the module (numba's
``cache=True``), so only the first run after an install pays the compile time. A kernel may
loop with ``prange`` (its module defines ``prange = range``): compiled with
``parallel=True`` the iterations are shared among the cores.
"""

from __future__ import annotations

import types
from collections.abc import Callable
from typing import Any, TypeVar

_COMPILED: dict[tuple[Any, ...], Any] = {}
F = TypeVar("F", bound=Callable[..., Any])


def kernel(fn: F) -> F:
    """Mark ``fn`` as a kernel (see the module docstring); returns it unchanged."""
    fn.__xyc_kernel__ = True  # type: ignore[attr-defined]
    return fn


def compiled(fn: Callable[..., Any], **options: Any) -> Any:
    """The numba dispatcher of the kernel ``fn``, whose calls to other kernels go to their
    compiled versions (memoised: one dispatcher per kernel and options)."""
    key = (fn, tuple(sorted(options.items())))
    if key in _COMPILED:
        return _COMPILED[key]
    import numba

    namespace = dict(fn.__globals__)
    namespace["prange"] = numba.prange  # a kernel's parallel loop (``range`` when interpreted)
    for name in fn.__code__.co_names:
        callee = namespace.get(name)
        if callable(callee) and getattr(callee, "__xyc_kernel__", False):
            namespace[name] = compiled(callee)
    clone = types.FunctionType(fn.__code__, namespace, fn.__name__, fn.__defaults__,
                               fn.__closure__)
    clone.__qualname__, clone.__module__ = fn.__qualname__, fn.__module__
    clone.__doc__ = fn.__doc__
    dispatcher = numba.njit(cache=True, **options)(clone)
    _COMPILED[key] = dispatcher
    return dispatcher
