"""Projection operators and the projection set.

For a set F of irreducible polynomials of level k (main variable x_k):

* Lazard's projection, the complete operator (McCallum, Parusinski, Paunescu 2019): the leading
  and trailing coefficients and the discriminant of every f in F, and the resultant of every pair.
* McCallum's projection reduced to leading coefficients (Brown 2001, "Improved projection for
  cylindrical algebraic decomposition"): the leading coefficient and discriminant of every f, and
  the resultant of every pair. It is valid where the input is well oriented: by McCallum's
  theorem (1998, Thm. 2 and 3) f is analytic delineable and order-invariant in its sections over
  a connected cell on which f is degree-invariant and not identically zero and its discriminant is
  order-invariant. The lifting checks both conditions at every sample (``Lifter`` with
  ``well_oriented``) and the engine falls back to Lazard's projection when one fails.

The irreducible factors of a projection populate the lower levels.

A level's resultants are computed in an evenly spread order (:func:`spread_order`), so that the
rate of the first ones predicts the rest: :class:`Pace` stops a level that would take far longer
than the time left (3.6 million resultants at level 2 of the degree-4 vehicle with a symbolic
torque bound) before it spends that time.
"""

from __future__ import annotations

import time
from array import array
from dataclasses import dataclass, field
from fractions import Fraction
from itertools import combinations
from math import gcd
from typing import Any, Callable, Iterator, Mapping, cast

from flint import fmpq_mpoly, fmpq_mpoly_ctx

from .algebraic import compare, real_roots
from .errors import BudgetExceededError
from .flintbridge import (
    coefficients_in,
    degree_in,
    discriminant,
    from_flint,
    irreducible_factors,
    main_level,
    resultant,
    signed_factorization,
    to_flint,
    to_fmpq,
    to_univariate,
    univariate_factors,
)
from .formula import And, Formula, Rel, atoms


@dataclass
class ProjectionFactor:
    """An irreducible projection factor of level ``level`` with a stable ``id`` inside it."""

    poly: fmpq_mpoly
    level: int
    id: int
    origin: str = "input"


@dataclass
class ProjectionSet:
    """The square-free basis of irreducible factors, level by level (levels[k], k = 1..n)."""

    ctx: fmpq_mpoly_ctx
    n: int
    levels: list[list[ProjectionFactor]] = field(default_factory=list)
    index: dict[str, tuple[int, int]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.levels:
            self.levels = [[] for _ in range(self.n + 1)]

    def add(self, p: fmpq_mpoly, origin: str = "input") -> tuple[int, int] | None:
        """Add the irreducible canonical p; returns its (level, id)."""
        lvl = main_level(p)
        if lvl == 0:
            return None
        key = str(p)
        if key in self.index:
            return self.index[key]
        fac = ProjectionFactor(p, lvl, len(self.levels[lvl]), origin)
        self.levels[lvl].append(fac)
        self.index[key] = (lvl, fac.id)
        return (lvl, fac.id)

    @staticmethod
    def of_atoms(matrix: Formula, ctx: fmpq_mpoly_ctx, n: int
                 ) -> tuple[ProjectionSet, dict[int, tuple[int, list[tuple[int, int, int]]]]]:
        """The set of the irreducible factors of the matrix's atoms, and per atom (by id) its
        constant sign and factors as (level, id, exponent)."""
        pset = ProjectionSet(ctx, n)
        atom_data: dict[int, tuple[int, list[tuple[int, int, int]]]] = {}
        for r in atoms(matrix):
            if id(r) in atom_data:
                continue
            sgn, facs = signed_factorization(to_flint(r.poly, ctx))
            items = []
            for g, e in facs:
                lvl_id = pset.add(g)
                assert lvl_id is not None
                items.append((lvl_id[0], lvl_id[1], e))
            atom_data[id(r)] = (sgn, items)
        return pset, atom_data

    def count(self) -> int:
        return sum(len(lv) for lv in self.levels)

    def sotd(self) -> int:
        """The sum of the total degrees of all factors (Dolzmann, Seidl, Sturm 2004)."""
        return sum(int(f.poly.total_degree()) for level in self.levels for f in level)

    def drop(self, level: int, needless: Callable[[ProjectionFactor], bool],
             check: Callable[[], None] | None = None) -> int:
        """Remove the derived factors of ``level`` that ``needless`` rejects; input factors stay and
        keep their ids (they come first), the others are renumbered. Returns how many went. ``check``
        runs before each test (a box test of a high-degree factor can take a while, and a level can
        hold thousands)."""
        def kept_one(f: ProjectionFactor) -> bool:
            if f.origin == "input":
                return True
            if check is not None:
                check()
            return not needless(f)

        kept = [f for f in self.levels[level] if kept_one(f)]
        dropped = len(self.levels[level]) - len(kept)
        if dropped:
            for i, fac in enumerate(kept):
                assert fac.origin != "input" or fac.id == i, "input factors must precede derived ones"
                fac.id = i
            self.levels[level] = kept
            self.index = {k: v for k, v in self.index.items() if v[0] != level}
            for fac in kept:
                self.index[str(fac.poly)] = (level, fac.id)
        return dropped

    def drop_rootless(self, lo: Fraction | None, hi: Fraction | None, check: Callable[[], None] | None = None) -> int:
        """Remove the derived level-1 factors without a real root in the closed interval [lo, hi]
        (``check`` before each, as in drop).

        Sound when every level-1 cell outside the interval falsifies a relation of the top-level
        conjunction, so that it is decided there and roots outside never matter.
        """
        def rootless(fac: ProjectionFactor) -> bool:
            return not any((lo is None or compare(r, lo) >= 0) and (hi is None or compare(r, hi) <= 0)
                           for h in univariate_factors(to_univariate(fac.poly, 0)) for r in real_roots(h))

        return self.drop(1, rootless, check)


class BoxPruner:
    """Derived projection factors with a constant sign on the closed bounding box of the top-level
    relations (exact Bernstein coefficients) are needless. The box is the linear relations' (exact LP),
    narrowed by all of them (cad.propagation).

    Sound because every point outside the box falsifies a conjunct of the matrix, so only cells
    inside it can be true; a factor with no zero on the box has no section there, and the kept
    factors stay delineable over their own projection (Lazard), so the stacks inside the box are
    unchanged when it and its resultants and discriminant are left out.
    """

    def __init__(self, box: Mapping[str, tuple[Fraction, Fraction]]):
        self.box = box
        self.dropped = 0
        # the same coefficients and factors are tested by both projections and by the lifting
        self._signs: dict[str, int] = {}

    @staticmethod
    def of(matrix: Formula, stats: dict) -> BoxPruner | None:
        """The pruner of a top-level conjunction with a bounding box (None otherwise)."""
        from .propagation import implied_bounds

        if not isinstance(matrix, And):
            return None
        rels = [r for r in matrix.args if isinstance(r, Rel)]
        # the linear relations' box by exact LP, narrowed by all of them (the torque bound's quadratics
        # narrow the vehicle's control points: vehicle_chapter_3d builds 3,833 cells instead of 12,556)
        raw = implied_bounds(rels)
        box = {v: (lo, hi) for v, (lo, hi) in raw.items() if lo is not None and hi is not None and lo < hi}
        if not box:
            return None
        stats["bounding_box"] = {v: [str(lo), str(hi)] for v, (lo, hi) in box.items()}
        return BoxPruner(box)

    def __call__(self, fac: Any) -> bool:
        hit = not self.may_vanish(fac.poly)
        self.dropped += hit
        return hit

    def may_vanish(self, poly: fmpq_mpoly) -> bool:
        """False when ``poly`` provably has no zero on the closed box."""
        return self.sign(poly) == 0

    def sign(self, poly: fmpq_mpoly) -> int:
        """+1 or -1 when ``poly`` provably has that sign on the whole closed box, else 0."""
        from .preprocess import sign_on_box

        key = str(poly)
        s = self._signs.get(key)
        if s is None:
            names = poly.context().names()
            s = 0
            # most factors change sign at a corner: only the others are converted for Bernstein's test
            if not (any(d > 0 and names[i] not in self.box for i, d in enumerate(poly.degrees()))
                    or self._changes_sign(poly)):
                s = sign_on_box(from_flint(poly), self.box)
            self._signs[key] = s
        return s

    def _changes_sign(self, poly: fmpq_mpoly) -> bool:
        """Whether poly is zero or takes both signs at the box's corners and centre: then it vanishes
        on the (connected) box, and no Bernstein enclosure is needed to say so."""
        names = poly.context().names()
        used = [i for i, d in enumerate(poly.degrees()) if d > 0]
        ranges = [self.box.get(v, (Fraction(0), Fraction(0))) for v in names]
        centre = [to_fmpq((lo + hi) / 2) for lo, hi in ranges]
        seen: set[int] = set()
        for pick in range(2 ** len(used) + 1):
            point = list(centre)
            if pick < 2 ** len(used):
                for bit, i in enumerate(used):
                    point[i] = to_fmpq(ranges[i][(pick >> bit) & 1])
            v = poly(*point)
            seen.add((v > 0) - (v < 0))
            if 0 in seen or len(seen) > 1:
                return True
        return False

    def outside(self, point: Mapping[str, Any]) -> bool:
        """Whether a point (exact coordinates, some of the box's variables) lies outside the box."""
        from .algebraic import compare

        for v, x in point.items():
            if v in self.box:
                lo, hi = self.box[v]
                if compare(x, lo) < 0 or compare(x, hi) > 0:
                    return True
        return False


OPERATORS = ("lazard", "mccallum")


def invariance_degrees(co: Mapping[int, fmpq_mpoly], may_vanish: Callable[[fmpq_mpoly], bool] | None
                       ) -> list[int]:
    """The degrees of the coefficients that McCallum's reduced projection keeps, from the leading
    one down: the next one is kept while the last is not constant and may vanish. On a cell where
    they are sign-invariant and one of them is nonzero, f is degree-invariant."""
    degrees = sorted(co, reverse=True)
    kept = [degrees[0]]
    if may_vanish is not None:
        for d, below in zip(degrees, degrees[1:]):
            if co[d].is_constant() or not may_vanish(co[d]):
                break
            kept.append(below)
    return kept


def lazard_projection(polys: list[fmpq_mpoly], k: int,
                      check: Callable[[], None] | None = None,
                      pair_filter: Callable[[int, fmpq_mpoly, fmpq_mpoly], bool] | None = None,
                      discriminant_filter: Callable[[int, fmpq_mpoly], bool] | None = None,
                      trailing: bool = True, may_vanish: Callable[[fmpq_mpoly], bool] | None = None,
                      pace: Callable[[int, int], None] | None = None) -> list[tuple[fmpq_mpoly, str]]:
    """Lazard's projection of irreducible polynomials of level k (generator k-1), with origins;
    without the trailing coefficients (``trailing=False``) it is McCallum's projection reduced to
    the coefficients that keep f degree-invariant: the leading one, then the next ones while the
    last is not constant and ``may_vanish`` says it can vanish where cells matter (QEPCAD B's rule
    with the bounding box for its zero test; without ``may_vanish``, the leading one only, as in
    Brown 2001). The lifting checks degree invariance either way.

    Leading (and trailing) coefficients and discriminants of every f, resultants of every pair
    (minus the pairs that ``pair_filter`` and the discriminants that ``discriminant_filter``
    prove irrelevant), the resultants computed in :func:`spread_order` and listed in pair order;
    ``pace(done, total)`` is called after each of them.
    """
    g = k - 1
    out: list[tuple[fmpq_mpoly, str]] = []
    for f in polys:
        if check:
            check()
        co = coefficients_in(f, g)
        if trailing:
            out.append((co[max(co)], f"coefficient of level {k}"))
            out.append((co[min(co)], f"coefficient of level {k}"))
        else:
            out += [(co[d], f"coefficient of level {k}") for d in invariance_degrees(co, may_vanish)]
        if degree_in(f, g) >= 2 and (discriminant_filter is None or discriminant_filter(k, f)):
            out.append((discriminant(f, g), f"discriminant of level {k}"))
    # the kept pairs as two arrays of indices (a level can have millions of pairs), with a deadline
    # check every PAIR_CHECK_STRIDE of them while the filter runs
    left, right = array("i"), array("i")
    for j, (a, b) in enumerate(combinations(range(len(polys)), 2)):
        if check and not j % PAIR_CHECK_STRIDE:
            check()
        if pair_filter is None or pair_filter(k, polys[a], polys[b]):
            left.append(a)
            right.append(b)
    n = len(left)
    results: list[fmpq_mpoly | None] = [None] * n
    if pace is not None:
        pace(0, n)
    for done, i in enumerate(spread_order(n), 1):
        if check:
            check()
        results[i] = resultant(polys[left[i]], polys[right[i]], g)
        if pace is not None:
            pace(done, n)
    out += [(cast(fmpq_mpoly, r), f"resultant of level {k}") for r in results]
    return out


PAIR_CHECK_STRIDE = 4096


def spread_order(n: int) -> Iterator[int]:
    """A permutation of 0..n-1 whose every prefix samples the whole range evenly: i * s mod n, for
    the first step s coprime to n from round(n / golden ratio) up."""
    if n < 3:
        yield from range(n)
        return
    step = round(n * 0.6180339887)
    while gcd(step, n) != 1:
        step += 1
    for i in range(n):
        yield i * step % n


#: seconds of one level's resultants after which their rate predicts the level's cost
FORECAST_AFTER_SECONDS = 2.0
#: a level predicted to need more than this many times the time left stops at once
FORECAST_MARGIN = 3.0


class Pace:
    """Stops the resultants of ``level`` when, at the rate of those done, the rest would take more
    than FORECAST_MARGIN times the time left before ``deadline`` (a ``clock`` time)."""

    def __init__(self, level: int, deadline: float, clock: Callable[[], float] = time.monotonic):
        self.level = level
        self.deadline = deadline
        self.clock = clock
        self.start = clock()

    def __call__(self, done: int, total: int) -> None:
        """Called before the level's ``total`` resultants (``done`` = 0: the rate is measured from
        here) and after each of them."""
        now = self.clock()
        if done == 0:
            self.start = now
            return
        spent = now - self.start
        if spent < FORECAST_AFTER_SECONDS or done >= total or now >= self.deadline:
            return  # past the deadline the budget's own check reports the overrun
        need = spent / done * (total - done)
        left = self.deadline - now  # positive: past the deadline there is no forecast
        if need > FORECAST_MARGIN * left:
            raise BudgetExceededError(
                "time_budget", self.deadline - self.start, phase="projection",
                forecast=f"the projection of level {self.level} needs {total:,} resultants: about {need:,.0f} s "
                         f"more at the rate of the first {done:,}, with {left:,.0f} s left")


def _anywhere(poly: fmpq_mpoly) -> bool:
    return True


def may_vanish_on(box: BoxPruner | None) -> Callable[[fmpq_mpoly], bool]:
    """The zero test of McCallum's coefficient rule: the box's, or "may vanish" everywhere without one
    (the projection and the lifting's degree check must use the same one)."""
    return box.may_vanish if box is not None else _anywhere


def project(pset: ProjectionSet, deadline: float | None = None,
            progress: Callable[[dict], None] | None = None,
            check: Callable[[], None] | None = None,
            pair_filter: Callable[[int, fmpq_mpoly, fmpq_mpoly], bool] | None = None,
            discriminant_filter: Callable[[int, fmpq_mpoly], bool] | None = None,
            needless: BoxPruner | None = None,
            operator: str = "lazard",
            before_plane: Callable[[ProjectionSet], None] | None = None) -> ProjectionSet:
    """Close pset under the projection ``operator`` (one of OPERATORS), from level n down to level
    2; derived factors that ``needless`` rejects are dropped before their level is projected (and
    at level 1). With a ``deadline`` (time.monotonic) a level whose resultants would take far longer
    than the time left raises BudgetExceededError as soon as their rate says so (:class:`Pace`).
    ``before_plane(pset)`` runs once level 2 is final, before its resultants (cad.estimate)."""
    if operator not in OPERATORS:
        raise ValueError(f"unknown projection operator {operator!r}")
    for k in range(pset.n, 1, -1):
        if needless is not None:
            pset.drop(k, needless, check)
        if k == 2 and before_plane is not None:
            before_plane(pset)
        if progress:  # levels k..n are final here: nothing is added to them or dropped from them again
            progress({"phase": "projection", "level": k, "factors": pset.count()})
        polys = [f.poly for f in pset.levels[k]]
        pace = Pace(k, deadline) if deadline is not None else None
        for p, origin in lazard_projection(polys, k, check, pair_filter, discriminant_filter,
                                           trailing=operator == "lazard",
                                           may_vanish=may_vanish_on(needless), pace=pace):
            if check is not None:  # factoring a level's resultants took 9 s past a deadline, unchecked
                check()
            for q in irreducible_factors(p):
                pset.add(q, origin)
    if needless is not None:
        pset.drop(1, needless, check)
    return pset


__all__ = ["FORECAST_AFTER_SECONDS", "FORECAST_MARGIN", "OPERATORS", "PAIR_CHECK_STRIDE", "BoxPruner", "Pace",
           "ProjectionFactor",
           "ProjectionSet", "invariance_degrees", "lazard_projection", "may_vanish_on", "project", "spread_order"]
