"""The paper's metrics (43)-(46) over a window of a run.

For samples ``e_k`` taken every ``T`` seconds inside the window ``[t0, t1]`` (both ends
included)::

    rms = sqrt(mean(e_k^2))      (43), (45): (1/T) int e^2 dt by the rectangle rule
    max = max |e_k|              (44), (46)

Reported in micrometres. Beside them, for a study (a tuner must see what a gain costs in
force): per axis the force command's rms and the rms of its change from one period to the next,
in newtons over the same window (:func:`force_figures_n`).

The default window skips the first 0.2 s of the run, where every controller settles from rest
onto a reference that starts with full speed (the clover starts at the origin at ``q pi`` =
61 mm/s), and ends at the last sample.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from xy_interfaces_py.errors import InputError

UM_PER_M = 1e6


def window_mask(t: NDArray[np.float64], t0: float, t1: float) -> NDArray[np.bool_]:
    mask = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
    if not mask.any():
        raise InputError(f"the scoring window [{t0:g}, {t1:g}] s holds no sample "
                         f"(the run covers [{t[0]:g}, {t[-1]:g}] s)")
    return mask


def max_rms_um(signal_m: NDArray[np.float64]) -> dict[str, float]:
    """``{"max": max|e|, "rms": rms(e)}`` in micrometres."""
    signal = np.asarray(signal_m, dtype=float)
    return {"max": float(np.max(np.abs(signal)) * UM_PER_M),
            "rms": float(np.sqrt(np.mean(signal * signal)) * UM_PER_M)}


def force_figures_n(force_n: NDArray[np.float64]) -> dict[str, float | None]:
    """``{"rms": rms(F_k), "change_rms": rms(F_k - F_{k-1}), "max": max |F_k|}`` [N] of a
    force command sampled
    every period. The change from one period to the next is where encoder quantisation,
    amplified by the loop gains, shows (the default M3 carries tens of newtons of it on X);
    a smooth command has a change rms far below its rms. None for a figure whose samples are
    not all finite (a command topic missing from a bag)."""
    force = np.asarray(force_n, dtype=float)
    finite = bool(np.isfinite(force).all()) and force.size > 0
    change = np.diff(force)
    return {"rms": float(np.sqrt(np.mean(force * force))) if finite else None,
            "change_rms": float(np.sqrt(np.mean(change * change)))
            if finite and change.size else None,
            "max": float(np.max(np.abs(force))) if finite else None}


def score(t: NDArray[np.float64], signals: Mapping[str, NDArray[np.float64]], t0: float,
          t1: float) -> dict[str, object]:
    """Metrics of the signals ``eps_est``, ``eps_true``, ``ex``, ``ey`` [m] over ``[t0, t1]``,
    and of the force commands ``cmd_x``, ``cmd_y`` [N] where given."""
    mask = window_mask(t, t0, t1)
    out: dict[str, object] = {
        "window_s": [float(t0), float(t1)],
        "contour_error_um": {"estimated": max_rms_um(signals["eps_est"][mask]),
                             "true": max_rms_um(signals["eps_true"][mask])},
        "axis_error_um": {"x": max_rms_um(signals["ex"][mask]),
                          "y": max_rms_um(signals["ey"][mask])},
    }
    if "cmd_x" in signals and "cmd_y" in signals:
        out["force_n"] = {axis: force_figures_n(signals[f"cmd_{axis}"][mask])
                          for axis in ("x", "y")}
    return out


def _max_rms_rows(rows_m: NDArray[np.float64]) -> list[dict[str, float]]:
    """:func:`max_rms_um` of every row (the same bits: numpy reduces each row of a
    C-contiguous array as it reduces that row alone)."""
    peak = np.max(np.abs(rows_m), axis=1) * UM_PER_M
    rms = np.sqrt(np.mean(rows_m * rows_m, axis=1)) * UM_PER_M
    return [{"max": float(p), "rms": float(r)} for p, r in zip(peak, rms)]


def _force_rows(rows_n: NDArray[np.float64]) -> list[dict[str, float | None]]:
    """:func:`force_figures_n` of every row."""
    if rows_n.shape[1] == 0 or not np.isfinite(rows_n).all():
        return [force_figures_n(row) for row in rows_n]
    change = np.diff(rows_n, axis=1)
    rms = np.sqrt(np.mean(rows_n * rows_n, axis=1))
    peak = np.max(np.abs(rows_n), axis=1)
    change_rms = (np.sqrt(np.mean(change * change, axis=1)) if change.shape[1]
                  else [None] * len(rows_n))
    return [{"rms": float(r), "change_rms": None if c is None else float(c),
             "max": float(p)} for r, c, p in zip(rms, change_rms, peak)]


def score_rows(t: NDArray[np.float64], signals: Mapping[str, NDArray[np.float64]],
               t0: float, t1: float) -> list[dict[str, object]]:
    """:func:`score` of many runs sampled at the same times ``t`` at once: every signal a
    2-D array with one row per run (a 1-D signal is shared by every run). The same numbers,
    bit for bit, as :func:`score` of each row (``tests/test_metrics.py``)."""
    mask = window_mask(t, t0, t1)
    inside = np.flatnonzero(mask)
    first, last = int(inside[0]), int(inside[-1])
    # (the samples of a window over rising times are one run of them: a slice, no copy)
    window: slice | NDArray[np.bool_] = (slice(first, last + 1)
                                         if last - first + 1 == len(inside) else mask)
    rows = max(len(v) for v in signals.values() if np.ndim(v) == 2)
    picked = {name: np.broadcast_to(np.asarray(v, dtype=float)[..., window],
                                    (rows, len(inside)))
              for name, v in signals.items()}
    figures = {name: _max_rms_rows(picked[name]) for name in ("eps_est", "eps_true", "ex", "ey")}
    forces = ({axis: _force_rows(picked[f"cmd_{axis}"]) for axis in ("x", "y")}
              if "cmd_x" in signals and "cmd_y" in signals else None)
    bounds = [float(t0), float(t1)]
    out: list[dict[str, object]] = []
    for k in range(rows):
        one: dict[str, object] = {
            "window_s": list(bounds),
            "contour_error_um": {"estimated": figures["eps_est"][k],
                                 "true": figures["eps_true"][k]},
            "axis_error_um": {"x": figures["ex"][k], "y": figures["ey"][k]},
        }
        if forces is not None:
            one["force_n"] = {axis: forces[axis][k] for axis in ("x", "y")}
        out.append(one)
    return out

