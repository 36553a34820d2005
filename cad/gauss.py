"""Gauss elimination of innermost quantified variables by equations linear in them.

Weispfenning's virtual substitution for an equation of degree one (Weispfenning 1988, "The
complexity of linear problems in fields"; Redlog's Gauss elimination): if a*v + b = 0 is a conjunct
of the matrix of an innermost ``exists v`` and a never vanishes, then

    exists v: (a*v + b = 0 and phi)   <=>   phi[v := -b/a],

and dually, if a*v + b != 0 is a disjunct of an innermost ``forall v``,

    forall v: (a*v + b != 0 or phi)   <=>   phi[v := -b/a].

Each relation p ~ 0 of phi, of degree d in v, becomes a^d * p(-b/a) ~ 0, a polynomial; where
a < 0 and d is odd the relation is reversed. "Never vanishes" is proved without a box: a is a
nonzero constant, or a constant plus monomials of even exponents, all of one sign; or a's sign is
fixed by the conjuncts C of the matrix that do not mention v (each irreducible factor of a is of
that shape, or a conjunct g > 0, g < 0 or g != 0, the last for even powers only). Then

    exists v: (C and a*v + b = 0 and phi)   <=>   C and phi[v := -b/a]

(where C is false, so are both sides), and under forall a matrix C and psi, with psi the only
conjunct that mentions v, is C and forall v: psi, so that a disjunct a*v + b != 0 of psi serves.
A disjunct D of psi without v fixes signs by its negation: forall v: (D or psi') is D or
forall v: psi', and D is a disjunct of the result (qepcad_app_forall_bx of the classic set:
y0 <= 0 is one, so 2*y0*b + ... != 0 eliminates b where y0 > 0).

A variable that occurs in even powers only is first halved when that gives it such an equation
(v^2 = w, w >= 0): exists v: phi(v^2) <=> exists w: (w >= 0 and phi(w)), and forall v: (C and
psi(v^2)) <=> forall w: (C and (w < 0 or psi(w))). On the ellipse problems of the classic set
(x_axis_ellipse), (x - c)^2*b^2 + a^2*y^2 = a^2*b^2 then eliminates y under a > 0.
"""

from __future__ import annotations

from flint import fmpq_mpoly_ctx

from .flintbridge import from_flint, make_context, signed_factorization, to_flint
from .formula import FLIPPED, NEGATED, And, Const, Formula, Or, Rel, atoms, conj, disj, free_variables, map_relations
from .poly import Poly

Blocks = list[tuple[str, list[str]]]


def eliminate_linear(blocks: Blocks, matrix: Formula) -> tuple[Blocks, Formula, list[str]]:
    """(blocks, matrix) with the innermost block's variables eliminated while an equation (a
    disequation under ``forall``) linear in one of them with a coefficient of fixed sign is a
    conjunct (a disjunct); also the eliminated variables, in order."""
    blocks = [(kind, list(vs)) for kind, vs in blocks]
    gone: list[str] = []
    while blocks:
        kind, vs = blocks[-1]
        found = _pivot(matrix, vs, kind)
        if found is None:
            for v in vs:  # a variable of even powers only, halved, may have one
                halved = _halved(matrix, v, kind)
                if halved is not None and (found := _pivot(halved, [v], kind)) is not None:
                    matrix = halved
                    break
        if found is None:
            break
        v, pivot, a, b, sign = found
        split = _split(matrix, v, kind)
        assert split is not None  # _pivot found the pivot among these parts
        context, parts = split
        rest = [c for c in parts if c is not pivot]
        if kind == "exists":
            matrix = map_relations(conj(rest), lambda r: _substituted(r, v, a, b, sign))
        else:
            matrix = conj([*context, map_relations(disj(rest), lambda r: _substituted(r, v, a, b, sign))])
        vs.remove(v)
        gone.append(v)
        if not vs:
            blocks.pop()
    return blocks, matrix, gone


def _split(matrix: Formula, v: str, kind: str) -> tuple[list[Formula], list[Formula]] | None:
    """(C, parts): the conjuncts that do not mention v, and the conjuncts (exists) or the disjuncts
    of the one conjunct that mentions v (forall; None when several do)."""
    context, mine = _conjuncts_in(matrix, v)
    if kind == "exists":
        return context, list(matrix.args) if isinstance(matrix, And) else [matrix]
    if len(mine) != 1:
        return None
    parts: list[Formula] = list(mine[0].args) if isinstance(mine[0], Or) else [mine[0]]
    return context, parts


def _conjuncts_in(matrix: Formula, v: str) -> tuple[list[Formula], list[Formula]]:
    """The conjuncts of the matrix without v, and those with v."""
    conjuncts: list[Formula] = list(matrix.args) if isinstance(matrix, And) else [matrix]
    return ([c for c in conjuncts if v not in free_variables(c)],
            [c for c in conjuncts if v in free_variables(c)])


def _pivot(matrix: Formula, names: list[str], kind: str) -> tuple[str, Rel, Poly, Poly, int] | None:
    """A variable v of ``names`` and the relation a*v + b ~ 0 that eliminates it (the one with the
    fewest terms), with a, b and the sign of a."""
    op = "=" if kind == "exists" else "!="
    best: tuple[int, tuple[str, Rel, Poly, Poly, int]] | None = None
    ctx: fmpq_mpoly_ctx | None = None
    for v in names:
        split = _split(matrix, v, kind)
        if split is None:
            continue
        context, parts = split
        if kind == "forall":
            # forall v: (D or psi) is D or forall v: psi for a disjunct D without v: where D is false
            # its negation holds, so it fixes signs as a conjunct of the context does
            context = context + [Rel(d.poly, NEGATED[d.op]) for d in parts
                                 if isinstance(d, Rel) and v not in d.poly.variables()]
        known: dict[str, int] | None = None  # the context's factor signs, once per variable
        for r in parts:
            if not isinstance(r, Rel) or r.op != op or r.poly.degree(v) != 1:
                continue
            if best is not None and len(r.poly.terms) >= best[0]:
                continue
            co = r.poly.coefficients(v)
            sign = _constant_sign(co[1])
            if not sign and not co[1].is_constant():
                if ctx is None:
                    ctx = make_context(sorted({u for a in atoms(matrix) for u in a.poly.variables()}))
                known = _context_signs(context, ctx) if known is None else known
                sign = _sign_given(co[1], known, ctx)
            if sign:
                best = (len(r.poly.terms), (v, r, co[1], co.get(0, Poly.const(0)), sign))
    return None if best is None else best[1]


def _halved(matrix: Formula, v: str, kind: str) -> Formula | None:
    """The matrix in w = v^2 (named v), with w >= 0, when v occurs in even powers only."""
    used = [r for r in atoms(matrix) if r.poly.degree(v) > 0]
    if not used or any(k % 2 for r in used for k in r.poly.coefficients(v)):
        return None
    w = Poly.var(v)

    def halve(r: Rel) -> Formula:
        if r.poly.degree(v) == 0:
            return r
        return Rel(sum((c * w ** (k // 2) for k, c in r.poly.coefficients(v).items()), Poly.const(0)), r.op)

    if kind == "exists":
        return conj([Rel(w, ">="), map_relations(matrix, halve)])
    context, mine = _conjuncts_in(matrix, v)
    return conj([*context, disj([Rel(w, "<"), map_relations(conj(mine), halve)])])


def _context_signs(context: list[Formula], ctx: fmpq_mpoly_ctx) -> dict[str, int]:
    """Irreducible factor -> its sign wherever the relations among ``context`` hold (0: nonzero,
    sign unknown), from the conjuncts g > 0, g < 0 and g != 0 (up to a constant and a power)."""
    known: dict[str, int] = {}
    for r in context:
        if not isinstance(r, Rel) or r.op not in ("<", ">", "!="):
            continue
        s, facs = signed_factorization(to_flint(r.poly, ctx))
        if len(facs) != 1:
            continue
        g, e = facs[0]
        sign = 0 if (r.op == "!=" or e % 2 == 0) else (s if r.op == ">" else -s)
        if sign or str(g) not in known:  # a sign says more than "nonzero": keep it
            known[str(g)] = sign
    return known


def _sign_given(a: Poly, known: dict[str, int], ctx: fmpq_mpoly_ctx) -> int:
    """+1 or -1 when the factor signs ``known`` (see _context_signs) fix the sign of a, else 0."""
    if not known:
        return 0
    total, facs = signed_factorization(to_flint(a, ctx))
    for g, e in facs:
        sign = _constant_sign(from_flint(g))
        if not sign:
            if str(g) not in known or (known[str(g)] == 0 and e % 2):
                return 0
            sign = known[str(g)] or 1  # an even power of a nonzero factor is positive
        total *= sign ** e
    return total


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
