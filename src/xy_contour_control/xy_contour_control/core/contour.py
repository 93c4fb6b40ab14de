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

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from .trajectory import Line, Trajectory

Array = NDArray[np.float64]


def contour_error_estimate(ex: float, ey: float, sin_theta: float, cos_theta: float) -> float:
    """Eq. (4)-(5): ``eps = -sin(theta) e_x + cos(theta) e_y`` [m]."""
    return -sin_theta * ex + cos_theta * ey


def normal(theta: float | Array) -> tuple[float | Array, float | Array]:
    """Left unit normal ``(n_x, n_y) = (-sin theta, cos theta)`` of the tangent angle."""
    return -np.sin(theta), np.cos(theta)


def true_contour_error(trajectory: Trajectory, t: Array, px: Array, py: Array,
                       horizon_s: float | None = None) -> Array:
    """Signed shortest distance [m] from the points ``(px, py)`` to the reference curve.

    For a :class:`Line` the distance is exact. For other curves the whole path (one period, or
    ``[0, max(t) + 1 s]`` if it does not repeat) is sampled densely, a k-d tree finds the
    nearest sample of every point (globally, so at the clover's centre crossing the other
    branch counts too), and Newton's method on ``(r(tau) - p) . r'(tau) = 0`` refines it from
    that sample and from the point's own reference time.
    """
    t = np.asarray(t, dtype=float)
    px = np.asarray(px, dtype=float)
    py = np.asarray(py, dtype=float)
    if isinstance(trajectory, Line):
        s = trajectory.sample(t)
        theta = s.theta
        # distance to the infinite line through the origin along theta
        return np.sin(theta) * px - np.cos(theta) * py
    repeats = trajectory.repeats_after_s
    span = repeats if repeats else float(np.max(t)) + 1.0
    if horizon_s is not None:
        span = horizon_s
    n_dense = max(20_000, int(span / 2e-5))
    tau = np.linspace(0.0, span, n_dense, endpoint=repeats is None)
    dense = trajectory.sample(tau)
    tree = cKDTree(np.column_stack([dense.x, dense.y]))
    _, index = tree.query(np.column_stack([px, py]))
    best = None
    for seed in (tau[index], t):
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
