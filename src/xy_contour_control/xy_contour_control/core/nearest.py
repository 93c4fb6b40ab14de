"""The k nearest of a fixed set of points in the plane, exactly: what the true contour error
asks of a k-d tree (:mod:`.contour`), from a uniform grid of buckets and a compiled kernel.

scipy's ``cKDTree`` answered this before; importing ``scipy.spatial`` (with ``scipy.sparse``,
``scipy.linalg`` and scipy's array-API layer) was the largest single part of the start-up
of ``xyc sim`` and ``xyc score``. The answer is the same set: the ``k`` points of least
Euclidean distance (``sqrt(dx^2 + dy^2)``, as the tree computes it), in ascending order of
distance, equal distances in ascending order of index (the tree leaves their order open;
what :mod:`.contour` does with them does not depend on it). ``tests/test_trajectory_contour.py``
checks it against ``cKDTree`` itself.

The grid: cells of side ``h`` over the points' bounding box, the points sorted by cell. A
query looks at the cells ring by ring around the grid's cell nearest it (square rings of
cells), keeping the best ``k`` so far; the search ends once the ``k``-th is nearer than any
cell not yet looked at, or once the rings cover the whole grid.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from xy_interfaces_py.kernels import kernel, runnable

Array = NDArray[np.float64]

#: ``numba.prange`` where compiled (see :mod:`xy_interfaces_py.kernels`).
prange = range


@kernel
def _gap(a: float, lo: float, hi: float) -> float:
    """How far ``a`` lies outside ``[lo, hi]`` (0 inside)."""
    if a < lo:
        return lo - a
    if a > hi:
        return a - hi
    return 0.0


@kernel
def _to_cells(x: float, y: float, x0: float, y0: float, h: float, gx0: int, gx1: int,
              gy0: int, gy1: int) -> float:
    """The distance from ``(x, y)`` to the cells ``[gx0, gx1] x [gy0, gy1]`` (inf if none)."""
    if gx0 > gx1 or gy0 > gy1:
        return math.inf
    dx = _gap(x, x0 + gx0 * h, x0 + (gx1 + 1) * h)
    dy = _gap(y, y0 + gy0 * h, y0 + (gy1 + 1) * h)
    return math.sqrt(dx * dx + dy * dy)


@kernel
def nearest_in_grid(px: Array, py: Array, order: NDArray[np.int64],
                    starts: NDArray[np.int64], nx: int, ny: int, x0: float, y0: float,
                    h: float, qx: Array, qy: Array, dist: Array,
                    index: NDArray[np.int64]) -> None:
    """For every query ``(qx[m], qy[m])``: its ``k = dist.shape[1]`` nearest points of
    ``(px, py)`` into ``dist[m]`` and ``index[m]`` (ascending; a kernel, compiled with the
    queries shared among the cores). ``order`` lists the points cell by cell, the points of
    cell ``c = cy nx + cx`` at ``order[starts[c]:starts[c + 1]]``. The rings are of the
    grid's cell nearest the query (a query outside the grid starts at its edge); after each
    ring the search ends once the ``k``-th point found is nearer than every cell not yet
    looked at (the strips of the grid outside the rings so far)."""
    k = dist.shape[1]
    for m in prange(len(qx)):
        x, y = qx[m], qy[m]
        cx = min(max(int(math.floor(min(max((x - x0) / h, -1.0), nx + 1.0))), 0), nx - 1)
        cy = min(max(int(math.floor(min(max((y - y0) / h, -1.0), ny + 1.0))), 0), ny - 1)
        found = 0
        bound2 = math.inf
        r = 0
        while True:
            for gy in range(max(0, cy - r), min(ny - 1, cy + r) + 1):
                edge = gy == cy - r or gy == cy + r
                gx = max(0, cx - r) if edge else cx - r
                while gx <= min(nx - 1, cx + r):
                    if gx >= 0 and not (found == k and _to_cells(
                            x, y, x0, y0, h, gx, gx, gy, gy) > dist[m, k - 1]):
                        cell = gy * nx + gx
                        for s in range(starts[cell], starts[cell + 1]):
                            j = order[s]
                            dx = x - px[j]
                            dy = y - py[j]
                            d2 = dx * dx + dy * dy
                            if found == k and d2 > bound2:
                                continue  # (its root is above the k-th's: no root needed)
                            d = math.sqrt(d2)
                            if found == k and (d > dist[m, k - 1] or (
                                    d == dist[m, k - 1] and j > index[m, k - 1])):
                                continue
                            at = found if found < k else k - 1
                            while at > 0 and (dist[m, at - 1] > d or (
                                    dist[m, at - 1] == d and index[m, at - 1] > j)):
                                dist[m, at] = dist[m, at - 1]
                                index[m, at] = index[m, at - 1]
                                at -= 1
                            dist[m, at] = d
                            index[m, at] = j
                            if found < k:
                                found += 1
                            if found == k:
                                bound2 = dist[m, k - 1] * dist[m, k - 1] * (1.0 + 1e-14)
                    gx += 1 if edge or r == 0 else 2 * r
            rx0, rx1 = max(0, cx - r), min(nx - 1, cx + r)
            ry0, ry1 = max(0, cy - r), min(ny - 1, cy + r)
            if rx0 == 0 and ry0 == 0 and rx1 == nx - 1 and ry1 == ny - 1:
                break  # (every cell looked at)
            rest = min(_to_cells(x, y, x0, y0, h, 0, rx0 - 1, 0, ny - 1),
                       _to_cells(x, y, x0, y0, h, rx1 + 1, nx - 1, 0, ny - 1),
                       _to_cells(x, y, x0, y0, h, rx0, rx1, 0, ry0 - 1),
                       _to_cells(x, y, x0, y0, h, rx0, rx1, ry1 + 1, ny - 1))
            # (a hair inside the strips' edges: a point on a cell's edge may sit an ulp out)
            if found == k and dist[m, k - 1] < rest - 1e-9 * h:
                break
            r += 1


class Nearest:
    """The points ``(x, y)`` in a grid of buckets, for :meth:`query`."""

    def __init__(self, points: Array) -> None:
        points = np.ascontiguousarray(points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 2 or len(points) == 0:
            raise ValueError("points of shape (n, 2), n >= 1")
        self.n = len(points)
        self.px = np.ascontiguousarray(points[:, 0])
        self.py = np.ascontiguousarray(points[:, 1])
        self.x0, self.y0 = float(self.px.min()), float(self.py.min())
        wide = float(self.px.max()) - self.x0
        high = float(self.py.max()) - self.y0
        # about four cells a point over the box: a curve fills few of them, and a cell it
        # crosses holds a run of its samples (one cell a point held runs of about 57 of the
        # clover's dense samples; four, half that run and a kNN query a third faster)
        h = 0.5 * math.sqrt(wide * high / self.n) if wide > 0 and high > 0 else \
            max(wide, high) / self.n
        self.h = h if h > 0 else 1.0
        self.nx = int(wide / self.h) + 1
        self.ny = int(high / self.h) + 1
        cx = np.minimum((self.px - self.x0) // self.h, self.nx - 1).astype(np.int64)
        cy = np.minimum((self.py - self.y0) // self.h, self.ny - 1).astype(np.int64)
        cells = cy * self.nx + cx
        self.order = np.argsort(cells, kind="stable").astype(np.int64)
        self.starts = np.zeros(self.nx * self.ny + 1, dtype=np.int64)
        np.cumsum(np.bincount(cells, minlength=self.nx * self.ny), out=self.starts[1:])

    def query(self, queries: Array, k: int) -> tuple[Array, NDArray[np.int64]]:
        """The ``k`` nearest points of every query point (rows of ``queries``, shape
        ``(m, 2)``): their distances and indexes, each of shape ``(m, k)``, ascending."""
        if not 1 <= k <= self.n:
            raise ValueError(f"k = {k} of {self.n} points")
        queries = np.asarray(queries, dtype=np.float64).reshape(-1, 2)
        dist = np.full((len(queries), k), np.inf)
        index = np.full((len(queries), k), self.n, dtype=np.int64)
        runnable(nearest_in_grid, parallel=True)(
            self.px, self.py, self.order, self.starts, self.nx, self.ny, self.x0, self.y0,
            self.h, np.ascontiguousarray(queries[:, 0]), np.ascontiguousarray(queries[:, 1]),
            dist, index)
        return dist, index
