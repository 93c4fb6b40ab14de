"""CEAM: the contour error analysis model, re-derived, with stability and frequency responses.

The analysis is linear and continuous-time: ideal current loop (eq. 2), viscous friction ``B``,
no Coulomb friction, no encoder quantisation, no sampling (the 10 kHz hold adds a phase lag of
``omega T / 2``, 0.4 deg at 22 Hz) and no coupling delay. The path is a straight line at angle
``theta`` (``C1 = sin theta``, ``C2 = cos theta`` constant), the paper's setting for (4)-(5).

Two forms, which the tests hold equal:

* **state space** (:func:`coupled_system`): each axis' loop exactly as the core implements it
  (M1/M2: the cascade with its first-order velocity filter; M3: plant + LESO (23) with the
  bandwidth gains (28), ``k_L = 0``, + law (31)), the coupling law closed around both;
* **closed form** (:func:`ceam_m12`, :func:`ceam_m3_ideal`): the CEAM by superposition.

Re-derivation of (10)-(14) (M1/M2). Per axis, with ``P = 1 / (M s + B)``, ``G = k_vp + k_vk / s``,
the velocity filter ``F_v = 1 / (tau_v s + 1)`` and the CCC velocity offset ``c_i eps``::

    e_i = [s f_i r_i - G P c_i eps - P D_i] / a_i,   f_i = 1 + G P F_v,   a_i = s f_i + k_p G P

(the paper's ``a_1`` with ``F_v = 1``). With ``c_i = C_c W_i n_i`` and ``n = (-C1, C2)`` (the
correction along the path normal, see :mod:`.contour`), ``eps = n . e`` gives::

    eps = [-C1 s f_x b r_x + C2 s f_y a r_y + C1 P_x b D_x - C2 P_y a D_y] / (a b + b c + a d)
    c = C_c W_x C1^2 G_x P_x,   d = C_c W_y C2^2 G_y P_y,   a = a_x,   b = a_y

Differences from the paper: (i) the factor 2 of (14), (18), (36), (39) is not there: the paper's
Steps 1 and 2 each carry the coupling term ``eps C_c C_x`` and adding (8) to (9) counts it twice;
superposition counts it once. (ii) ``C1^2`` and ``C2^2`` instead of ``C1``, ``C2``: the
compensation acts along the normal, so the direction enters once in the correction and once in
the estimate. (iii) (7) has a doubled ``P_x`` in its denominator; it is ``G P / (1 + G P)``.
(iv) (16)'s sign of the ``y_x*`` term follows from (4): it is negative.

M3 with an ideal observer (42): ``z = x`` and ``z3`` cancels the disturbance, each axis obeys
``s^2 y = K_p (r - y + m_i C_c n_i eps) - K_d s y + C_i C_c n_i eps`` (form "paper"), so with
``A_i = s^2 + K_d,i s + K_p,i`` and ``q_i = C_c (m_i K_p,i + C_i)`` the characteristic polynomial
(38) is ``A_x A_y + q_x C1^2 A_y + q_y C2^2 A_x`` with (again without the factor 2)::

    L1 = 1, L2 = K_dx + K_dy, L3 = K_px + K_py + K_dx K_dy + q_x C1^2 + q_y C2^2,
    L4 = K_dx K_py + K_dy K_px + q_x C1^2 K_dy + q_y C2^2 K_dx,
    L5 = K_px K_py + q_x C1^2 K_py + q_y C2^2 K_px
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from xy_interfaces_py.errors import ConfigError

from .config import ExperimentConfig
from .tuning import ladrc_gains, leso_gains_continuous

Array = NDArray[np.float64]
#: Inputs of the coupled system, in order.
INPUTS = ("r_x", "rv_x", "ra_x", "r_y", "rv_y", "ra_y", "D_x", "D_y")
OUTPUTS = ("eps", "e_x", "e_y")


@dataclass(frozen=True)
class StateSpace:
    """``dx/dt = A x + B w``, ``z = C x + D w`` with ``w`` = :data:`INPUTS` and ``z`` =
    :data:`OUTPUTS`."""

    A: Array
    B: Array
    C: Array
    D: Array

    def response(self, output: str, input_: str, freq_hz: Array) -> NDArray[np.complex128]:
        """Frequency response ``z/w`` at ``freq_hz``."""
        i, j = OUTPUTS.index(output), INPUTS.index(input_)
        n = self.A.shape[0]
        out = np.empty(len(freq_hz), dtype=complex)
        for k, f in enumerate(np.atleast_1d(freq_hz)):
            s = 2j * math.pi * f
            x = np.linalg.solve(s * np.eye(n) - self.A, self.B[:, j])
            out[k] = self.C[i] @ x + self.D[i, j]
        return out

    def characteristic(self) -> Array:
        """Coefficients of ``det(s I - A)``, highest power first."""
        return np.real(np.poly(self.A))


def _axis(config: ExperimentConfig, axis: str) -> tuple[Array, Array, Array]:
    """``(A, B, C)`` of one axis loop; inputs ``[r, rv, ra, dp, dv, da, D]``, output ``p``."""
    plant = config.plant()
    prm = plant.x if axis == "x" else plant.y
    m, b = prm.mass_kg, prm.viscous_n_s_per_m
    if config.controller == "M3":
        g = config.ladrc_gains(axis)
        kp, kd = ladrc_gains(g.omega_c, g.xi)
        b1, b2, b3 = leso_gains_continuous(g.omega_o)
        b0 = 1.0 / g.mass_kg
        track = 1.0 if g.form == "tracking" else 0.0
        # states p, v, z1, z2, z3;  F = (u0 - z3) / b0
        # u0 = kp (r - z1 + dp) - kd z2 + track (kd rv + ra) + da
        f_x = np.array([0, 0, -kp, -kd, -1.0]) / b0          # F from states
        f_w = np.array([kp, track * kd, track, kp, 0, 1.0, 0]) / b0   # F from inputs
        a = np.zeros((5, 5))
        bm = np.zeros((5, 7))
        a[0, 1] = 1.0
        a[1] = f_x / m
        a[1, 1] -= b / m
        bm[1] = f_w / m
        bm[1, 6] += 1.0 / m
        a[2] = [b1, 0, -b1, 1, 0]
        a[3] = [b2, 0, -b2, 0, 1]
        a[3] += b0 * f_x
        bm[3] = b0 * f_w
        a[4] = [b3, 0, -b3, 0, 0]
        c = np.array([1.0, 0, 0, 0, 0])
        return a, bm, c
    gains = config.cascade_gains(axis)
    tau = gains.tau_v_s
    # states p, v, vf, I;  v_ref = kp (r - p) + dv;  F = kvp (v_ref - vf) + I
    a = np.zeros((4, 4))
    bm = np.zeros((4, 7))
    a[0, 1] = 1.0
    a[1] = [-gains.kvp * gains.kp / m, -b / m, -gains.kvp / m, 1.0 / m]
    bm[1] = [gains.kvp * gains.kp / m, 0, 0, 0, gains.kvp / m, 0, 1.0 / m]
    a[2] = [0, 1.0 / tau, -1.0 / tau, 0]
    a[3] = [-gains.kvk * gains.kp, 0, -gains.kvk, 0]
    bm[3] = [gains.kvk * gains.kp, 0, 0, 0, gains.kvk, 0, 0]
    return a, bm, np.array([1.0, 0, 0, 0])


def coupling_vectors(config: ExperimentConfig) -> dict[str, Array]:
    """Per axis the gains ``(k_p, k_v, k_a)`` multiplying ``n_i eps`` (see :mod:`.coupling`)."""
    g = config.coupling_gains()
    if config.controller == "M2":
        return {"x": np.array([0, g.cc * g.cx, 0]), "y": np.array([0, g.cc * g.cy, 0])}
    if config.controller == "M3":
        return {"x": np.array([g.cc * g.mx, 0, g.cc * g.cx]),
                "y": np.array([g.cc * g.my, 0, g.cc * g.cy])}
    return {"x": np.zeros(3), "y": np.zeros(3)}


def coupled_system(config: ExperimentConfig, theta: float) -> StateSpace:
    """Both axes and the coupling law on a straight line at angle ``theta`` [rad]."""
    nvec = {"x": -math.sin(theta), "y": math.cos(theta)}
    parts = {ax: _axis(config, ax) for ax in ("x", "y")}
    gains = coupling_vectors(config)
    sizes = [parts[ax][0].shape[0] for ax in ("x", "y")]
    n = sum(sizes)
    a = np.zeros((n, n))
    bm = np.zeros((n, len(INPUTS)))
    offset = {"x": 0, "y": sizes[0]}
    # eps = n . (r - p) = E_x x + E_w w
    e_x = np.zeros(n)
    e_w = np.zeros(len(INPUTS))
    for ax in ("x", "y"):
        o, k = offset[ax], parts[ax][0].shape[0]
        e_x[o:o + k] = -nvec[ax] * parts[ax][2]
        e_w[INPUTS.index(f"r_{ax}")] = nvec[ax]
    for ax in ("x", "y"):
        ai, bi, _ = parts[ax]
        o, k = offset[ax], ai.shape[0]
        a[o:o + k, o:o + k] = ai
        for col, name in enumerate(("r", "rv", "ra")):
            bm[o:o + k, INPUTS.index(f"{name}_{ax}")] += bi[:, col]
        bm[o:o + k, INPUTS.index(f"D_{ax}")] += bi[:, 6]
        comp = bi[:, 3:6] @ gains[ax] * nvec[ax]   # state derivative per unit eps
        a[o:o + k, :] += np.outer(comp, e_x)
        bm[o:o + k, :] += np.outer(comp, e_w)
    c = np.zeros((3, n))
    d = np.zeros((3, len(INPUTS)))
    c[0], d[0] = e_x, e_w
    for row, ax in ((1, "x"), (2, "y")):
        o, k = offset[ax], parts[ax][0].shape[0]
        c[row, o:o + k] = -parts[ax][2]
        d[row, INPUTS.index(f"r_{ax}")] = 1.0
    return StateSpace(a, bm, c, d)


def ceam_m12(config: ExperimentConfig, theta: float, freq_hz: Array) -> dict[str, Any]:
    """The closed-form CEAM of M1/M2 (module docstring): ``eps / r_x``, ``eps / r_y``,
    ``eps / D_x``, ``eps / D_y`` at ``freq_hz``."""
    if config.controller == "M3":
        raise ValueError("ceam_m12 is the cascade's CEAM")
    s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
    c1, c2 = math.sin(theta), math.cos(theta)
    plant = config.plant()
    terms = {}
    g = config.coupling_gains()
    weight = {"x": g.cc * g.cx, "y": g.cc * g.cy} if config.controller == "M2" else \
        {"x": 0.0, "y": 0.0}
    for ax, prm in (("x", plant.x), ("y", plant.y)):
        gains = config.cascade_gains(ax)
        p = 1.0 / (prm.mass_kg * s + prm.viscous_n_s_per_m)
        gv = gains.kvp + gains.kvk / s
        fv = 1.0 / (gains.tau_v_s * s + 1.0)
        f = 1.0 + gv * p * fv
        terms[ax] = (p, gv, f, s * f + gains.kp * gv * p)
    (px, gx, fx, a), (py, gy, fy, b) = terms["x"], terms["y"]
    cc = weight["x"] * c1 ** 2 * gx * px
    dd = weight["y"] * c2 ** 2 * gy * py
    den = a * b + b * cc + a * dd
    return {"r_x": -c1 * s * fx * b / den, "r_y": c2 * s * fy * a / den,
            "D_x": c1 * px * b / den, "D_y": -c2 * py * a / den}


def ceam_m3_ideal(config: ExperimentConfig, theta: float) -> Array:
    """Characteristic polynomial ``[L1..L5]`` of (38)-(39), re-derived (ideal observer)."""
    c1, c2 = math.sin(theta), math.cos(theta)
    k = {}
    g = config.coupling_gains()
    for ax, m_i, c_i in (("x", g.mx, g.cx), ("y", g.my, g.cy)):
        lg = config.ladrc_gains(ax)
        kp, kd = ladrc_gains(lg.omega_c, lg.xi)
        k[ax] = (kp, kd, g.cc * (m_i * kp + c_i))
    (kpx, kdx, qx), (kpy, kdy, qy) = k["x"], k["y"]
    qx, qy = qx * c1 ** 2, qy * c2 ** 2
    return np.array([1.0, kdx + kdy, kpx + kpy + kdx * kdy + qx + qy,
                     kdx * kpy + kdy * kpx + qx * kdy + qy * kdx,
                     kpx * kpy + qx * kpy + qy * kpx])


# --- Routh ------------------------------------------------------------------------------------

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


def stability(config: ExperimentConfig, angles: int = 19) -> tuple[Routh, float]:
    """The least stable straight-line case over ``angles`` path angles in [0, pi/2] (by the
    largest real part of the roots): its Routh table and angle."""
    worst: tuple[float, Routh, float] | None = None
    for theta in np.linspace(0.0, math.pi / 2, angles):
        poly = coupled_system(config, float(theta)).characteristic()
        table = routh(poly)
        margin = float(np.max(np.roots(poly).real))
        if worst is None or margin > worst[0] or (not table.stable and worst[1].stable):
            worst = (margin, table, float(theta))
    assert worst is not None
    return worst[1], worst[2]


def check_stable(config: ExperimentConfig) -> None:
    """The stability gate: ConfigError naming the failing Routh entry if CEAM finds the
    configured controller unstable on some straight line."""
    table, theta = stability(config)
    if table.stable:
        return
    n = len(table.rows) - 1
    row = table.first_change if table.first_change is not None else n
    raise ConfigError(f"experiment.controller={config.controller}",
                      "gains CEAM finds stable",
                      f"Routh table {table.verdict} at path angle {math.degrees(theta):.0f} deg: "
                      f"first-column entry of s^{n - row} = {table.rows[row][0]:.4g} "
                      f"({table.sign_changes} sign change(s))")


# --- predictions the simulation can check -------------------------------------------------------

def line_steady_state(config: ExperimentConfig, theta: float, speed_mps: float) -> float:
    """Steady contour error [m] on a line at ``theta`` with constant ``speed_mps``: the final
    value of the response to the ramp reference ``r = v t``, ``rv = v`` (and ``ra = 0``)."""
    ss = coupled_system(config, theta)
    v = {"x": speed_mps * math.cos(theta), "y": speed_mps * math.sin(theta)}
    # final value of z for r = v t: z_ss = lim_{s->0} s * (G_r(s) v / s^2 + G_rv(s) v / s)
    s = 1e-9
    n = ss.A.shape[0]
    w = np.zeros(len(INPUTS), dtype=complex)
    for ax in ("x", "y"):
        w[INPUTS.index(f"r_{ax}")] = v[ax] / s
        w[INPUTS.index(f"rv_{ax}")] = v[ax]
    x = np.linalg.solve(s * np.eye(n) - ss.A, ss.B @ w)
    return float(np.real(ss.C[0] @ x + ss.D[0] @ w))


def disturbance_gain(config: ExperimentConfig, theta: float, axis: str,
                     freq_hz: Any) -> NDArray[np.complex128]:
    """``eps / D_axis`` [m/N] at ``freq_hz`` on a line at ``theta``."""
    return coupled_system(config, theta).response("eps", f"D_{axis}", np.atleast_1d(freq_hz))


# --- report, plots --------------------------------------------------------------------------

REPORT_FREQUENCIES_HZ = (1.0, 5.0, 22.0, 100.0)


def report(config: ExperimentConfig, theta: float | None = None,
           speed_mps: float | None = None) -> dict[str, Any]:
    """Everything ``xyc ceam`` prints, with units, for the configured controller."""
    if theta is None:
        theta = float(config["trajectory.line.angle_rad"])  # type: ignore[arg-type]
    speed = speed_mps if speed_mps is not None else float(
        config["trajectory.line.speed_mps"])  # type: ignore[arg-type]
    table, worst = stability(config)
    freqs = np.array(REPORT_FREQUENCIES_HZ)
    gains: dict[str, Any] = {}
    for axis in ("x", "y"):
        g = disturbance_gain(config, theta, axis, freqs)
        gains[axis] = {f"{f:g}": {"magnitude_um_per_n": float(abs(v) * 1e6),
                                  "phase_deg": float(np.degrees(np.angle(v)))}
                       for f, v in zip(freqs, g)}
    out: dict[str, Any] = {
        "controller": config.controller, "stable": table.stable,
        "routh": {"verdict": table.verdict, "path_angle_deg": math.degrees(worst),
                  "order": len(table.rows) - 1, "first_column": table.first_column(),
                  "rows": table.rows, "sign_changes": table.sign_changes,
                  "first_sign_change_row": table.first_change, "notes": table.notes,
                  "max_root_real_part_per_s": float(np.max(np.roots(
                      coupled_system(config, worst).characteristic()).real))},
        "line": {"angle_deg": math.degrees(theta), "speed_mps": speed,
                 "steady_contour_error_um": line_steady_state(config, theta, speed) * 1e6},
        "disturbance_to_contour_error": gains,
        "model": "continuous time, ideal current loop, viscous friction only, no encoder "
                 "quantisation, no sampling, coupling delay 0, " + (
                     "continuous LESO (23) with the gains (28)" if config.controller == "M3"
                     else "velocity filter as a first-order lag"),
    }
    if config.controller == "M3":
        poly = ceam_m3_ideal(config, math.pi / 4)
        ideal = routh(poly)
        out["ideal_observer"] = {"path_angle_deg": 45.0, "L": poly.tolist(),
                                 "routh_first_column": ideal.first_column(),
                                 "verdict": ideal.verdict}
    return out


def plot(configs: dict[str, ExperimentConfig], out: Any, theta: float = math.pi / 6) -> list[Any]:
    """Bode plots of the disturbance-to-contour-error components (Fig. 6) and the
    characteristic curves of Fig. 3."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    freqs = np.logspace(-1, 3, 400)
    fig, (mag, phase) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (name, cfg) in enumerate(configs.items()):
        for axis, style in (("y", "-"), ("x", "--")):
            g = disturbance_gain(cfg, theta, axis, freqs)
            mag.loglog(freqs, np.abs(g) * 1e6, style, color=colors[i % len(colors)],
                       label=f"{name}: eps / D_{axis}")
            phase.semilogx(freqs, np.degrees(np.unwrap(np.angle(g))), style,
                           color=colors[i % len(colors)])
    for f in (1.0, 5.0, 22.0):
        mag.axvline(f, color="grey", lw=0.5)
        phase.axvline(f, color="grey", lw=0.5)
    mag.set(ylabel="|eps / D| [um/N]", title=f"Disturbance force to contour error (line at "
            f"{math.degrees(theta):.0f} deg), CEAM")
    phase.set(xlabel="frequency [Hz]", ylabel="phase [deg]")
    mag.legend(fontsize=8)
    fig.tight_layout()
    written.append(out / "ceam_bode.png")
    fig.savefig(written[-1], dpi=150)
    plt.close(fig)

    base = next(iter(configs.values()))
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    from .config import load_config

    values = dict(base.values)
    values.update({"experiment.controller": "M2", "control.cascade.y.position_kt": 0.125})
    ccs = np.linspace(0.0, 3.0, 31)
    ss_err = [abs(line_steady_state(load_config(None, {**values, "control.m2.cc": float(cc)}),
                                    theta, 0.05)) * 1e6 for cc in ccs]
    left.plot(ccs, ss_err)
    left.set(xlabel="CCC gain C_c", ylabel="steady contour error [um]",
             title="(a) contour error vs CCC gain\n(M2, 50 mm/s line, Y position gain halved)")
    kts = np.linspace(0.1, 0.6, 26)
    ex, ey = [], []
    f0 = np.array([0.5])
    for kt in kts:
        cfg = load_config(None, {**values, "control.cascade.y.position_kt": 0.25,
                                 "control.cascade.x.position_kt": float(kt)})
        ss = coupled_system(cfg, theta)
        ex.append(abs(ss.response("eps", "r_x", f0)[0]) * 0.0195 * 1e6)
        ey.append(abs(ss.response("eps", "r_y", f0)[0]) * 0.0195 * 1e6)
    right.plot(kts, ex, label="eps_x part (reference on X)")
    right.plot(kts, ey, label="eps_y part (reference on Y)")
    right.set(xlabel="X position loop KT", ylabel="contour error component [um]",
              title="(b) raising one axis' gain (M2, 0.5 Hz, 19.5 mm amplitude)")
    right.legend(fontsize=8)
    fig.tight_layout()
    written.append(out / "ceam_fig3.png")
    fig.savefig(written[-1], dpi=150)
    plt.close(fig)
    return written
