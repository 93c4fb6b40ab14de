"""The project's small exception module.

Every error a user can cause is one of these; the command line turns each into one line on
stderr and a non-zero exit code (see ``EXIT_CODES``), never a traceback.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import TracebackType


class XycError(Exception):
    """Base class of every error the project raises on purpose."""

    exit_code = 1


class ConfigError(XycError):
    """A parameter is unknown, of the wrong type, or outside its documented range.

    ``parameter`` names the offending parameter (dotted ROS name), ``expected`` says what was
    allowed and ``received`` what came.
    """

    exit_code = 2

    def __init__(self, parameter: str, expected: str, received: object) -> None:
        self.parameter = parameter
        self.expected = expected
        self.received = received
        super().__init__(f"parameter '{parameter}': expected {expected}, got {received!r}")

    def renamed(self, prefix: str = "", names: Mapping[str, str] | None = None) -> ConfigError:
        """The same error under the parameter's real name: ``names[parameter]`` if given,
        else ``prefix + parameter``. A core object names its own fields (``mass_kg``); the
        configuration layer, which knows where the value came from, reports it under the
        dotted ROS name (``plant.x.mass_kg``)."""
        if names and self.parameter in names:
            return ConfigError(names[self.parameter], self.expected, self.received)
        return ConfigError(prefix + self.parameter, self.expected, self.received)


class reported_as:  # noqa: N801 (used as a function: ``with reported_as(prefix):``)
    """Re-raise a :class:`ConfigError` raised inside the block under its dotted name (see
    :meth:`ConfigError.renamed`). (A class, not a generator: a sweep enters it about a dozen
    times a point.)"""

    __slots__ = ("prefix", "names")

    def __init__(self, prefix: str = "", names: Mapping[str, str] | None = None) -> None:
        self.prefix = prefix
        self.names = names

    def __enter__(self) -> None:
        return None

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 trace: TracebackType | None) -> None:
        if isinstance(exc, ConfigError):
            raise exc.renamed(self.prefix, self.names) from None


class InputError(XycError):
    """A run-time input (a measurement, a command, a file) is not usable."""

    exit_code = 3


class MessageError(InputError):
    """A message of the graph that cannot be used: off the step grid, before step 0, with the
    wrong field lengths, or not of this run. Nodes reject it (never a traceback)."""


class SafetyTrip(XycError):
    """A running loop stopped itself: a limit was exceeded or an input stayed bad too long."""

    exit_code = 4

    def __init__(self, source: str, reason: str, step: int | None = None) -> None:
        self.source = source
        self.reason = reason
        self.step = step
        at = f" at step {step}" if step is not None else ""
        super().__init__(f"{source} tripped{at}: {reason}")


class BagError(XycError):
    """A recorded bag is missing, unreadable or incomplete."""

    exit_code = 5


class Interrupted(XycError):
    """The user stopped a run (SIGINT/SIGTERM); what was recorded was closed cleanly."""

    exit_code = 130


EXIT_CODES = {
    "ok": 0,
    "error": XycError.exit_code,
    "config": ConfigError.exit_code,
    "input": InputError.exit_code,
    "safety_trip": SafetyTrip.exit_code,
    "bag": BagError.exit_code,
    "incomplete_run_scored": 6,
    "interrupted": Interrupted.exit_code,
}
