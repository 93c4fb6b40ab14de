"""Contour control of an X-Y PMLSM stage (Wang et al., IEEE Access 2022), in three layers,
each importing only from the layers below (and from ``xy_interfaces_py`` and
``xy_plant_sim``):

* ``core/``: the pure core, no rclpy: control laws (M1/M2 cascade, M3 LADRC + LESO, the
  coupling law), trajectories, contour error, metrics, the offline simulator and its trace,
  the CEAM model, the Routh test and the stability gate;
* ``ros/``: the ROS shell: the nodes (axis, coupling, trajectory, recorder), the bag writer
  the recorder uses and the graph runners;
* ``tools/``: the ``xyc`` command line, scoring from a bag, bag reading and trace rebuild,
  inspection, plots and reports.

The Python API (``tools/api.py``) is this package's face: ``import xy_contour_control as xyc``,
then ``xyc.simulate(controller="M3")``, ``xyc.sweep(...)``, ``xyc.score(bag)``... Its names
are loaded when first used, so that importing a node's module does not import the tools.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

#: The API's names, loaded from ``tools/api.py`` when first asked for.
API = ("Calibration", "Metrics", "Run", "SweepResult", "TuneResult", "XycError", "calibrate",
       "ceam", "compare", "configure", "plot", "run_graph", "score", "simulate", "sweep",
       "table3", "trace_frame", "tune")

__all__ = list(API)

if TYPE_CHECKING:
    from .tools.api import (  # noqa: F401
        Calibration,
        Metrics,
        Run,
        SweepResult,
        TuneResult,
        XycError,
        calibrate,
        ceam,
        compare,
        configure,
        plot,
        run_graph,
        score,
        simulate,
        sweep,
        table3,
        trace_frame,
        tune,
    )


def __getattr__(name: str) -> Any:
    if name in API:
        from .tools import api

        return getattr(api, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *API])
