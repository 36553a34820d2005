"""Float approximations of exact values: labels of numbers, and vectorised values of cell bounds.

Exact values (a bound of ``x > 1e400``, a box corner, a volume) are shown with a float
approximation beside them; ``float()`` of a Fraction beyond about 1.8e308 raises
OverflowError, and a label must never fail the answer it decorates. Root functions of cells are
evaluated in floats for figures and float membership (``cells.contains_float``) only: no float
here decides an exact answer.
"""

from __future__ import annotations

import math
from fractions import Fraction
from functools import lru_cache
from typing import Any, Mapping, SupportsFloat

import numpy as np

from .formula import parse_polynomial
from .poly import Poly


def approx_float(x: SupportsFloat) -> float | None:
    """The float nearest to x, or None when x lies outside the finite float range.

    >>> from fractions import Fraction
    >>> approx_float(Fraction(1, 4)), approx_float(Fraction(10**400)), approx_float(Fraction(1, 10**400))
    (0.25, None, 0.0)
    """
    try:
        f = float(x)
    except OverflowError:
        return None
    return f if math.isfinite(f) else None


def float_label(q: Fraction) -> float:
    """The float nearest to q, or +-inf beyond the float range (for ``__float__``, which must return a float)."""
    f = approx_float(q)
    if f is not None:
        return f
    return math.inf if q > 0 else -math.inf


@lru_cache(maxsize=4096)
def _parsed(text: str) -> Poly:
    return parse_polynomial(text)


# ---------------------------------------------------------------------------- root functions, vectorised
def poly_values(p: Poly, values: Mapping[str, np.ndarray], n: int) -> np.ndarray:
    """Float values of p at n points (one array per variable); coefficients beyond the float range
    count as +-inf."""
    total = np.zeros(n)
    for mono, c in p.terms.items():
        term = np.full(n, float_label(c))
        for v, e in mono:
            term = term * values[v] ** e
        total = total + term
    return total


def _distinct_real(coeffs: np.ndarray) -> np.ndarray:
    scale = np.max(np.abs(coeffs)) if len(coeffs) else 0.0
    if scale == 0 or not np.all(np.isfinite(coeffs)):
        return np.array([])
    c = coeffs / scale
    nz = np.nonzero(np.abs(c) > 1e-14)[0]
    if not len(nz):
        return np.array([])
    c = c[nz[0]:]
    if len(c) < 2:
        return np.array([])
    r = np.roots(c)
    # a multiple root comes back as a cluster with tiny imaginary parts
    real = np.sort(r[np.abs(r.imag) <= 1e-6 * (1 + np.abs(r.real))].real)
    if not len(real):
        return real
    clusters = [[real[0]]]
    for x in real[1:]:
        if abs(x - clusters[-1][-1]) > 1e-6 * (1 + abs(x)):
            clusters.append([x])
        else:
            clusters[-1].append(x)
    # the mean of a cluster is far closer to a multiple root than any of its members
    return np.array([sum(c) / len(c) for c in clusters])


def root_values(bound: Mapping[str, Any], var: str, prefix: Mapping[str, np.ndarray], n: int) -> np.ndarray:
    """Float values of a cell bound (an indexed root, or the max / min of several) at n prefix points,
    NaN where the root does not exist."""
    for kind, pick in (("max", np.fmax), ("min", np.fmin)):
        if kind in bound:
            parts = [root_values(e, var, prefix, n) for e in bound[kind]]
            out = parts[0]
            for part in parts[1:]:
                out = np.where(np.isnan(out) | np.isnan(part), np.nan, pick(out, part))
            return out
    poly = _parsed(bound["poly"])
    k = int(bound["index"])
    coeffs = poly.coefficients(var)
    deg = max(coeffs) if coeffs else 0
    table = np.zeros((deg + 1, n))
    for d, c in coeffs.items():
        table[deg - d] = poly_values(c, prefix, n)
    out = np.full(n, np.nan)
    if deg == 1 or deg == 2:
        fast = _low_degree_roots(table, k)
        done = ~np.isnan(fast) | _decided(table, k)
        out[done] = fast[done]
    else:
        done = np.zeros(n, dtype=bool)
    for i in np.nonzero(~done)[0]:
        roots = _distinct_real(table[:, i])
        if k <= len(roots):
            out[i] = roots[k - 1]
    return out


def _low_degree_roots(table: np.ndarray, k: int) -> np.ndarray:
    """The k-th distinct real root of rows of coefficients of degree 1 or 2 (highest first), vectorised;
    NaN where the leading coefficient (nearly) vanishes or the root is missing: those go the general way."""
    with np.errstate(divide="ignore", invalid="ignore"):
        if len(table) == 2:
            b, c = table
            ok = np.abs(b) > 1e-12 * (np.abs(b) + np.abs(c))
            return np.where(ok & (k == 1), -c / b, np.nan)
        a, b, c = table
        scale = np.abs(a) + np.abs(b) + np.abs(c)
        ok = np.abs(a) > 1e-9 * scale
        disc = b * b - 4 * a * c
        sq = np.sqrt(np.where(disc > 0, disc, 0.0))
        # no cancellation: q = -(b + sign(b) sq) / 2, roots q / a and c / q
        q = -0.5 * (b + np.where(b >= 0, 1.0, -1.0) * sq)
        r1, r2 = q / a, np.where(q != 0, c / q, 0.0)
        lo, hi = np.fmin(r1, r2), np.fmax(r1, r2)
        clear = ok & (np.abs(disc) > 1e-9 * (b * b + np.abs(4 * a * c)))
        two = clear & (disc > 0)
        out = np.full(len(a), np.nan)
        out[two] = (lo if k == 1 else hi)[two] if k <= 2 else np.nan
        return out


def _decided(table: np.ndarray, k: int) -> np.ndarray:
    """Rows where the low-degree formula's NaN means "no such root" for sure (no general solve needed)."""
    if len(table) == 2:
        b, c = table
        return (np.abs(b) > 1e-12 * (np.abs(b) + np.abs(c))) & (k != 1)
    a, b, c = table
    scale = np.abs(a) + np.abs(b) + np.abs(c)
    disc = b * b - 4 * a * c
    ok = np.abs(a) > 1e-9 * scale
    clear = ok & (np.abs(disc) > 1e-9 * (b * b + np.abs(4 * a * c)))
    return clear & ((disc < 0) | (k > 2))


__all__ = ["approx_float", "float_label", "poly_values", "root_values"]
