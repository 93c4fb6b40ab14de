"""Gain rules of the paper, written out.

M1's three loops (Section IV-A):

* current loop, PI by the Siemens technical optimum: see
  :func:`xy_plant_sim.core.pmlsm.siemens_optimum_current_pi` (the current loop is in the drive);
  closed, it acts like ``1 / (2 T_sigma_i s + 1)``. With the ``ideal`` current model it is a unit
  gain (eq. 2).
* velocity loop, PI (1) by the oscillation-index (resonance peak ``M_r``) method for the
  type-II loop::

      L(s) = G_v(s) P(s) / (T_eq s + 1) ~= K_N (T_i s + 1) / (s^2 (T_eq s + 1))
      G_v(s) = k_vp + k_vk / s = k_vp (T_i s + 1) / (T_i s),    K_N = k_vp / (M T_i)

  ``M_r`` minimal for a given mid-frequency width ``h = T_i / T_eq`` gives
  ``K_N = (h + 1) / (2 h^2 T_eq^2)``, i.e. ``k_vp = M (h + 1) / (2 h T_eq)``,
  ``k_vk = k_vp / (h T_eq)``; ``h = (M_r + 1) / (M_r - 1)``, ``h = 5`` for ``M_r = 1.5``.
  The viscous term ``B`` of (2) is neglected in the design (``B / M`` is far below the
  crossover). ``T_eq`` sums the small lags: the velocity filter, half a sample of
  zero-order hold, and ``2 T_sigma_i`` of the current loop with the electrical model.
* position loop, P with ``xi = 1``, ``K T = 0.25``: the closed velocity loop is approximated by
  ``1 / (T_v s + 1)`` with ``T_v = 1 / omega_c = 2 h T_eq / (h + 1)`` (crossover of the
  type-II loop), then ``k_p / (s (T_v s + 1))`` has ``xi = 1 / (2 sqrt(k_p T_v))`` and ``K T =
  k_p T_v = 0.25`` gives ``xi = 1``: ``k_p = 0.25 / T_v``.

M3 (Section III-A-2):

* control law (29): ``K_pL = omega_c^2``, ``K_dL = 2 xi omega_c``;
* observer (28) in continuous time with ``k_L = 0`` (see :mod:`.ladrc`), and its exact discrete
  counterpart with all three poles at ``exp(-omega_o T)``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from xy_interfaces_py.checks import nonnegative, positive
from xy_interfaces_py.errors import ConfigError


def velocity_pi_oscillation_index(mass_kg: float, t_eq_s: float, h: float
                                  ) -> tuple[float, float]:
    """Velocity PI ``(k_vp [N s/m], k_vk [N/m])`` by the oscillation-index method."""
    positive("mass_kg", mass_kg)
    positive("t_eq_s", t_eq_s)
    if not (h > 1.0 and math.isfinite(h)):
        raise ConfigError("h", "a finite number > 1", h)
    kvp = mass_kg * (h + 1.0) / (2.0 * h * t_eq_s)
    return kvp, kvp / (h * t_eq_s)


def velocity_loop_time_constant(t_eq_s: float, h: float) -> float:
    """Equivalent first-order time constant ``T_v = 2 h T_eq / (h + 1)`` [s] of the closed
    velocity loop (the inverse of the type-II loop's crossover)."""
    return 2.0 * h * t_eq_s / (h + 1.0)


def position_p_gain(t_velocity_s: float, kt: float = 0.25) -> float:
    """Position P gain ``k_p = KT / T_v`` [1/s]; ``KT = 0.25`` gives ``xi = 1``."""
    positive("t_velocity_s", t_velocity_s)
    positive("kt", kt)
    return kt / t_velocity_s


def ladrc_gains(omega_c: float, xi: float) -> tuple[float, float]:
    """``(K_pL, K_dL) = (omega_c^2, 2 xi omega_c)`` of (29)."""
    positive("omega_c", omega_c)
    positive("xi", xi)
    return omega_c * omega_c, 2.0 * xi * omega_c


def leso_gains_continuous(omega_o: float, k_l: float = 0.0) -> tuple[float, float, float]:
    """Eq. (28): ``beta_1 = 3 w_o - k_L``, ``beta_2 = 3 w_o^2 - k_L beta_1``,
    ``beta_3 = w_o^3 - k_L beta_2``."""
    positive("omega_o", omega_o)
    nonnegative("k_l", k_l)
    b1 = 3.0 * omega_o - k_l
    b2 = 3.0 * omega_o ** 2 - k_l * b1
    return b1, b2, omega_o ** 3 - k_l * b2


def leso_gains_discrete(omega_o: float, period_s: float) -> tuple[float, float, float]:
    """Gains ``(l1, l2, l3)`` of the current-form discrete LESO.

    The extended model ``x = (p, v, a_L)`` with ``dv/dt = a_L + b0 u`` and ``a_L`` constant is
    discretised exactly by zero-order hold (matrix ``Phi``, see :mod:`.ladrc`). With the
    correction ``z += L (p - z1)`` applied after each prediction the error evolves as
    ``(I - L H) Phi``; placing its three eigenvalues at ``beta = exp(-omega_o T)`` (the
    zero-order-hold image of (27)'s triple pole ``-omega_o``) gives in closed form (Miklosovic,
    Radke and Gao, 2006)::

        l1 = 1 - beta^3,  l2 = 3 (1 - beta)^2 (1 + beta) / (2 T),  l3 = (1 - beta)^3 / T^2
    """
    positive("omega_o", omega_o)
    positive("period_s", period_s)
    beta = math.exp(-omega_o * period_s)
    return (1.0 - beta ** 3,
            1.5 * (1.0 - beta) ** 2 * (1.0 + beta) / period_s,
            (1.0 - beta) ** 3 / period_s ** 2)


def leso_transition(period_s: float) -> NDArray[np.float64]:
    """The zero-order-hold transition matrix ``Phi`` of the extended state ``(p, v, a_L)``."""
    t = period_s
    return np.array([[1.0, t, 0.5 * t * t], [0.0, 1.0, t], [0.0, 0.0, 1.0]])
