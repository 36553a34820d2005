"""The client side of the plot task (``"plot"``, run in the workers: service.engine.task_plot).

The task draws a figure with :mod:`models.plot` and returns JSON text ``{"media_type", "data",
"axes"}`` with the file base64-encoded (worker replies are text); ``axes`` locates the plotting
area of a set or boxes figure (see service.engine.axes_of), null for a trajectory.
"""

from __future__ import annotations

import base64
import json
from typing import Any

TASK = "plot"


def decode(text: str) -> tuple[bytes, str, dict[str, Any] | None]:
    """(file bytes, media type, axes) of a task's answer."""
    d = json.loads(text)
    return base64.b64decode(d["data"]), str(d["media_type"]), d.get("axes")
