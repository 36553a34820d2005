"""Open cylindrical algebraic coverings: the full-dimensional cells of an existential formula of strict
relations, without the projection of the whole set.

The conflict-driven covering search of Ábrahám, Davenport, England and Kremer ("Deciding the consistency
of non-linear real arithmetic constraints with a conflict driven search using cylindrical algebraic
coverings", JLAMP 2021), restricted to sectors. Every sample is rational: an open set is non-empty
exactly when it has a point off the finitely many roots of its polynomials, so the sections are never
needed to decide a quantified level. Over a sample s of the levels below k, level k is covered by open
intervals around rational samples t; an interval's *reasons* are polynomials whose signs fix the
truth on it: the factors of a false atom, or the characterization that the level above returned.
An interval reaches from the nearest root below t to the nearest root above t of its level-k reasons.
A false quantified level returns the characterization of a good covering (Brown's single open cell
per interval: leading coefficients and discriminants of the reasons, their resultants with the
interval's bounding polynomials, and the resultants of neighbouring intervals' bounds); the first
true interval ends the search with its own.

The free levels are covered the same way, each interval with its truth. An interval of the last free
level whose sample has a witness w of the quantified variables may instead take as reasons the
atoms' polynomials with w substituted (the set where w stays a witness): degree-2 curves for the
vehicle requests, where the projection's reasons fragment the plane. Each witness's interval stops
short of the set's boundary, so only ``witnesses`` of them per covering (a Zeno sequence otherwise).

Output: the true full-dimensional cells over the free variables, cylindrical and disjoint (a good
covering's intervals overlap or touch; each cell runs from the previous interval's upper bound to its
own), in the cell format of :mod:`cad.cells`. Lower-dimensional cells are not decided.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from functools import cmp_to_key
from typing import Any, Sequence

from flint import fmpq, fmpq_mpoly, fmpq_poly

from .algebraic import Coordinate, between, compare, low_degree_real_roots, real_roots, sort_exactly
from .approx import approx_float
from .budget import Budget
from .cells import root_value
from .errors import NotSupportedError
from .flintbridge import (
    coefficients_in,
    discriminant,
    from_flint,
    irreducible_factors,
    main_level,
    make_context,
    resultant,
    signed_factorization,
    substitute_rationals,
    to_flint,
    univariate_factors,
)
from .formula import And, Const, Formula, Or, Rel, atoms, sign_satisfies
from .output import sample_entry, unbounded
from .preprocess import prenex, to_nnf

__all__ = ["OpenCoverings", "Interval", "STRICT", "WITNESS_CELLS", "applies"]

STRICT = ("<", ">", "!=")
# intervals per covering of a free level that may end at a root only a witness cell brought (see the
# module's docstring): each such sequence stops short of the set's boundary, so without a limit a
# covering may never close (a Zeno sequence); the roots of the finitely many other polynomials end it
WITNESS_CELLS = 4
# resamples of one level before the level below moves its sample instead (a polynomial that
# vanishes identically over the sample does so over a lower-dimensional set of the levels below)
RESAMPLES = 16


def applies(f: Formula) -> bool:
    """Whether the search decides f: in prenex form every quantifier is exists and every relation strict."""
    blocks, matrix = prenex(to_nnf(f))
    return all(kind == "exists" for kind, _ in blocks) and all(a.op in STRICT for a in atoms(matrix))


class _Resample(Exception):
    """A sample lies on a root of a reason (level ``level``), or a reason vanishes over it."""

    def __init__(self, level: int):
        super().__init__(level)
        self.level = level


class _Sample:
    """A rational point of the first k levels, with its flint values and a cache key made once."""

    __slots__ = ("values", "flint", "key")

    def __init__(self, values: tuple[Fraction, ...]):
        self.values = values
        self.flint = [fmpq(x.numerator, x.denominator) for x in values]
        self.key = tuple((x.numerator, x.denominator) for x in values)

    def extended(self, t: Fraction) -> _Sample:
        return _Sample((*self.values, t))


@dataclass(eq=False)
class Interval:
    """An open interval (lower, upper) of one level over a sample of the levels below (None: infinite),
    bounded by roots of the reasons ``lower_poly`` / ``upper_poly``; ``main`` are its reasons of its own
    level, ``below`` those of lower levels; ``sub`` the covering of the next free level over its sample."""

    lower: Coordinate | None
    lower_poly: int | None
    upper: Coordinate | None
    upper_poly: int | None
    main: frozenset[int]
    below: frozenset[int]
    sample: Fraction
    truth: bool = False
    sub: list[Interval] | None = None
    witness: dict[int, Fraction] = field(default_factory=dict)


# a compiled matrix: ("atom", sign, ((factor id, exponent), ...), op, level) | ("and"|"or", children) | ("const", b)
_Node = tuple


class OpenCoverings:
    """The covering search for ``exists x_{nfree+1} .. x_n: matrix`` (strict relations, and/or) in ``order``."""

    def __init__(self, matrix: Formula, order: Sequence[str], nfree: int, budget: Budget | None = None,
                 witnesses: int = WITNESS_CELLS):
        self.order = list(order)
        self.n = len(order)
        self.nfree = nfree
        self.budget = budget if budget is not None else Budget()
        self.witnesses = witnesses
        self.ctx = make_context(self.order)
        self.polys: list[fmpq_mpoly] = []
        self.levels: list[int] = []
        self._ids: dict[str, int] = {}
        self._roots: dict[tuple, list[Coordinate]] = {}
        self._projected: dict[tuple, frozenset[int]] = {}
        self.stats: dict[str, int] = {"samples": 0, "resamples": 0, "root_isolations": 0, "resultants": 0,
                                      "witness_cells": 0, "rebuilt_without_witnesses": 0}
        self.tree = self._compile(matrix)
        self.atom_factors = list(range(len(self.polys)))
        # the polynomials of the atoms and of their projections (a finite set): a root of any other one
        # came from a witness's substitution
        self._clean: set[int] = set(self.atom_factors)
        self._witness: dict[int, Fraction] = {}
        self._zeros = [fmpq(0)] * self.n
        self._zero = self.ctx.from_dict({})
        self._coefficients: dict[int, list[fmpq_mpoly]] = {}

    # ------------------------------------------------------------------ polynomials
    def _id(self, f: fmpq_mpoly) -> int:
        key = str(f)
        i = self._ids.get(key)
        if i is None:
            i = len(self.polys)
            self._ids[key] = i
            self.polys.append(f)
            self.levels.append(main_level(f))
        return i

    def _compile(self, f: Formula) -> _Node:
        if isinstance(f, Rel):
            if f.op not in STRICT:
                raise NotSupportedError(f"open coverings need strict relations (<, >, !=), not {f.op}")
            sign, factors = signed_factorization(to_flint(f.poly, self.ctx))
            ids = tuple((self._id(g), e) for g, e in factors)
            return ("atom", sign, ids, f.op, max((self.levels[i] for i, _ in ids), default=0))
        if isinstance(f, (And, Or)):
            return ("and" if isinstance(f, And) else "or", tuple(self._compile(a) for a in f.args))
        if isinstance(f, Const):
            return ("const", f.value)
        raise NotSupportedError(f"open coverings need a quantifier-free matrix of and/or, not {type(f).__name__}")

    def _sign(self, i: int, point: _Sample) -> int:
        """sign f_i(point) for a point of at least f_i's level."""
        k = self.levels[i]
        v = self.polys[i](*point.flint[:k], *self._zeros[k:])
        return (v > 0) - (v < 0)

    def _truth(self, node: _Node, k: int, point: _Sample) -> tuple[bool | None, frozenset[int]]:
        """The matrix's truth at a rational point of level k (None: it depends on later variables) and the
        factors that fix it: a smallest deciding child's, or all children's."""
        tag = node[0]
        if tag == "atom":
            _, sign, factors, op, level = node
            if level > k:
                return None, frozenset()
            s = sign
            for i, e in factors:
                si = self._sign(i, point)
                if si == 0:
                    s = 0
                    break
                if si < 0 and e % 2:
                    s = -s
            return sign_satisfies(s, op), frozenset(i for i, _ in factors)
        if tag == "const":
            return bool(node[1]), frozenset()
        decisive = tag == "or"
        best: frozenset[int] | None = None
        unknown = False
        others: list[frozenset[int]] = []
        for child in node[1]:
            t, why = self._truth(child, k, point)
            if t is None:
                unknown = True
            elif t == decisive:
                if best is None or len(why) < len(best):
                    best = why
            else:
                others.append(why)
        if best is not None:
            return decisive, best
        if unknown:
            return None, frozenset()
        return not decisive, frozenset().union(*others)

    def roots(self, i: int, s: _Sample) -> list[Coordinate]:
        """The real roots, ascending, of f_i(s, x_k) (k its level; s rational of length k - 1)."""
        key = (i, s.key)
        out = self._roots.get(key)
        if out is None:
            k = self.levels[i]
            coefficients = self._coefficients.get(i)
            if coefficients is None:
                co = coefficients_in(self.polys[i], k - 1)
                coefficients = self._coefficients[i] = [co.get(d, self._zero) for d in range(max(co) + 1)]
            # each coefficient in x_k evaluated at s (the later generators at 0: they do not occur)
            values = (*s.flint, *self._zeros[len(s.flint):])
            u = fmpq_poly([c(*values) for c in coefficients])
            if u.is_zero():
                raise _Resample(k - 1)  # f_i vanishes identically over s
            if u.degree() <= 0:
                out = []
            elif u.degree() <= 2:  # closed form, without flint's factorisation
                out = [r for r, _ in low_degree_real_roots([int(c) for c in u.numer().coeffs()])]
            else:
                out = [r for h in univariate_factors(u) for r in real_roots(h)]
            sort_exactly(out)
            self._roots[key] = out
            self.stats["root_isolations"] += 1
        return out

    # ------------------------------------------------------------------ projection (cached per pair)
    def _projection(self, kind: str, f: int, g: int | None, k: int) -> frozenset[int]:
        """Irreducible factors of lc_{x_k}(f_f), disc_{x_k}(f_f) or res_{x_k}(f_f, f_g)."""
        key = (kind, f, g)
        out = self._projected.get(key)
        if out is None:
            # one covering's characterization can take many resultants: the budget is checked before each
            self.budget.check("the open coverings' projections")
            a = self.polys[f]
            p: fmpq_mpoly | None
            if kind == "lc":
                co = coefficients_in(a, k - 1)
                p = co[max(co)]
            elif kind == "disc":
                p = discriminant(a, k - 1) if a.degrees()[k - 1] >= 2 else None
            else:
                assert g is not None
                p = resultant(a, self.polys[g], k - 1)
                self.stats["resultants"] += 1
            out = frozenset() if p is None or p.is_constant() else \
                frozenset(self._id(q) for q in irreducible_factors(p))
            if f in self._clean and (g is None or g in self._clean):
                self._clean.update(out)
            self._projected[key] = out
        return out

    def _resultant(self, f: int | None, g: int | None, k: int) -> frozenset[int]:
        """The factors of res_{x_k}(f_f, f_g) (none for a missing or repeated polynomial)."""
        if f is None or g is None or f == g:
            return frozenset()
        return self._projection("res", min(f, g), max(f, g), k)

    def characterization(self, covering: Sequence[Interval], k: int, ordered: bool = False) -> frozenset[int]:
        """Polynomials of levels below k whose sign-invariant open cell around the sample keeps every
        interval of the good covering valid (Ábrahám et al.'s construct_characterization, sectors only);
        ``ordered`` also keeps neighbouring intervals' upper bounds in order (the output cells of a free
        level run between them)."""
        out: set[int] = set()
        for iv in covering:
            out |= iv.below
            for q in iv.main:
                out |= self._projection("lc", q, None, k)
                out |= self._projection("disc", q, None, k)
                out |= self._resultant(iv.lower_poly, q, k) | self._resultant(iv.upper_poly, q, k)
        for left, right in zip(covering, covering[1:]):
            out |= self._resultant(left.upper_poly, right.lower_poly, k)
            if ordered:
                out |= self._resultant(left.upper_poly, right.upper_poly, k)
        return frozenset(out)

    # ------------------------------------------------------------------ intervals and coverings
    def _interval(self, reasons: frozenset[int], s: _Sample, t: Fraction, k: int) -> Interval:
        """The interval around t of the level-k reasons over s."""
        main = frozenset(i for i in reasons if self.levels[i] == k)
        below = frozenset(i for i in reasons if self.levels[i] < k)
        lo = hi = None
        lo_p = hi_p = None
        for i in main:
            roots = self.roots(i, s)
            a, b = 0, len(roots)  # bisection: the first root above t
            while a < b:
                m = (a + b) // 2
                c = compare(roots[m], t)
                if c == 0:
                    raise _Resample(k)
                if c < 0:
                    a = m + 1
                else:
                    b = m
            if a and (lo is None or compare(roots[a - 1], lo) > 0):
                lo, lo_p = roots[a - 1], i
            if a < len(roots) and (hi is None or compare(roots[a], hi) < 0):
                hi, hi_p = roots[a], i
        return Interval(lo, lo_p, hi, hi_p, main, below, t)

    @staticmethod
    def _by_lower(covering: list[Interval]) -> list[Interval]:
        def cmp(a: Interval, b: Interval) -> int:
            if a.lower is None or b.lower is None:
                return (b.lower is None) - (a.lower is None)
            return compare(a.lower, b.lower)
        return sorted(covering, key=cmp_to_key(cmp))

    @staticmethod
    def _above(a: Coordinate | None, b: Coordinate | None) -> bool:
        """a > b for upper bounds (None: +infinity)."""
        if a is None:
            return b is not None
        return b is not None and compare(a, b) > 0

    def _gap(self, covering: list[Interval]) -> tuple[Coordinate | None, Coordinate | None] | None:
        """The first open gap (lo, hi) the intervals leave (a point where two touch is no gap), or None."""
        reach: Coordinate | None = None
        started = False
        for iv in self._by_lower(covering):
            if not started:
                if iv.lower is not None:
                    return None, iv.lower
                started, reach = True, iv.upper
            else:
                assert reach is not None  # an unbounded reach returned already
                if iv.lower is not None and compare(iv.lower, reach) > 0:
                    return reach, iv.lower
                if self._above(iv.upper, reach):
                    reach = iv.upper
            if reach is None:
                return None
        return (None, None) if not started else (reach, None)

    def _good(self, covering: list[Interval]) -> list[Interval]:
        """A good sub-covering: from -infinity, each next interval the one reaching farthest."""
        out: list[Interval] = []
        reach: Coordinate | None = None
        while True:
            best = None
            for iv in covering:
                starts = iv.lower is None or (reach is not None and compare(iv.lower, reach) <= 0)
                if starts and (best is None or self._above(iv.upper, best.upper)):
                    best = iv
            assert best is not None, "the intervals do not cover the line"
            out.append(best)
            if best.upper is None:
                return out
            reach = best.upper

    def _atom_roots(self, k: int, s: _Sample) -> list[Coordinate]:
        """The real roots, ascending, of the level-k atoms' factors over s."""
        out = [r for i in self.atom_factors if self.levels[i] == k for r in self.roots(i, s)]
        sort_exactly(out)
        return out

    def _sample(self, atom_roots: list[Coordinate], covering: list[Interval], attempt: int) -> Fraction | None:
        """A rational in the first gap, in its lowest sector of the atoms' roots (moved towards the gap's
        lower end on a resample); None when the line is covered."""
        gap = self._gap(covering)
        if gap is None:
            return None
        lo, hi = gap
        first = next((r for r in atom_roots if lo is None or compare(r, lo) > 0), None)
        t = between(lo, first if first is not None and (hi is None or compare(first, hi) < 0) else hi)
        for _ in range(attempt):
            t = between(lo, t)
        return t

    def _covering(self, k: int, s: _Sample, substitute: bool = False) -> tuple[bool, list[Interval]]:
        """Level k over the rational sample s: (True, [a true interval]) for a quantified level with a
        witness, else (False, the intervals found); a free level returns every interval with its truth.
        With ``substitute`` a free level's intervals may rest on witness cells, until ``witnesses`` of them
        end at a root that only a witness brought; then the last free level does without them, and an
        earlier one builds such an interval again without them."""
        free = k <= self.nfree
        found: list[Interval] = []
        allowance = self.witnesses if substitute and free else 0  # tainted intervals it may still take
        atom_roots = self._atom_roots(k, s)
        while True:
            self.budget.check("the open coverings")
            attempt = 0
            plain = False  # this sample again, without witnesses
            while True:
                try:
                    t = self._sample(atom_roots, found, attempt)
                    if t is None:
                        return False, found
                    iv = self._decide(k, s, t, free, substitute and not plain and (k < self.nfree or allowance > 0))
                    if allowance == 0 and k < self.nfree and self._tainted(iv):
                        iv = self._decide(k, s, t, free, False)
                        self.stats["rebuilt_without_witnesses"] += 1
                    break
                except _Resample as e:
                    if e.level != k:
                        raise
                    self.stats["resamples"] += 1
                    if substitute and free and not plain:
                        # a witness's polynomials can vanish at the very sample they came from (a witness
                        # equal to a coordinate of it): moving the sample would only bring a new such witness
                        plain = True
                        continue
                    plain = False
                    attempt += 1
                    if attempt > RESAMPLES and k > 1:
                        raise _Resample(k - 1) from None
                    if attempt > 4 * RESAMPLES:
                        raise NotSupportedError("open coverings: no sample off the reasons' roots") from None
            if iv.truth and not free:
                return True, [iv]
            if allowance and self._tainted(iv):
                allowance -= 1
            found.append(iv)

    def _tainted(self, iv: Interval) -> bool:
        """Whether the interval ends at a root that only a witness's substitution brought."""
        return any(b is not None and b not in self._clean for b in (iv.lower_poly, iv.upper_poly))

    def _decide(self, k: int, s: _Sample, t: Fraction, free: bool, substitute: bool) -> Interval:
        """The interval of level k around t over s, with its truth (and sub-covering at a free level)."""
        self.stats["samples"] += 1
        point = s.extended(t)
        truth, reasons = self._truth(self.tree, k, point)
        sub: list[Interval] | None = None
        witness: dict[int, Fraction] = {}
        if truth is None:
            if k < self.nfree:
                sub = self._good(self._covering(k + 1, point, substitute)[1])
                reasons = self.characterization(sub, k + 1, ordered=True)
            else:
                truth, found = self._covering(k + 1, point)
                if truth:
                    self._witness[k + 1] = found[0].sample
                if truth and k == self.nfree and substitute:
                    witness = {j: w for j, w in self._witness.items() if j > self.nfree}
                    reasons = self._witness_reasons(witness)
                    self.stats["witness_cells"] += 1
                else:
                    reasons = self.characterization(found if truth else self._good(found), k + 1)
        elif truth:
            for j in range(k + 1, self.n + 1):
                self._witness[j] = Fraction(0)  # the matrix holds whatever the later variables are
        iv = self._interval(reasons, s, t, k)
        iv.truth, iv.sub, iv.witness = bool(truth), sub, witness
        return iv

    def _witness_reasons(self, witness: dict[int, Fraction]) -> frozenset[int]:
        """The atoms' factors with the quantified variables fixed at ``witness``: where their signs stay,
        the witness stays one."""
        values = {j - 1: fmpq(w.numerator, w.denominator) for j, w in witness.items() if j > self.nfree}
        out: set[int] = set()
        for i in self.atom_factors:
            if self.levels[i] > self.nfree:
                out.update(self._id(q) for q in irreducible_factors(substitute_rationals(self.polys[i], values)))
            else:
                out.add(i)
        return frozenset(out)

    # ------------------------------------------------------------------ entry points
    def decide(self) -> bool:
        """The truth of the sentence (no free variables)."""
        if self.nfree:
            raise ValueError("decide() is for sentences; use cells()")
        truth, _ = self._truth(self.tree, 0, _Sample(()))
        if truth is not None:
            return truth
        return self._run(lambda: self._covering(1, _Sample(()))[0])

    def covering(self) -> list[Interval]:
        """The good covering of the first free level, each interval with its truth and sub-covering."""
        return self._run(lambda: self._good(self._covering(1, _Sample(()), self.witnesses > 0)[1]))

    def _run(self, work: Any) -> Any:
        while True:
            try:
                return work()
            except _Resample as e:
                # a level-0 resample: a reason vanishes identically; no sample can move
                raise NotSupportedError(f"open coverings: a polynomial vanishes identically (level {e.level})") from e

    def cells(self) -> list[dict[str, Any]]:
        """The true full-dimensional cells, disjoint and cylindrical, in :mod:`cad.cells`' format."""
        out: list[dict[str, Any]] = []
        self._cells(self.covering(), 1, [], [], out)
        return out

    def _bound(self, poly: int | None, value: Coordinate | None, s: Sequence[Fraction]) -> dict[str, Any] | None:
        if poly is None or value is None:
            return None
        roots = self.roots(poly, _Sample(tuple(s)))
        index = next(j for j, r in enumerate(roots) if compare(r, value) == 0) + 1
        return {"poly": str(from_flint(self.polys[poly])), "index": index, "approx": approx_float(value)}

    def _cells(self, covering: list[Interval], k: int, s: list[Fraction], conds: list[dict],
               out: list[dict[str, Any]]) -> None:
        """Cells of one good covering over the sample s: from each interval's predecessor's upper bound to
        its own upper bound (a sub-interval of it, since the covering has no gap)."""
        var = self.order[k - 1]
        prev: Interval | None = None
        for iv in covering:
            if prev is None:
                lower = (iv.lower_poly, iv.lower)
            else:
                lower = (prev.upper_poly, prev.upper)
            prev = iv
            if not (iv.truth or iv.sub):
                continue
            cond = {"var": var, "lower": self._bound(lower[0], lower[1], s), "upper": self._bound(iv.upper_poly,
                    iv.upper, s), "lower_closed": False, "upper_closed": False}
            here = conds + [cond]
            if iv.sub is not None:
                # the sub-covering was built over iv.sample, which may lie left of this cell
                if lower[1] is not None and compare(iv.sample, lower[1]) <= 0:
                    t = between(lower[1], iv.upper)
                else:
                    t = iv.sample
                self._cells_over(iv.sub, k + 1, s + [iv.sample], here, out, s + [t])
            else:
                t = between(lower[1], iv.upper)
                # true whatever the later free variables are (decided by this level's atoms)
                rest = self.order[k:self.nfree]
                here += [unbounded(v) for v in rest]
                sample = [sample_entry(v, x) for v, x in zip(self.order, s + [t] + [Fraction(0)] * len(rest))]
                out.append({"dimension": self.nfree, "conditions": here, "sample": sample})

    def _cells_over(self, covering: list[Interval], k: int, built: list[Fraction], conds: list[dict],
                    out: list[dict[str, Any]], at: list[Fraction]) -> None:
        """The cells of a sub-covering built over ``built``, with the bounds' indices read there and the
        samples taken over ``at`` (a point of the same cell below)."""
        mark = len(out)
        self._cells(covering, k, built, conds, out)
        if at != built:
            for cell in out[mark:]:
                values = list(at)
                for cond in cell["conditions"][len(at):]:
                    prefix = tuple(zip(self.order, values))
                    lo = None if cond["lower"] is None else root_value(cond["lower"], cond["var"], prefix)
                    hi = None if cond["upper"] is None else root_value(cond["upper"], cond["var"], prefix)
                    values.append(between(lo, hi))
                cell["sample"] = [sample_entry(v, x) for v, x in zip(self.order, values)]
