"""flatcad as a Python library: the service's operations in-process, without HTTP.

Every function takes and returns JSON-ready data in the shapes of the HTTP API (without the
service's ``id`` and ``cached`` fields), so a request body sent to the service works here as
it is, and a result printed here can be sent back to the service. Budgets are off unless given.

>>> r = qe("forall x: x^2 + b*x + c > 0", variables=["b", "c"])
>>> r["formula"]
'b^2 - 4*c < 0'
>>> contains(r, [{"b": 0, "c": 1}, {"b": "3", "c": "1/2"}])
[True, False]

Errors are the engine's own exceptions (``cad.errors.CadError`` and ``models.errors.ModelError``
subclasses), not HTTP statuses.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from fractions import Fraction
from typing import Any

from cad.errors import InvalidInputError
from cad.points import STRATEGIES
from cad.points import points as _cad_points
from cad.qe import QeOptions, QeResult
from cad.qe import qe as _cad_qe

from .builder import build_problem
from .check import check_trajectory
from .values import json_ready
from .witness import control_points_at

__all__ = ["qe", "contains", "build", "feasible_set", "check", "points", "horizon_summary", "route_options",
           "builder_input", "Progress", "STRATEGIES", "SERVICE_KEYS"]

Progress = Callable[[dict[str, Any]], None]
"""A progress callback: called with {"phase", "level", "cells", ...} while the engine works."""

# Keys of trajectory request bodies that belong to the service (budgets, jobs, certified boxes),
# not to the trajectory builder.
SERVICE_KEYS = frozenset({"async", "options", "method", "box", "limits"})


def _options(given: Mapping[str, Any] | None, time_budget: float | None, cell_budget: int | None,
             extra: Mapping[str, Any]) -> QeOptions:
    # a null option is its default, as in the service's bodies; an unknown one is an error (QeOptions.coerce),
    # not dropped: a misspelt option must not pass silently
    opts = {k: v for k, v in dict(given or {}).items() if v is not None}
    opts.update({k: v for k, v in extra.items() if v is not None})
    if time_budget is not None:
        opts["time_budget"] = time_budget
    if cell_budget is not None:
        opts["cell_budget"] = cell_budget
    return QeOptions.coerce(opts)


def qe(formula: str, variables: Sequence[str] | None = None, parameters: Sequence[str] | None = None, *,
       time_budget: float | None = None, cell_budget: int | None = None, progress: Progress | None = None,
       **options: Any) -> dict[str, Any]:
    """Eliminate the quantifiers of ``formula``: cells, equivalent formula and stats, as ``POST /v1/qe``."""
    res = _cad_qe(formula, variables=variables, parameters=parameters,
                  options=_options(None, time_budget, cell_budget, options), progress=progress)
    out: dict[str, Any] = json_ready(res.to_dict())
    return out


def contains(result: Mapping[str, Any], points: Sequence[Mapping[str, Any]]) -> list[bool]:
    """Exact membership of points in a ``qe`` (or exact ``feasible_set``) result, as ``/contains``."""
    qe_part = result["qe"] if isinstance(result.get("qe"), Mapping) else result
    return [bool(b) for b in QeResult.from_dict(qe_part).contains(points)]


def build(request: Mapping[str, Any]) -> dict[str, Any]:
    """The control-point system of a trajectory request (control points, signals, relations, formula)."""
    out: dict[str, Any] = json_ready(build_problem(builder_input(request)).to_dict())
    return out


def builder_input(request: Mapping[str, Any]) -> dict[str, Any]:
    """The trajectory builder's part of an endpoint's body: all but the service's own keys."""
    if not isinstance(request, Mapping):
        raise InvalidInputError("a trajectory request must be an object", request)
    return {k: v for k, v in request.items() if k not in SERVICE_KEYS}


def feasible_set(request: Mapping[str, Any], *, time_budget: float | None = None, cell_budget: int | None = None,
                 progress: Progress | None = None) -> dict[str, Any]:
    """The exact set of feasible control points of a trajectory request, as ``POST /v1/trajectories/feasible-set``.

    The request is the endpoint's body; its ``options`` (budgets, ``simplify``, ...) apply unless
    ``time_budget`` / ``cell_budget`` are given here. The answer is always exact (CAD): the
    service's certified boxes (``"method": "boxes"``) are :func:`cad.boxes.approximate`.
    """
    built_from = builder_input(request)
    method = request.get("method", "auto")
    if method not in ("auto", "cad"):
        raise InvalidInputError(f"method {method!r}: the Python API computes exact sets only (auto or cad); "
                                "certified boxes are cad.boxes.approximate", method)
    opts = _options(request.get("options"), time_budget, cell_budget, {})
    if progress is not None:
        progress({"phase": "building"})
    prob = build_problem(built_from)
    for key, value in route_options(prob.horizon_symbol).items():
        setattr(opts, key, value)
    res = _cad_qe(prob.formula, variables=prob.variables, parameters=prob.parameters, options=opts,
                  progress=progress)
    out: dict[str, Any] = {"method": method}
    built = json_ready(prob.to_dict())
    for key in ("control_points", "signals", "system", "formula", "variables", "parameters", "free_variables",
                "quantified"):
        out[key] = built.get(key)
    out["horizon_symbol"] = built.get("horizon_symbol")
    out["exact"] = True
    out["qe"] = json_ready(res.to_dict())
    if prob.horizon_symbol:
        out["horizon"] = horizon_summary(prob.horizon_symbol, out["qe"])
    return out


def route_options(horizon_symbol: str | None) -> dict[str, Any]:
    """The options a trajectory request's exact route sets itself: with a symbolic horizon the minimum time
    is read off the cells of the leading horizon, so the parameters stay first."""
    return {"parameter_position": "first"} if horizon_symbol else {}


def horizon_summary(symbol: str, qe_part: Mapping[str, Any]) -> dict[str, Any]:
    """Minimum time: the infimum of the feasible horizons, exact, and whether it is attained."""
    from cad.algebraic import coord_text
    from cad.approx import approx_float
    from cad.cells import first_infimum

    inf = first_infimum(qe_part.get("cells") or [])
    if inf is None:
        return {"symbol": symbol, "feasible": bool(qe_part.get("cells")), "infimum": None}
    value, attained = inf
    return {"symbol": symbol, "feasible": True, "infimum": coord_text(value), "approx": approx_float(value),
            "attained": attained}


def check(request: Mapping[str, Any]) -> dict[str, Any]:
    """Exact check of numeric control points against the constraints, as ``POST /v1/trajectories/check``."""
    out: dict[str, Any] = json_ready(check_trajectory(builder_input(request)))
    return out


def points(result: Mapping[str, Any], count: int = 1, strategy: str = "center", seed: int = 0,
           time_budget: float | None = None) -> list[dict[str, Any]]:
    """Verified rational points of a ``qe`` or ``feasible_set`` result with certified margins, as ``/points``.

    For a feasible set each point also has the exact ``control_points`` of every flat output,
    ready for :func:`check`.
    """
    is_fs = isinstance(result.get("qe"), Mapping)
    qe_part = result["qe"] if is_fs else result
    if "cells" not in qe_part:
        raise InvalidInputError("points need an exact result (a qe result, or a feasible set with a qe part)",
                                sorted(result))
    exact_formula = str(qe_part.get("formula_status", "")).startswith("exact")
    found = _cad_points(qe_part["cells"], qe_part["free_variables"], count, strategy, seed=seed,
                        formula=qe_part.get("formula") if exact_formula else None)
    if is_fs:
        problem = {"formula": result["formula"], "control_points": result["control_points"],
                   "quantified": result.get("quantified") or []}
        for item in found:
            pt = {v: Fraction(x) for v, x in item["point"].items()}
            item["control_points"] = control_points_at(problem, pt, time_budget)
    out: list[dict[str, Any]] = json_ready(found)
    return out
