"""The offline simulator: the core objects in one loop, no ROS.

Step ``k`` (time ``t_k = k T``), in the order the node graph runs it:

1. the plant's encoders give ``p_k`` (measured state stamped ``k``);
2. the coupling law computes ``eps_k`` and the compensation from ``p*_k`` and ``p_k``;
3. each axis controller steps on ``(p*_k, p_k, compensation_{k-d})`` and returns its force
   command stamped ``k`` (``d`` = ``experiment.coupling_delay_steps``; before step ``d`` the
   delayed compensation is zero), each followed by its check of the limits
   (:mod:`.limits`; the contour limit right after the coupling law);
4. the plant integrates from ``t_k`` to ``t_{k+1}`` with both commands held.

The run records one row per step (see :data:`.trace.TRACE_COLUMNS`).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from xy_interfaces_py.config import ENGINES, ExperimentConfig
from xy_interfaces_py.contract import ZERO, Compensation, ParameterChange
from xy_interfaces_py.errors import ConfigError

from . import experiment, limits
from .limits import saturation_steps
from .trace import RAW_COLUMNS, Trace, derive_trace
from .trajectory import reference_table


def simulate(config: ExperimentConfig, progress: Callable[[int, int], None] | None = None,
             engine: str = "fast", full: bool = True,
             changes: Sequence[ParameterChange] = ()) -> Trace:
    """Run the experiment offline and return its trace (both engines give the same bits).
    ``full`` False: the fast engine keeps only what the metrics need (see
    :func:`.engine.simulate_fast`); the reference always keeps everything. ``changes``:
    run-time parameter changes as a graph's bag records them (the reference engine runs
    them)."""
    if changes:
        return simulate_reference(config, progress, changes)
    if engine == "fast":
        from .engine import simulate_fast

        return simulate_fast(config, progress, full)
    if engine != "reference":
        raise ConfigError("engine", " or ".join(ENGINES), engine)
    return simulate_reference(config, progress)


def simulate_reference(config: ExperimentConfig,
                       progress: Callable[[int, int], None] | None = None,
                       changes: Sequence[ParameterChange] = ()) -> Trace:
    """The experiment, stepped by the core objects in plain Python (the reference).
    ``changes`` (run-time parameter changes, :class:`~xy_interfaces_py.contract.
    ParameterChange`): from each change's step on, the controllers and the coupling law run
    with its values, each continuing from its state, as the nodes do."""
    from .engine import check_memory

    check_memory(config, "reference")
    started = time.perf_counter()
    n = config.experiment.steps
    dt = config.experiment.period_s
    t = np.arange(n, dtype=np.float64) * dt
    ref = reference_table(experiment.trajectory(config), n, dt)
    rx, ry = ref.x.tolist(), ref.y.tolist()
    rvx, rvy, rax, ray = ref.vx.tolist(), ref.vy.tolist(), ref.ax.tolist(), ref.ay.tolist()
    times = t.tolist()
    plant = experiment.plant(config)
    ax_x, ax_y = plant.axes
    ctrl_x = experiment.axis_controller(config, "x")
    ctrl_y = experiment.axis_controller(config, "y")
    coupling = experiment.coupling_law(config)
    delay = config.experiment.coupling_delay_steps
    pending: deque[tuple[Compensation, Compensation]] = deque([(ZERO, ZERO)] * delay)
    lim = config.limits
    limit_args = (lim.min_following_error_m, lim.following_error_m, lim.max_velocity_mps,
                  lim.travel_m, saturation_steps(config))
    peak_x, peak_y = ax_x.params.peak_force_n, ax_y.params.peak_force_n
    sat_x = sat_y = 0.0
    rows: list[tuple[float, ...]] = []
    append = rows.append
    report_every = max(1, n // 20)
    schedule = change_schedule(changes)
    next_change = min(schedule, default=-1)
    start = config
    for k in range(n):
        if k == next_change:  # (an int compare a step; the schedule only when it is due)
            config = experiment.load_experiment(None, {**config.values, **schedule[k]})
            next_change = min((j for j in schedule if j > k), default=-1)
            ctrl_x = experiment.retuned(ctrl_x, config, "x")
            ctrl_y = experiment.retuned(ctrl_y, config, "y")
            coupling = experiment.coupling_law(config)
        mx, my = plant.measured()
        eps, comp_x, comp_y = coupling.step(rx[k], ry[k], rvx[k], rvy[k], mx, my, rax[k],
                                            ray[k], times[k])
        if limits.contour_beyond(eps, lim.contour_error_m):
            raise limits.trip(limits.CONTOUR, "", eps, lim.contour_error_m, k, dt)
        if delay:
            pending.append((comp_x, comp_y))
            use_x, use_y = pending.popleft()
        else:
            use_x, use_y = comp_x, comp_y
        fx = ctrl_x.step(rx[k], rvx[k], rax[k], mx, use_x[0], use_x[1], use_x[2], dt)
        code, sat_x, value, bound = limits.axis_limit(rx[k], rvx[k], mx, fx, peak_x, sat_x,
                                                      *limit_args)
        if code:
            raise limits.trip(code, "x", value, bound, k, dt)
        fy = ctrl_y.step(ry[k], rvy[k], ray[k], my, use_y[0], use_y[1], use_y[2], dt)
        code, sat_y, value, bound = limits.axis_limit(ry[k], rvy[k], my, fy, peak_y, sat_y,
                                                      *limit_args)
        if code:
            raise limits.trip(code, "y", value, bound, k, dt)
        px, vx, py, vy = ax_x.position_m, ax_x.velocity_mps, ax_y.position_m, ax_y.velocity_mps
        plant.step(fx, fy, times[k], dt)
        (load_x, load_y), (mass_x, mass_y) = plant.load_force_n, plant.added_mass_kg
        append((mx, my, px, py, vx, vy, fx, fy, eps, *use_x, *use_y,
                *ctrl_x.state(), *ctrl_y.state(), ax_x.force_n, ax_y.force_n, load_x, load_y,
                mass_x, mass_y))
        if progress is not None and (k + 1) % report_every == 0:
            progress(k + 1, n)
    table: NDArray[np.float64] = np.asarray(rows, dtype=np.float64)
    raw: dict[str, NDArray[np.float64]] = {
        "ref_x": ref.x, "ref_y": ref.y, "ref_vx": ref.vx, "ref_vy": ref.vy,
        "ref_ax": ref.ax, "ref_ay": ref.ay}
    for index, name in enumerate(RAW_COLUMNS):
        raw[name] = table[:, index]
    data = derive_trace(start, raw)
    return Trace(config=start, data=data, wall_s=time.perf_counter() - started)


def change_schedule(changes: Sequence[ParameterChange]) -> dict[int, dict[str, object]]:
    """The values that change at each step (YAML text read as ROS reads it), in order."""
    from xy_interfaces_py.parameters import load_yaml

    schedule: dict[int, dict[str, object]] = {}
    for change in sorted(changes, key=lambda c: c.step):
        values = schedule.setdefault(change.step, {})
        values.update({k: load_yaml(v) for k, v in change.values.items()})
    return schedule
