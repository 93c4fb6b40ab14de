"""Contour error: the first-order estimate (4)-(5) and the true shortest distance.

Convention (used everywhere in the project). With the reference point ``r*`` moving along the
unit tangent ``t = (cos theta, sin theta)``, the left normal is ``n = (-sin theta, cos theta)``
and the axis errors are ``e = r* - r`` (eq. 3). The estimate (4)-(5) is::

    eps = -C1 e_x + C2 e_y = n . (r* - r),        C1 = sin theta,  C2 = cos theta

so ``eps > 0`` means the actual point lies to the *right* of the path (clockwise side) and
``eps < 0`` to its left. The true contour error has the same sign convention: the signed
distance ``n(tau*) . (r(tau*) - r)`` to the closest point ``r(tau*)`` of the whole reference
curve.

Correction direction (derived here because the paper's signs disagree between (6), (8)-(12) and
(31)-(33)): moving the actual point by ``delta`` changes the estimate by ``-n . delta``; the
correction that removes a positive ``eps`` moves the point along ``+n``. A coupling term therefore
enters axis ``i`` as ``gain * n_i * eps`` with ``n_x = -C1`` and ``n_y = +C2``, added to that
axis's position error (APC), velocity reference (CCC of M2) or acceleration (CCC of M3).
``tests/test_coupling_sign.py`` proves it at many path angles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from xy_interfaces_py.kernels import kernel, runnable

from .nearest import Nearest
from .trajectory import Line, Trajectory

Array = NDArray[np.float64]


def contour_error_estimate(ex: float, ey: float, sin_theta: float, cos_theta: float) -> float:
    """Eq. (4)-(5): ``eps = -sin(theta) e_x + cos(theta) e_y`` [m]."""
    return -sin_theta * ex + cos_theta * ey


def normal(theta: float | Array) -> tuple[float | Array, float | Array]:
    """Left unit normal ``(n_x, n_y) = (-sin theta, cos theta)`` of the tangent angle."""
    return -np.sin(theta), np.cos(theta)


@kernel
def foot_point(dense: Array, spacing_s: float, periodic: bool, j: int, px: float, py: float
               ) -> tuple[float, int]:
    """Signed distance [m] from ``(px, py)`` to the curve near the dense sample ``j``, and the
    sample nearest the foot point (a kernel).

    ``dense[j] = (x, y, vx, vy, ax, ay)`` at ``tau_j = j spacing``. Near a sample the curve is
    its second-order Taylor model ``r(tau_j + d) = r_j + v_j d + a_j d^2 / 2``; Newton's
    method on ``(r(d) - p) . r'(d) = 0`` finds the foot, re-centred on the nearest sample until
    ``|d| <= 3/4 spacing``. The model's error there is ``|jerk| (3/4 spacing)^3 / 6`` (for the
    clover at the 20 us spacing below: 3e-16 m), so the distance is exact to rounding."""
    n = dense.shape[0]
    d = 0.0
    limit = 1024.0 * spacing_s  # a step moves at most this far (20 ms on the clover)
    for _ in range(64):
        row = dense[j]
        ax, ay = row[4], row[5]
        tx, ty = row[2] + ax * d, row[3] + ay * d
        dx = row[0] + (row[2] + 0.5 * ax * d) * d - px
        dy = row[1] + (row[3] + 0.5 * ay * d) * d - py
        h = tx * tx + ty * ty + dx * ax + dy * ay
        if not h > 0.0:
            break
        step = max(-limit, min(limit, (dx * tx + dy * ty) / h))
        d -= step
        shift = 0
        if abs(d) > 0.75 * spacing_s:  # (not at 0.5: no ping-pong between two samples)
            shift = int(math.floor(d / spacing_s + 0.5))
        if shift != 0:
            # re-centre on the sample nearest the estimate, then go on from there
            target = j + shift
            if periodic:
                target %= n
            else:
                target = max(0, min(n - 1, target))
                shift = target - j
            if shift != 0:
                j = target
                d -= shift * spacing_s
        if abs(step) <= 1e-6 * spacing_s:
            break  # Newton converges quadratically: what is left is below 1e-12 spacing
    row = dense[j]
    tx, ty = row[2] + row[4] * d, row[3] + row[5] * d
    dx = row[0] + (row[2] + 0.5 * row[4] * d) * d - px
    dy = row[1] + (row[3] + 0.5 * row[5] * d) * d - py
    dist = math.sqrt(dx * dx + dy * dy)
    return (dist if -ty * dx + tx * dy >= 0.0 else -dist), j


#: ``numba.prange`` where compiled (see :mod:`xy_interfaces_py.kernels`).
prange = range


@kernel
def nearest_feet(dense: Array, spacing_s: float, periodic: bool, seeds: NDArray[np.int64],
                 px: Array, py: Array, best: Array) -> None:
    """For every point, :func:`foot_point` from each of its seed samples ``seeds[k, :]`` in
    turn, ``best[k]`` replaced by a foot nearer than it (strictly): the signed distance to
    the nearest foot (a kernel; compiled, the points are shared among the cores)."""
    for k in prange(len(px)):
        for c in range(seeds.shape[1]):
            other, _ = foot_point(dense, spacing_s, periodic, seeds[k, c], px[k], py[k])
            if abs(other) < abs(best[k]):
                best[k] = other


#: Points per task of :func:`local_feet`; inside a task each point starts from its
#: predecessor's foot.
BLOCK = 4096
#: Dense samples nearest a doubtful point that seed its global foot search: near the clover's
#: centre four passes of the curve meet, their samples 1.2 um apart, and the nearest sample
#: can belong to a pass farther than another by less than that (seen: 24 nm).
GLOBAL_SEEDS = 16


@kernel
def local_feet(dense: Array, spacing_s: float, periodic: bool, clearance: Array,
               exclusion_m: float, t: Array, px: Array, py: Array, out: Array,
               doubtful: NDArray[np.bool_]) -> None:
    """:func:`foot_point` of every point ``px[row, k], py[row, k]`` (a row per run, sampled at
    the times ``t[k]``) from a sample near its foot: the one at its own reference time for
    the first point of a block, the predecessor's foot advanced by the time step after it.
    ``doubtful``: another branch of the curve could be nearer (the point is not closer to its
    foot than half the path's clearance there)."""
    n = dense.shape[0]
    rows, m = px.shape
    blocks = (m + BLOCK - 1) // BLOCK
    for task in prange(rows * blocks):
        row = task // blocks
        first = (task % blocks) * BLOCK
        j = -1
        for k in range(first, min(m, first + BLOCK)):
            if j < 0:
                seed = int(math.floor(t[k] / spacing_s + 0.5))
            else:
                seed = j + int(math.floor((t[k] - t[k - 1]) / spacing_s + 0.5))
            seed = seed % n if periodic else max(0, min(n - 1, seed))
            signed, j = foot_point(dense, spacing_s, periodic, seed, px[row, k], py[row, k])
            out[row, k] = signed
            distance = abs(signed)
            doubtful[row, k] = not (2.0 * distance < clearance[j]
                                    and 4.0 * distance < exclusion_m)


@dataclass(frozen=True)
class PathTable:
    """A curve sampled densely for :func:`true_contour_error`: the samples, their spacing, a
    search of the nearest samples (:class:`.nearest.Nearest`), and per sample a lower bound
    of its distance to the rest of the curve (all but an arc of ``exclusion_m`` either side):
    where a point lies closer to its local foot than half that *clearance*, no other branch
    can be nearer."""

    dense: Array
    spacing_s: float
    periodic: bool
    tree: Nearest
    clearance_m: Array
    exclusion_m: float

    @classmethod
    def of(cls, trajectory: Trajectory, span_s: float, periodic: bool) -> PathTable:
        tau = dense_times(span_s, not periodic)
        n_dense = len(tau)
        s = trajectory.sample(tau)
        dense = np.ascontiguousarray(np.column_stack([s.x, s.y, s.vx, s.vy, s.ax, s.ay]))
        spacing = float(tau[1] - tau[0])
        speed = np.hypot(s.vx, s.vy)
        cross = np.abs(s.vx * s.ay - s.vy * s.ax)
        radius = float(np.min(np.where(cross > 0.0, speed ** 3 / np.where(cross > 0, cross, 1.0),
                                       np.inf)))
        exclusion = min(1e-3, 0.5 * radius)
        arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(s.x), np.diff(s.y)))])
        total = arc[-1] + (float(np.hypot(s.x[0] - s.x[-1], s.y[0] - s.y[-1])) if periodic
                           else np.inf)
        # Clearance from a coarse subset (every 16th sample, arc step <= h): any point q of
        # the curve lies within h/2 of a coarse sample c, so |r_j - q| >= |r_j - c| - h/2; the
        # nearest coarse samples outside the window (shrunk by h) bound it from below.
        stride = 16
        coarse = np.arange(0, n_dense, stride)
        coarse_arc = arc[coarse]
        step = float(np.max(np.diff(coarse_arc))) if len(coarse) > 1 else 0.0
        coarse_tree = Nearest(dense[coarse, :2])
        neighbours = min(64, len(coarse))

        def bound(at: NDArray[np.int64]) -> Array:
            dist, idx = coarse_tree.query(dense[at, :2], k=neighbours)
            along = np.abs(coarse_arc[idx] - arc[at][:, None])
            along = np.minimum(along, total - along)
            outside = along > exclusion - step
            first = np.where(outside.any(axis=1), np.argmax(outside, axis=1), neighbours - 1)
            return np.asarray(dist[np.arange(len(at)), first] - 0.5 * step)

        # first for the coarse samples (a dense one is within h/2 of one: less h/2 more) ...
        coarse_bound = bound(coarse) - 0.5 * step
        low = np.arange(n_dense) // stride
        high = (low + 1) % len(coarse) if periodic else np.minimum(low + 1, len(coarse) - 1)
        clearance = np.minimum(coarse_bound[low], coarse_bound[high])
        # ... then, where that is tight (near a crossing), for the dense samples themselves
        tight = np.flatnonzero(clearance < 0.1 * exclusion)
        if tight.size:
            clearance[tight] = bound(tight)
        return cls(dense, spacing, periodic, Nearest(dense[:, :2]), clearance, exclusion)


def dense_times(span_s: float, endpoint: bool) -> Array:
    """The dense parameter grid of a curve over ``[0, span_s]``: 20 us apart, at least 20,000
    samples (the end left out for a periodic curve, whose end is its start)."""
    return np.linspace(0.0, span_s, max(20_000, int(span_s / 2e-5)), endpoint=endpoint)


def _span(trajectory: Trajectory, t: Array, horizon_s: float | None) -> float:
    """How much of the curve a point may lie nearest: ``horizon_s`` if given, else one
    period, or ``[0, max(t) + 1 s]`` for a curve that does not repeat."""
    if horizon_s is not None:
        return horizon_s
    repeats = trajectory.repeats_after_s
    return repeats if repeats else float(np.max(t)) + 1.0


@lru_cache(maxsize=8)
def path_table(trajectory: Trajectory, span_s: float, periodic: bool) -> PathTable:
    return PathTable.of(trajectory, span_s, periodic)


def true_contour_error(trajectory: Trajectory, t: Array, px: Array, py: Array,
                       horizon_s: float | None = None) -> Array:
    """Signed shortest distance [m] from the points ``(px, py)`` to the reference curve.

    For a :class:`Line` the distance is exact. For other curves the whole path (one period, or
    ``[0, max(t) + 1 s]`` if it does not repeat) is sampled densely (:class:`PathTable`); each
    point's foot is found near its own reference time (:func:`local_feet`, compiled); where
    the path's clearance does not rule out another branch (the clover's centre crossing), the
    nearest sample of the whole path seeds a second search and the nearer foot wins. Agrees
    with :func:`true_contour_error_newton` (the direct method) to rounding
    (``tests/test_engine.py``). ``px`` and ``py`` may also be 2-D: one row per run, all sampled
    at ``t``."""
    t = np.ascontiguousarray(t, dtype=float)
    px = np.ascontiguousarray(px, dtype=float)
    py = np.ascontiguousarray(py, dtype=float)
    if isinstance(trajectory, Line):
        return _line_distance(trajectory, t, px, py)
    periodic = trajectory.repeats_after_s is not None and horizon_s is None
    table = path_table(trajectory, float(_span(trajectory, t, horizon_s)), periodic)
    rows_x, rows_y = np.atleast_2d(px), np.atleast_2d(py)
    out = np.empty_like(rows_x)
    doubtful = np.empty(rows_x.shape, dtype=np.bool_)
    runnable(local_feet, parallel=True)(table.dense, table.spacing_s, periodic,
                                         table.clearance_m, table.exclusion_m, t, rows_x,
                                         rows_y, out, doubtful)
    flat, fx, fy = out.reshape(-1), rows_x.reshape(-1), rows_y.reshape(-1)
    check = np.flatnonzero(doubtful.reshape(-1) & np.isfinite(flat))
    if check.size:
        # the nearest samples, not only the nearest: where two branches pass the point at
        # nearly the same distance, the nearest sample may lie on the farther one
        _, seeds = table.tree.query(np.column_stack([fx[check], fy[check]]), k=GLOBAL_SEEDS)
        best = flat[check]
        runnable(nearest_feet, parallel=True)(table.dense, table.spacing_s, periodic, seeds,
                                              fx[check], fy[check], best)
        flat[check] = best
    return out.reshape(px.shape)


def _line_distance(trajectory: Line, t: Array, px: Array, py: Array) -> Array:
    theta = trajectory.sample(t).theta
    # distance to the infinite line through the origin along theta
    return np.sin(theta) * px - np.cos(theta) * py


def true_contour_error_newton(trajectory: Trajectory, t: Array, px: Array, py: Array,
                              horizon_s: float | None = None) -> Array:
    """The direct method (kept as the check of :func:`true_contour_error`): a k-d tree finds
    the :data:`GLOBAL_SEEDS` nearest dense samples of every point (globally, so at the
    clover's centre crossing the other passes count too), and Newton's method on the
    closed-form curve, ``(r(tau) - p) . r'(tau) = 0``, refines each of them and the point's
    own reference time; the nearest foot wins."""
    t = np.asarray(t, dtype=float)
    px = np.asarray(px, dtype=float)
    py = np.asarray(py, dtype=float)
    if isinstance(trajectory, Line):
        return _line_distance(trajectory, t, px, py)
    tau = dense_times(_span(trajectory, t, horizon_s), trajectory.repeats_after_s is None)
    dense = trajectory.sample(tau)
    from scipy.spatial import cKDTree  # (an independent search: this is the check)

    tree = cKDTree(np.column_stack([dense.x, dense.y]))
    _, index = tree.query(np.column_stack([px, py]), k=GLOBAL_SEEDS)
    best = None
    for seed in (*(tau[column] for column in np.atleast_2d(index.T)), t):
        tau_star = _newton(trajectory, seed.copy(), px, py)
        ref = trajectory.sample(tau_star)
        dx, dy = ref.x - px, ref.y - py
        dist = np.hypot(dx, dy)
        theta = ref.theta
        signed = np.where(-np.sin(theta) * dx + np.cos(theta) * dy >= 0.0, dist, -dist)
        if best is None:
            best = signed
        else:
            best = np.where(np.abs(signed) < np.abs(best), signed, best)
    assert best is not None
    return best


def _newton(trajectory: Trajectory, tau: Array, px: Array, py: Array,
            iterations: int = 6) -> Array:
    for _ in range(iterations):
        s = trajectory.sample(tau)
        dx, dy = s.x - px, s.y - py
        g = dx * s.vx + dy * s.vy
        h = s.vx * s.vx + s.vy * s.vy + dx * s.ax + dy * s.ay
        step = np.where(h > 0.0, g / np.where(h > 0.0, h, 1.0), 0.0)
        tau = tau - np.clip(step, -1e-2, 1e-2)
    return tau
