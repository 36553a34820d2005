"""Reduced projection for existential conjunctions of linear relations (convex polyhedra).

For P = {x : l_i(x) op_i 0} the projections P_k onto (x_1..x_k) are computed exactly by
Fourier–Motzkin with redundant relations removed; their relations are implied by the formula
and are added to it, so partial CAD discards every cell outside P_k at level k. Inside P_k the
stack structure only changes where two level-k hyperplanes meet inside the closure of P_k, so
only those pairs need a resultant: every other crossing happens over cells already known false.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Sequence

from .formula import And, Formula, Rel, conj
from .poly import Poly
from .preprocess import drop_implied_linear

Half = tuple[dict[str, Fraction], Fraction, bool]  # a.x + b (<0 if strict else <=0)


def linear_conjunction(matrix: Formula, quantifiers: Sequence[str]) -> list[Rel] | None:
    """The relations of matrix if it is a conjunction of linear (in)equalities under exists only."""
    if any(q != "exists" for q in quantifiers):
        return None
    rels = list(matrix.args) if isinstance(matrix, And) else [matrix]
    if not rels or not all(isinstance(r, Rel) for r in rels):
        return None
    for r in rels:
        assert isinstance(r, Rel)
        if r.poly.degree() > 1 or r.op == "!=":
            return None
    return rels  # type: ignore[return-value]


def _halves(rels: Sequence[Rel]) -> list[Half]:
    out: list[Half] = []
    for r in rels:
        a: dict[str, Fraction] = {}
        b = Fraction(0)
        for mono, c in r.poly.terms.items():
            if mono:
                a[mono[0][0]] = c
            else:
                b = c
        if r.op in ("<", "<="):
            out.append((a, b, r.op == "<"))
        elif r.op in (">", ">="):
            out.append(({k: -v for k, v in a.items()}, -b, r.op == ">"))
        else:  # equality: both directions, non-strict
            out.append((a, b, False))
            out.append(({k: -v for k, v in a.items()}, -b, False))
    return out


def _to_rel(h: Half) -> Rel | None:
    a, b, strict = h
    p = Poly({((k,1),): v for k, v in a.items() if v}) + b
    if p.is_constant():
        return None
    return Rel(p, "<" if strict else "<=")


def fourier_motzkin(halves: list[Half], var: str) -> list[Half] | None:
    """Eliminate var from a system of half-spaces; None if it is certified infeasible."""
    lower: list[Half] = []
    upper: list[Half] = []
    rest: list[Half] = []
    for h in halves:
        c = h[0].get(var, Fraction(0))
        (upper if c > 0 else lower if c < 0 else rest).append(h)
    out = list(rest)
    for (au, bu, su) in upper:
        cu = au[var]
        for (al, bl, sl) in lower:
            cl = -al[var]
            a = {}
            for k in set(au) | set(al):
                if k == var:
                    continue
                v = au.get(k, Fraction(0)) / cu + al.get(k, Fraction(0)) / cl
                if v:
                    a[k] = v
            b = bu / cu + bl / cl
            out.append((a, b, su or sl))
    final: list[Half] = []
    for a, b, s in out:
        if not a:
            if b > 0 or (b == 0 and s):
                return None
            continue
        final.append((a, b, s))
    rels = [r for r in (_to_rel(h) for h in final) if r is not None]
    from .formula import normalize_atoms

    normed = [normalize_atoms(r) for r in rels]
    uniq: list[Rel] = []
    seen = set()
    for r in normed:
        if isinstance(r, Rel) and (r.poly, r.op) not in seen:
            seen.add((r.poly, r.op))
            uniq.append(r)
    kept = drop_implied_linear(uniq)
    if kept is None:
        return None
    return _halves(kept)


class LinearPlan:
    """Projections P_k and the pair filter for the reduced projection."""

    def __init__(self, rels: list[Rel], order: list[str]):
        self.order = order
        n = len(order)
        self.polytopes: dict[int, list[Half]] = {}
        self.infeasible = False
        current = _halves(rels)
        self.polytopes[n] = current
        extra: list[Rel] = []
        for k in range(n, 1, -1):
            nxt = fourier_motzkin(current, order[k - 1])
            if nxt is None:
                self.infeasible = True
                return
            self.polytopes[k - 1] = nxt
            for h in nxt:
                r = _to_rel(h)
                if r is not None:
                    extra.append(r)
            current = nxt
        self.implied = extra

    def projection_formula(self, k: int) -> Formula:
        """The exact projection P_k as a conjunction (true when k is 0 and P is non-empty)."""
        from .formula import TRUE, normalize_atoms

        if k == 0:
            return TRUE
        rels = [r for r in (_to_rel(h) for h in self.polytopes[k]) if r is not None]
        return normalize_atoms(conj(rels))

    def augmented(self, matrix: Formula) -> Formula:
        """The matrix with the implied projection relations added (an equivalent formula)."""
        from .formula import normalize_atoms

        return normalize_atoms(conj([matrix, *self.implied]))

    def pair_needed(self, level: int, f: Poly, g: Poly) -> bool:
        """Whether {f = 0, g = 0} can meet the closure of P_level (False only when certified empty)."""
        if level > 3:
            return True
        vars_ = self.order[:level]
        rows = []
        for p in (f, g):
            a = [Fraction(0)] * level
            b = Fraction(0)
            for mono, c in p.terms.items():
                if mono:
                    a[vars_.index(mono[0][0])] = c
                else:
                    b = c
            rows.append((a, -b))  # a.x = -b
        sol = _solve_two(rows, level)
        if sol is None:
            return False  # parallel distinct hyperplanes never meet
        if sol == "keep":
            return True
        base, direction = sol
        lo, hi = None, None
        for a_h, b_h, _s in self.polytopes.get(level, []):
            coeff = [a_h.get(v, Fraction(0)) for v in vars_]
            val = sum(c * x for c, x in zip(coeff, base)) + b_h
            slope = sum(c * x for c, x in zip(coeff, direction)) if direction else Fraction(0)
            # closure: val + t*slope <= 0
            if slope == 0:
                if val > 0:
                    return False
            elif slope > 0:
                bound = -val / slope
                hi = bound if hi is None or bound < hi else hi
            else:
                bound = -val / slope
                lo = bound if lo is None or bound > lo else lo
            if lo is not None and hi is not None and lo > hi:
                return False
        return True


def _solve_two(rows, level: int):
    """Solutions of two linear equations in `level` unknowns as base + t*direction (level <= 3)."""
    (a1, b1), (a2, b2) = rows
    if level == 2:
        det = a1[0] * a2[1] - a1[1] * a2[0]
        if det == 0:
            # parallel or equal: equal lines meet everywhere, keep the pair to be safe
            if all(x == 0 for x in a1):
                return None
            ratio = None
            for x, y in zip(a1, a2):
                if x:
                    ratio = y / x
                    break
            if ratio is not None and all(y == ratio * x for x, y in zip(a1, a2)) and b2 == ratio * b1:
                return "keep"  # the same line
            return None
        x = (b1 * a2[1] - b2 * a1[1]) / det
        y = (a1[0] * b2 - a2[0] * b1) / det
        return ([x, y], [])
    # level 3: direction = a1 x a2
    d = [a1[1] * a2[2] - a1[2] * a2[1], a1[2] * a2[0] - a1[0] * a2[2], a1[0] * a2[1] - a1[1] * a2[0]]
    if all(v == 0 for v in d):
        return "keep"  # parallel planes: not worth a special case, keep the pair
    # a particular solution: fix the coordinate with the largest |d| component to 0
    i = max(range(3), key=lambda j: abs(d[j]))
    others = [j for j in range(3) if j != i]
    m = [[a1[others[0]], a1[others[1]]], [a2[others[0]], a2[others[1]]]]
    det = m[0][0] * m[1][1] - m[0][1] * m[1][0]
    x0 = (b1 * m[1][1] - b2 * m[0][1]) / det
    x1 = (m[0][0] * b2 - m[1][0] * b1) / det
    base = [Fraction(0)] * 3
    base[others[0]] = x0
    base[others[1]] = x1
    return (base, d)
