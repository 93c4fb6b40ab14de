"""Safety limits: what trips a run, the same in ``xyc sim``, the fast engine and the graph.

Per axis, at every step ``k``, after the controller computed its command (the configuration's
``limits`` section, :class:`~xy_interfaces_py.config.LimitsParams`):

* following error ``|p*_k - p_k| > max(MIN_FERROR, FERROR |v*_k| / v_max)`` (LinuxCNC's rule:
  a fast axis may lag more than one at rest);
* the encoder reading outside the soft travel limits ``+-travel_m``;
* the command at the peak force for more than ``saturation_s``.

And the contour error estimate ``|eps_k| > contour_error_m``, checked where it is computed
(the coupling law, before the axes).

The safe action is a quick stop: the run ends at the tripping step, the plant is not advanced
any further (the stage stays where it is; in this simulation that is the ideal of a drive's
quick stop), the trip is latched in the run's end marker (status ``tripped``, with the values
that caused it), and ``xyc sim`` raises the same :class:`~xy_interfaces_py.errors.SafetyTrip`.
Trajectories that leave the travel limits are refused when loaded (:func:`check_travel`).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from xy_interfaces_py.config import ExperimentConfig
from xy_interfaces_py.errors import ConfigError, SafetyTrip
from xy_interfaces_py.kernels import kernel

from .trajectory import Trajectory

FOLLOWING, TRAVEL, SATURATION, CONTOUR = 1, 2, 3, 4


@kernel
def axis_limit(ref_p: float, ref_v: float, meas_p: float, force: float, peak: float,
               saturated: float, min_ferror: float, ferror: float, vmax: float, travel: float,
               max_saturated: float) -> tuple[int, float, float, float]:
    """``(code, saturated steps, value, limit)`` of one axis at one step (a kernel): code 0
    (within), :data:`FOLLOWING`, :data:`TRAVEL` or :data:`SATURATION`. Inputs that are not
    finite are the input guard's (:mod:`.guard`): no limit judges them."""
    error = ref_p - meas_p
    if error - error != 0.0:
        return 0, saturated, 0.0, 0.0
    allowed = ferror * abs(ref_v) / vmax
    if allowed < min_ferror:
        allowed = min_ferror
    if abs(error) > allowed:
        return FOLLOWING, saturated, error, allowed
    if meas_p > travel or meas_p < -travel:
        return TRAVEL, saturated, meas_p, travel
    if force >= peak or force <= -peak:
        saturated += 1.0
    else:
        saturated = 0.0
    if saturated > max_saturated:
        return SATURATION, saturated, saturated, max_saturated
    return 0, saturated, 0.0, 0.0


@kernel
def contour_beyond(eps: float, limit: float) -> bool:
    """Whether a (finite) contour error estimate is beyond its limit (a kernel)."""
    return eps - eps == 0.0 and abs(eps) > limit


def _um(value_m: float) -> str:
    um = value_m * 1e6
    if abs(um) < 1e3:
        return f"{um:.3f} um"
    return f"{um:.1f} um" if abs(um) < 1e7 else f"{um:.3g} um"


def reason(code: int, axis: str, value: float, limit: float, period_s: float) -> str:
    """The line a trip reports (the same everywhere)."""
    if code == FOLLOWING:
        return f"{axis} following error {_um(value)} beyond the limit {_um(limit)}"
    if code == TRAVEL:
        return (f"{axis} position {_um(value)} outside the soft limits +-{_um(limit)}")
    if code == SATURATION:
        return (f"{axis} force at the peak for {value * period_s * 1e3:.1f} ms (limit "
                f"{limit * period_s * 1e3:.1f} ms)")
    return f"contour error {_um(value)} beyond the limit {_um(limit)}"


def trip(code: int, axis: str, value: float, limit: float, step: int,
         period_s: float) -> SafetyTrip:
    return SafetyTrip("limits", reason(code, axis, value, limit, period_s), step)


def saturation_steps(config: ExperimentConfig) -> float:
    """``limits.saturation_s`` in steps."""
    return float(round(config.limits.saturation_s / config.experiment.period_s))


@lru_cache(maxsize=32)
def trajectory_reach(trajectory: Trajectory, span_s: float, samples: int) -> float:
    """The largest ``|x|`` or ``|y|`` of ``trajectory`` over ``samples`` times evenly over
    ``[0, span_s]`` [m] (kept for the next configuration with the same path: a sweep's)."""
    s = trajectory.sample(np.linspace(0.0, span_s, samples))
    return float(max(np.max(np.abs(s.x)), np.max(np.abs(s.y))))


def check_travel(config: ExperimentConfig, trajectory: Trajectory) -> None:
    """Refuse a trajectory that leaves the soft travel limits (sampled over the run, or one
    period of a periodic one, at most 200,000 points)."""
    span = config.experiment.duration_s
    if trajectory.repeats_after_s:
        span = min(span, trajectory.repeats_after_s)
    reach = trajectory_reach(trajectory, span, min(200_000, max(2, config.experiment.steps)))
    travel = config.limits.travel_m
    if reach > travel:
        raise ConfigError("limits.travel_m", f">= the trajectory's reach {reach * 1e3:.3f} mm "
                          "(the soft travel limits must hold the whole path)", travel)
