"""Reference trajectories: data plus a small class each.

A trajectory gives position [m], velocity [m/s] and acceleration [m/s^2] of both axes as
closed-form functions of time [s] (numpy arrays in, arrays out), and the tangent angle
``theta = atan2(vy, vx)`` [rad] that the contour error estimate (5) needs. Every trajectory
starts at the origin, where the plant starts, so that there is no initial position error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from xy_interfaces_py.config import (
    TRAJECTORIES,
    CircleParams,
    CloverParams,
    LineParams,
    TrajectoryParams,
)
from xy_interfaces_py.errors import ConfigError
from xy_interfaces_py.kernels import kernel

Array = NDArray[np.float64]


class Samples(NamedTuple):
    """Reference samples at the times ``t``; every field has the shape of ``t``."""

    t: Array
    x: Array
    y: Array
    vx: Array
    vy: Array
    ax: Array
    ay: Array

    @property
    def theta(self) -> Array:
        """Tangent angle to the X axis [rad], eq. (5)'s theta."""
        return np.arctan2(self.vy, self.vx)


class Trajectory:
    """Base class. Subclasses implement :meth:`sample` and :attr:`repeats_after_s`, the time
    after which the path repeats (None if it never does). Each trajectory is its parameter
    section of the configuration (``trajectory.<name>.*``) plus its closed-form samples."""

    name = "trajectory"

    @property
    def repeats_after_s(self) -> float | None:
        return None

    def path_constants(self) -> tuple[float, float, float]:
        """``(kind, c0, c1)``: the curve as :func:`path_point` evaluates it."""
        raise NotImplementedError  # pragma: no cover - abstract

    def sample(self, t: ArrayLike) -> Samples:  # pragma: no cover - abstract
        raise NotImplementedError


@dataclass(frozen=True)
class Clover(CloverParams, Trajectory):
    """The four-leaf clover of eq. (47)::

        x(t) = q sin(w t) sin(w t / 2),   y(t) = q sin(w t) cos(w t / 2)

    with ``q`` = 1.95e4 um and ``w`` = pi rad/s in the paper: one clover every 4 s, speed between
    q w / 2 (leaf tips) and q w (centre), radius of curvature q / 5 at the tips.
    """

    name = "clover"

    @property
    def repeats_after_s(self) -> float:
        return 4.0 * math.pi / self.omega_rad_s

    def path_constants(self) -> tuple[float, float, float]:
        return PATH_CLOVER, self.q_m, self.omega_rad_s

    def sample(self, t: ArrayLike) -> Samples:
        t = np.asarray(t, dtype=float)
        w, q = self.omega_rad_s, self.q_m
        sa, ca = np.sin(w * t), np.cos(w * t)
        sb, cb = np.sin(0.5 * w * t), np.cos(0.5 * w * t)
        return Samples(
            t=t,
            x=q * sa * sb,
            y=q * sa * cb,
            vx=q * w * (ca * sb + 0.5 * sa * cb),
            vy=q * w * (ca * cb - 0.5 * sa * sb),
            ax=q * w * w * (ca * cb - 1.25 * sa * sb),
            ay=q * w * w * (-1.25 * sa * cb - ca * sb),
        )


@dataclass(frozen=True)
class Line(LineParams, Trajectory):
    """A straight line through the origin at ``angle_rad`` to the X axis, at constant
    ``speed_mps`` from t = 0 (a velocity step at the start)."""

    name = "line"

    def sample(self, t: ArrayLike) -> Samples:
        t = np.asarray(t, dtype=float)
        c, s = math.cos(self.angle_rad), math.sin(self.angle_rad)
        zero = np.zeros_like(t)
        v = self.speed_mps
        return Samples(t, v * c * t, v * s * t, zero + v * c, zero + v * s, zero, zero.copy())

    def path_constants(self) -> tuple[float, float, float]:
        return PATH_LINE, self.speed_mps, self.angle_rad


@dataclass(frozen=True)
class Circle(CircleParams, Trajectory):
    """A circle of ``radius_m`` run counter-clockwise once per ``period_s``, starting at the
    origin heading +Y (centre at (-radius, 0))."""

    name = "circle"

    @property
    def repeats_after_s(self) -> float:
        return self.period_s

    def path_constants(self) -> tuple[float, float, float]:
        return PATH_CIRCLE, self.radius_m, 2.0 * math.pi / self.period_s

    def sample(self, t: ArrayLike) -> Samples:
        t = np.asarray(t, dtype=float)
        r, w = self.radius_m, 2.0 * math.pi / self.period_s
        c, s = np.cos(w * t), np.sin(w * t)
        return Samples(t, r * (c - 1.0), r * s, -r * w * s, r * w * c,
                       -r * w * w * c, -r * w * w * s)


#: The curves :func:`path_point` evaluates (``Trajectory.path_constants``'s kind).
PATH_CLOVER, PATH_CIRCLE, PATH_LINE = 0.0, 1.0, 2.0


@kernel
def path_point(kind: float, c0: float, c1: float, t: float
               ) -> tuple[float, float, float, float, float, float]:
    """``(x, y, vx, vy, ax, ay)`` of a curve at time ``t`` (a kernel: the scalar twin of the
    classes' ``sample``, with ``math``, for a search along the curve at run time; its last
    bits may differ from ``sample``'s numpy ones, and every engine and node calls this one).
    ``kind`` and ``c0``, ``c1`` as ``Trajectory.path_constants`` gives them: the clover (q, w),
    the circle (radius, w), the line (speed, angle)."""
    if kind == PATH_CLOVER:
        q, w = c0, c1
        sa, ca = math.sin(w * t), math.cos(w * t)
        sb, cb = math.sin(0.5 * w * t), math.cos(0.5 * w * t)
        return (q * sa * sb, q * sa * cb, q * w * (ca * sb + 0.5 * sa * cb),
                q * w * (ca * cb - 0.5 * sa * sb), q * w * w * (ca * cb - 1.25 * sa * sb),
                q * w * w * (-1.25 * sa * cb - ca * sb))
    if kind == PATH_CIRCLE:
        r, w = c0, c1
        c, s = math.cos(w * t), math.sin(w * t)
        return r * (c - 1.0), r * s, -r * w * s, r * w * c, -r * w * w * c, -r * w * w * s
    v, angle = c0, c1
    c, s = math.cos(angle), math.sin(angle)
    return v * c * t, v * s * t, v * c, v * s, 0.0, 0.0


#: The reference is sampled in blocks of this many steps, aligned at multiples of it from step
#: 0, by the offline simulator and by the trajectory node alike, so that both hand the very same
#: numpy calls the very same arrays (and get bit-identical references).
REFERENCE_CHUNK = 4096


def reference_chunk(trajectory: Trajectory, first_step: int, count: int,
                    period_s: float) -> Samples:
    """Samples of steps ``first_step .. first_step + count - 1`` at ``t_k = k * period_s``."""
    steps = np.arange(first_step, first_step + count, dtype=np.float64)
    return trajectory.sample(steps * period_s)


def reference_table(trajectory: Trajectory, steps: int, period_s: float) -> Samples:
    """Samples of steps ``0 .. steps - 1``, computed block by block (:data:`REFERENCE_CHUNK`)."""
    parts = [reference_chunk(trajectory, k, min(REFERENCE_CHUNK, steps - k), period_s)
             for k in range(0, steps, REFERENCE_CHUNK)]
    return Samples(*(np.concatenate([getattr(p, f) for p in parts]) for f in Samples._fields))


TRAJECTORY_CLASSES: dict[str, type[Clover] | type[Circle] | type[Line]] = {
    "clover": Clover, "circle": Circle, "line": Line}


def make_trajectory(name: str, params: TrajectoryParams) -> Trajectory:
    """The trajectory ``name`` with its section of ``params`` (``trajectory.<name>.*``)."""
    if name not in TRAJECTORY_CLASSES:
        raise ConfigError("trajectory", "one of " + ", ".join(TRAJECTORIES), name)
    section = getattr(params, name)
    return TRAJECTORY_CLASSES[name](**{f.name: getattr(section, f.name)
                                       for f in fields(section)})
