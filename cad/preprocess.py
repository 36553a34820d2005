"""Preprocessing before projection: negation normal form, prenex form, simplification.

Simplification keeps the formula equivalent over the reals: relations on the same polynomial are
merged, a linear relation implied by the other linear relations of a conjunction (certified by
an exact Farkas combination found by linear programming) is dropped, and so is a nonlinear
relation that holds on the whole bounding box of the linear ones (certified by the signs of
exact Bernstein coefficients, with a few subdivisions).
"""

from __future__ import annotations

import itertools
import time
from fractions import Fraction
from functools import lru_cache
from typing import Mapping, Sequence

from .formula import (
    FALSE,
    NEGATED,
    TRUE,
    And,
    Const,
    Formula,
    Iff,
    Implies,
    Not,
    Or,
    Quantified,
    Rel,
    conj,
    disj,
    normalize_atoms,
    sign_satisfies,
)
from .lp import implied, simplex_min
from .poly import Poly

# sign sets of the relations: bit 0 negative, bit 1 zero, bit 2 positive
_MASK = {"<": 1, "=": 2, ">": 4, "<=": 3, ">=": 6, "!=": 5}
_OP = {v: k for k, v in _MASK.items()}


def to_nnf(f: Formula, negate: bool = False) -> Formula:
    """Negation normal form: only and/or over relations and quantifiers; implies/iff expanded."""
    if isinstance(f, Rel):
        return Rel(f.poly, NEGATED[f.op]) if negate else f
    if isinstance(f, Const):
        return Const(f.value != negate)
    if isinstance(f, Not):
        return to_nnf(f.arg, not negate)
    if isinstance(f, And):
        args = [to_nnf(a, negate) for a in f.args]
        return disj(args) if negate else conj(args)
    if isinstance(f, Or):
        args = [to_nnf(a, negate) for a in f.args]
        return conj(args) if negate else disj(args)
    if isinstance(f, Implies):
        return to_nnf(Or((Not(f.lhs), f.rhs)), negate)
    if isinstance(f, Iff):
        both = And((f.lhs, f.rhs))
        neither = And((Not(f.lhs), Not(f.rhs)))
        return to_nnf(Or((both, neither)), negate)
    if isinstance(f, Quantified):
        kind = f.kind if not negate else ("forall" if f.kind == "exists" else "exists")
        return Quantified(kind, f.variables, to_nnf(f.body, negate))
    raise TypeError(f)


def prenex(f: Formula) -> tuple[list[tuple[str, list[str]]], Formula]:
    """Prenex form of an NNF formula: quantifier blocks (outermost first) and the matrix."""
    used: set[str] = set()
    counter = itertools.count()

    def fresh(v: str, avoid: set[str]) -> str:
        while True:
            name = f"{v}_{next(counter)}"
            if name not in avoid:
                return name

    from .formula import free_variables

    all_free = free_variables(f)

    def go(g: Formula) -> tuple[list[tuple[str, str]], Formula]:
        if isinstance(g, Quantified):
            prefix = []
            body = g.body
            ren: dict[str, Poly] = {}
            for v in g.variables:
                if v in used or v in all_free:
                    nv = fresh(v, used | all_free)
                    ren[v] = Poly.var(nv)
                    v = nv
                used.add(v)
                prefix.append((g.kind, v))
            if ren:
                body = substitute_formula(body, ren)
            inner, m = go(body)
            return prefix + inner, m
        if isinstance(g, (And, Or)):
            prefix = []
            args = []
            for a in g.args:
                p, m = go(a)
                prefix += p
                args.append(m)
            return prefix, (conj(args) if isinstance(g, And) else disj(args))
        return [], g

    pairs, matrix = go(f)
    blocks: list[tuple[str, list[str]]] = []
    for kind, v in pairs:
        if blocks and blocks[-1][0] == kind:
            blocks[-1][1].append(v)
        else:
            blocks.append((kind, [v]))
    # a quantified variable that does not occur is dropped (the quantifier is vacuous over R)
    from .formula import free_variables as fv

    occurring = fv(matrix)
    blocks = [(k, [v for v in vs if v in occurring]) for k, vs in blocks]
    blocks = [(k, vs) for k, vs in blocks if vs]
    merged: list[tuple[str, list[str]]] = []
    for k, vs in blocks:
        if merged and merged[-1][0] == k:
            merged[-1][1].extend(vs)
        else:
            merged.append((k, vs))
    return merged, matrix


def substitute_formula(f: Formula, values: Mapping[str, Poly | Fraction]) -> Formula:
    """Replace variables by polynomials or numbers in every relation."""
    if isinstance(f, Rel):
        return Rel(f.poly.substitute(values), f.op)
    if isinstance(f, Const):
        return f
    if isinstance(f, Not):
        return Not(substitute_formula(f.arg, values))
    if isinstance(f, And):
        return And(tuple(substitute_formula(a, values) for a in f.args))
    if isinstance(f, Or):
        return Or(tuple(substitute_formula(a, values) for a in f.args))
    if isinstance(f, Implies):
        return Implies(substitute_formula(f.lhs, values), substitute_formula(f.rhs, values))
    if isinstance(f, Iff):
        return Iff(substitute_formula(f.lhs, values), substitute_formula(f.rhs, values))
    if isinstance(f, Quantified):
        inner = {k: v for k, v in values.items() if k not in f.variables}
        return Quantified(f.kind, f.variables, substitute_formula(f.body, inner))
    raise TypeError(f)


# ---------------------------------------------------------------------------- simplification
def simplify(f: Formula, variables: set[str], deadline: float | None = None) -> Formula:
    """An equivalent NNF matrix with merged relations and without implied linear relations."""
    f = normalize_atoms(f)
    return _simp(f, deadline)


def _simp(f: Formula, deadline: float | None) -> Formula:
    if isinstance(f, And):
        args = [_simp(a, deadline) for a in f.args]
        g = conj(args)
        if not isinstance(g, And):
            return g
        return _simplify_conjunction(list(g.args), deadline)
    if isinstance(f, Or):
        args = [_simp(a, deadline) for a in f.args]
        g = disj(args)
        if not isinstance(g, Or):
            return g
        return _simplify_disjunction(list(g.args))
    return f


def _merge_relations(rels: list[Rel], conjunction: bool) -> list[Formula] | Const:
    by_poly: dict[Poly, int] = {}
    order: list[Poly] = []
    for r in rels:
        m = _MASK[r.op]
        if r.poly not in by_poly:
            by_poly[r.poly] = m
            order.append(r.poly)
        else:
            by_poly[r.poly] = (by_poly[r.poly] & m) if conjunction else (by_poly[r.poly] | m)
    out: list[Formula] = []
    for p in order:
        m = by_poly[p]
        if m == 0:
            if conjunction:
                return FALSE
            continue
        if m == 7:
            if not conjunction:
                return TRUE
            continue
        out.append(Rel(p, _OP[m]))
    return out


def _simplify_disjunction(args: list[Formula]) -> Formula:
    rels = [a for a in args if isinstance(a, Rel)]
    rest: list[Formula] = [a for a in args if not isinstance(a, Rel)]
    merged = _merge_relations(rels, conjunction=False)
    if isinstance(merged, Const):
        return merged
    return disj(merged + rest)


def _simplify_conjunction(args: list[Formula], deadline: float | None) -> Formula:
    rels = [a for a in args if isinstance(a, Rel)]
    rest: list[Formula] = [a for a in args if not isinstance(a, Rel)]
    merged = _merge_relations(rels, conjunction=True)
    if isinstance(merged, Const):
        return merged
    kept = drop_implied_linear([r for r in merged if isinstance(r, Rel)], deadline)
    if kept is None:
        return FALSE
    out: list[Formula] = list(drop_implied_by_box(kept, deadline))
    return conj(out + rest)


# ---------------------------------------------------------------------------- exact linear programming
def _linear_form(p: Poly) -> tuple[dict[str, Fraction], Fraction] | None:
    """(a, b) with p = a.x + b when p has degree <= 1."""
    if p.degree() > 1:
        return None
    a: dict[str, Fraction] = {}
    b = Fraction(0)
    for mono, c in p.terms.items():
        if not mono:
            b = c
        else:
            a[mono[0][0]] = c
    return a, b


def drop_implied_linear(rels: list[Rel], deadline: float | None = None) -> list[Rel] | None:
    """Remove linear inequalities implied by the other linear ones (exact Farkas certificates,
    one relation at a time, so an empty system stays empty); never None in this version, the type
    leaves room for callers that map certified infeasibility to false."""
    lin = _as_upper_bounds(rels)
    if len(lin) < 2:
        return rels
    names = sorted({k for _, a, _, _ in lin for k in a})
    dense = [([a.get(v, Fraction(0)) for v in names], c, strict) for _, a, c, strict in lin]
    drop: set[int] = set()
    for idx, (i, _, _, _) in enumerate(lin):
        if deadline is not None and time.monotonic() > deadline:
            break
        others = [row for k, row in enumerate(dense) if k != idx and lin[k][0] not in drop]
        if others and implied(*dense[idx], others):
            drop.add(i)
    return [r for k, r in enumerate(rels) if k not in drop]


def linear_bounding_box(rels: Sequence[Rel]) -> dict[str, tuple[Fraction | None, Fraction | None]]:
    """Tightest closed bounds lo <= x <= hi implied by the linear relations (exact LP duality).

    The bound on x is min y.c over y >= 0 with sum y_j a_j = +-e_x (the Farkas dual of max x).
    """
    return dict(_linear_bounding_box(tuple(rels)))


# the box of one matrix is asked for by every order candidate's projection and by the decomposition (three
# times on most inputs, each a few exact LPs: about 30 ms of solotareff_cubic's 70 ms before this cache)
@lru_cache(maxsize=512)
def _linear_bounding_box(rels: tuple[Rel, ...]) -> tuple[tuple[str, tuple[Fraction | None, Fraction | None]], ...]:
    lin = _as_upper_bounds(list(rels))
    names = sorted({k for _, a, _, _ in lin for k in a})
    box: dict[str, tuple[Fraction | None, Fraction | None]] = {}
    if not lin:
        return ()
    A = [[lin[j][1].get(v, Fraction(0)) for j in range(len(lin))] for v in names]
    cost = [c for _, _, c, _ in lin]
    for v in names:
        bounds: list[Fraction | None] = []
        for sign in (-1, 1):
            rhs = [Fraction(sign) if w == v else Fraction(0) for w in names]
            sol = simplex_min(A, rhs, cost)
            bounds.append(None if sol is None else sign * sol[1])
        box[v] = (bounds[0], bounds[1])
    return tuple(box.items())


def _as_upper_bounds(rels: list[Rel]) -> list[tuple[int, dict[str, Fraction], Fraction, bool]]:
    """The linear inequalities of ``rels`` as a.x <= c (strict flag), with their positions."""
    lin: list[tuple[int, dict[str, Fraction], Fraction, bool]] = []
    for i, r in enumerate(rels):
        lf = _linear_form(r.poly)
        if lf is None or r.op not in ("<", "<=", ">", ">="):
            continue
        a, b = lf
        if r.op in (">", ">="):  # a.x + b > 0  <=>  -a.x < b
            lin.append((i, {k: -v for k, v in a.items()}, b, r.op == ">"))
        else:  # a.x + b < 0  <=>  a.x < -b
            lin.append((i, dict(a), -b, r.op == "<"))
    return lin


def holds_on_box(rel: Rel, box: Mapping[str, tuple[Fraction, Fraction]], splits: int = 16) -> bool:
    """Whether ``rel`` holds at every point of the closed box (exact Bernstein enclosures).

    >>> from cad.formula import parse_formula
    >>> holds_on_box(parse_formula("x*y - 2 < 0"), {"x": (Fraction(0), Fraction(1)), "y": (Fraction(-1), Fraction(1))})
    True
    """
    if rel.op not in ("<", "<=", ">", ">="):
        return False
    want = 1 if rel.op in (">", ">=") else -1
    return want in signs_on_box(rel.poly, box, (want,), strict=rel.op in ("<", ">"), splits=splits)


def sign_on_box(poly: Poly, box: Mapping[str, tuple[Fraction, Fraction]], splits: int = 16) -> int:
    """+1 or -1 when poly > 0, resp. < 0, at every point of the closed box (exact Bernstein enclosures), else 0
    (no sign proved)."""
    found = signs_on_box(poly, box, (1, -1), strict=True, splits=splits)
    return 1 if 1 in found else -1 if -1 in found else 0


def signs_on_box(poly: Poly, box: Mapping[str, tuple[Fraction, Fraction]], want: tuple[int, ...], strict: bool,
                 splits: int = 16) -> set[int]:
    """The signs s of ``want`` with s*poly > 0 (>= 0 unless ``strict``) at every point of the closed box.

    One subdivision serves every sign asked for: a piece whose Bernstein coefficients prove some of
    them refutes the others (poly >= 0 and <= 0 on a piece only if its coefficients are all zero, and
    then both are proved), and only a piece that proves none is split, at most ``splits`` times.
    """
    from .bernstein import bernstein_coefficients, coefficient_range, split_tensor

    vs = sorted(poly.variables())
    if not vs:
        c = _sign(poly.constant_value())
        return {s for s in want if s * c > 0 or (c == 0 and not strict)}
    if any(v not in box for v in vs):
        return set()
    alive = set(want)
    todo = [bernstein_coefficients(poly, box, vs)]
    budget = splits
    while todo and alive:
        t = todo.pop()
        lo, hi = coefficient_range(t)
        proved = ({1} if lo > 0 or (lo == 0 and not strict) else set()) | \
            ({-1} if hi < 0 or (hi == 0 and not strict) else set())
        if proved:
            alive &= proved  # a piece proving only signs no longer asked for refutes the rest
            continue
        if budget == 0:
            return set()
        budget -= 1
        widest = max(range(len(vs)), key=lambda i: t.box[i][1] - t.box[i][0])
        todo.extend(split_tensor(t, vs[widest]))
    return alive


def _sign(c: Fraction) -> int:
    return (c > 0) - (c < 0)


def drop_implied_by_box(rels: list[Rel], deadline: float | None = None) -> list[Rel]:
    """Remove nonlinear inequalities that hold on the bounding box of the linear relations.

    The linear relations stay, so the conjunction keeps its meaning: on its solution set (a subset
    of the box) a dropped relation holds anyway. (Not the box that the nonlinear relations narrow, see
    cad.propagation: a relation that narrowed it would hold on it and be dropped, and with it the bound.)
    """
    nonlinear = [i for i, r in enumerate(rels)
                 if r.op in ("<", "<=", ">", ">=") and r.poly.degree() > 1]
    if not nonlinear:
        return rels
    raw = linear_bounding_box(rels)
    box = {v: (lo, hi) for v, (lo, hi) in raw.items() if lo is not None and hi is not None and lo < hi}
    if not box:
        return rels
    drop = set()
    for i in nonlinear:
        if deadline is not None and time.monotonic() > deadline:
            break
        if holds_on_box(rels[i], box):
            drop.add(i)
    return [r for k, r in enumerate(rels) if k not in drop]


__all__ = ["to_nnf", "prenex", "simplify", "substitute_formula", "drop_implied_linear", "drop_implied_by_box",
           "holds_on_box", "linear_bounding_box", "sign_on_box", "sign_satisfies", "signs_on_box"]
