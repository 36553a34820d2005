"""Plot tasks, run in the computation workers like every other CPU-bound step (``"service.plots:task_plot"``).

A task draws a figure with :mod:`models.plot` and returns JSON text
``{"media_type", "data", "axes"}`` with the file base64-encoded (worker replies are text); ``axes``
locates the plotting area of a set or boxes figure (see :func:`axes_of`), null for a trajectory.
"""

from __future__ import annotations

import base64
import json
from typing import TYPE_CHECKING, Any

from cad.formula import parse_limits
from service.workers import ProgressSink

if TYPE_CHECKING:
    from matplotlib.figure import Figure

TASK = "service.plots:task_plot"


def task_plot(payload: dict[str, Any], progress: ProgressSink) -> str:
    """``payload``: ``{"kind": "set" | "boxes" | "trajectory", "data", "format", "options"}``."""
    from models.plot import FORMATS, boxes_figure, feasible_set_figure, render, trajectory_figure
    from service import workers

    fmt = payload.get("format", "svg")
    opts: dict[str, Any] = dict(payload.get("options") or {})
    size = opts.pop("size", None)
    kind = payload["kind"]
    # request text (a trajectory's bounds, a cut value) is read under the worker's parse limits
    with parse_limits(getattr(workers, "_LIMITS", None)):
        if kind == "trajectory":
            fig = trajectory_figure(payload["data"], size=size)
        elif kind == "boxes":
            fig = boxes_figure(payload["data"], window=opts.get("window"), **({"size": size} if size else {}))
        else:
            fig = feasible_set_figure(payload["data"], window=opts.get("window"), at=opts.get("at"),
                                      resolution=int(opts.get("resolution") or 200),
                                      **({"size": size} if size else {}))
        data = render(fig, fmt)
    return json.dumps({"media_type": FORMATS[fmt], "data": base64.b64encode(data).decode("ascii"),
                       "axes": None if kind == "trajectory" else axes_of(fig)})


def axes_of(fig: Figure) -> dict[str, Any]:
    """Where a 2-D figure's data lie in its image, so that a client can turn a click into coordinates:
    the variables, the window ``[xmin, xmax, ymin, ymax]`` and the plotting area ``[left, top, right,
    bottom]`` as fractions of the image's width and height from its top-left corner (the layout is
    decided automatically, so no client could know it otherwise)."""
    ax = fig.axes[0]  # models.plot's set and boxes figures have one axes, labelled with the variables
    box = ax.get_position()  # figure fractions from the bottom-left, final: render() lays out nothing more
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    return {"x": ax.get_xlabel(), "y": ax.get_ylabel(), "window": [x0, x1, y0, y1],
            "box": [box.x0, 1 - box.y1, box.x1, 1 - box.y0]}


def decode(text: str) -> tuple[bytes, str, dict[str, Any] | None]:
    """(file bytes, media type, axes) of a task's answer."""
    d = json.loads(text)
    return base64.b64decode(d["data"]), str(d["media_type"]), d.get("axes")
