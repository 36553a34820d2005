"""Fourier-Motzkin's pairing rule in the projection of an innermost existential variable.

Fourier-Motzkin elimination of x from a conjunction of linear bounds pairs each lower bound with
each upper bound and never two bounds of the same side: max(lower) < min(upper) is all that
exists x says. The same holds for the CAD projection of the last variable x_n when the innermost
block is existential and the matrix is a conjunction.

A conjunct c*f^e ~ 0 (~ one of <, <=, >, >=; c a rational; e odd; f irreducible, of degree 1 in
x_n, whose leading coefficient has a fixed sign on the closed bounding box of the conjuncts)
is a *one-sided* bound: its root is a lower end of every interval of x_n where it holds (side "L"),
or an upper end of every one (side "R"). The resultant of two factors of the same side is left out
of the projection.

Why the truth of "exists x_n: matrix" stays invariant on a cell C of level n-1 (sign-invariant for
every projection polynomial that is kept): take p0, p1 in C with the fibre T(p0) non-empty and
T(p1) empty, and a path from p0 to p1 in C. The fibre is the intersection of the conjuncts' sets,
a union of intervals whose ends are roots of factors of level n; an interval of T can only close
where a lower end meets an upper end: two roots of one factor (its discriminant, kept), or a root
of f that ends intervals from below with a root of g that ends them from above. Points of T lie in
the box, so one-sided factors keep their side there, and a same-side pair never meets this way;
every other pair has its resultant kept, so (McCallum, or Lazard, applied to the pair) f*g is
delineable on C and the two roots that would meet coincide on all of C or nowhere on it, a
contradiction either way. The stacks over C are built at its sample point exactly, so the lifting
needs nothing else; the cells of levels below n are a complete decomposition of what is kept.

Only the last level is pruned: below it the fibres are no longer cut out by the conjuncts alone.

The same rule serves a *free* last variable (a quantifier-free conjunction), whose cells must then
describe the set rather than decide a sentence. Over a cell C of level n-1 the lower roots l_i are
no longer ordered among themselves, but their maximum lambda = max l_i is a continuous function on
C whose order against every other root (each root of a factor without a side, and each upper root
u_j, with its minimum mu) is invariant: lambda < r iff every l_i < r, and lambda = r iff every
l_i <= r and some l_i = r, each of them fixed on C by a resultant that is kept. So the roots of
the factors without a side, lambda and mu make a stack of continuous functions over C (the
*extreme stack*, see lifting), on whose cells every conjunct has a fixed truth, provided that the
bounds of one side are all strict or all closed: then at v = lambda(x) the lower bounds that reach
the maximum all say the same, whichever they are. So with ``uniform`` the minority strictness of a
side gets no side (its factor is projected with every other). A cell bounded by lambda is written
max(l_1, ..., l_m) < v (every entry with its closedness), one bounded by mu min(u_1, ..., u_k) > v.
The sides hold on the bounding box only. Outside it every point is false; that the description
of a base cell reaching outside it stays exact rests on the same argument as the box pruning of
the projection (cad.projection.BoxPruner), and the tests check membership at points outside the box.

A free level n-1 gets extreme stacks too when no factor of level n involves x_{n-1}
(:func:`independent_of_last`; two symbolic bounds, u < Umax and V <= Vmax, each in its own
variable): then level n projects nothing that involves x_{n-1}, so the factors of level n-1 are
its conjuncts' own, and those of level n are delineable over every cell of level n-1 that lies over
one cell C of level n-2, whatever x_{n-1} is. The argument above, with level n-1 for n, makes
lambda and mu of x_{n-1} a stack over C on whose cells its conjuncts have fixed truths, and over
each such cell level n's stack is built as before.
"""

from __future__ import annotations

from typing import Callable, Collection, Mapping, Sequence

from flint import fmpq_mpoly, fmpq_mpoly_ctx

from .flintbridge import coefficients_in, degree_in, main_level, signed_factorization, to_flint
from .formula import And, Formula, Rel, atoms
from .projection import BoxPruner


class OneSidedBounds:
    """The sides ("L" or "R") of the one-sided bound factors of the last level; pairs of one side
    need no resultant. ``closed[key]`` says whether the bound holds at its root, ``conjuncts[key]``
    is the bound itself."""

    def __init__(self, n: int, sides: Mapping[str, str], closed: Mapping[str, bool] | None = None,
                 conjuncts: Mapping[str, Rel] | None = None, holds: Mapping[str, int] | None = None):
        self.n = n
        self.sides = dict(sides)
        self.closed = dict(closed or {})
        self.conjuncts = dict(conjuncts or {})
        self.holds = dict(holds or {})  # the factor's sign where its bound holds, off the root

    def paired(self) -> dict[str, str]:
        """The sides that had pairs left out: those with two bounds or more."""
        count = {side: sum(s == side for s in self.sides.values()) for side in ("L", "R")}
        return {k: s for k, s in self.sides.items() if count[s] >= 2}

    def allowed(self, key: str) -> int:
        """The factor's signs (bit s + 1 for the sign s) at which its bound holds."""
        return (1 << (self.holds[key] + 1)) | (2 if self.closed[key] else 0)

    @staticmethod
    def of(matrix: Formula, ctx: fmpq_mpoly_ctx, box: BoxPruner | None, exclude: Collection[str] = (),
           uniform: bool = False, level: int | None = None) -> OneSidedBounds:
        """The one-sided factors of the last generator of ``ctx`` (or of generator ``level``, 1-based,
        for a free level that :func:`independent_of_last` admits) among the conjuncts of ``matrix``
        (whose innermost block must be existential, or, with ``uniform``, which must be free of
        quantifiers); factors in ``exclude`` (added to the projection for another reason) have no
        side. With ``uniform`` the bounds of one side are all strict or all closed: those of the
        side's smaller kind (the closed ones on a tie) get no side."""
        n = len(ctx.names()) if level is None else level
        top = n - 1  # generator index of the bounded variable
        seen: dict[str, int] = {}
        for atom in atoms(matrix):
            for g, _ in signed_factorization(to_flint(atom.poly, ctx))[1]:
                if main_level(g) == n:
                    seen[str(g)] = seen.get(str(g), 0) + 1
        conjuncts = list(matrix.args) if isinstance(matrix, And) else [matrix]
        sides: dict[str, str] = {}
        closed: dict[str, bool] = {}
        bounds: dict[str, Rel] = {}
        holds: dict[str, int] = {}
        for r in conjuncts:
            if not isinstance(r, Rel) or r.op not in ("<", "<=", ">", ">="):
                continue
            sign, facs = signed_factorization(to_flint(r.poly, ctx))
            if len(facs) != 1:
                continue
            g, e = facs[0]
            key = str(g)
            if main_level(g) != n or e % 2 == 0 or degree_in(g, top) != 1 or seen.get(key) != 1 or key in exclude:
                continue
            lc = _sign(coefficients_in(g, top)[1], box)
            if lc == 0:
                continue
            above = sign * lc * (1 if r.op in (">", ">=") else -1)  # the sign of the atom above the root
            sides[key] = "L" if above > 0 else "R"
            closed[key] = r.op in ("<=", ">=")
            bounds[key] = r
            holds[key] = lc if above > 0 else -lc
        if uniform:
            for side in ("L", "R"):
                mine = [k for k, s in sides.items() if s == side]
                strict = sum(not closed[k] for k in mine)
                keep_closed = 2 * strict < len(mine)
                for k in mine:
                    if closed[k] != keep_closed:
                        del sides[k]
        return OneSidedBounds(n, sides, {k: closed[k] for k in sides}, {k: bounds[k] for k in sides},
                              {k: holds[k] for k in sides})

    def keeps(self, level: int, f: fmpq_mpoly, g: fmpq_mpoly) -> bool:
        """Whether the resultant of f and g (of ``level``) is needed."""
        if level != self.n:
            return True
        side = self.sides.get(str(f))
        return side is None or side != self.sides.get(str(g))

    def __len__(self) -> int:
        return len(self.sides)


def _sign(c: fmpq_mpoly, box: BoxPruner | None) -> int:
    """+1 or -1 when c has that sign on the whole closed box (or is that constant), else 0."""
    if c.is_constant():
        v = next(iter(c.to_dict().values()), 0)
        return (v > 0) - (v < 0)
    return box.sign(c) if box is not None else 0


def independent_of_last(last: Collection[fmpq_mpoly], n: int) -> bool:
    """Whether no factor of the last level ``n`` (``last``: all of them, before the projection) involves
    generator n-1."""
    return n >= 2 and all(degree_in(g, n - 2) == 0 for g in last)


def free_extremes(matrix: Formula, ctx: fmpq_mpoly_ctx, box: BoxPruner | None, last: Collection[fmpq_mpoly],
                  exclude: Collection[str] = ()) -> list[OneSidedBounds]:
    """The one-sided bounds of the free last level of a quantifier-free conjunction, and of the level
    below it when no factor of the last (``last``) involves its variable: those that leave pairs out."""
    n = len(ctx.names())
    levels = [n] + ([n - 1] if n > 2 and independent_of_last(last, n) else [])
    return [b for b in (OneSidedBounds.of(matrix, ctx, box, exclude, uniform=True, level=k) for k in levels)
            if b.paired()]


def keeps_pairs(bounded: Sequence[OneSidedBounds]) -> Callable[[int, fmpq_mpoly, fmpq_mpoly], bool]:
    """The projection's pair filter of several levels' one-sided bounds."""
    def keeps(level: int, f: fmpq_mpoly, g: fmpq_mpoly) -> bool:
        return all(b.keeps(level, f, g) for b in bounded)
    return keeps


__all__ = ["OneSidedBounds", "free_extremes", "independent_of_last", "keeps_pairs"]
