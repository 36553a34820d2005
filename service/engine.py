"""The one module where the service meets the engine: the tasks the worker processes run.

Each task takes a validated payload (plain JSON data, exact numbers as text) and a progress sink,
calls cad / models, and answers JSON text. Request text is read under the parse limits of the
service (``configure``, called once when a worker starts), so no request can make exact
arithmetic unbounded. Routes never call the engine directly: they hand a task name and payload to
the pool (service.workers), which runs ``TASKS[name]`` in a worker under the time budget.
"""

from __future__ import annotations

import base64
import inspect
import json
from collections import OrderedDict
from fractions import Fraction
from typing import TYPE_CHECKING, Any, Callable

from cad.errors import BudgetExceededError
from cad.formula import ParseLimits, parse_limits
from models.values import json_ready
from service.errors import ServiceError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

ProgressSink = Callable[[dict[str, Any]], None]
Task = Callable[[dict[str, Any], ProgressSink], str]

# The parse limits of request text in this worker process, and the size of its cache of decoded stored
# results (QeResult.from_dict is not free; results are a deterministic function of their id, so the id
# is the key): both set by configure() when the worker starts.
_LIMITS: ParseLimits | None = None
_DECODED: OrderedDict[str, Any] = OrderedDict()
_DECODED_ITEMS = 64


def configure(limits: ParseLimits | None, decoded_items: int = 64) -> None:
    """Set this process's parse limits and decoded-result cache size (once, at worker start)."""
    global _LIMITS, _DECODED_ITEMS
    _LIMITS = limits
    _DECODED_ITEMS = decoded_items


def to_json(obj: Any) -> str:
    """Strict JSON (no NaN/Infinity, which browsers and most parsers reject) of json_ready(obj).

    JSON's own types go straight to the encoder and only the other values pass through json_ready
    (its full walk took 1.7 of the 2.1 s that 58,000 certified boxes took to encode); a non-finite
    float or a key the encoder refuses sends the whole object through json_ready. The answers' keys
    are strings (or ints, which both paths print alike); a bool or None key, which no answer has,
    would print as JSON's true/null here and as True/None through json_ready."""
    try:
        return json.dumps(obj, separators=(",", ":"), allow_nan=False, default=json_ready)
    except (ValueError, TypeError):
        return json.dumps(json_ready(obj), separators=(",", ":"), allow_nan=False)


def _fraction(v: Any) -> Fraction:
    from service.exact import to_fraction

    return to_fraction(v, _LIMITS)


def task_qe(payload: dict[str, Any], progress: ProgressSink) -> str:
    from cad.qe import QeOptions, qe

    # validated by schemas.QeOptionsIn, which is built from QeOptions itself, and the budgets capped
    # (service.problems.qe_plan): the engine's type takes them as they are
    options = QeOptions.coerce(payload.get("options", {}))
    try:
        res = qe(payload["formula"], variables=payload.get("variables"), parameters=payload.get("parameters"),
                 options=options, progress=progress)
    except BudgetExceededError as exc:
        # report the budget the client was given, in the unit it asked for
        given = options.time_budget if exc.limit == "time_budget" else options.cell_budget
        raise ServiceError(422, "budget_exceeded", str(exc), {"limit": exc.limit, "value": given}) from None
    return to_json(res.to_dict())


def task_approximate(payload: dict[str, Any], progress: ProgressSink) -> str:
    from cad.boxes import BoxLimits, approximate

    box = {v: (_fraction(lo), _fraction(hi)) for v, (lo, hi) in payload["box"].items()}
    lim = payload.get("limits", {})
    kwargs: dict[str, Any] = {}
    for key in ("max_depth", "max_boxes", "max_output"):
        if lim.get(key) is not None:
            kwargs[key] = int(lim[key])
    if lim.get("tolerance") is not None:
        kwargs["tolerance"] = _fraction(lim["tolerance"])
    extra: dict[str, Any] = {}
    # The engine stops cleanly at its own time limit, returning what it has certified so far;
    # killing the worker is only the backstop.
    if "time_budget" in inspect.signature(approximate).parameters and payload.get("time_budget") is not None:
        extra["time_budget"] = float(payload["time_budget"])
    for key in ("cuts", "order"):
        if key in payload:
            extra[key] = payload[key]
    out = approximate(payload["formula"], box, limits=BoxLimits(**kwargs), progress=progress, **extra)
    return to_json(out)


def implied_box(formula: str) -> dict[str, list[Fraction]]:
    """A box implied by the relations of a built (trusted) system, its atoms read as a conjunction: the
    tightest one of its linear relations (exact LP), narrowed by all of them (cad.propagation); variables
    it leaves unbounded on a side are left out. (An exact-in-time system, forall tau: tau < 0 or tau > 1
    or ..., is no conjunction: its LP is infeasible and bounds nothing, and propagation then bounds the
    control points as if tau ranged over [0, 1]: sound, but by that reading, not by design.)"""
    from cad.formula import atoms, parse_formula
    from cad.propagation import implied_bounds

    rels = list(atoms(parse_formula(formula)))
    box = implied_bounds(rels)
    return {v: [lo, hi] for v, (lo, hi) in box.items() if lo is not None and hi is not None and lo < hi}


def task_implied_box(payload: dict[str, Any], progress: ProgressSink) -> str:
    """:func:`implied_box` of ``payload["formula"]`` in a worker: exact LP is CPU work the server must not do
    (0.5 s on a 6-point quadrotor request)."""
    with parse_limits(_LIMITS):
        return to_json(implied_box(payload["formula"]))


def task_build(payload: dict[str, Any], progress: ProgressSink) -> str:
    from models.builder import build_problem

    # the builder reads the request's own numbers and expressions
    with parse_limits(_LIMITS):
        prob = build_problem(payload)
    d = json_ready(prob.to_dict())
    for key in ("control_points", "signals", "system", "formula", "variables", "parameters"):
        if key not in d:
            d[key] = json_ready(getattr(prob, key, None))
    return to_json(d)


def task_check(payload: dict[str, Any], progress: ProgressSink) -> str:
    from models.check import check_trajectory

    with parse_limits(_LIMITS):
        return to_json(check_trajectory(payload))


def task_points(payload: dict[str, Any], progress: ProgressSink) -> str:
    from cad.points import points
    from models.witness import control_points_at

    res = payload["result"]
    with parse_limits(_LIMITS):
        found = points(res["cells"], res["free_variables"], int(payload["count"]), payload["strategy"],
                       seed=int(payload.get("seed") or 0),
                       formula=res.get("formula") if str(res.get("formula_status", "")).startswith("exact") else None)
        problem = payload.get("problem")
        if problem is not None:
            for item in found:
                pt = {v: Fraction(x) for v, x in item["point"].items()}
                item["control_points"] = control_points_at(problem, pt, payload.get("time_budget"))
    return to_json({"strategy": payload["strategy"], "points": found})


def task_check_point(payload: dict[str, Any], progress: ProgressSink) -> str:
    from models.check import check_trajectory
    from models.witness import control_points_at

    with parse_limits(_LIMITS):
        pt = {v: _fraction(x) for v, x in payload["point"].items()}
        cps = control_points_at(payload["problem"], pt, payload.get("time_budget"))
        body = {**payload["request"], "control_points": cps}
        if payload.get("sample_count") is not None:
            body["sample_count"] = payload["sample_count"]
        return to_json({"control_points": cps, **check_trajectory(body)})


def _stored_result(payload: dict[str, Any]) -> Any:
    from cad.qe import QeResult

    id = str(payload["id"])
    res = _DECODED.get(id)
    if res is not None:
        _DECODED.move_to_end(id)
        return res
    res = QeResult.from_dict(json.loads(payload["result"]))
    if _DECODED_ITEMS > 0:
        _DECODED[id] = res
        while len(_DECODED) > _DECODED_ITEMS:
            _DECODED.popitem(last=False)
    return res


def task_contains(payload: dict[str, Any], progress: ProgressSink) -> str:
    """Exact membership of points (exact numbers, already validated) in a stored QE result."""
    res = _stored_result(payload)
    names = set(res.free_variables)
    points = payload["points"]
    for i, p in enumerate(points):
        missing, extra = sorted(names - set(p)), sorted(set(p) - names)
        if missing or extra:
            raise ServiceError(422, "bad_points", f"point {i} must give exactly the free variables {sorted(names)}",
                               {"index": i, "missing": missing, "unexpected": extra,
                                "free_variables": list(res.free_variables)})
    with parse_limits(_LIMITS):
        flags = res.contains(points)
    return json.dumps([bool(b) for b in flags])


def task_instantiate(payload: dict[str, Any], progress: ProgressSink) -> str:
    """A stored QE result with exact values substituted for some of its leading free variables."""
    res = _stored_result(payload)
    values = payload["values"]
    unknown = sorted(set(values) - set(res.free_variables))
    if unknown:
        raise ServiceError(422, "bad_values", f"not free variables of this result: {', '.join(unknown)}",
                           {"unexpected": unknown, "free_variables": list(res.free_variables)})
    with parse_limits(_LIMITS):
        inst = res.instantiate(values, payload.get("options"))
    return to_json(inst.to_dict())


def task_plot(payload: dict[str, Any], progress: ProgressSink) -> str:
    """``payload``: ``{"kind": "set" | "boxes" | "trajectory", "data", "format", "options"}``."""
    from models.plot import FORMATS, boxes_figure, feasible_set_figure, render, trajectory_figure
    fmt = payload.get("format", "svg")
    opts: dict[str, Any] = dict(payload.get("options") or {})
    size = opts.pop("size", None)
    kind = payload["kind"]
    # request text (a trajectory's bounds, a cut value) is read under the worker's parse limits
    with parse_limits(_LIMITS):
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


TASKS: dict[str, Task] = {
    "qe": task_qe,
    "approximate": task_approximate,
    "build": task_build,
    "implied_box": task_implied_box,
    "check": task_check,
    "points": task_points,
    "check_point": task_check_point,
    "contains": task_contains,
    "instantiate": task_instantiate,
    "plot": task_plot,
}
