"""Guards that NaN cannot pass.

Each check is written as ``if not (condition): raise`` so that a NaN, which fails every
comparison, is refused too.
"""

from __future__ import annotations

import math

from .errors import ConfigError, InputError


def positive(name: str, value: float) -> float:
    """Return ``value`` if it is a finite number > 0, else raise ConfigError."""
    if not (isinstance(value, (int, float)) and value > 0 and math.isfinite(value)):
        raise ConfigError(name, "a finite number > 0", value)
    return float(value)


def nonnegative(name: str, value: float) -> float:
    """Return ``value`` if it is a finite number >= 0, else raise ConfigError."""
    if not (isinstance(value, (int, float)) and value >= 0 and math.isfinite(value)):
        raise ConfigError(name, "a finite number >= 0", value)
    return float(value)


def time_step(dt: float) -> float:
    """Check a step size given to a core ``step``: finite and > 0 seconds."""
    if not (dt > 0 and math.isfinite(dt)):
        raise InputError(f"step size dt must be a finite number > 0 s, got {dt!r}")
    return dt


def number(name: str, value: object) -> float:
    """``value`` as a float if it is a real number (not a bool), else ConfigError: for flat
    parameter values, which are typed ``object``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(name, "a number", value)
    return float(value)
