"""CEAM: the contour error analysis model, re-derived: the coupled model and its predictions
(the Routh test is :mod:`.routh`, the stability gate :mod:`.stability`).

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
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from xy_interfaces_py.config import ExperimentConfig
from xy_interfaces_py.controllers import APC_CCC, VELOCITY_CCC, kind

from . import gains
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
    a, bm, c = _axis_loops([config], axis)
    return a[0], bm[0], c


def _axis_loops(configs: Sequence[ExperimentConfig], axis: str) -> tuple[Array, Array, Array]:
    """:func:`_axis` of configurations of one controller kind at once: ``A`` and ``B``
    stacked, shapes ``(N, k, k)`` and ``(N, k, 7)``, and the one ``C`` (the same numbers as
    one at a time: each entry from the same operations in the same order)."""
    n = len(configs)
    prm = [config.plant.axis(axis) for config in configs]
    m = np.array([p.mass_kg for p in prm])
    b = np.array([p.viscous_n_s_per_m for p in prm])
    zero = np.zeros(n)
    if kind(configs[0].experiment.controller).is_ladrc:
        rows = []
        for config in configs:
            g = gains.ladrc_gains(config, axis)
            kp, kd = ladrc_gains(g.omega_c, g.xi)
            rows.append((kp, kd, *leso_gains_continuous(g.omega_o), 1.0 / g.mass_kg,
                         1.0 if g.form == "tracking" else 0.0))
        kp, kd, b1, b2, b3, b0, track = np.array(rows).T
        # states p, v, z1, z2, z3;  F = (u0 - z3) / b0
        # u0 = kp (r - z1 + dp) - kd z2 + track (kd rv + ra) + da
        f_x = np.stack([zero, zero, -kp, -kd, zero - 1.0], axis=1) / b0[:, None]  # F from states
        f_w = np.stack([kp, track * kd, track, kp, zero, zero + 1.0, zero],
                       axis=1) / b0[:, None]                                  # F from inputs
        a = np.zeros((n, 5, 5))
        bm = np.zeros((n, 5, 7))
        a[:, 0, 1] = 1.0
        a[:, 1] = f_x / m[:, None]
        a[:, 1, 1] -= b / m
        bm[:, 1] = f_w / m[:, None]
        bm[:, 1, 6] += 1.0 / m
        a[:, 2] = np.stack([b1, zero, -b1, zero + 1.0, zero], axis=1)
        a[:, 3] = np.stack([b2, zero, -b2, zero, zero + 1.0], axis=1)
        a[:, 3] += b0[:, None] * f_x
        bm[:, 3] = b0[:, None] * f_w
        a[:, 4] = np.stack([b3, zero, -b3, zero, zero], axis=1)
        return a, bm, np.array([1.0, 0, 0, 0, 0])
    cgs = [gains.cascade_gains(config, axis) for config in configs]
    kvp, kp, kvk, tau = np.array([(cg.kvp, cg.kp, cg.kvk, cg.tau_v_s) for cg in cgs]).T
    # states p, v, vf, I;  v_ref = kp (r - p) + dv;  F = kvp (v_ref - vf) + I
    a = np.zeros((n, 4, 4))
    bm = np.zeros((n, 4, 7))
    a[:, 0, 1] = 1.0
    a[:, 1] = np.stack([-kvp * kp / m, -b / m, -kvp / m, 1.0 / m], axis=1)
    bm[:, 1] = np.stack([kvp * kp / m, zero, zero, zero, kvp / m, zero, 1.0 / m], axis=1)
    a[:, 2] = np.stack([zero, 1.0 / tau, -1.0 / tau, zero], axis=1)
    a[:, 3] = np.stack([-kvk * kp, zero, -kvk, zero], axis=1)
    bm[:, 3] = np.stack([kvk * kp, zero, zero, zero, kvk, zero, zero], axis=1)
    return a, bm, np.array([1.0, 0, 0, 0])


def coupling_vectors(config: ExperimentConfig) -> dict[str, Array]:
    """Per axis the gains ``(k_p, k_v, k_a)`` multiplying ``n_i eps`` (see :mod:`.coupling`)."""
    g = config.coupling_gains()
    law = kind(config.experiment.controller).coupling
    if law == VELOCITY_CCC:
        return {"x": np.array([0, g.cc * g.cx, 0]), "y": np.array([0, g.cc * g.cy, 0])}
    if law == APC_CCC:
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


def line_polynomials(config: ExperimentConfig, thetas: Any) -> NDArray[np.float64]:
    """The characteristic polynomial ``det(s I - A(theta))`` of :func:`coupled_system` at
    every angle of ``thetas`` [rad], highest power first, shape ``(len(thetas), n + 1)``, from
    the two axis loops alone. ``A(theta)`` is the axes' loops ``A_0`` (block-diagonal) less the
    coupling ``n_a n_b u_a c_b^T`` for each pair of axes ``a, b`` (``u_a``: axis ``a``'s state
    derivative per unit of ``eps``, ``c_b``: axis ``b``'s position output), which is the
    rank-one ``w v^T`` with ``w = n_x u_x + n_y u_y`` and ``v = n_x c_x + n_y c_y``; so by the
    matrix determinant lemma, the loops being apart (``c_b^T (s I - A_a)^-1 u_a`` is 0 for
    ``a != b``),

    ``det(s I - A) = p_x p_y + n_x^2 q_x p_y + n_y^2 q_y p_x``,

    with ``p_a = det(s I - A_a)`` and ``q_a = det(s I - A_a + u_a c_a^T) - p_a``: four
    characteristic polynomials of one axis' size in place of one of both axes' per angle."""
    return many_line_polynomials([config], thetas)[0]


def many_line_polynomials(configs: Sequence[ExperimentConfig],
                          thetas: Any) -> NDArray[np.float64]:
    """:func:`line_polynomials` of configurations whose axis loops have one size (one
    controller kind), shape ``(len(configs), len(thetas), n + 1)``: every loop's eigenvalues
    in one call, the polynomials formed from them row by row in numpy (each row as
    :func:`numpy.poly` forms it: the product of ``s - root`` in the roots' order)."""
    thetas = np.atleast_1d(np.asarray(thetas, dtype=np.float64))
    couplings = [coupling_vectors(config) for config in configs]
    loops = []  # (per configuration: x's loop, x's with its coupling, the same of y)
    for ax in ("x", "y"):
        ai, bi, ci = _axis_loops(configs, ax)
        # (the state derivative per unit eps, one configuration at a time: the product's
        # rounding is that of one configuration's matrices)
        per_eps = np.stack([bi[i, :, 3:6] @ c[ax] for i, c in enumerate(couplings)])
        loops += [ai, ai - per_eps[:, :, None] * ci]
    roots = np.linalg.eigvals(np.stack([loops[0], loops[1], loops[2], loops[3]],
                                       axis=1).reshape(-1, *loops[0].shape[1:]))
    size = roots.shape[1]
    poly = np.zeros((roots.shape[0], size + 1), dtype=np.complex128)
    poly[:, 0] = 1.0
    for j in range(size):
        poly[:, 1:j + 2] = poly[:, 1:j + 2] - roots[:, j:j + 1] * poly[:, :j + 1]
    real = poly.real
    px, cx, py, cy = real[0::4], real[1::4], real[2::4], real[3::4]
    both, from_x, from_y = _rows_product(px, py), _rows_product(cx - px, py), \
        _rows_product(cy - py, px)
    sin2, cos2 = np.sin(thetas) ** 2, np.cos(thetas) ** 2
    return (both[:, None] + sin2[None, :, None] * from_x[:, None]
            + cos2[None, :, None] * from_y[:, None])


def _rows_product(a: Array, b: Array) -> Array:
    """Row by row, the product of the polynomials ``a[k]`` and ``b[k]`` (highest first)."""
    out = np.zeros((a.shape[0], a.shape[1] + b.shape[1] - 1))
    for i in range(a.shape[1]):
        out[:, i:i + b.shape[1]] += a[:, i:i + 1] * b
    return out


def ceam_m12(config: ExperimentConfig, theta: float, freq_hz: Array) -> dict[str, Any]:
    """The closed-form CEAM of M1/M2 (module docstring): ``eps / r_x``, ``eps / r_y``,
    ``eps / D_x``, ``eps / D_y`` at ``freq_hz``."""
    chosen = kind(config.experiment.controller)
    if chosen.is_ladrc:
        raise ValueError("ceam_m12 is the cascade's CEAM")
    s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
    c1, c2 = math.sin(theta), math.cos(theta)
    terms = {}
    g = config.coupling_gains()
    weight = {"x": g.cc * g.cx, "y": g.cc * g.cy} if chosen.coupling == VELOCITY_CCC else \
        {"x": 0.0, "y": 0.0}
    for ax in ("x", "y"):
        prm = config.plant.axis(ax)
        cg = gains.cascade_gains(config, ax)
        p = 1.0 / (prm.mass_kg * s + prm.viscous_n_s_per_m)
        gv = cg.kvp + cg.kvk / s
        fv = 1.0 / (cg.tau_v_s * s + 1.0)
        f = 1.0 + gv * p * fv
        terms[ax] = (p, gv, f, s * f + cg.kp * gv * p)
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
        lg = gains.ladrc_gains(config, ax)
        kp, kd = ladrc_gains(lg.omega_c, lg.xi)
        k[ax] = (kp, kd, g.cc * (m_i * kp + c_i))
    (kpx, kdx, qx), (kpy, kdy, qy) = k["x"], k["y"]
    qx, qy = qx * c1 ** 2, qy * c2 ** 2
    return np.array([1.0, kdx + kdy, kpx + kpy + kdx * kdy + qx + qy,
                     kdx * kpy + kdy * kpx + qx * kdy + qy * kdx,
                     kpx * kpy + qx * kpy + qy * kpx])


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


