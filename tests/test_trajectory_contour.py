"""Trajectories and contour error against closed-form answers."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from xy_contour_control.core import contour
from xy_contour_control.core.contour import contour_error_estimate, normal, true_contour_error
from xy_contour_control.core.trajectory import Circle, Clover, Line


@pytest.mark.parametrize("traj", [Clover(), Circle(), Line(0.3, 0.04)])
def test_derivatives_match_finite_differences(traj) -> None:  # type: ignore[no-untyped-def]
    t = np.linspace(0.05, 3.9, 200)
    h = 1e-6
    s, sp, sm = traj.sample(t), traj.sample(t + h), traj.sample(t - h)
    np.testing.assert_allclose(s.vx, (sp.x - sm.x) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(s.vy, (sp.y - sm.y) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(s.ax, (sp.vx - sm.vx) / (2 * h), atol=1e-5)
    np.testing.assert_allclose(s.ay, (sp.vy - sm.vy) / (2 * h), atol=1e-5)


def test_clover_geometry() -> None:
    c = Clover()
    assert c.repeats_after_s == pytest.approx(4.0)
    s = c.sample(np.array([0.0, 0.5, 1.0, 4.0]))
    assert s.x[0] == 0.0 and s.y[0] == 0.0
    speed = np.hypot(s.vx, s.vy)
    assert speed[0] == pytest.approx(0.0195 * math.pi)      # centre: q w
    assert speed[1] == pytest.approx(0.0195 * math.pi / 2)  # leaf tip: q w / 2
    tip_r = np.hypot(s.x[1], s.y[1])
    assert tip_r == pytest.approx(0.0195)
    # radius of curvature at the tip: q / 5
    curvature = abs(s.vx[1] * s.ay[1] - s.vy[1] * s.ax[1]) / speed[1] ** 3
    assert 1.0 / curvature == pytest.approx(0.0195 / 5)
    np.testing.assert_allclose([s.x[3], s.y[3]], [0.0, 0.0], atol=1e-15)


def test_estimate_sign_convention() -> None:
    # moving along +X (theta = 0): a point below the path (to the right) has eps > 0
    assert contour_error_estimate(0.0, 1e-6, 0.0, 1.0) == pytest.approx(1e-6)
    # moving along +Y (theta = 90 deg): a point at +x (to the right) has e_x < 0, eps > 0
    assert contour_error_estimate(-1e-6, 0.0, 1.0, 0.0) == pytest.approx(1e-6)


@given(st.floats(-math.pi, math.pi), st.floats(-1e-3, 1e-3), st.floats(-1e-2, 1e-2))
def test_estimate_is_exact_on_a_line(angle: float, offset: float, along: float) -> None:
    """On a straight line the first-order estimate is exact for any point."""
    nx, ny = normal(angle)
    tx, ty = math.cos(angle), math.sin(angle)
    ref = np.array([0.02 * tx, 0.02 * ty])
    point = ref + along * np.array([tx, ty]) - offset * np.array([nx, ny])
    ex, ey = ref - point
    eps = contour_error_estimate(ex, ey, math.sin(angle), math.cos(angle))
    assert eps == pytest.approx(offset, abs=1e-15)
    line = Line(angle, 0.05)
    true = true_contour_error(line, np.array([0.4]), point[:1], point[1:])
    assert true[0] == pytest.approx(offset, abs=1e-15)


def test_true_error_on_a_circle() -> None:
    circle = Circle(0.01, 2.0)
    t = np.linspace(0, 2, 50, endpoint=False)
    s = circle.sample(t)
    for radius in (0.0099, 0.0101):
        angle = np.arctan2(s.y, s.x + 0.01)
        px, py = radius * np.cos(angle) - 0.01, radius * np.sin(angle)
        # lag the reference time: the closest point search must not depend on it
        err = true_contour_error(circle, t + 0.01, px, py)
        # counter-clockwise: the outside is to the right, eps > 0
        np.testing.assert_allclose(err, radius - 0.01, atol=1e-12)


def test_true_error_on_the_clover_normal_offsets() -> None:
    clover = Clover()
    t = np.linspace(0.1, 3.9, 400)
    s = clover.sample(t)
    nx, ny = normal(s.theta)
    d = 3e-6
    err = true_contour_error(clover, t - 0.005, s.x - d * nx, s.y - d * ny)
    np.testing.assert_allclose(err, d, atol=1e-10)


def test_true_error_near_the_centre_uses_the_other_branch() -> None:
    """At the origin the clover crosses itself at right angles (heading +Y at t = 0, -X at
    t = 1 s). A point 5 um off the t = 1 s branch but 1 um beside the other branch is 1 um from
    the curve: the search is global, not limited to the point's own reference time."""
    clover = Clover()
    s = clover.sample(np.array([0.0, 1.0]))
    assert abs(s.vx[0]) < 1e-12 and s.vy[0] > 0 and s.vx[1] < 0 and abs(s.vy[1]) < 1e-12
    err = true_contour_error(clover, np.array([1.0]), np.array([1e-6]), np.array([-5e-6]))
    assert abs(err[0]) == pytest.approx(1e-6, rel=1e-2)


@pytest.mark.parametrize("traj", [Clover(), Circle(0.01, 2.0), Clover(0.01, 2 * math.pi)],
                         ids=["clover", "circle", "small-fast-clover"])
def test_the_foot_point_search_agrees_with_the_direct_method(traj) -> None:  # type: ignore[no-untyped-def]
    """The dense-table search with its clearance test against the direct method (a k-d
    tree over the whole curve and Newton on the closed form), on 3,000 points scattered up
    to about 1 mm around the whole path (each with a reference time that may be far from
    its foot) and 400 around the clover's centre crossing, where another branch is nearer:
    equal to rounding, signs included. (This found both searches wrong there: each seeded
    its global search with the nearest dense sample only, which can lie on a pass of the
    curve 24 nm farther than another.)"""
    from xy_contour_control.core.contour import true_contour_error_newton

    rng = np.random.default_rng(11)
    period = traj.repeats_after_s
    tt = rng.uniform(0.0, period, 3000)
    s = traj.sample(tt)
    px = s.x + rng.normal(0.0, 3e-4, tt.size)
    py = s.y + rng.normal(0.0, 3e-4, tt.size)
    lagged = (tt + rng.normal(0.0, 0.02, tt.size)) % period
    cx = rng.normal(0.0, 2e-5, 400)  # around the origin, where the clover crosses itself
    cy = rng.normal(0.0, 2e-5, 400)
    ct = rng.uniform(0.0, period, 400)
    for times, xs, ys in ((lagged, px, py), (ct, cx, cy)):
        fast = true_contour_error(traj, times, xs, ys)
        direct = true_contour_error_newton(traj, times, xs, ys)
        assert np.max(np.abs(fast - direct)) < 1e-14, np.argmax(np.abs(fast - direct))
        assert np.all(np.abs(fast) <= np.hypot(xs - traj.sample(times).x,
                                               ys - traj.sample(times).y) + 1e-15)
    # and against brute force near the crossing: the nearest of 2 million samples of the
    # curve (spaced gap = |v| T apart, so at most gap^2 / 8 / d farther than the curve itself
    # for a point d away from it, gap / 2 on it) and the side that sample lies on
    from scipy.spatial import cKDTree

    tau = np.linspace(0.0, period, 2_000_000, endpoint=False)
    dense = traj.sample(tau)
    gap = float(np.max(np.hypot(dense.vx, dense.vy))) * (tau[1] - tau[0])
    nearest, at = cKDTree(np.column_stack([dense.x, dense.y])).query(np.column_stack([cx, cy]))
    side = -np.sin(dense.theta[at]) * (dense.x[at] - cx) + np.cos(dense.theta[at]) * (
        dense.y[at] - cy)
    slack = np.minimum(gap / 2, gap * gap / 8 / np.maximum(nearest - gap / 2, 1e-300))
    fast = true_contour_error(traj, ct, cx, cy)
    assert np.all(np.abs(fast) <= nearest + 1e-15)
    assert np.all(np.abs(fast) >= nearest - slack - 1e-15), np.max(nearest - np.abs(fast))
    clear = nearest > 4 * gap  # (the side of a point on the curve is a matter of rounding)
    assert clear.sum() > 300 and np.array_equal(np.sign(fast[clear]), np.sign(side[clear]))


@pytest.mark.parametrize("traj", [Clover(), Circle(0.01, 2.0), Circle(0.001, 0.5),
                                  Clover(0.001, math.pi)],
                         ids=["clover", "circle", "small-circle", "small-clover"])
def test_the_path_clearance_bounds_the_distance_to_the_rest_of_the_curve(traj) -> None:  # type: ignore[no-untyped-def]
    """The clearance that decides which points need a global search is a lower bound of each
    sample's distance to the curve outside its exclusion arc (brute force over every dense
    sample: a bound too high would skip the other branch; one too low only sends more points
    to the global search, which gives the same answer slower); the exclusion arc is
    min(1 mm, half the smallest radius of curvature)."""
    from xy_contour_control.core.contour import PathTable

    period = traj.repeats_after_s
    table = PathTable.of(traj, period, True)
    s = traj.sample(np.linspace(0.0, period, 20_001)[:-1])
    radius = np.min(np.hypot(s.vx, s.vy) ** 3 / np.abs(s.vx * s.ay - s.vy * s.ax))
    assert table.exclusion_m == pytest.approx(min(1e-3, 0.5 * radius), rel=1e-3)
    xy = table.dense[:, :2]
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    total = arc[-1] + float(np.hypot(*(xy[0] - xy[-1])))
    rng = np.random.default_rng(5)
    near_centre = np.flatnonzero(np.hypot(*xy.T) < 2e-3)
    probe = np.concatenate([rng.choice(len(xy), 60, replace=False),
                            rng.choice(near_centre, min(60, len(near_centre)), replace=False)])
    for j in probe:
        along = np.abs(arc - arc[j])
        outside = np.minimum(along, total - along) > table.exclusion_m
        true = float(np.min(np.hypot(*(xy[outside] - xy[j]).T)))
        assert table.clearance_m[j] <= true, (j, table.clearance_m[j], true)


def test_the_reference_table_in_chunks_is_the_samples_of_its_steps() -> None:
    """Built block by block (4,096 steps a block), the table of 10,000 steps is the
    trajectory sampled at each step's time, the last partial block included."""
    from xy_contour_control.core.trajectory import REFERENCE_CHUNK, reference_table

    steps = 2 * REFERENCE_CHUNK + 1808
    table = reference_table(Clover(), steps, 1e-4)
    direct = Clover().sample(np.arange(steps) * 1e-4)
    for name in ("x", "y", "vx", "vy", "ax", "ay"):
        np.testing.assert_allclose(getattr(table, name), getattr(direct, name), rtol=0,
                                   atol=1e-15)


def _line_table(n: int, spacing: float, speed: float = 0.1) -> np.ndarray:
    """The dense table ``(x, y, vx, vy, ax, ay)`` of the line ``y = 0`` run at ``speed``."""
    tau = np.arange(n) * spacing
    zeros = np.zeros(n)
    return np.column_stack([speed * tau, zeros, np.full(n, speed), zeros, zeros, zeros])


def _circle_table(n: int, radius: float = 0.01) -> tuple[np.ndarray, float]:
    """One turn of a circle run counter-clockwise in 1 s, ``n`` samples (periodic)."""
    w = 2 * math.pi
    tau = np.arange(n) / n
    c, s = np.cos(w * tau), np.sin(w * tau)
    r = radius
    return np.column_stack([r * c, r * s, -r * w * s, r * w * c, -r * w * w * c,
                            -r * w * w * s]), 1.0 / n


def test_the_foot_search_stays_on_an_open_curve_and_wraps_on_a_closed_one() -> None:
    """:func:`contour.foot_point` from a sample far from the foot: on an open curve (a line)
    a point beyond the end has its foot index at the last sample, one before the start at the
    first, at the perpendicular distance (left of the path negative); on a closed one (a
    circle) the index wraps past the end to the foot's sample."""
    spacing = 1e-3
    line = _line_table(100, spacing)
    for px, j0, j_end in ((0.2 * 0.1, 0, 99), (-0.05 * 0.1, 99, 0)):
        for py, sign in ((2e-6, -1.0), (-3e-6, 1.0)):
            dist, j = contour.foot_point(line, spacing, False, j0, px, py)
            assert j == j_end
            assert dist == pytest.approx(sign * abs(py), rel=1e-9)
    circle, step = _circle_table(1000)
    for seed, angle, expected in ((995, 0.0025 * 2 * math.pi, 2.5), (3, -0.004 * 2 * math.pi,
                                                                       996.0)):
        px, py = 0.0105 * math.cos(angle), 0.0105 * math.sin(angle)
        dist, j = contour.foot_point(circle, step, True, seed, px, py)
        assert abs(j - expected) <= 0.5  # the sample nearest the foot
        assert dist == pytest.approx(0.0005, rel=1e-9)  # outside a counter-clockwise turn: right


def test_a_straight_path_has_the_widest_exclusion_arc() -> None:
    """A line bends nowhere (no radius of curvature): its exclusion arc is the 1 mm cap."""
    from xy_contour_control.core.contour import PathTable

    table = PathTable.of(Line(), 2.0, False)
    assert table.exclusion_m == 1e-3


@pytest.mark.parametrize("shape", ["clover", "line", "one point"])
def test_the_nearest_samples_are_the_k_d_trees(shape: str) -> None:
    """The grid search finds what scipy's k-d tree finds: the same distances to the last
    bit and the same points (where no two are at one distance), for queries on the curve,
    near it, far off and outside its box, k from 1 to 64; a k past the points is refused."""
    from scipy.spatial import cKDTree

    from xy_contour_control.core.nearest import Nearest

    rng = np.random.default_rng(11)
    t = np.linspace(0.0, 2 * math.pi, 20_000, endpoint=False)
    if shape == "clover":
        r = 0.01 * np.sin(2 * t)
        points = np.column_stack([r * np.cos(t), r * np.sin(t)])
    elif shape == "line":
        points = np.column_stack([t * 1e-3, np.zeros_like(t)])  # (a box of no height)
    else:
        points = np.array([[0.002, -0.001]])
    grid, tree = Nearest(points), cKDTree(points)
    for scale in (1e-6, 1e-3, 0.05, 10.0):
        queries = points[rng.integers(0, len(points), 300)] + rng.normal(0.0, scale, (300, 2))
        for k in sorted({1, 16, 64, len(points)} & set(range(1, min(64, len(points)) + 1))):
            dist, index = grid.query(queries, k)
            expected, where = tree.query(queries, k=k)
            expected, where = expected.reshape(dist.shape), where.reshape(dist.shape)
            assert np.array_equal(dist, expected), (scale, k)
            apart = np.all(np.diff(expected, axis=1) > 0, axis=1)  # (no tie in a row)
            assert np.array_equal(index[apart], where[apart]), (scale, k)
            assert (np.diff(dist, axis=1) >= 0).all()
    with pytest.raises(ValueError):
        grid.query(points[:1], len(points) + 1)
