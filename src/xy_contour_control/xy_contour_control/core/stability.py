"""The CEAM stability gate: the least stable straight line of the coupled model, by Routh.

:func:`check_stable` runs when an experiment is loaded (``xyc sim``, ``xyc graph``, the
control nodes) and refuses a parameter set whose Routh table is not stable at some path angle
in [0, 90] deg, naming the failing entry. It sees what the continuous model sees: instability
caused by sampling is outside it (the observer bandwidth limit ``omega_o T <= 1`` of the
configuration guards that side).

The gate screens first: a parameter set whose every straight-line system has all its
eigenvalues clearly in the left half plane (:func:`clearly_stable`: real parts below
:data:`SCREEN` times the largest modulus, the 19 systems' eigenvalues in one batched call) is
stable, and Routh is not run for it; Routh decides every other set and writes the reason of
a refusal. The two agree wherever the screen decides (``tests/test_ceam.py`` checks it on
random parameter sets, stable and unstable); the screen costs about a twentieth of the 19
Routh tables, which made the gate most of a short sweep point's time.
"""

from __future__ import annotations

import math

import numpy as np

from xy_interfaces_py.config import ExperimentConfig
from xy_interfaces_py.errors import ConfigError

from .ceam import coupled_system, line_matrices
from .routh import Routh, routh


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


#: How far left of the imaginary axis, relative to the largest eigenvalue's modulus, every
#: eigenvalue must be for :func:`clearly_stable` (far beyond the eigenvalues' rounding)
SCREEN = 1e-3


def clearly_stable(config: ExperimentConfig, angles: int = 19) -> bool:
    """Whether every straight-line system of :func:`stability`'s angles has all its
    eigenvalues at real parts below ``-SCREEN`` times their largest modulus."""
    thetas = np.linspace(0.0, math.pi / 2, angles)
    try:
        values = np.linalg.eigvals(line_matrices(config, thetas))
    except np.linalg.LinAlgError:
        return False
    if not np.isfinite(values).all():
        return False
    return bool((values.real.max(axis=1) < -SCREEN * np.abs(values).max(axis=1)).all())


def check_stable(config: ExperimentConfig) -> None:
    """The stability gate: ConfigError naming the failing Routh entry if CEAM finds the
    configured controller unstable on some straight line (a set :func:`clearly_stable`
    finds stable passes at once)."""
    if clearly_stable(config):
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


