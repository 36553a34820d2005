"""Gauss elimination of innermost quantified variables by equations linear in them.

Weispfenning's virtual substitution for an equation of degree one (Weispfenning 1988, "The
complexity of linear problems in fields"; Redlog's Gauss elimination): if a*v + b = 0 is a conjunct
of the matrix of an innermost ``exists v`` and a never vanishes, then

    exists v: (a*v + b = 0 and phi)   <=>   phi[v := -b/a],

and dually, if a*v + b != 0 is a disjunct of an innermost ``forall v``,

    forall v: (a*v + b != 0 or phi)   <=>   phi[v := -b/a].

Each relation p ~ 0 of phi, of degree d in v, becomes a^d * p(-b/a) ~ 0, a polynomial; where
a < 0 and d is odd the relation is reversed. "Never vanishes" is proved without a box: a is a
nonzero constant, or a constant plus monomials of even exponents, all of one sign.
"""

from __future__ import annotations

from .formula import FLIPPED, And, Const, Formula, Or, Rel, conj, disj, map_relations
from .poly import Poly

Blocks = list[tuple[str, list[str]]]


def eliminate_linear(blocks: Blocks, matrix: Formula) -> tuple[Blocks, Formula, list[str]]:
    """(blocks, matrix) with the innermost block's variables eliminated while an equation (a
    disequation under ``forall``) linear in one of them with a coefficient of constant sign is a
    conjunct (a disjunct); also the eliminated variables, in order."""
    blocks = [(kind, list(vs)) for kind, vs in blocks]
    gone: list[str] = []
    while blocks:
        kind, vs = blocks[-1]
        found = _pivot(matrix, vs, kind)
        if found is None:
            break
        v, pivot, a, b, sign = found
        rest = [c for c in _parts(matrix, kind) if c is not pivot]
        joined = conj(rest) if kind == "exists" else disj(rest)
        matrix = map_relations(joined, lambda r: _substituted(r, v, a, b, sign))
        vs.remove(v)
        gone.append(v)
        if not vs:
            blocks.pop()
    return blocks, matrix, gone


def _parts(matrix: Formula, kind: str) -> list[Formula]:
    """The conjuncts (exists) or disjuncts (forall) of the matrix."""
    join = And if kind == "exists" else Or
    return list(matrix.args) if isinstance(matrix, join) else [matrix]


def _pivot(matrix: Formula, names: list[str], kind: str) -> tuple[str, Rel, Poly, Poly, int] | None:
    """A variable v of ``names`` and the relation a*v + b ~ 0 that eliminates it (the one with the
    fewest terms), with a, b and the sign of a."""
    op = "=" if kind == "exists" else "!="
    best: tuple[int, tuple[str, Rel, Poly, Poly, int]] | None = None
    for r in _parts(matrix, kind):
        if not isinstance(r, Rel) or r.op != op:
            continue
        for v in names:
            if r.poly.degree(v) != 1:
                continue
            co = r.poly.coefficients(v)
            sign = _constant_sign(co[1])
            if sign and (best is None or len(r.poly.terms) < best[0]):
                best = (len(r.poly.terms), (v, r, co[1], co.get(0, Poly.const(0)), sign))
    return None if best is None else best[1]


def _constant_sign(a: Poly) -> int:
    """+1 or -1 when a has that sign at every real point (by the shape of its terms), else 0."""
    if a.is_constant():
        c = a.constant_value()
        return (c > 0) - (c < 0)
    terms = list(a)
    const = [c for mono, c in terms if not mono]
    if not const:
        return 0
    sign = 1 if const[0] > 0 else -1
    for mono, c in terms:
        if any(e % 2 for _, e in mono) or (c > 0) != (sign > 0):
            return 0
    return sign


def _substituted(r: Rel, v: str, a: Poly, b: Poly, sign: int) -> Formula:
    """a^d * r.poly(-b/a) ~ 0, with d the degree of r in v (reversed when a < 0 and d is odd)."""
    d = r.poly.degree(v)
    if d == 0:
        return r
    q = Poly.const(0)
    for i, c in r.poly.coefficients(v).items():
        q = q + c * (-b) ** i * a ** (d - i)
    op = FLIPPED[r.op] if sign < 0 and d % 2 else r.op
    if q.is_constant():
        return Const(Rel(q, op).holds(q.constant_value()))
    return Rel(q, op)


__all__ = ["eliminate_linear"]
