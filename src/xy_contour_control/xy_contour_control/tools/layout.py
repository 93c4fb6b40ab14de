"""The Foxglove layout this project ships for its live view and its bags, made with
foxglove-sdk's layout API (``foxglove.layouts``): the path (y against x, reference and
measured), the contour error estimate and the force commands against time, the run's status
and ``/diagnostics``.

It is written to the package (``foxglove_layout.json``, :func:`layout_path`) by
``python -m xy_contour_control.tools.layout``; a test checks that the shipped file is what
:func:`foxglove_layout` makes and that every message path in it names a field of its
topic's type. Import it in Foxglove with "Layouts" -> "Import from file".

The values are SI, as on the wire (metres, newtons): Foxglove plots the fields as they are.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from xy_interfaces_py import contract

#: The shipped layout (package data).
LAYOUT_FILE = "foxglove_layout.json"

#: Every message path the layout plots: (topic, field path after the topic, label)
PATH_SERIES = (
    (contract.REFERENCE, "points[0].positions", "reference"),
    (contract.STATE, "position", "measured (encoder)"),
)
TIME_SERIES = {
    "contour error estimate [m]": ((contract.COMPENSATION, "points[0].positions[2]",
                                    "eps (4)"),),
    "force command [N]": ((contract.COMMAND["x"], "effort[0]", "x"),
                          (contract.COMMAND["y"], "effort[0]", "y")),
}


def layout_path() -> Path:
    """Where the shipped layout is."""
    return Path(__file__).resolve().parent.parent / LAYOUT_FILE


def foxglove_layout() -> Any:
    """The layout (a ``foxglove.layouts.Layout``)."""
    import foxglove.layouts as fl

    path = fl.PlotPanel(title="path: y against x [m]", config=fl.PlotConfig(
        x_axis_val="custom", x_axis_label="x [m]", time_range="all", show_legend=True,
        paths=[fl.PlotSeries(value=f"{topic}.{field}[1]", x_value_path=f"{topic}.{field}[0]",
                             label=label) for topic, field, label in PATH_SERIES]))
    plots = [fl.SplitItem(proportion=1, content=fl.PlotPanel(
        title=title, config=fl.PlotConfig(
            x_axis_val="timestamp", show_legend=True,
            paths=[fl.PlotSeries(value=f"{topic}.{field}", label=label,
                                 timestamp_method="headerStamp")
                   for topic, field, label in series])))
        for title, series in TIME_SERIES.items()]
    status = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=1, content=fl.DiagnosticsSummaryPanel(
            title="diagnostics", config=fl.DiagnosticsSummaryConfig(
                topic_to_render=contract.DIAGNOSTICS, sort_by_level=True))),
        fl.SplitItem(proportion=1, content=fl.RawMessagesPanel(
            title="run end", config=fl.RawMessagesConfig(topic_path=contract.RUN_END))),
    ])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=2, content=path),
        fl.SplitItem(proportion=2, content=fl.SplitContainer(direction="column",
                                                             items=plots)),
        fl.SplitItem(proportion=1, content=status),
    ]))


def layout_json() -> str:
    """The layout as the JSON file Foxglove imports (the SDK's serialization, one line)."""
    return str(foxglove_layout().to_json()) + "\n"


def main() -> int:
    """Write the shipped layout (``--check``: exit 1 if the shipped one differs)."""
    text = layout_json()
    target = layout_path()
    if sys.argv[1:] == ["--check"]:
        return 0 if target.is_file() and target.read_text() == text else 1
    target.write_text(text)
    print(target)
    return 0


if __name__ == "__main__":
    sys.exit(main())
