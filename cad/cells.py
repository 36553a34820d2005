"""Cylindrical cells as plain data, and exact membership of rational points.

A cell is ``{"dimension", "conditions", "sample"}``; a condition on variable v is either
``{"var", "lower", "upper", "lower_closed", "upper_closed"}`` or ``{"var", "equals"}``, where a
bound is ``{"poly", "index", "approx"}``: the index-th distinct real root in v of ``poly`` once
the earlier variables are replaced by their values. A lower bound may also be
``{"max": [root, ...]}`` and an upper bound ``{"min": [root, ...]}`` (cells of polyhedra read
off their facets): the largest, or smallest, of several roots, each root with its own
``"closed"`` flag (the condition's ``lower_closed``/``upper_closed`` is then null).
"""

from __future__ import annotations

from fractions import Fraction
from functools import cmp_to_key, lru_cache
from typing import Any, Mapping, Sequence

import numpy as np

from .algebraic import Coordinate, compare, real_roots, sort_exactly
from .approx import root_values
from .errors import FormulaSyntaxError, InvalidInputError, NumberError
from .flintbridge import make_context, to_flint, to_fmpq, to_univariate, univariate_factors
from .formula import parse_polynomial
from .poly import Poly
from .rationals import read_number


@lru_cache(maxsize=4096)
def _parsed(text: str) -> Poly:
    return parse_polynomial(text)


def _roots_in(poly_text: str, var: str, prefix: tuple[tuple[str, Fraction], ...]) -> list[Coordinate] | None:
    """Distinct real roots in ``var`` of poly after substituting ``prefix``; None if it vanishes."""
    return _roots_cached(poly_text, var, prefix)


@lru_cache(maxsize=65536)
def _roots_cached(poly_text: str, var: str, prefix: tuple[tuple[str, Fraction], ...]) -> list[Coordinate] | None:
    p = _parsed(poly_text)
    used = p.variables()
    values = {v: x for v, x in prefix if v in used}
    q = p.substitute(values) if values else p
    if q.is_zero():
        return None
    extra = q.variables() - {var}
    if extra:
        raise InvalidInputError(f"bound {poly_text} depends on {sorted(extra)} not fixed before {var}")
    if q.is_constant():
        return []
    ctx = make_context([var])
    uni = to_univariate(to_flint(q, ctx), 0)
    roots: list[Coordinate] = []
    for h in univariate_factors(uni):
        roots.extend(real_roots(h))
    sort_exactly(roots)
    return roots


def root_value(bound: Mapping[str, Any], var: str, prefix: tuple[tuple[str, Fraction], ...]) -> Coordinate | None:
    roots = _roots_in(bound["poly"], var, prefix)
    k = int(bound["index"])
    if roots is None or k < 1 or k > len(roots):
        return None
    return roots[k - 1]


def bound_entries(bound: Mapping[str, Any], closed: bool | None) -> list[tuple[Mapping[str, Any], bool]]:
    """The single roots of one side of a condition, each with its closedness."""
    for key in ("max", "min"):
        if key in bound:
            return [(e, bool(e.get("closed", False))) for e in bound[key]]
    return [(bound, bool(closed))]


def bound_value(bound: Mapping[str, Any], var: str, prefix: tuple[tuple[str, Fraction], ...]) -> Coordinate | None:
    """The value of a bound (a root, or the max / min of roots) over a rational prefix."""
    values = []
    for e, _ in bound_entries(bound, None):
        r = root_value(e, var, prefix)
        if r is None:
            return None
        values.append(r)
    pick = min if "min" in bound else max
    return pick(values, key=cmp_to_key(compare))


def condition_holds(cond: Mapping[str, Any], x: Fraction, prefix: tuple[tuple[str, Fraction], ...]) -> bool:
    """Exact truth of one cell condition at the rational value x (earlier values in prefix)."""
    var = cond["var"]
    if cond.get("equals") is not None:
        r = root_value(cond["equals"], var, prefix)
        return r is not None and compare(x, r) == 0
    for key, side in (("lower", 1), ("upper", -1)):
        b = cond.get(key)
        if b is None:
            continue
        for e, closed in bound_entries(b, cond.get(f"{key}_closed", False)):
            r = root_value(e, var, prefix)
            if r is None:
                return False
            c = side * compare(x, r)
            if c < 0 or (c == 0 and not closed):
                return False
    return True


def first_infimum(cells: Sequence[Mapping[str, Any]]) -> tuple[Coordinate, bool] | None:
    """inf of the first variable over the union of cells, and whether it is attained; None if the
    union is empty or unbounded below (the first condition depends on nothing, so it is exact)."""
    best: tuple[Coordinate, bool] | None = None
    for cell in cells:
        cond = cell["conditions"][0]
        var = cond["var"]
        if cond.get("equals") is not None:
            value, attained = root_value(cond["equals"], var, ()), True
        elif cond.get("lower") is None:
            return None
        else:
            value = bound_value(cond["lower"], var, ())
            if value is None:
                continue
            # attained when every root that reaches the maximum is a closed bound
            entries = bound_entries(cond["lower"], cond.get("lower_closed", False))
            attained = all(closed for e, closed in entries
                           if (r := root_value(e, var, ())) is not None and compare(r, value) == 0)
        if value is None:
            continue
        if best is None or compare(value, best[0]) < 0 or (compare(value, best[0]) == 0 and attained):
            best = (value, attained)
    return best


def cell_contains(cell: Mapping[str, Any], point: Mapping[str, Fraction]) -> bool:
    """Whether the rational point lies in the cell (exact)."""
    prefix: list[tuple[str, Fraction]] = []
    for cond in cell["conditions"]:
        v = cond["var"]
        x = point[v]
        if not condition_holds(cond, x, tuple(prefix)):
            return False
        prefix.append((v, x))
    return True


def contains(cells: Sequence[Mapping[str, Any]], variables: Sequence[str],
             points: Sequence[Mapping[str, Any]]) -> list[bool]:
    """Exact membership of rational points in the union of cells."""
    out = []
    for pt in points:
        p = coerce_point(pt, variables)
        out.append(any(cell_contains(c, p) for c in cells))
    return out


def coerce_point(pt: Mapping[str, Any], variables: Sequence[str]) -> dict[str, Fraction]:
    """A point with exact rational coordinates; strings and numbers are read as exact decimals."""
    missing = [v for v in variables if v not in pt]
    if missing:
        raise InvalidInputError(f"point {dict(pt)!r} lacks a value for {missing}", missing)
    out: dict[str, Fraction] = {}
    for v in variables:
        out[v] = exact_number(pt[v], v)
    return out


def exact_number(x: Any, name: str = "value") -> Fraction:
    """Exact rational from an int, Fraction, decimal string or float (floats via their shortest repr).

    Read by :func:`cad.rationals.read_number`; a value that is no number raises InvalidInputError.
    """
    try:
        return read_number(x)
    except FormulaSyntaxError as err:
        raise InvalidInputError(f"{name}: {x!r} is not a rational number", x) from err
    except NumberError as err:
        if err.kind == "boolean":
            message = f"{name}: expected a number, got {x!r}"
        elif err.kind == "not_finite":
            message = f"{name}: {x!r} is not a finite number"
        elif err.kind == "too_long":
            message = f"{name}: {x!r} is not a rational number"
        else:
            message = f"{name}: expected a number, got {type(x).__name__}"
        raise InvalidInputError(message, x) from err


# ---------------------------------------------------------------------------- floats for plotting
def contains_float(cells: Sequence[Mapping[str, Any]], variables: Sequence[str],
                   points: np.ndarray, tolerance: float = 1e-9) -> np.ndarray:
    """Vectorised float membership: 1 inside, 0 outside, -1 too close to a boundary to call.

    Floats here only label approximations for plotting; exact answers come from :func:`contains`.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != len(variables):
        raise InvalidInputError("points must be an array of shape (m, number of variables)")
    result = np.zeros(len(pts), dtype=int)
    uncertain = np.zeros(len(pts), dtype=bool)
    prefixes = [{v: pts[:, i] for i, v in enumerate(variables[:j])} for j in range(len(variables))]
    for cell in cells:
        inside = np.ones(len(pts), dtype=bool)
        unsure = np.zeros(len(pts), dtype=bool)
        for j, cond in enumerate(cell["conditions"]):
            x = pts[:, j]
            if cond.get("equals") is not None:
                r = root_values(cond["equals"], cond["var"], prefixes[j], len(pts))
                near = np.abs(x - r) <= tolerance * (1 + np.abs(r))
                unsure |= near & inside
                inside &= False
                continue
            for key, sgn in (("lower", 1), ("upper", -1)):
                b = cond.get(key)
                if b is None:
                    continue
                for e, _ in bound_entries(b, None):
                    r = root_values(e, cond["var"], prefixes[j], len(pts))
                    d = sgn * (x - r)
                    near = np.abs(x - r) <= tolerance * (1 + np.abs(r))
                    unsure |= near & inside
                    inside &= (d > 0) & ~np.isnan(r)
        result[inside & ~unsure] = 1
        uncertain |= unsure
    result[(result == 0) & uncertain] = -1
    return result


__all__ = ["cell_contains", "contains", "contains_float", "coerce_point", "exact_number", "condition_holds",
           "bound_entries", "bound_value", "root_value", "first_infimum",
           "to_fmpq"]
