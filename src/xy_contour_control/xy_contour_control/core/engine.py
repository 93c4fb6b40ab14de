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
from typing import Any

import numpy as np
from numpy.typing import NDArray

from xy_interfaces_py.config import ExperimentConfig
from xy_interfaces_py.controllers import KERNEL, kind
from xy_interfaces_py.errors import InputError, SafetyTrip
from xy_interfaces_py.kernels import compiled, kernel
from xy_plant_sim.core.disturbance import sample_loads
from xy_plant_sim.core.plant import quantise
from xy_plant_sim.core.pmlsm import A_PEAK, axis_step

from . import experiment, limits, metrics
from .cascade import CascadeAxisController, cascade_law
from .coupling import coupling_law
from .kernel_controller import KernelAxisController
from .ladrc import ladrc_law
from .limits import CONTOUR, axis_limit, check_travel, contour_beyond, saturation_steps
from .trace import RAW_COLUMNS, Trace, derive_trace, metrics_document
from .trajectory import Samples, reference_table

Array = NDArray[np.float64]

#: The columns a study keeps per step (enough for every metric); a full run keeps
#: :data:`.trace.RAW_COLUMNS`.
METRIC_COLUMNS = ("meas_x", "meas_y", "cmd_x", "cmd_y", "eps_est")
#: Layout of a scenario's scalars.
SCALARS = ("ladrc", "kernel", "out0", "out1", "out2", "own_coupling", "resolution_m",
           "delay_steps",
           "period_s", "max_bad_steps", "kp_x", "kv_x", "ka_x", "kp_y", "kv_y", "ka_y",
           "estimate", "path_kind", "path_c0", "path_c1", "min_following_error_m",
           "following_error_m", "max_velocity_mps", "travel_m", "saturation_steps",
           "contour_error_m")
#: Layout of an axis controller's constants, M1/M2 and M3: the law kernel's parameters in
#: its order, the period ``dt`` left out (a test checks them against the signatures).
CASCADE_LAW = ("kp", "kvp", "kvk", "alpha", "limit")
LADRC_LAW = ("kp", "kd", "b0", "l1", "l2", "l3", "half_t2", "limit", "tracking")
LAW_SIZE = max(len(CASCADE_LAW), len(LADRC_LAW))
#: Layout of an axis controller's state, M1/M2 and M3 (the LESO's predicted and corrected
#: estimates).
CASCADE_STATE = ("velocity", "integrator", "previous", "velocity_ref")
LADRC_STATE = ("z1_predicted", "z2_predicted", "z3_predicted", "z1", "z2", "z3")
CTRL_SIZE = max(len(CASCADE_STATE), len(LADRC_STATE))
#: Layout of an axis' plant state (what :func:`xy_plant_sim.core.pmlsm.axis_step` steps).
PLANT_STATE = ("p", "v", "i", "integral", "force")
#: Inputs an axis' guard holds, in order: the last good ones, then those that tripped it.
GUARD_INPUTS = ("rp", "rv", "ra", "meas", "cp", "cv", "ca")
#: Guard state per axis: the last good inputs, the count of consecutive bad steps, the
#: inputs that tripped it, the steps at the force limit.
GUARD = (*GUARD_INPUTS, "bad_steps", *(f"tripped_{n}" for n in GUARD_INPUTS),
         "saturated_steps")
GUARD_SIZE = len(GUARD)
#: Coupling state: the held tangent, the delay line's head, and a trip's step, value, limit.
COUPLING_STATE = ("cos", "sin", "head", "trip_step", "trip_value", "trip_limit")
#: Layout of the reference table's rows (:func:`_reference`).
REFERENCE = ("x", "y", "vx", "vy", "ax", "ay")
#: The compensation of both axes: ``(p, v, a)`` of X, then of Y.
COMPENSATION = ("x_p", "x_v", "x_a", "y_p", "y_v", "y_a")
# Where each of them sits (numba folds these module globals into the compiled code; a test
# checks them against the layouts and the trace's columns).
S_LADRC = SCALARS.index("ladrc")
S_KERNEL = SCALARS.index("kernel")  # a plug-in's law (then its three state values' places)
S_OUT = SCALARS.index("out0")
S_OWN_COUPLING = SCALARS.index("own_coupling")  # a plug-in's coupling law: its constants
S_END = len(SCALARS)  # (after the named scalars)
S_RESOLUTION = SCALARS.index("resolution_m")
S_DELAY = SCALARS.index("delay_steps")
S_PERIOD = SCALARS.index("period_s")
S_MAX_BAD = SCALARS.index("max_bad_steps")
S_COUPLING = SCALARS.index("kp_x")  # the six coupling factors from here
S_ESTIMATE = SCALARS.index("estimate")  # the estimate and its path's three constants
S_MIN_FOLLOWING = SCALARS.index("min_following_error_m")
S_FOLLOWING = SCALARS.index("following_error_m")
S_MAX_VELOCITY = SCALARS.index("max_velocity_mps")
S_TRAVEL = SCALARS.index("travel_m")
S_SATURATION = SCALARS.index("saturation_steps")
S_CONTOUR = SCALARS.index("contour_error_m")
C_COS = COUPLING_STATE.index("cos")
C_SIN = COUPLING_STATE.index("sin")
C_HEAD = COUPLING_STATE.index("head")
C_TRIP_STEP = COUPLING_STATE.index("trip_step")
C_TRIP_VALUE = COUPLING_STATE.index("trip_value")
C_TRIP_LIMIT = COUPLING_STATE.index("trip_limit")
G_LAST = GUARD.index("rp")  # the seven last good inputs from here
G_BAD = GUARD.index("bad_steps")
G_TRIPPED = GUARD.index("tripped_rp")  # the seven inputs that tripped it from here
G_SATURATED = GUARD.index("saturated_steps")
P_POS = PLANT_STATE.index("p")
P_VEL = PLANT_STATE.index("v")
P_CURRENT = PLANT_STATE.index("i")
P_INTEGRAL = PLANT_STATE.index("integral")
P_FORCE = PLANT_STATE.index("force")
Q_VELOCITY = CASCADE_STATE.index("velocity")
Q_INTEGRATOR = CASCADE_STATE.index("integrator")
Q_PREVIOUS = CASCADE_STATE.index("previous")
Q_VELOCITY_REF = CASCADE_STATE.index("velocity_ref")
Z_PREDICTED = LADRC_STATE.index("z1_predicted")  # z1..z3 predicted from here
Z_CORRECTED = LADRC_STATE.index("z1")  # z1..z3 corrected from here
REF_P = REFERENCE.index("x")  # + axis
REF_V = REFERENCE.index("vx")  # + axis
REF_A = REFERENCE.index("ax")  # + axis
# the rows a run writes (:data:`.trace.RAW_COLUMNS`, or :data:`METRIC_COLUMNS`)
R_MEAS_X = RAW_COLUMNS.index("meas_x")
R_MEAS_Y = RAW_COLUMNS.index("meas_y")
R_TRUE_X = RAW_COLUMNS.index("true_x")
R_TRUE_Y = RAW_COLUMNS.index("true_y")
R_VEL_X = RAW_COLUMNS.index("vel_x")
R_VEL_Y = RAW_COLUMNS.index("vel_y")
R_CMD_X = RAW_COLUMNS.index("cmd_x")
R_CMD_Y = RAW_COLUMNS.index("cmd_y")
R_EPS = RAW_COLUMNS.index("eps_est")
R_COMP = RAW_COLUMNS.index("comp_x_p")  # the six of COMPENSATION from here
R_STATE = RAW_COLUMNS.index("x_state0")  # x_state0..2, y_state0..2 from here
R_FORCE_X = RAW_COLUMNS.index("x_force_n")
R_FORCE_Y = RAW_COLUMNS.index("y_force_n")
R_LOAD_X = RAW_COLUMNS.index("x_load_n")
R_LOAD_Y = RAW_COLUMNS.index("y_load_n")
R_ADDED_X = RAW_COLUMNS.index("x_added_mass_kg")
R_ADDED_Y = RAW_COLUMNS.index("y_added_mass_kg")
M_MEAS_X = METRIC_COLUMNS.index("meas_x")
M_MEAS_Y = METRIC_COLUMNS.index("meas_y")
M_CMD_X = METRIC_COLUMNS.index("cmd_x")
M_CMD_Y = METRIC_COLUMNS.index("cmd_y")
M_EPS = METRIC_COLUMNS.index("eps_est")
#: What :func:`run_steps` returns: :data:`DONE`; :data:`GUARD_TRIP` ``+ axis`` when that
#: axis' input guard tripped; :data:`LIMIT` ``+ LIMIT_STRIDE * code + axis`` when a limit
#: did (``code`` of :mod:`.limits`; the contour limit's axis is 0).
DONE = 0
GUARD_TRIP = 1
LIMIT = 100
LIMIT_STRIDE = 10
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
    :data:`METRIC_COLUMNS`). Returns :data:`DONE`, or the code of a trip (:data:`GUARD_TRIP`,
    :data:`LIMIT`) at step ``coupling[C_TRIP_STEP]``. Every array is addressed by the named
    indexes of its layout (:data:`SCALARS`, :data:`COUPLING_STATE`, :data:`GUARD`, ...)."""
    is_ladrc = scalars[S_LADRC] != 0.0
    is_kernel = scalars[S_KERNEL] != 0.0
    res, delay = scalars[S_RESOLUTION], int(scalars[S_DELAY])
    dt, max_bad = scalars[S_PERIOD], scalars[S_MAX_BAD]
    use = np.zeros(len(COMPENSATION))
    force = np.zeros(2)
    for k in range(k0, k1):
        px, vx = plant[0, P_POS], plant[0, P_VEL]
        py, vy = plant[1, P_POS], plant[1, P_VEL]
        mx = quantise(px, res)
        my = quantise(py, res)
        rx, ry = ref[k, REF_P], ref[k, REF_P + 1]
        rvx, rvy = ref[k, REF_V], ref[k, REF_V + 1]
        rax, ray = ref[k, REF_A], ref[k, REF_A + 1]
        f0, e0 = S_COUPLING, S_ESTIMATE
        eps, cos_t, sin_t, c0, c1, c2, c3, c4, c5 = coupling_law(
            coupling[C_COS], coupling[C_SIN], scalars[f0], scalars[f0 + 1], scalars[f0 + 2],
            scalars[f0 + 3], scalars[f0 + 4], scalars[f0 + 5], scalars[e0], scalars[e0 + 1],
            scalars[e0 + 2], scalars[e0 + 3], k * dt, rx, ry, rvx, rvy, rax, ray, mx, my)
        coupling[C_COS] = cos_t
        coupling[C_SIN] = sin_t
        if scalars[S_OWN_COUPLING] != 0.0:
            c0, c1, c2, c3, c4, c5 = coupling_plugin(scalars[S_END:], eps, cos_t, sin_t, rvx,
                                                     rvy, rax, ray)
        if contour_beyond(eps, scalars[S_CONTOUR]):
            coupling[C_TRIP_STEP], coupling[C_TRIP_VALUE] = k, eps
            coupling[C_TRIP_LIMIT] = scalars[S_CONTOUR]
            return LIMIT + LIMIT_STRIDE * CONTOUR
        if delay > 0:
            head = int(coupling[C_HEAD])
            for c in range(len(COMPENSATION)):
                use[c] = ring[head, c]
            ring[head, 0], ring[head, 1], ring[head, 2] = c0, c1, c2
            ring[head, 3], ring[head, 4], ring[head, 5] = c3, c4, c5
            coupling[C_HEAD] = (head + 1) % delay
        else:
            use[0], use[1], use[2], use[3], use[4], use[5] = c0, c1, c2, c3, c4, c5
        for axis in range(2):
            meas = mx if axis == 0 else my
            rp, rv, ra = ref[k, REF_P + axis], ref[k, REF_V + axis], ref[k, REF_A + axis]
            cp, cv, ca = use[3 * axis], use[3 * axis + 1], use[3 * axis + 2]
            # the input guard (.guard.InputGuard): the same fast check as the objects
            g = guard[axis]
            if is_kernel:
                check = rp + rv + ra + meas + cp + cv + ca
            elif is_ladrc:
                check = rp + rv + ra + meas + cp + ca
            else:
                check = rp + meas + cv + rv + ra
            finite = True
            if check - check != 0.0:
                finite = (math.isfinite(rp) and math.isfinite(rv) and math.isfinite(ra)
                          and math.isfinite(meas) and math.isfinite(cv))
                if is_ladrc or is_kernel:
                    finite = finite and math.isfinite(cp) and math.isfinite(ca)
            if finite:
                g[G_LAST], g[G_LAST + 1], g[G_LAST + 2], g[G_LAST + 3] = rp, rv, ra, meas
                g[G_LAST + 4], g[G_LAST + 5], g[G_LAST + 6] = cp, cv, ca
                g[G_BAD] = 0.0
            else:
                g[G_BAD] += 1.0
                if g[G_BAD] > max_bad:
                    t0 = G_TRIPPED
                    g[t0], g[t0 + 1], g[t0 + 2], g[t0 + 3] = rp, rv, ra, meas
                    g[t0 + 4], g[t0 + 5], g[t0 + 6] = cp, cv, ca
                    coupling[C_TRIP_STEP] = k
                    return GUARD_TRIP + axis
                rp, rv, ra, meas = g[G_LAST], g[G_LAST + 1], g[G_LAST + 2], g[G_LAST + 3]
                cp, cv, ca = g[G_LAST + 4], g[G_LAST + 5], g[G_LAST + 6]
            law = laws[axis]  # (the law's parameters in its order, dt left out: *_LAW)
            st = ctrl[axis]
            if is_kernel:
                f = axis_law(law, st, dt, rp, rv, ra, meas, cp, cv, ca)
                limit = axes[axis, A_PEAK]
                f = limit if f > limit else -limit if f < -limit else f
            elif is_ladrc:
                (f, st[Z_PREDICTED], st[Z_PREDICTED + 1], st[Z_PREDICTED + 2],
                 st[Z_CORRECTED], st[Z_CORRECTED + 1], st[Z_CORRECTED + 2]) = ladrc_law(
                    law[0], law[1], law[2], law[3], law[4], law[5], dt, law[6], law[7],
                    law[8] != 0.0, st[Z_PREDICTED], st[Z_PREDICTED + 1], st[Z_PREDICTED + 2],
                    rp, rv, ra, meas, cp, ca)
            else:
                f, st[Q_VELOCITY], st[Q_INTEGRATOR], st[Q_VELOCITY_REF] = cascade_law(
                    law[0], law[1], law[2], law[3], law[4], dt, st[Q_VELOCITY],
                    st[Q_INTEGRATOR], st[Q_PREVIOUS], rp, meas, cv)
                st[Q_PREVIOUS] = meas
            force[axis] = f
            code, g[G_SATURATED], value, bound = axis_limit(
                ref[k, REF_P + axis], ref[k, REF_V + axis], mx if axis == 0 else my, f,
                axes[axis, A_PEAK], g[G_SATURATED], scalars[S_MIN_FOLLOWING],
                scalars[S_FOLLOWING], scalars[S_MAX_VELOCITY], scalars[S_TRAVEL],
                scalars[S_SATURATION])
            if code:
                coupling[C_TRIP_STEP], coupling[C_TRIP_VALUE] = k, value
                coupling[C_TRIP_LIMIT] = bound
                return LIMIT + LIMIT_STRIDE * code + axis
        lx, ly, ax, ay = sample_loads(k * dt, px, py, events, event_state)
        for axis in range(2):
            p = plant[axis]
            p[P_POS], p[P_VEL], p[P_CURRENT], p[P_INTEGRAL], p[P_FORCE] = axis_step(
                axes[axis], p[P_POS], p[P_VEL], p[P_CURRENT], p[P_INTEGRAL], force[axis],
                lx if axis == 0 else ly, ax if axis == 0 else ay, dt)
        row = out[k - k0]
        if full:
            row[R_MEAS_X], row[R_MEAS_Y], row[R_TRUE_X], row[R_TRUE_Y] = mx, my, px, py
            row[R_VEL_X], row[R_VEL_Y] = vx, vy
            row[R_CMD_X], row[R_CMD_Y], row[R_EPS] = force[0], force[1], eps
            for c in range(len(COMPENSATION)):
                row[R_COMP + c] = use[c]
            for axis in range(2):
                st = ctrl[axis]
                at = R_STATE + 3 * axis
                if is_kernel:
                    o = S_OUT
                    row[at], row[at + 1], row[at + 2] = (
                        st[int(scalars[o])], st[int(scalars[o + 1])], st[int(scalars[o + 2])])
                elif is_ladrc:
                    row[at], row[at + 1], row[at + 2] = (
                        st[Z_CORRECTED], st[Z_CORRECTED + 1], st[Z_CORRECTED + 2])
                else:
                    row[at], row[at + 1], row[at + 2] = (
                        st[Q_VELOCITY], st[Q_INTEGRATOR], st[Q_VELOCITY_REF])
            row[R_FORCE_X], row[R_FORCE_Y] = plant[0, P_FORCE], plant[1, P_FORCE]
            row[R_LOAD_X], row[R_LOAD_Y] = lx, ly
            row[R_ADDED_X], row[R_ADDED_Y] = ax, ay
        else:
            row[M_MEAS_X], row[M_MEAS_Y] = mx, my
            row[M_CMD_X], row[M_CMD_Y], row[M_EPS] = force[0], force[1], eps
    return DONE


#: ``numba.prange`` where compiled (see :mod:`xy_interfaces_py.kernels`).
prange = range


@kernel
def axis_law(c: Array, st: Array, dt: float, ref_p: float, ref_v: float, ref_a: float,
             meas_p: float, comp_p: float, comp_v: float, comp_a: float) -> float:
    """Where :func:`run_steps` calls a plug-in kind's law: compiled, this name is bound to
    the kind's kernel (:func:`_stepper`); unbound it is never called."""
    return 0.0


@kernel
def coupling_plugin(c: Array, eps: float, cos_theta: float, sin_theta: float, ref_vx: float,
                    ref_vy: float, ref_ax: float, ref_ay: float
                    ) -> tuple[float, float, float, float, float, float]:
    """Where :func:`run_steps` calls a plug-in kind's coupling law (bound as
    :func:`axis_law` is); unbound it is never called."""
    return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0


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
    controller: str = "M3"  # (its kind: a plug-in's law is bound into the compiled loop)
    ctrl_size: int = CTRL_SIZE


def pack(config: ExperimentConfig, checked: bool = False) -> Packed:
    """The scenario's constants, read off the very objects the reference path steps. With
    ``checked``, also the trajectory's travel check, in the order of
    :func:`..experiment.check_objects` (which it then is too: the same objects built, the
    same first refusal; a sweep's point builds them once)."""
    plant = experiment.plant(config)
    if checked:
        check_travel(config, experiment.trajectory(config))
    dt = config.experiment.period_s
    chosen = kind(config.experiment.controller)
    controllers = [experiment.axis_controller(config, axis) for axis in "xy"]
    size = max([LAW_SIZE, *(len(c.constants) for c in controllers
                            if isinstance(c, KernelAxisController))])
    laws = np.zeros((2, size))
    sources = []
    for axis in range(2):
        ctrl = controllers[axis]
        sources.append(ctrl.guard.source)
        if isinstance(ctrl, KernelAxisController):
            laws[axis, :len(ctrl.constants)] = ctrl.constants
        elif isinstance(ctrl, CascadeAxisController):
            g = ctrl.gains
            law = {"kp": g.kp, "kvp": g.kvp, "kvk": g.kvk, "alpha": ctrl.alpha(dt),
                   "limit": ctrl.force_limit_n}
            laws[axis, :len(CASCADE_LAW)] = [law[name] for name in CASCADE_LAW]
        else:
            law = {"kp": ctrl.kp, "kd": ctrl.kd, "b0": ctrl.b0, "l1": ctrl.l1, "l2": ctrl.l2,
                   "l3": ctrl.l3, "half_t2": ctrl.half_t2, "limit": ctrl.force_limit_n,
                   "tracking": 1.0 if ctrl.tracking else 0.0}
            laws[axis, :len(LADRC_LAW)] = [law[name] for name in LADRC_LAW]
    delay = config.experiment.coupling_delay_steps
    lim = config.limits
    coupling = experiment.coupling_law(config)
    factors = coupling.factors()
    named = {"ladrc": 1.0 if chosen.is_ladrc else 0.0,
             "kernel": 1.0 if chosen.law == KERNEL else 0.0,
             **dict(zip(("out0", "out1", "out2"), map(float, chosen.state_out))),
             "own_coupling": 1.0 if coupling.custom is not None else 0.0,
             "resolution_m": plant.resolution_m, "delay_steps": float(delay), "period_s": dt,
             "max_bad_steps": float(config.control.max_bad_input_steps),
             **dict(zip(("kp_x", "kv_x", "ka_x", "kp_y", "kv_y", "ka_y"), factors)),
             **dict(zip(("estimate", "path_kind", "path_c0", "path_c1"),
                        coupling.estimate_constants())),
             "min_following_error_m": lim.min_following_error_m,
             "following_error_m": lim.following_error_m,
             "max_velocity_mps": lim.max_velocity_mps, "travel_m": lim.travel_m,
             "saturation_steps": saturation_steps(config),
             "contour_error_m": lim.contour_error_m}
    scalars = np.array([*(named[name] for name in SCALARS), *coupling.constants],
                       dtype=np.float64)
    table = np.array(plant.schedule.table, dtype=np.float64).reshape(-1, len(NO_EVENT))
    state = np.array(plant.schedule.state, dtype=np.float64).reshape(-1, 2)
    return Packed(np.array([a.constants for a in plant.axes]), laws, scalars, table, state,
                  delay, (sources[0], sources[1]), chosen.name, max(CTRL_SIZE,
                                                                    chosen.state_size))


class _State:
    """The mutable state of a batch of scenarios, zero at rest (the objects' reset)."""

    def __init__(self, packs: Sequence[Packed]) -> None:
        count = len(packs)
        size = max(1, max(p.events.shape[0] for p in packs))
        depth = max(1, max(p.delay for p in packs))
        self.plant = np.zeros((count, 2, len(PLANT_STATE)))
        self.ctrl = np.zeros((count, 2, max(p.ctrl_size for p in packs)))
        self.guard = np.zeros((count, 2, GUARD_SIZE))
        self.coupling = np.zeros((count, len(COUPLING_STATE)))
        self.coupling[:, C_COS] = 1.0  # the held tangent before the first |v*| > 0
        self.rings = np.zeros((count, depth, len(COMPENSATION)))
        self.events = np.tile(np.array(NO_EVENT), (count, size, 1))
        self.event_state = np.full((count, size, 2), math.nan)
        self.event_state[:, :, 0] = math.inf
        for s, p in enumerate(packs):
            if not p.scalars[S_LADRC] and not p.scalars[S_KERNEL]:
                self.ctrl[s, :, Q_PREVIOUS] = math.nan  # no previous reading yet
            self.events[s, :p.events.shape[0]] = p.events
            self.event_state[s, :p.events.shape[0]] = p.event_state


def _trip(packed: Packed, state: _State, s: int, code: int) -> SafetyTrip:
    """The reference path's :class:`SafetyTrip` for a guard or a limit that tripped."""
    if code >= LIMIT:
        kind, axis = divmod(code - LIMIT, LIMIT_STRIDE)
        c = state.coupling[s]
        return limits.trip(kind, "" if kind == CONTOUR else "xy"[axis],
                           float(c[C_TRIP_VALUE]), float(c[C_TRIP_LIMIT]),
                           int(c[C_TRIP_STEP]), float(packed.scalars[S_PERIOD]))
    axis = code - GUARD_TRIP
    g = state.guard[s, axis]
    rp, rv, ra, meas, cp, cv, ca = (float(v) for v in g[G_TRIPPED:G_TRIPPED + 7])
    values = ((rp, rv, ra, meas, cp, cv, ca)
              if packed.scalars[S_LADRC] or packed.scalars[S_KERNEL] else
              (rp, meas, cv, rv, ra))
    limit = int(packed.scalars[S_MAX_BAD])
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
    step = compiled(run_steps, _binding(packed.controller))
    for k0 in range(0, n, SEGMENT_STEPS):
        k1 = min(n, k0 + SEGMENT_STEPS)
        code = step(packed.axes, packed.laws, packed.scalars, state.events[0],
                    state.plant[0], state.ctrl[0], state.guard[0], state.event_state[0],
                    state.coupling[0], state.rings[0], ref, k0, k1, out[k0:k1], full)
        if code != DONE:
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


def _binding(controller: str) -> dict[str, Any] | None:
    """What a plug-in kind binds into the compiled loop: its law as :func:`axis_law`, its
    coupling law (if its own) as :func:`coupling_plugin`."""
    chosen = kind(controller) if controller else None
    if chosen is None or chosen.law != KERNEL:
        return None
    bound: dict[str, Any] = {"axis_law": chosen.kernel}
    if chosen.coupling_kernel is not None:
        bound["coupling_plugin"] = chosen.coupling_kernel
    return bound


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
    groups: dict[tuple[Any, int, float, str], list[int]] = {}
    for index, config in enumerate(configs):
        exp = config.experiment
        key = (experiment.trajectory(config), exp.steps, exp.period_s, exp.controller
               if kind(exp.controller).law == KERNEL else "")  # (a plug-in: its own loop)
        groups.setdefault(key, []).append(index)
    for (_, _, _, controller), members in groups.items():
        run = compiled(run_scenarios, _binding(controller), parallel=True)
        samples, ref = _reference(configs[members[0]])
        for first in range(0, len(members), group_size):
            chunk = members[first:first + group_size]
            packed = [pack(configs[i]) if packs is None else packs[i] for i in chunk]
            state = _State(packed)
            # a scenario's columns each in one run of memory (the metrics read them whole);
            # the kernel writes a step's row through the transposed view
            columns = np.empty((len(chunk), len(METRIC_COLUMNS), ref.shape[0]))
            status = np.zeros(len(chunk), dtype=np.int64)
            width = max(p.laws.shape[1] for p in packed)
            laws = np.stack([p.laws if p.laws.shape[1] == width else
                             np.pad(p.laws, ((0, 0), (0, width - p.laws.shape[1])))
                             for p in packed])
            run(np.stack([p.axes for p in packed]), laws,
                np.stack([p.scalars for p in packed]), state.events, state.plant, state.ctrl,
                state.guard, state.event_state, state.coupling, state.rings, ref,
                columns.transpose(0, 2, 1), status)
            t = np.arange(ref.shape[0], dtype=np.float64) * configs[chunk[0]].experiment.period_s
            eps_true = true_contour_error(experiment.trajectory(configs[chunk[0]]), t,
                                          columns[:, M_MEAS_X], columns[:, M_MEAS_Y])
            windows: dict[tuple[float, float], list[int]] = {}
            for s, index in enumerate(chunk):
                if status[s] != DONE:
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

