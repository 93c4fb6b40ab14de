"""The fast engine: the offline experiment compiled, for one run or many scenarios at once.

Same math, compiled. The step below (:func:`run_steps`) is the loop of
:func:`.simulator.simulate` written on arrays; every law it applies is a core *kernel*, the
very function the reference objects and the nodes call: :func:`.coupling.coupling_law`,
:func:`.cascade.cascade_law` (M1/M2), :func:`.ladrc.ladrc_law` (M3),
:func:`xy_plant_sim.core.pmlsm.axis_step` (both current models, friction, RK4),
:func:`xy_plant_sim.core.disturbance.sample_loads` (the paper's cases and the user's events)
and :func:`xy_plant_sim.core.plant.quantise` (encoders). Their constants come from the
reference objects themselves (:func:`pack` builds the plant, the controllers and the coupling
law of a configuration with :mod:`.experiment` and reads their derived gains), so a change to
a law or to its tuning reaches both paths at once. Only the glue is written here: the order of
a step, the cross-axis delay line and the non-finite input guard of :mod:`.guard` (hold the
last good inputs, trip after ``control.max_bad_input_steps``).

Why numba: the loop is sequential in time (each step needs the last), so vectorised numpy can
only run scenarios side by side, one Python-level step at a time (measured: about 1.5 us per
step for 256 scenarios, far from one scenario's compiled 0.15 us); numba compiles the very
Python functions the reference runs, needs no second language and caches its machine code on
disk. The compiled kernels round exactly as the interpreted ones (no ``fastmath``, no FMA
contraction, the same libm): the fast trace equals the reference trace bit for bit
(``tests/test_engine.py``).

A scenario is a configuration; any number of them run together (:func:`run_batch`), each
with its own parameters (masses, friction, gains, delay, events, encoder, current model,
controller, law form). Scenarios that share the trajectory, the period and the length share
one reference table; the rest run in groups.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from xy_interfaces_py.config import ExperimentConfig
from xy_interfaces_py.errors import InputError, SafetyTrip
from xy_interfaces_py.kernels import compiled, kernel
from xy_plant_sim.core.disturbance import sample_loads
from xy_plant_sim.core.plant import quantise
from xy_plant_sim.core.pmlsm import axis_step

from . import experiment, limits, metrics
from .cascade import CascadeAxisController, cascade_law
from .coupling import coupling_law
from .ladrc import ladrc_law
from .limits import CONTOUR, axis_limit, check_travel, contour_beyond, saturation_steps
from .trace import RAW_COLUMNS, Trace, derive_trace, metrics_document
from .trajectory import Samples, reference_table

Array = NDArray[np.float64]

#: The columns a study keeps per step (enough for every metric); a full run keeps
#: :data:`.trace.RAW_COLUMNS`.
METRIC_COLUMNS = ("meas_x", "meas_y", "cmd_x", "cmd_y", "eps_est")
#: Layout of a scenario's scalars.
SCALARS = ("ladrc", "resolution_m", "delay_steps", "period_s", "max_bad_steps",
           "kp_x", "kv_x", "ka_x", "kp_y", "kv_y", "ka_y", "min_following_error_m",
           "following_error_m", "max_velocity_mps", "travel_m", "saturation_steps",
           "contour_error_m")
#: Layout of an axis controller's constants: M1/M2 ``(kp, kvp, kvk, alpha, limit)``, M3
#: ``(kp, kd, b0, l1, l2, l3, T^2/2, limit, tracking)``.
LAW_SIZE = 9
#: Guard state per axis: the last good inputs ``(p*, v*, a*, p, dp, dv, da)``, the count of
#: consecutive bad steps, the inputs that tripped it, the steps at the force limit.
GUARD_SIZE = 16
#: Return codes of :func:`run_steps` for a limit: ``LIMIT + 10 * code + axis``
#: (:mod:`.limits`; the contour limit's axis is 0).
LIMIT = 100
#: An event row that never acts (pads the event tables of a batch to one size).
NO_EVENT = (0.0, 0.0, 0.0, math.inf, math.nan, math.inf, 0.0, 0.0)
#: Steps per call of the compiled loop in a single run (progress is reported between calls).
SEGMENT_STEPS = 1 << 16


@kernel
def run_steps(axes: Array, laws: Array, scalars: Array, events: Array, plant: Array,
              ctrl: Array, guard: Array, event_state: Array, coupling: Array, ring: Array,
              ref: Array, k0: int, k1: int, out: Array, full: bool) -> int:
    """Steps ``k0 .. k1 - 1`` of one scenario, in :mod:`.simulator`'s order. State (updated in
    place): ``plant[axis] = (p, v, i, current integral, force)``, ``ctrl[axis]`` (M1/M2:
    filtered velocity, integrator, previous reading, velocity reference; M3: predicted
    ``z1..z3``, corrected ``z1..z3``), ``guard``, ``event_state``, ``coupling = (cos, sin,
    delay-line head, trip step, value and limit of a limit trip)``, ``ring`` (the delay line).
    Writes one row per step into ``out`` (:data:`.trace.RAW_COLUMNS` if ``full``, else
    :data:`METRIC_COLUMNS`). Returns 0, ``1 + axis`` when that axis' input guard tripped, or
    :data:`LIMIT` ``+ 10 code + axis`` when a limit did (:mod:`.limits`), at step
    ``coupling[3]``."""
    is_ladrc = scalars[0] != 0.0
    res, delay, dt, max_bad = scalars[1], int(scalars[2]), scalars[3], scalars[4]
    use = np.zeros(6)
    force = np.zeros(2)
    for k in range(k0, k1):
        px, vx, py, vy = plant[0, 0], plant[0, 1], plant[1, 0], plant[1, 1]
        mx = quantise(px, res)
        my = quantise(py, res)
        rx, ry, rvx, rvy = ref[k, 0], ref[k, 1], ref[k, 2], ref[k, 3]
        eps, cos_t, sin_t, c0, c1, c2, c3, c4, c5 = coupling_law(
            coupling[0], coupling[1], scalars[5], scalars[6], scalars[7], scalars[8],
            scalars[9], scalars[10], rx, ry, rvx, rvy, mx, my)
        coupling[0] = cos_t
        coupling[1] = sin_t
        if contour_beyond(eps, scalars[16]):
            coupling[3], coupling[4], coupling[5] = k, eps, scalars[16]
            return LIMIT + 10 * CONTOUR
        if delay > 0:
            head = int(coupling[2])
            for c in range(6):
                use[c] = ring[head, c]
            ring[head, 0], ring[head, 1], ring[head, 2] = c0, c1, c2
            ring[head, 3], ring[head, 4], ring[head, 5] = c3, c4, c5
            coupling[2] = (head + 1) % delay
        else:
            use[0], use[1], use[2], use[3], use[4], use[5] = c0, c1, c2, c3, c4, c5
        for axis in range(2):
            meas = mx if axis == 0 else my
            rp, rv, ra = ref[k, axis], ref[k, 2 + axis], ref[k, 4 + axis]
            cp, cv, ca = use[3 * axis], use[3 * axis + 1], use[3 * axis + 2]
            # the input guard (.guard.InputGuard): the same fast check as the objects
            g = guard[axis]
            if is_ladrc:
                check = rp + rv + ra + meas + cp + ca
            else:
                check = rp + meas + cv + rv + ra
            finite = True
            if check - check != 0.0:
                finite = (math.isfinite(rp) and math.isfinite(rv) and math.isfinite(ra)
                          and math.isfinite(meas) and math.isfinite(cv))
                if is_ladrc:
                    finite = finite and math.isfinite(cp) and math.isfinite(ca)
            if finite:
                g[0], g[1], g[2], g[3], g[4], g[5], g[6] = rp, rv, ra, meas, cp, cv, ca
                g[7] = 0.0
            else:
                g[7] += 1.0
                if g[7] > max_bad:
                    g[8], g[9], g[10], g[11], g[12], g[13], g[14] = rp, rv, ra, meas, cp, cv, ca
                    coupling[3] = k
                    return 1 + axis
                rp, rv, ra, meas, cp, cv, ca = g[0], g[1], g[2], g[3], g[4], g[5], g[6]
            law = laws[axis]
            st = ctrl[axis]
            if is_ladrc:
                f, st[0], st[1], st[2], st[3], st[4], st[5] = ladrc_law(
                    law[0], law[1], law[2], law[3], law[4], law[5], dt, law[6], law[7],
                    law[8] != 0.0, st[0], st[1], st[2], rp, rv, ra, meas, cp, ca)
            else:
                f, st[0], st[1], st[3] = cascade_law(law[0], law[1], law[2], law[3], law[4],
                                                     dt, st[0], st[1], st[2], rp, meas, cv)
                st[2] = meas
            force[axis] = f
            code, g[15], value, bound = axis_limit(ref[k, axis], ref[k, 2 + axis],
                                                   mx if axis == 0 else my, f, axes[axis, 1],
                                                   g[15],
                                                   scalars[11], scalars[12], scalars[13],
                                                   scalars[14], scalars[15])
            if code:
                coupling[3], coupling[4], coupling[5] = k, value, bound
                return LIMIT + 10 * code + axis
        lx, ly, ax, ay = sample_loads(k * dt, px, py, events, event_state)
        for axis in range(2):
            p = plant[axis]
            p[0], p[1], p[2], p[3], p[4] = axis_step(
                axes[axis], p[0], p[1], p[2], p[3], force[axis], lx if axis == 0 else ly,
                ax if axis == 0 else ay, dt)
        row = out[k - k0]
        if full:
            row[0], row[1], row[2], row[3], row[4], row[5] = mx, my, px, py, vx, vy
            row[6], row[7], row[8] = force[0], force[1], eps
            for c in range(6):
                row[9 + c] = use[c]
            for axis in range(2):
                st = ctrl[axis]
                if is_ladrc:
                    row[15 + 3 * axis], row[16 + 3 * axis], row[17 + 3 * axis] = (
                        st[3], st[4], st[5])
                else:
                    row[15 + 3 * axis], row[16 + 3 * axis], row[17 + 3 * axis] = (
                        st[0], st[1], st[3])
            row[21], row[22], row[23], row[24] = plant[0, 4], plant[1, 4], lx, ly
            row[25], row[26] = ax, ay
        else:
            row[0], row[1], row[2], row[3], row[4] = mx, my, force[0], force[1], eps
    return 0


#: ``numba.prange`` where compiled (see :mod:`xy_interfaces_py.kernels`).
prange = range


def run_scenarios(axes: Array, laws: Array, scalars: Array, events: Array, plant: Array,
                  ctrl: Array, guard: Array, event_state: Array, coupling: Array,
                  rings: Array, ref: Array, out: Array, status: Array) -> None:
    """:func:`run_steps` of every scenario (the leading axis), all steps, in parallel."""
    for s in prange(axes.shape[0]):
        status[s] = run_steps(axes[s], laws[s], scalars[s], events[s], plant[s], ctrl[s],
                              guard[s], event_state[s], coupling[s], rings[s], ref, 0,
                              ref.shape[0], out[s], False)


@dataclass
class Packed:
    """One scenario's constants as arrays (see :func:`pack`)."""

    axes: Array     # (2, len(AXIS_CONSTANTS))
    laws: Array     # (2, LAW_SIZE)
    scalars: Array  # (len(SCALARS),)
    events: Array   # (E, len(EVENT_COLUMNS))
    event_state: Array  # (E, 2)
    delay: int
    sources: tuple[str, str]


def pack(config: ExperimentConfig, checked: bool = False) -> Packed:
    """The scenario's constants, read off the very objects the reference path steps. With
    ``checked``, also the trajectory's travel check, in the order of
    :func:`..experiment.check_objects` (which it then is too: the same objects built, the
    same first refusal; a sweep's point builds them once)."""
    plant = experiment.plant(config)
    if checked:
        check_travel(config, experiment.trajectory(config))
    dt = config.experiment.period_s
    laws = np.zeros((2, LAW_SIZE))
    sources = []
    for axis in range(2):
        ctrl = experiment.axis_controller(config, "xy"[axis])
        sources.append(ctrl.guard.source)
        if isinstance(ctrl, CascadeAxisController):
            g = ctrl.gains
            laws[axis, :5] = (g.kp, g.kvp, g.kvk, ctrl.alpha(dt), ctrl.force_limit_n)
        else:
            laws[axis] = (ctrl.kp, ctrl.kd, ctrl.b0, ctrl.l1, ctrl.l2, ctrl.l3, ctrl.half_t2,
                          ctrl.force_limit_n, 1.0 if ctrl.tracking else 0.0)
    delay = config.experiment.coupling_delay_steps
    lim = config.limits
    scalars = np.array([1.0 if config.experiment.controller == "M3" else 0.0,
                        plant.resolution_m, float(delay), dt,
                        float(config.control.max_bad_input_steps),
                        *experiment.coupling_law(config).factors(),
                        lim.min_following_error_m, lim.following_error_m,
                        lim.max_velocity_mps, lim.travel_m, saturation_steps(config),
                        lim.contour_error_m])
    table = np.array(plant.schedule.table, dtype=np.float64).reshape(-1, len(NO_EVENT))
    state = np.array(plant.schedule.state, dtype=np.float64).reshape(-1, 2)
    return Packed(np.array([a.constants for a in plant.axes]), laws, scalars, table, state,
                  delay, (sources[0], sources[1]))


class _State:
    """The mutable state of a batch of scenarios, zero at rest (the objects' reset)."""

    def __init__(self, packs: Sequence[Packed]) -> None:
        count = len(packs)
        size = max(1, max(p.events.shape[0] for p in packs))
        depth = max(1, max(p.delay for p in packs))
        self.plant = np.zeros((count, 2, 5))
        self.ctrl = np.zeros((count, 2, 6))
        self.guard = np.zeros((count, 2, GUARD_SIZE))
        self.coupling = np.zeros((count, 6))
        self.coupling[:, 0] = 1.0  # the held tangent before the first |v*| > 0
        self.rings = np.zeros((count, depth, 6))
        self.events = np.tile(np.array(NO_EVENT), (count, size, 1))
        self.event_state = np.full((count, size, 2), math.nan)
        self.event_state[:, :, 0] = math.inf
        for s, p in enumerate(packs):
            if not p.scalars[0]:
                self.ctrl[s, :, 2] = math.nan  # no previous reading yet
            self.events[s, :p.events.shape[0]] = p.events
            self.event_state[s, :p.events.shape[0]] = p.event_state


def _trip(packed: Packed, state: _State, s: int, code: int) -> SafetyTrip:
    """The reference path's :class:`SafetyTrip` for a guard or a limit that tripped."""
    if code >= LIMIT:
        kind, axis = divmod(code - LIMIT, 10)
        c = state.coupling[s]
        return limits.trip(kind, "" if kind == CONTOUR else "xy"[axis], float(c[4]),
                           float(c[5]), int(c[3]), float(packed.scalars[3]))
    axis = code - 1
    g = state.guard[s, axis]
    rp, rv, ra, meas, cp, cv, ca = (float(v) for v in g[8:15])
    values = (rp, rv, ra, meas, cp, cv, ca) if packed.scalars[0] else (rp, meas, cv, rv, ra)
    limit = int(packed.scalars[4])
    return SafetyTrip(packed.sources[axis], f"non-finite input for {limit + 1} consecutive "
                      f"steps (limit {limit}): {values}")


def _reference(config: ExperimentConfig) -> tuple[Samples, Array]:
    """The reference table ``(n, 6)``: x, y, vx, vy, ax, ay per step (as the simulator's)."""
    ref = reference_table(experiment.trajectory(config), config.experiment.steps,
                          config.experiment.period_s)
    return ref, np.ascontiguousarray(np.column_stack([ref.x, ref.y, ref.vx, ref.vy, ref.ax,
                                                      ref.ay]))


#: Bytes a run holds per step: the trace's columns, the reference and what scoring adds (the
#: fast engine, full or metrics only), and the reference engine's rows of Python floats.
BYTES_PER_STEP = {"full": 8 * (len(RAW_COLUMNS) + 12 + 6 + 8), "metrics": 8 * (5 + 6 + 3 + 8),
                  "reference": 1700}


def check_memory(config: ExperimentConfig, kind: str) -> None:
    """Refuse a run whose trace would not fit in the memory this machine has available,
    with the figure it would need (an InputError, before anything is allocated)."""
    steps = config.experiment.steps
    need = steps * BYTES_PER_STEP[kind]
    available = available_memory_bytes()
    if available is not None and need > available:
        raise InputError(f"a {config.experiment.duration_s:g} s run is {steps:,} steps: its "
                         f"trace needs about {need / 1e9:,.1f} GB and {available / 1e9:,.1f} GB "
                         "are available; shorten it or raise experiment.period_s")


def available_memory_bytes() -> int | None:
    """``MemAvailable`` of ``/proc/meminfo`` (None where unknown)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as stream:
            for line in stream:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def simulate_fast(config: ExperimentConfig,
                  progress: Callable[[int, int], None] | None = None,
                  full: bool = True) -> Trace:
    """:func:`.simulator.simulate`, compiled: the same trace, bit for bit. With ``full``
    False the trace holds only what the metrics need (time, reference position and
    :data:`METRIC_COLUMNS`): a fifth of the memory, and what ``xyc sim`` keeps unless asked
    for the trace."""
    started = time.perf_counter()
    check_memory(config, "full" if full else "metrics")
    n = config.experiment.steps
    samples, ref = _reference(config)
    packed = pack(config)
    state = _State([packed])
    columns = RAW_COLUMNS if full else METRIC_COLUMNS
    out = np.empty((n, len(columns)))
    step = compiled(run_steps)
    for k0 in range(0, n, SEGMENT_STEPS):
        k1 = min(n, k0 + SEGMENT_STEPS)
        code = step(packed.axes, packed.laws, packed.scalars, state.events[0],
                    state.plant[0], state.ctrl[0], state.guard[0], state.event_state[0],
                    state.coupling[0], state.rings[0], ref, k0, k1, out[k0:k1], full)
        if code:
            raise _trip(packed, state, 0, code)
        if progress is not None:
            progress(k1, n)
    raw = {"ref_x": samples.x, "ref_y": samples.y, "ref_vx": samples.vx,
           "ref_vy": samples.vy, "ref_ax": samples.ax, "ref_ay": samples.ay}
    for index, name in enumerate(columns):
        raw[name] = out[:, index]
    if full:
        data = derive_trace(config, raw)
    else:
        data = {**raw, "t": np.arange(n, dtype=np.float64) * config.experiment.period_s}
    return Trace(config=config, data=data, wall_s=time.perf_counter() - started)


@dataclass
class Outcome:
    """One scenario of a batch: its metrics (``xyc.metrics/1``), or the trip that ended it."""

    metrics: dict[str, object] | None
    trip: SafetyTrip | None


def run_batch(configs: Sequence[ExperimentConfig], group_size: int = 32,
              packs: Sequence[Packed] | None = None) -> list[Outcome]:
    """Every scenario's metrics, scenarios with one reference table run together
    (``group_size`` at a time, in parallel over the cores), keeping per scenario only the
    columns the metrics need (:data:`METRIC_COLUMNS`). ``packs``: each configuration's
    :func:`pack`, where the caller has them already."""
    from .contour import true_contour_error

    outcomes: list[Outcome | None] = [None] * len(configs)
    groups: dict[object, list[int]] = {}
    for index, config in enumerate(configs):
        exp = config.experiment
        key = (experiment.trajectory(config), exp.steps, exp.period_s)
        groups.setdefault(key, []).append(index)
    run = compiled(run_scenarios, parallel=True)
    for members in groups.values():
        samples, ref = _reference(configs[members[0]])
        for first in range(0, len(members), group_size):
            chunk = members[first:first + group_size]
            packed = [pack(configs[i]) if packs is None else packs[i] for i in chunk]
            state = _State(packed)
            # a scenario's columns each in one run of memory (the metrics read them whole);
            # the kernel writes a step's row through the transposed view
            columns = np.empty((len(chunk), len(METRIC_COLUMNS), ref.shape[0]))
            status = np.zeros(len(chunk), dtype=np.int64)
            run(np.stack([p.axes for p in packed]), np.stack([p.laws for p in packed]),
                np.stack([p.scalars for p in packed]), state.events, state.plant, state.ctrl,
                state.guard, state.event_state, state.coupling, state.rings, ref,
                columns.transpose(0, 2, 1), status)
            t = np.arange(ref.shape[0], dtype=np.float64) * configs[chunk[0]].experiment.period_s
            eps_true = true_contour_error(experiment.trajectory(configs[chunk[0]]), t,
                                          columns[:, 0], columns[:, 1])
            windows: dict[tuple[float, float], list[int]] = {}
            for s, index in enumerate(chunk):
                if status[s]:
                    outcomes[index] = Outcome(None, _trip(packed[s], state, s, int(status[s])))
                else:
                    windows.setdefault(configs[index].experiment.window(), []).append(s)
            for window, rows in windows.items():
                # (the metrics of every scenario of one window at once, as Trace.metrics
                # computes them one by one)
                column = {name: columns[rows, c] for c, name in enumerate(METRIC_COLUMNS)}
                scored = metrics.score_rows(t, {
                    "eps_est": column["eps_est"], "eps_true": eps_true[rows],
                    "ex": samples.x - column["meas_x"], "ey": samples.y - column["meas_y"],
                    "cmd_x": column["cmd_x"], "cmd_y": column["cmd_y"]}, *window)
                for s, figures in zip(rows, scored):
                    outcomes[chunk[s]] = Outcome(metrics_document(configs[chunk[s]],
                                                                  ref.shape[0], figures), None)
    return [o for o in outcomes if o is not None]

