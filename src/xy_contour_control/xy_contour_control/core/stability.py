"""The CEAM stability gate: the least stable straight line of the coupled model, by Routh.

:func:`check_stable` runs when an experiment is loaded (``xyc sim``, ``xyc graph``, the
control nodes) and refuses a parameter set whose Routh table is not stable at some path angle
in [0, 90] deg, naming the failing entry. It sees what the continuous model sees: instability
caused by sampling is outside it (the observer bandwidth limit ``omega_o T <= 1`` of the
configuration guards that side).

The gate screens first: a parameter set whose every straight-line system has all its roots
clearly in the left half plane (:func:`clearly_stable`: real parts below :data:`SCREEN`
times the roots' geometric-mean modulus; the 19 characteristic polynomials built from the
two axis loops and tested together, shifted by the margin) is stable, and the full Routh
tables are not made for it; Routh decides every other set and writes the reason of a
refusal. The two agree wherever the screen decides (``tests/test_ceam.py`` checks it on
random parameter sets, stable and unstable). The gate was most of a short sweep point's
time: 19 Routh tables in Python, then 19 eigenvalue problems of both axes' size.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from xy_interfaces_py.config import ExperimentConfig
from xy_interfaces_py.controllers import kind
from xy_interfaces_py.errors import ConfigError

from .ceam import coupled_system, many_line_polynomials
from .routh import Routh, clearly_stable_rows, routh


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


#: How far left of the imaginary axis, relative to the geometric mean of the roots' moduli,
#: every root must be for :func:`clearly_stable` (far beyond the coefficients' rounding)
SCREEN = 1e-3


def clearly_stable(config: ExperimentConfig, angles: int = 19) -> bool:
    """Whether every straight-line system of :func:`stability`'s angles has all its roots at
    real parts below ``-SCREEN`` times their geometric-mean modulus: the characteristic
    polynomials from the axis loops (:func:`..ceam.line_polynomials`), shifted and tested by
    Routh all at once (:func:`..routh.clearly_stable_rows`)."""
    return screen([config], angles)[0]


def screen(configs: Sequence[ExperimentConfig], angles: int = 19) -> list[bool]:
    """:func:`clearly_stable` of each configuration, the polynomials of all of them (of one
    degree) tested in one go: what a sweep's chunk of points does."""
    thetas = np.linspace(0.0, math.pi / 2, angles)
    kinds: dict[bool, list[int]] = {}  # (one loop size per controller kind)
    for index, config in enumerate(configs):
        if kind(config.experiment.controller).has_model:  # (the others: check_stable says)
            kinds.setdefault(kind(config.experiment.controller).is_ladrc, []).append(index)
    clear = [False] * len(configs)
    for members in kinds.values():
        try:
            rows = many_line_polynomials([configs[i] for i in members], thetas)
        except np.linalg.LinAlgError:
            continue  # (not clear: Routh decides)
        verdicts = clearly_stable_rows(rows.reshape(-1, rows.shape[2]), SCREEN)
        every = np.asarray(np.asarray(verdicts).reshape(len(members), angles).all(axis=1),
                           dtype=bool)
        for index, verdict in zip(members, every.tolist()):
            clear[index] = bool(verdict)
    return clear


def check_stable(config: ExperimentConfig, clear: bool | None = None) -> None:
    """The stability gate: ConfigError naming the failing Routh entry if CEAM finds the
    configured controller unstable on some straight line (a set :func:`clearly_stable`
    finds stable passes at once; ``clear``: that screen's verdict, where the caller has it
    already, :func:`screen`). A controller without a CEAM loop model (a plug-in's, unless it
    brings one) is refused; ``experiment.stability_gate: false`` opens the gate for the run."""
    if not config.experiment.stability_gate:
        return
    chosen = kind(config.experiment.controller)
    if not chosen.has_model:
        raise ConfigError("experiment.controller",
                          "a controller with a CEAM loop model for the stability gate (or "
                          "--set experiment.stability_gate=false to run it unjudged)",
                          chosen.name)
    if clearly_stable(config) if clear is None else clear:
        return
    table, theta = stability(config)
    if table.stable:
        return
    n = len(table.rows) - 1
    row = table.first_change if table.first_change is not None else n
    raise ConfigError(f"experiment.controller={config.experiment.controller}",
                      "gains CEAM finds stable",
                      f"Routh table {table.verdict} at path angle {math.degrees(theta):.0f} deg: "
                      f"first-column entry of s^{n - row} = {table.rows[row][0]:.4g} "
                      f"({table.sign_changes} sign change(s))")


