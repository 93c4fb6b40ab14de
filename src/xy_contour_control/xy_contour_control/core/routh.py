"""The Routh-Hurwitz stability test (pure): a table, its first column and the verdict.

General: any real polynomial, highest power first. Rows are computed normalised to a largest
entry of 1 and with the frequency scaled so that the table stays reliable on 10th-order
polynomials whose coefficients span 30 decades; zero first-column entries (epsilon method)
and zero rows (auxiliary polynomial) are handled. The verdicts are tested against
``numpy.roots``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Routh:
    """A Routh table: ``rows[i]`` is the row of ``s^(n-i)``; ``verdict`` is ``stable``,
    ``unstable`` (``sign_changes`` roots in the right half plane, the first at row
    ``first_change``) or ``marginal`` (roots on the imaginary axis: a row of zeros)."""

    rows: list[list[float]]
    verdict: str
    sign_changes: int
    first_change: int | None
    notes: list[str]

    @property
    def stable(self) -> bool:
        return self.verdict == "stable"

    def first_column(self) -> list[float]:
        return [r[0] for r in self.rows]


def routh(coefficients: Any, eps: float = 1e-9) -> Routh:
    """Routh table of ``sum c_k s^(n-k)`` (highest power first).

    Rows are computed normalised to a largest entry of 1 (a positive factor changes no sign,
    and the coefficients here span 20 orders of magnitude) and reported at their true scale.
    A zero in the first column is replaced by ``eps`` (the epsilon method); a row of zeros is
    replaced by the derivative of the auxiliary polynomial above it and makes the verdict at
    best ``marginal``."""
    c = [float(v) for v in np.atleast_1d(coefficients)]
    while c and c[0] == 0.0:
        c.pop(0)
    if not c:
        raise ValueError("the zero polynomial has no Routh table")
    if c[0] < 0:
        c = [-v for v in c]
    n = len(c) - 1
    width = n // 2 + 1
    # frequency scaling s = sigma * s': roots / sigma, signs unchanged, coefficients balanced
    tail = next((abs(v) for v in reversed(c) if v != 0.0), 1.0)
    last = max(k for k, v in enumerate(c) if v != 0.0) if any(c) else 0
    sigma = (tail / abs(c[0])) ** (1.0 / last) if last else 1.0
    c = [v / sigma ** k for k, v in enumerate(c)]

    def pad(row: list[float]) -> list[float]:
        return row + [0.0] * (width - len(row))

    def unit(row: list[float]) -> tuple[list[float], float]:
        m = max(abs(v) for v in row)
        return ([v / m for v in row], m) if m > 0 else (row, 1.0)

    scaled, scales = [], []
    for row in (pad(c[0::2]), pad(c[1::2])):
        r, m = unit(row)
        scaled.append(r)
        scales.append(m)
    notes: list[str] = []
    marginal = False
    if n >= 1 and max(abs(v) for v in pad(c[1::2])) == 0.0:
        scaled[1], scales[1] = unit([scaled[0][j] * (n - 2 * j) for j in range(width)])
        marginal = True
        notes.append(f"row s^{n - 1} is zero: derivative of the auxiliary polynomial")
    for i in range(2, n + 1):
        top, above = scaled[i - 2], scaled[i - 1]
        if abs(above[0]) < eps:
            above = [eps] + above[1:]
            scaled[i - 1] = above
            notes.append(f"zero in the first column at s^{n - (i - 1)}: replaced by epsilon")
        new = [(above[0] * top[j + 1] - top[0] * above[j + 1]) / above[0]
               if j + 1 < width else 0.0 for j in range(width)]
        size = max(abs(v) for v in new)
        if size < eps:  # a row of zeros: roots symmetric about the origin
            power = n - (i - 1)
            new = [above[j] * (power - 2 * j) for j in range(width)]
            marginal = True
            notes.append(f"row s^{power - 1} is zero: replaced by the derivative of the "
                         "auxiliary polynomial (roots on the imaginary axis)")
            size = max(abs(v) for v in new) or 1.0
            scales.append(scales[i - 1] * size)
        else:
            scales.append(scales[i - 2] * size)
        scaled.append([v / size for v in new])
    rows = [[v * k * sigma ** (i + 2 * j) for j, v in enumerate(r)]
            for i, (r, k) in enumerate(zip(scaled, scales))][:n + 1]
    first = [r[0] for r in scaled[:n + 1]]
    changes = 0
    first_change = None
    for i in range(1, len(first)):
        if (first[i] > 0) != (first[i - 1] > 0):
            changes += 1
            if first_change is None:
                first_change = i
    verdict = "unstable" if changes else ("marginal" if marginal else "stable")
    return Routh(rows, verdict, changes, first_change, notes)




#: A first-column entry of a normalised row at or below this counts as not positive in
#: :func:`clearly_stable_rows` (what is left of a zero after rounding).
TINY = 1e-12


@lru_cache(maxsize=16)
def _shift(n: int, delta: float) -> np.ndarray:
    """``M`` with ``c @ M.T`` the coefficients of ``p(z - delta)`` for the degree-``n``
    polynomial ``p`` of ``c`` (highest power first): ``M[i, k] = C(n-k, n-i) (-delta)^(i-k)``."""
    m = np.zeros((n + 1, n + 1))
    for i in range(n + 1):
        for k in range(i + 1):
            m[i, k] = math.comb(n - k, n - i) * (-delta) ** (i - k)
    return m


def clearly_stable_rows(coefficients: Any, margin: float) -> np.ndarray:
    """For every row of ``coefficients`` (a polynomial per row, highest power first, all of
    one degree ``n``): whether every root has a real part below ``-margin`` times the roots'
    geometric-mean modulus ``(c_n / c_0)^(1/n)``. The test: the polynomial frequency-scaled
    so that the geometric mean is 1 (``s = sigma z``, the scaling :func:`routh` uses), then
    shifted by ``margin`` (``z -> z - margin``), and Routh's first column of that all
    positive, rows normalised to a largest entry of 1, every row at once in numpy.

    A screen, sure only of one side: False wherever anything is in doubt (a coefficient that
    is not positive, which no stable polynomial has; a first-column entry at or below
    :data:`TINY`; anything not finite), and then :func:`routh` decides."""
    c = np.array(coefficients, dtype=np.float64, ndmin=2)
    rows, size = c.shape
    n = size - 1
    with np.errstate(all="ignore"):
        ok = np.isfinite(c).all(axis=1) & (c[:, 0] != 0.0)
        c = c / np.where(c[:, :1] != 0.0, c[:, :1], 1.0)
        ok &= (c > 0.0).all(axis=1)
        if n < 1:
            return ok
        sigma = np.where(ok, c[:, -1], 1.0) ** (1.0 / n)
        c = (c / sigma[:, None] ** np.arange(size)) @ _shift(n, margin).T
        width = n // 2 + 2
        prev, cur = np.zeros((rows, width)), np.zeros((rows, width))
        prev[:, :(n + 2) // 2] = c[:, 0::2]
        cur[:, :(n + 1) // 2] = c[:, 1::2]
        for _ in range(n - 1):
            lead = cur[:, :1]
            ok &= lead[:, 0] > TINY
            nxt = np.zeros_like(prev)
            nxt[:, :-1] = (lead * prev[:, 1:] - prev[:, :1] * cur[:, 1:]) / np.where(
                lead > TINY, lead, 1.0)
            scale = np.abs(nxt).max(axis=1, keepdims=True)
            ok &= scale[:, 0] > 0.0
            prev, cur = cur, nxt / np.where(scale > 0.0, scale, 1.0)
        ok &= cur[:, 0] > TINY
        ok &= np.isfinite(cur).all(axis=1)
    return ok
