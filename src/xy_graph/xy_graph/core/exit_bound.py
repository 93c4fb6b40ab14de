"""A hard bound on how long a process may take to end: past it the process ends with the
exit code it was going to end with, whatever its threads are doing.

Why not a Python thread and a join with a timeout: the DDS participant's deletion (rclpy's
``destroy_when_not_in_use``, a C++ call that keeps the GIL) hung once with the GIL held (the
coupling node, under load, run 8 of 20 of the stop table's slow-start row: 120 s, until the
bench stopped it; its stacks showed the main thread waiting for the GIL in
``Thread.start()`` and the deletion thread inside the call). No Python code runs while a C
call keeps the GIL: not a timer thread, not a signal handler, not the join's timeout.

So the bound is in the C library: a POSIX timer (``timer_create``) that notifies by
``SIGEV_THREAD`` calls ``_exit(code)`` in a thread of glibc's when it expires (the timer's
``sigval`` is the code, passed as ``_exit``'s one integer argument). The interpreter is not
asked: no lock of its is taken. Shortly before (:data:`STACKS_BEFORE_S`), faulthandler's
watchdog thread (also C, also without the GIL) writes every thread's Python stack to
stderr, so that the log says where the process hung.

Where ``timer_create`` cannot be had (not Linux), faulthandler's watchdog ends the process
instead, with exit code 1.
"""
from __future__ import annotations

import ctypes
import faulthandler
import sys
from types import TracebackType

#: How long before the bound every thread's stack is written to stderr [s].
STACKS_BEFORE_S = 0.2
_CLOCK_MONOTONIC = 1
_SIGEV_THREAD = 2


class _SigEvent(ctypes.Structure):
    """Linux's ``struct sigevent`` (64 bytes): the value, the signal, the notification,
    then the union whose ``SIGEV_THREAD`` member is the function and its attributes."""

    _fields_ = [("value", ctypes.c_void_p), ("signo", ctypes.c_int),
                ("notify", ctypes.c_int), ("function", ctypes.c_void_p),
                ("attributes", ctypes.c_void_p), ("_pad", ctypes.c_int * 8)]


class _TimeSpec(ctypes.Structure):
    _fields_ = [("sec", ctypes.c_long), ("nsec", ctypes.c_long)]


class _ITimerSpec(ctypes.Structure):
    _fields_ = [("interval", _TimeSpec), ("value", _TimeSpec)]


def _libc() -> ctypes.CDLL | None:
    """The C library with the POSIX timers, or None where it has none we can use."""
    if not sys.platform.startswith("linux") or ctypes.sizeof(_SigEvent) != 64:
        return None
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.timer_create.argtypes = [ctypes.c_int, ctypes.POINTER(_SigEvent),
                                      ctypes.POINTER(ctypes.c_void_p)]
        libc.timer_settime.argtypes = [ctypes.c_void_p, ctypes.c_int,
                                       ctypes.POINTER(_ITimerSpec), ctypes.c_void_p]
        libc.timer_delete.argtypes = [ctypes.c_void_p]
        _ = libc._exit
    except (OSError, AttributeError):
        return None
    return libc


class ExitBound:
    """``with ExitBound(seconds, code):`` ends the process with ``code`` (``_exit``: no
    teardown, no flush of Python's buffers) if the block has not ended within ``seconds``
    of steady time; every thread's stack goes to stderr just before. Leaving the block in
    time disarms it. For the end of a process only: never in one that must go on (a test
    runner), since it ends the whole process."""

    def __init__(self, seconds: float, code: int) -> None:
        if not seconds > 0:
            raise ValueError(f"an exit bound of {seconds!r} s")
        self.seconds = float(seconds)
        self.code = int(code) & 0xFF
        self._timer: ctypes.c_void_p | None = None
        self._libc: ctypes.CDLL | None = None
        #: whether the C timer holds the bound (else faulthandler's, with exit code 1)
        self.exact = False

    def __enter__(self) -> ExitBound:
        for stream in (sys.stdout, sys.stderr):  # (what was said before is not lost)
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        libc = _libc()
        if libc is not None:
            event = _SigEvent(value=self.code, notify=_SIGEV_THREAD,
                              function=ctypes.cast(libc._exit, ctypes.c_void_p).value)
            timer = ctypes.c_void_p()
            if libc.timer_create(_CLOCK_MONOTONIC, ctypes.byref(event),
                                 ctypes.byref(timer)) == 0:
                sec, frac = divmod(self.seconds, 1.0)
                spec = _ITimerSpec(value=_TimeSpec(int(sec), int(frac * 1e9)))
                if libc.timer_settime(timer, 0, ctypes.byref(spec), None) == 0:
                    self._timer, self._libc, self.exact = timer, libc, True
                else:
                    libc.timer_delete(timer)
        if self.exact:
            faulthandler.dump_traceback_later(max(self.seconds - STACKS_BEFORE_S, 0.01),
                                              exit=False)
        else:
            faulthandler.dump_traceback_later(self.seconds, exit=True)
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._timer is not None and self._libc is not None:
            self._libc.timer_delete(self._timer)
            self._timer = None
        faulthandler.cancel_dump_traceback_later()
