"""An experiment's core objects, built from its typed configuration, and the one loader that
``xyc sim`` and every control node use.

:func:`load_experiment` reads the params file (defaults overlaid by a file and by overrides),
builds the typed :class:`~xy_interfaces_py.config.ExperimentConfig` (every parameter checked,
the whole-nanosecond period, the observer bandwidth against the period), then builds every
core object once (plant, trajectory, both axis controllers, coupling law) so that their own
checks run, and applies the CEAM stability gate. Core objects name their own fields in an error
(``omega_o``); the factories here report it under the parameter's dotted name
(``control.ladrc.x.omega_o_rad_s``).
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path

from xy_interfaces_py.config import (
    AXES,
    RUNTIME_WRITABLE,
    ExperimentConfig,
    TrajectoryParams,
    load_config,
)
from xy_interfaces_py.controllers import KERNEL, kind
from xy_interfaces_py.errors import reported_as
from xy_plant_sim.core.plant import XyPlant

from .cascade import CascadeAxisController
from .coupling import CouplingLaw
from .gains import cascade_gains, ladrc_gains
from .kernel_controller import KernelAxisController
from .ladrc import LadrcAxisController
from .stability import check_stable
from .trajectory import Trajectory, make_trajectory

DEFAULT_CONFIG = Path(__file__).resolve().parents[1] / "config" / "experiment.yaml"

AxisController = CascadeAxisController | LadrcAxisController | KernelAxisController


def trajectory(config: ExperimentConfig) -> Trajectory:
    """The configured trajectory (one object for every configuration with the same
    trajectory and section: trajectories are frozen, and a sweep's points share theirs)."""
    with reported_as("experiment."):
        return _trajectory(config.experiment.trajectory, config.trajectory)


@lru_cache(maxsize=32)
def _trajectory(name: str, params: TrajectoryParams) -> Trajectory:
    return make_trajectory(name, params)


def axis_controller(config: ExperimentConfig, axis: str) -> AxisController:
    """The configured controller of one axis (M1/M2: cascade, M3: LADRC)."""
    common = {"force_limit_n": f"plant.{axis}.peak_force_n",
              "period_s": "experiment.period_s",
              "max_bad_steps": "control.max_bad_input_steps"}
    force_limit = config.plant.axis(axis).peak_force_n
    max_bad = config.control.max_bad_input_steps
    chosen = kind(config.experiment.controller)
    if chosen.law == KERNEL:  # (a plug-in's own law)
        assert chosen.constants is not None
        with reported_as(chosen.axis_prefix(axis), common):
            return KernelAxisController(chosen, axis, chosen.constants(config.values, axis),
                                        force_limit, max_bad)
    if chosen.is_ladrc:
        where = f"control.ladrc.{axis}."
        names = {**common, "omega_c": where + "omega_c_rad_s", "xi": where + "xi",
                 "omega_o": where + "omega_o_rad_s", "form": "control.ladrc.form",
                 "mass_kg": f"control.{axis}.nominal_mass_kg"}
        with reported_as(where, names):
            return LadrcAxisController(axis, ladrc_gains(config, axis), force_limit,
                                       config.experiment.period_s, max_bad)
    gains = cascade_gains(config, axis)
    with reported_as(f"control.cascade.{axis}.", common):
        return CascadeAxisController(axis, gains, force_limit, max_bad)


def retuned(old: AxisController, config: ExperimentConfig, axis: str) -> AxisController:
    """``axis``' controller for a changed ``config`` (its gains), continuing from ``old``'s
    state: what a run-time parameter change does at a step boundary."""
    new = axis_controller(config, axis)
    new.take_state(old)  # type: ignore[arg-type]  # (same controller kind: same config)
    return new


def owned_gains(config: ExperimentConfig, owner: str) -> frozenset[str]:
    """The run-time writable parameters (``RUNTIME_WRITABLE``) that ``owner`` uses: an axis
    (``"x"``, ``"y"``) its controller's own gains, ``"coupling"`` the coupling gains of the
    configured controller (none for M1)."""
    chosen = kind(config.experiment.controller)
    prefix = chosen.coupling_prefix() if owner == "coupling" else chosen.axis_prefix(owner)
    return frozenset(n for n in RUNTIME_WRITABLE if prefix and n.startswith(prefix))


def coupling_law(config: ExperimentConfig) -> CouplingLaw:
    with reported_as(config.coupling_prefix(), {"controller": "experiment.controller",
                                                "contour_estimate": "control.contour_estimate"}):
        chosen = kind(config.experiment.controller)
        own = chosen.coupling_constants(config.values) if chosen.coupling_constants else ()
        return CouplingLaw(config.experiment.controller, config.coupling_gains(),
                           config.control.contour_estimate,
                           trajectory(config).path_constants(), own)


def plant(config: ExperimentConfig) -> XyPlant:
    with reported_as("plant."):
        return XyPlant.from_config(config)


def check_objects(config: ExperimentConfig) -> None:
    """Build every core object once, so that their own checks run (and the trajectory must
    stay within the soft travel limits)."""
    from .limits import check_travel

    plant(config)
    check_travel(config, trajectory(config))
    for axis in AXES:
        axis_controller(config, axis)
    coupling_law(config)


def check_experiment(config: ExperimentConfig) -> ExperimentConfig:
    """:func:`check_objects` and the CEAM gate; returns ``config``. What ``xyc sim`` and every
    control node run before the first step."""
    check_objects(config)
    check_stable(config)
    return config


def load_experiment(path: str | Path | None = None,
                    overrides: Mapping[str, object] | None = None) -> ExperimentConfig:
    """Defaults, overlaid by the params file ``path`` (if any), overlaid by ``overrides``
    (flat dotted names), checked as a whole (see the module docstring)."""
    return check_experiment(load_config(path, overrides))


def load_experiment_values(raw: Mapping[str, object]) -> ExperimentConfig:
    """:func:`load_experiment` of flat values (what a node declared): the nodes' loader."""
    return load_experiment(None, raw)
