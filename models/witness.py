"""Control points of a chosen point of a feasible set: kept ones substituted, eliminated ones witnessed.

A feasible-set point gives values to the kept control points only. The eliminated ones (existentially
quantified) get an exact witness: the system with the kept values substituted is solved by the CAD
engine in the eliminated variables, and a point of its largest cells is taken (cad.points). The
result is ready for the exact check.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any, Mapping

from cad.formula import Quantified, parse_formula, parse_polynomial, to_text
from cad.points import points
from cad.preprocess import substitute_formula
from cad.qe import qe

from .errors import InvalidProblemError


def control_points_at(problem: Mapping[str, Any], point: Mapping[str, Fraction],
                      time_budget: float | None = None) -> dict[str, list[Any]]:
    """Exact control points of every flat output at ``point`` (a value for each kept control point).

    A piecewise output's control points are one list per segment, as the builder gives them.
    """
    values = dict(point)
    f = parse_formula(problem["formula"])
    quantified = list(problem.get("quantified") or [])
    if quantified:
        body = f.body if isinstance(f, Quantified) else f
        sub = substitute_formula(body, values)
        res = qe(to_text(sub), variables=quantified, options={"time_budget": time_budget})
        found = points(res.cells, res.free_variables, 1, "center")
        if not found:
            raise InvalidProblemError("no trajectory of the set has these kept control points", "point",
                                      {k: str(v) for k, v in values.items()})
        values.update({v: Fraction(x) for v, x in found[0]["point"].items()})
    def value(c: str) -> str:
        return str(parse_polynomial(c).evaluate(values))

    out: dict[str, list[Any]] = {}
    for y, cps in problem["control_points"].items():
        out[y] = [[value(c) for c in seg] if isinstance(seg, list) else value(seg) for seg in cps]
    return out


__all__ = ["control_points_at"]
