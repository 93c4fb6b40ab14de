"""What the command line accepts as a number, and one line for what it refuses.

Every numeric option of ``xyc`` is parsed by one of these types, so that a number is checked
for what it means before any work starts: finite where it must be, an integer where it
counts, in range. A refusal is one line naming the option, ``xyc: error: --wait must be a
finite number >= 0 and <= 86,400 [s], got 'nan'``, exit 3 (an input error; the run length
is a parameter, ``experiment.duration_s``, checked by its spec: exit 2). argparse's own
refusals (an unknown option, a choice not offered) are one line too, exit 2.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from typing import NoReturn

from xy_interfaces_py.errors import InputError


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (exit 2); its subcommands' too."""

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: error: {message} (--help for usage)", file=sys.stderr)
        sys.exit(2)


def _figure(value: float) -> str:
    """``2,147,483,647`` rather than ``2.14748e+09``."""
    return f"{int(value):,}" if value == int(value) and abs(value) < 1e15 else f"{value:g}"


def _bound(low: float | None, high: float | None, low_open: bool, unit: str) -> str:
    parts = []
    if low is not None:
        parts.append(f"{'>' if low_open else '>='} {_figure(low)}")
    if high is not None:
        parts.append(f"<= {_figure(high)}")
    return " and ".join(parts) + (f" [{unit}]" if unit else "")


def number(option: str, low: float | None = None, high: float | None = None,
           low_open: bool = False, unit: str = "") -> Callable[[str], float]:
    """The type of the option ``option``: a finite number in ``[low, high]`` (``low_open``:
    ``> low``); InputError (exit 3) naming the option otherwise."""
    expected = f"a finite number {_bound(low, high, low_open, unit)}".rstrip()

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and (low is None or value > low or
                                          (not low_open and value == low))
                and (high is None or value <= high)):
            raise InputError(f"{option} must be {expected}, got {text!r}")
        return value

    return parse


def count(option: str, low: int = 1, high: int | None = None) -> Callable[[str], int]:
    """The type of the option ``option``: an integer in ``[low, high]`` (``12``, not ``12.5``
    nor ``1e3``); InputError (exit 3) naming the option otherwise."""
    expected = f"an integer {_bound(low, high, False, '')}"

    def parse(text: str) -> int:
        try:
            value = int(text.strip())
        except ValueError:
            raise InputError(f"{option} must be {expected}, got {text!r}") from None
        if value < low or (high is not None and value > high):
            raise InputError(f"{option} must be {expected}, got {text!r}")
        return value

    return parse


def seed(option: str) -> Callable[[str], int]:
    """A seed of numpy's generators: 0 to 2**32 - 1."""
    return count(option, 0, 2**32 - 1)


def wait(option: str) -> Callable[[str], float]:
    """A wait: zero or more seconds, finite (a day at most)."""
    return number(option, 0.0, 86_400.0, unit="s")


def timeout(option: str) -> Callable[[str], float]:
    """A timeout that leaves some time: more than zero seconds, finite (a day at most)."""
    return number(option, 0.0, 86_400.0, low_open=True, unit="s")
