"""The CEAM stability gate: the least stable straight line of the coupled model, by Routh.

:func:`check_stable` runs when an experiment is loaded (``xyc sim``, ``xyc graph``, the
control nodes) and refuses a parameter set whose Routh table is not stable at some path angle
in [0, 90] deg, naming the failing entry. It sees what the continuous model sees: instability
caused by sampling is outside it (the observer bandwidth limit ``omega_o T <= 1`` of the
configuration guards that side).
"""

from __future__ import annotations

import math

import numpy as np

from xy_interfaces_py.config import ExperimentConfig
from xy_interfaces_py.errors import ConfigError

from .ceam import coupled_system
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


def check_stable(config: ExperimentConfig) -> None:
    """The stability gate: ConfigError naming the failing Routh entry if CEAM finds the
    configured controller unstable on some straight line."""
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


