"""Lifting with Lazard valuations, partial (Collins–Hong) evaluation of the formula over stacks.

Over a sample point alpha of a cell of level j, each factor f of level j+1 is replaced by its
Lazard residue (f itself restricted to the fibre when f does not vanish identically there);
the real roots of the residues are isolated exactly and ordered, giving the stack of sectors
(rational sample points) and sections (algebraic sample points). Signs come from exact
rational arithmetic, from certified ball arithmetic, or from exact arithmetic in Q(theta).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Callable, Mapping, Sequence, cast

from flint import fmpq, fmpq_mpoly, fmpq_poly, fmpz_poly

from .algebraic import (
    Coordinate,
    KPoly,
    NumberField,
    RealAlgebraic,
    Rep,
    between,
    certified_sign,
    extend_field,
    is_root_exact,
    kpoly_ball,
    kpoly_eval_rational,
    kpoly_norm,
    kpoly_real_root_count,
    kpoly_trim,
    low_degree_real_roots,
    real_roots,
    sort_exactly,
)
from .budget import Budget
from .flintbridge import (
    arb_sign,
    coefficients_in,
    fraction,
    to_fmpq,
    to_univariate,
    univariate_factors_with_multiplicity,
    working_precision,
)
from .leaves import KRoot, coordinate_of
from .projection import BoxPruner, ProjectionFactor, ProjectionSet, invariance_degrees, may_vanish_on
from .rootless import RootlessFactors


@dataclass
class RootInfo:
    """A root in a stack: its value and the (factor id, index) pairs that describe it."""

    value: Coordinate
    describers: list[tuple[int, int]]  # (factor id of this level, 1-based index among its real roots)
    nullified_describers: list[tuple[int, int, tuple[int, ...]]]
    # in an extreme stack (see _extreme_plan): the root is the largest of these lower bounds' roots
    # (factor id, its root here) over the whole cell below, or the smallest of these upper bounds'
    max_of: tuple[tuple[int, Coordinate], ...] | None = None
    min_of: tuple[tuple[int, Coordinate], ...] | None = None


class Cell:
    """A cell of the CAD tree; level j means j coordinates are fixed."""

    __slots__ = ("level", "parent", "coord", "kind", "lower", "upper", "root", "signs", "truth",
                 "children", "_field", "position", "nullified", "false_leaves", "relative")

    def __init__(self, level: int, parent: Cell | None, coord: Coordinate | None, kind: str):
        self.level = level
        self.parent = parent
        self.coord = coord
        self.kind = kind  # 'root', 'sector', 'section'
        self.lower: RootInfo | None = None
        self.upper: RootInfo | None = None
        self.root: RootInfo | None = None
        self.signs: list[int] = []
        self.truth: bool | None = None
        self.children: list[Cell] | None = None
        self._field: tuple[NumberField | None, list[Rep]] | None = None
        self.position = 0
        self.nullified: dict[int, tuple[int, ...]] = {}
        self.false_leaves: set[tuple[int, ...]] | None = None  # sign vectors of unbuilt false leaves
        self.relative: KPoly | None = None  # a polynomial over the parent's field vanishing at coord

    def _exact(self) -> Coordinate:
        """This cell's own coordinate, exact: a section's root kept as a ball over Q(theta) (a KRoot, see
        Lifter._stack_over_field) becomes a Q-algebraic number here, when first needed."""
        assert self.coord is not None
        if isinstance(self.coord, KRoot):
            assert self.coord.K is not None
            if self.relative is None:
                self.relative = self.coord.R
            self.coord = coordinate_of(self.coord.K, self.coord)
        return self.coord

    def coords(self) -> list[Coordinate]:
        """The exact coordinates of the cell's sample."""
        out: list[Coordinate] = []
        c: Cell | None = self
        while c is not None and c.level > 0:
            out.append(c._exact())
            c = c.parent
        return out[::-1]

    def release(self) -> None:
        """Unlink the finished tree below this cell (its child and parent links), so that reference
        counting frees it at once: left linked, its cycles wait for the cycle collector, whose pass
        over them cost 0.8 s of the 9 s of vehicle_deg4_symbolic_umax_vmax (1.1 M objects)."""
        stack: list[Cell] = [self]
        while stack:
            c = stack.pop()
            if c.children:
                stack.extend(c.children)
            c.children = None
            c.parent = None

    def path(self) -> list[Cell]:
        out: list[Cell] = []
        c: Cell | None = self
        while c is not None and c.level > 0:
            out.append(c)
            c = c.parent
        return out[::-1]

    def field(self) -> tuple[NumberField | None, list[Rep]]:
        """Q(theta) containing every coordinate, and each coordinate in it."""
        if self._field is None:
            if self.level == 0:
                self._field = (None, [])
            else:
                assert self.parent is not None
                coord = self._exact()
                K, reps = self.parent.field()
                if isinstance(coord, Fraction):
                    self._field = (K, [*reps, coord])
                else:
                    self._field = extend_field(K, reps, coord, self.relative)
        return self._field

    @property
    def dimension(self) -> int:
        return sum(1 for c in self.path() if c.kind == "sector")


# ---------------------------------------------------------------------------- residues
def _rational_residue(f: fmpq_mpoly, names: tuple[str, ...], values: list[Fraction], k: int
                      ) -> tuple[fmpq_poly, tuple[int, ...]]:
    """Lazard residue of f at a rational point of level k-1, as a polynomial in x_k."""
    if values:
        # if f does not vanish at the whole point at once, no partial substitution vanished either
        g = f.subs({names[i]: to_fmpq(v) for i, v in enumerate(values)})
        if not g.is_zero():
            return to_univariate(g, k - 1), (0,) * len(values)
    nu: list[int] = []
    g = f
    for i, v in enumerate(values):
        q = to_fmpq(v)
        order = 0
        cur = g
        while True:
            s = cur.subs({names[i]: q})
            if not s.is_zero():
                g = s
                break
            cur = cur.derivative(names[i])
            order += 1
        nu.append(order)
    return to_univariate(g, k - 1), tuple(nu)


def _rational_residue_by_coefficients(coefficients: list[fmpq_mpoly], f: fmpq_mpoly, names: tuple[str, ...],
                                      values: list[Fraction], point: list[fmpq], k: int
                                      ) -> tuple[fmpq_poly, tuple[int, ...]]:
    """The Lazard residue of f = sum_j c_j x_k^j at a rational point of level k-1 (``point``: its
    coordinates as fmpq, padded with zeros to every generator) as sum_j c_j(point) x_k^j, each coefficient
    evaluated once; where all of them vanish (f nullified there) as _rational_residue computes it."""
    residue = fmpq_poly([c(*point) for c in coefficients])
    if not residue.is_zero():
        return residue, (0,) * len(values)
    return _rational_residue(f, names, values, k)


# measured on the classic set: term by term is up to twice as fast as the substitution of one coordinate
# after the other over fields of degree up to 16, a third slower from degree 22 on (hong_liska_steinberg_5_14)
TERMS_FIELD_DEGREE = 16
Terms = list[list[tuple[tuple[int, ...], fmpq]]]  # per coefficient c_j: (exponents of x_1..x_{k-1}, rational)


def _coordinate_power(K: NumberField, reps: list[Rep], powers: dict[tuple[int, int], fmpq_poly], i: int,
                      e: int) -> fmpq_poly:
    """The i-th coordinate to the power e, reduced in K; ``powers`` caches them between the factors
    of one stack."""
    key = (i, e)
    p = powers.get(key)
    if p is None:
        r = reps[i]
        if isinstance(r, Fraction):
            p = fmpq_poly([to_fmpq(r) ** e])
        else:
            p = fmpq_poly([1]) if e == 0 else K.mul(_coordinate_power(K, reps, powers, i, e - 1), r)
        powers[key] = p
    return p


def _field_residue_by_terms(terms: Terms, f: fmpq_mpoly, K: NumberField, reps: list[Rep], k: int,
                            powers: dict[tuple[int, int], fmpq_poly]) -> tuple[KPoly, tuple[int, ...]]:
    """The Lazard residue of f = sum_j c_j x_k^j at a point of Q(theta) as sum_j c_j(point) x_k^j, each
    term of c_j (``terms``) a rational times the coordinates' powers, products reduced in K; where all
    of them vanish (f nullified there) as _field_residue computes it, which is faster over fields of
    degree above TERMS_FIELD_DEGREE."""
    if K.degree > TERMS_FIELD_DEGREE:
        return _field_residue(f, K, reps, k, powers)
    out: KPoly = []
    for coefficient in terms:
        acc = fmpq_poly(0)
        for exps, c in coefficient:
            m = None
            for i, e in enumerate(exps):
                if e:
                    p = _coordinate_power(K, reps, powers, i, e)
                    m = p if m is None else K.mul(m, p)
            acc = acc + (m * c if m is not None else fmpq_poly([c]))
        out.append(acc)
    kpoly_trim(out)
    if out:
        return out, (0,) * len(reps)
    return _field_residue(f, K, reps, k, powers)


def _field_residue(f: fmpq_mpoly, K: NumberField, reps: list[Rep], k: int,
                   powers: dict[tuple[int, int], fmpq_poly] | None = None) -> tuple[KPoly, tuple[int, ...]]:
    """Lazard residue of f at an algebraic point (coordinates in Q(theta)), in K[x_k].

    ``powers`` caches the coordinates' powers in K between the factors of one stack."""
    nu = [0] * len(reps)
    # exponent tuple (x_1..x_k) -> element of K; rational coordinates are constant elements
    terms: dict[tuple[int, ...], fmpq_poly] = {e: fmpq_poly([c]) for e, c in f.to_dict().items()}
    if powers is None:
        powers = {}

    def power(i: int, e: int) -> fmpq_poly:
        return _coordinate_power(K, reps, powers, i, e)

    for i in range(len(reps)):
        order = 0
        cur = terms
        while True:
            new: dict[tuple[int, ...], fmpq_poly] = {}
            for e, c in cur.items():
                ee = e[:i] + (0,) + e[i + 1:]
                if not e[i]:
                    val = c
                elif c.degree() <= 0:  # a rational times a reduced element stays reduced
                    val = power(i, e[i]) * c
                else:
                    val = K.mul(c, power(i, e[i]))
                new[ee] = K.reduce(new.get(ee, fmpq_poly(0)) + val)
            new = {e: c for e, c in new.items() if not c.is_zero()}
            if new:
                terms = new
                break
            # identically zero on the fibre: differentiate in x_i (Lazard valuation)
            der: dict[tuple[int, ...], fmpq_poly] = {}
            for e, c in cur.items():
                if e[i]:
                    ee = e[:i] + (e[i] - 1,) + e[i + 1:]
                    der[ee] = der.get(ee, fmpq_poly(0)) + c * e[i]
            cur = {e: c for e, c in der.items() if not c.is_zero()}
            order += 1
        nu[i] = order
    deg = max((e[k - 1] for e in terms), default=0)
    out: KPoly = [fmpq_poly(0) for _ in range(deg + 1)]
    for e, c in terms.items():
        out[e[k - 1]] = out[e[k - 1]] + c
    return kpoly_trim(out), tuple(nu)


def _delineating_residue(f: fmpq_mpoly, k: int, residue: Callable[[fmpq_mpoly], tuple[Any, tuple[int, ...]]]
                         ) -> tuple[Any, tuple[int, ...]]:
    """For f of level k vanishing identically over a point p: the residue at p of a partial
    derivative of f in x_1..x_{k-1} of the least order m that does not vanish identically over p,
    and its multi-index.

    McCallum's delineating polynomial (Brown 2005, "The McCallum projection, lifting, and
    order-invariance"): on the line over p the order of f is m exactly where some derivative of
    order m is nonzero, so f is order-invariant in the cells of a stack that contains the roots of
    one of them.
    """
    names = f.context().names()[:k - 1]
    m = 1
    while True:
        for alpha in _multi_indices(len(names), m):
            d = f
            for name, e in zip(names, alpha):
                for _ in range(e):
                    d = d.derivative(name)
            if d.is_zero():
                continue
            R, nu = residue(d)
            if not any(nu):
                return R, alpha
        m += 1


def _multi_indices(n: int, m: int) -> list[tuple[int, ...]]:
    """The multi-indices of n entries and total m, lexicographically from the largest first entry."""
    if n == 1:
        return [(m,)]
    return [(i, *rest) for i in range(m, -1, -1) for rest in _multi_indices(n - 1, m - i)]


def _norm_factors(N: fmpq_poly) -> tuple[list[fmpz_poly], bool]:
    """The distinct irreducible factors of a norm, and whether it is square-free (then so is the
    residue it is the norm of: a repeated factor of R gives one of N(R))."""
    _, facs = univariate_factors_with_multiplicity(N)
    return [h for h, _ in facs], all(e == 1 for _, e in facs)


# ---------------------------------------------------------------------------- signs


def _sign_kpoly_at(K: NumberField, p: KPoly, x: Coordinate) -> int:
    if isinstance(x, Fraction):
        return K.sign(kpoly_eval_rational(K, p, x))

    def refine(times: int) -> None:
        x.refine(times)
        K.theta.refine(times)

    # the callers ask only off the roots of p (sector samples, sections of other factors): p(x) != 0
    return certified_sign(lambda: kpoly_ball(K, p, x.ball()), refine, lambda: f"sign of a polynomial at {x}")


def _roots_among(K: NumberField, R: KPoly, cands: list[Coordinate]) -> list[Coordinate]:
    """The candidates (roots of the norm of R) that are roots of R itself, exactly.

    Balls exclude most conjugate roots; Sturm's count of the real roots of R tells when the
    survivors are exactly the roots, so the exact per-root test is rarely needed.
    """
    if not cands:
        return []
    count = kpoly_real_root_count(K, R)
    if count == 0:
        return []
    sure = [c for c in cands if isinstance(c, Fraction) and kpoly_eval_rational(K, R, c).is_zero()]
    alive = [c for c in cands if not isinstance(c, Fraction)]
    for it in range(6):
        kept = []
        with working_precision(64 + 32 * it):
            for c in alive:
                if arb_sign(kpoly_ball(K, R, c.ball())) is None:
                    kept.append(c)
        alive = kept
        if len(sure) + len(alive) == count:
            return sure + alive
        for c in alive:
            c.refine(8 * (it + 1))
        K.theta.refine(8 * (it + 1))
    return sure + [c for c in alive if is_root_exact(K, R, c)]


# ---------------------------------------------------------------------------- lifting
def _stack_cell(k: int, parent: Cell, value: Coordinate, kind: str, nullified: dict[int, tuple[int, ...]],
                signs: list[int], position: int, truth: bool | None, lower: RootInfo | None = None,
                upper: RootInfo | None = None, root: RootInfo | None = None) -> Cell:
    """A sector (between ``lower`` and ``upper``) or section (at ``root``) of the stack over ``parent``."""
    c = Cell(k, parent, value, kind)
    c.nullified = nullified
    c.signs = signs
    c.position = position
    c.truth = truth
    c.lower, c.upper, c.root = lower, upper, root
    return c


class InvalidProjection(Exception):
    """A reduced projection turned out invalid on a cell; ``fallback`` names the option changes
    (of cad.qe.QeOptions) under which the computation is valid."""

    fallback: dict[str, Any] = {}


class NullifiedConstraint(InvalidProjection):
    """An equational constraint vanishes identically on a fibre: its reduced projection is void."""

    fallback = {"equational_constraints": False}


class NotWellOriented(InvalidProjection):
    """A factor is nullified, or drops degree on a cell of positive dimension: McCallum's reduced
    projection is not valid there (Lazard's is)."""

    fallback = {"projection": "lazard"}


@dataclass
class _StackPlan:
    """How the cells of one stack get their samples and signs, whatever isolated its roots.

    ``sample(i)`` is a sample of sector i (0..m, below root i); ``sector_signs(i, x)`` the factors'
    signs there (x is None unless ``eager``: then the signs need the sample);
    ``section_signs(i, left)`` the signs at root i, given those of the sector below it;
    ``section_root(i)`` root i with the coordinate its section cell keeps; ``relative(i)`` a
    polynomial over the parent's field vanishing there (or None).
    """

    infos: list[RootInfo]
    sample: Callable[[int], Coordinate]
    sector_signs: Callable[[int, Coordinate | None], list[int]]
    section_signs: Callable[[int, list[int]], list[int]]
    section_root: Callable[[int], RootInfo]
    relative: Callable[[int], KPoly | None]
    eager: bool


Roots = list[tuple[tuple, Coordinate, int]]  # (key, real root, multiplicity)


class Lifter:
    """Builds stacks over cells for the projection set ``pset``."""

    def __init__(self, pset: ProjectionSet, budget: Budget | None = None,
                 sections: bool = True, progress: Callable[[dict], None] | None = None,
                 well_oriented: bool = False, box: BoxPruner | None = None):
        self.pset = pset
        # McCallum's projection (reduced to leading coefficients) is in use: check its hypotheses
        self.well_oriented = well_oriented
        self._floors: dict[tuple[int, int], int] = {}
        self._coefficient_lists: dict[tuple[int, int], list[fmpq_mpoly]] = {}  # (level, factor id) -> c_0..c_d
        self._coefficient_terms: dict[tuple[int, int], Terms] = {}
        # outside the bounding box of the conjuncts (BoxPruner's) every point is false, so the stacks
        # there need not be valid (see BoxPruner): the checks are skipped for samples outside it
        self.box = box
        self.names = pset.ctx.names()
        self.budget = budget if budget is not None else Budget()
        self.sections = sections
        self.skipped: list[Cell] = []  # sections decided false by the open-set rule, not lifted
        self.closure_true = 0  # free leaf sections decided true by the closed-set rule, not lifted
        self.record_false = True
        self.progress = progress
        self._last_progress = time.monotonic()
        self._root_cache: dict[tuple, Coordinate] = {}
        self._fixed: dict[tuple[int, int], tuple[fmpq_poly, tuple[int, Roots]] | None] = {}  # see _fixed_roots
        # (level, factor ids) of an equational constraint whose reduced projection was used
        self.constraint: tuple[int, frozenset[int]] | None = None
        # per free trailing level, the sides ("L", "R") of its one-sided bounds whose same-side
        # resultants were left out: its stacks are extreme stacks (see _extreme_plan)
        self.extremes: dict[int, dict[int, str]] = {}  # level -> factor id -> side
        self._rootless: RootlessFactors | None = None
        self.rootless_stacks = 0  # quantified leaf stacks decided by rootless factors (cad.rootless), not lifted
        # constant bounds (lo, hi) of the top level's variable in the top-level conjunction (cad.rootless)
        self.leaf_bounds: tuple[Fraction | None, Fraction | None] | None = None

    def _guard(self, k: int, nullified: dict[int, tuple[int, ...]], cell: Cell | None = None,
               degrees: list[int] | None = None) -> None:
        if self.well_oriented and cell is not None:
            self._check_well_oriented(k, nullified, cell, degrees or [])
        if self.constraint is not None and k == self.constraint[0] and \
                any(fid in nullified for fid in self.constraint[1]):
            raise NullifiedConstraint(f"the equational constraint vanishes identically on a fibre of level {k - 1}")

    def _check_well_oriented(self, k: int, nullified: dict[int, tuple[int, ...]], cell: Cell,
                             degrees: list[int]) -> None:
        """McCallum's hypotheses over ``cell`` (checked at its sample, which suffices: the leading
        coefficients are sign-invariant on the cell, so a degree drop or a nullification at the
        sample is one on the whole cell): no factor of level k vanishes identically over a cell of
        positive dimension (over a point, a delineating derivative takes its place, see
        _delineating_residue), and over a cell of positive dimension none drops below the degree
        of the last coefficient the projection kept (above it, the kept coefficients fix the
        degree)."""
        if cell.dimension == 0:
            return
        problem = None
        if nullified:
            problem = "vanishes identically"
        elif any(d < self._floor(k, fac) for fac, d in zip(self.pset.levels[k], degrees)):
            problem = "drops degree"
        # the box test compares exact coordinates: only a cell that breaks a hypothesis pays for it
        if problem is not None and not (self.box is not None and self.box.outside(dict(zip(self.names,
                                                                                            cell.coords())))):
            raise NotWellOriented(f"a factor of level {k} {problem} over a cell of level {k - 1} "
                                  f"of dimension {cell.dimension}")

    def rootless_signs(self, path: Sequence[Cell]) -> tuple[dict[int, int], dict[int, int]]:
        """({top-level factor id: sign} of the quadratics without a real root over the sample of the cell of
        level n - 1 whose ``path`` (Cell.path) this is, the same with the signs between leaf_bounds added),
        from the signs along it (cad.rootless)."""
        if self._rootless is None:
            self._rootless = RootlessFactors(self.pset, self.leaf_bounds, self.check_deadline)
        return self._rootless.signs(path)

    def _delineate(self, cell: Cell, k: int) -> bool:
        """Whether a factor of level k nullified over ``cell`` is replaced by a delineating
        derivative: under McCallum's projection over a point below the top level (over a cell of
        positive dimension the lifting refuses it; at the top level only signs matter)."""
        return self.well_oriented and k < self.pset.n and cell.dimension == 0

    def _coefficients(self, k: int, fac: ProjectionFactor) -> list[fmpq_mpoly]:
        """fac's coefficients c_0..c_d as a polynomial in x_k, polynomials in x_1..x_{k-1}."""
        key = (k, fac.id)
        out = self._coefficient_lists.get(key)
        if out is None:
            by_power = coefficients_in(fac.poly, k - 1)
            zero = fac.poly.context().from_dict({})
            out = self._coefficient_lists[key] = [by_power.get(j, zero) for j in range(max(by_power, default=0) + 1)]
        return out

    def _terms(self, k: int, fac: ProjectionFactor) -> Terms:
        """The terms of fac's coefficients c_0..c_d in x_k (see _field_residue_by_terms)."""
        key = (k, fac.id)
        out = self._coefficient_terms.get(key)
        if out is None:
            out = self._coefficient_terms[key] = [[(e[:k - 1], c) for e, c in coefficient.to_dict().items()]
                                                  for coefficient in self._coefficients(k, fac)]
        return out

    def _floor(self, k: int, fac: ProjectionFactor) -> int:
        """The least degree of fac over a sample at which it is degree-invariant on the cell: that
        of the last coefficient the projection kept (see projection.invariance_degrees)."""
        key = (k, fac.id)
        d = self._floors.get(key)
        if d is None:
            d = self._floors[key] = invariance_degrees(coefficients_in(fac.poly, k - 1), may_vanish_on(self.box))[-1]
        return d

    @property
    def cells(self) -> int:
        """Cells built so far (counted against the budget's cell budget)."""
        return self.budget.cells

    def _count(self, level: int, cells: int) -> None:
        """Count a stack's cells against the budget, and report progress every half second."""
        self.budget.count_cells(cells)
        if self.progress:
            now = time.monotonic()
            if now - self._last_progress > 0.5:
                self._last_progress = now
                self.progress({"phase": "lifting", "level": level, "cells": self.cells})

    def check_deadline(self) -> None:
        """Raise when the time budget is spent (for long steps inside one stack)."""
        self.budget.check("lifting")

    def _note_false(self, cell: Cell, signs: list[int]) -> None:
        """Keep the sign vector of a false leaf that is not built (for the solution formula)."""
        if cell.false_leaves is None:
            cell.false_leaves = set()
        cell.false_leaves.add(tuple(signs))

    def _rational_roots(self, R: fmpq_poly) -> tuple[int, Roots]:
        """(sign of the leading coefficient, [(key, root, multiplicity)] of the distinct real roots,
        by irreducible factor) of a rational residue."""
        found: Roots = []
        d = R.degree()
        if d == 1 or d == 2:  # most residues: no factorisation (integer coefficients, R = num / den, den > 0)
            cs = [int(c) for c in R.numer().coeffs()]
            for x, e in low_degree_real_roots(cs):
                x = self._canon(x)
                found.append((_key(x), x, e))
            return (1 if cs[-1] > 0 else -1), found
        # a residue of high degree can take seconds to factor and isolate (7,767 level-1 factors of degree
        # up to 168 took 260 s in one stack): the deadline is checked before each, not only once a stack
        self.check_deadline()
        lc_sign, facs = univariate_factors_with_multiplicity(R)
        for h, e in facs:
            for r in real_roots(h):
                r = self._canon(r)
                found.append((_key(r), r, e))
        return lc_sign, found

    def _fixed_roots(self, k: int, fac: ProjectionFactor) -> tuple[fmpq_poly, tuple[int, Roots]] | None:
        """For a factor of x_k alone (rational coefficients in x_k): its residue at every point and
        _rational_roots of it, computed once; None for a factor of the coordinates below too."""
        key = (k, fac.id)
        if key not in self._fixed:
            coefficients = self._coefficients(k, fac)
            self._fixed[key] = None
            if all(c.is_constant() for c in coefficients):
                R = fmpq_poly([c.leading_coefficient() if not c.is_zero() else fmpq(0) for c in coefficients])
                self._fixed[key] = (R, self._rational_roots(R))
        return self._fixed[key]

    def _canon(self, c: Coordinate) -> Coordinate:
        """One object per real algebraic number of the computation (their intervals refine once)."""
        if not isinstance(c, RealAlgebraic):  # not isinstance(c, Fraction): see _key
            return c
        key = c.key()
        hit = self._root_cache.get(key)
        if hit is None:
            self._root_cache[key] = c
            return c
        return hit

    def lift(self, cell: Cell, keep: Callable[[list[int], str], bool] | None = None,
             stop_at_true: bool = False, stop_at_false: bool = False, free: bool = True,
             rootless: Mapping[int, int] | None = None) -> list[Cell] | None:
        """The stack over ``cell``: sectors and sections of level cell.level + 1.

        With ``keep(signs, kind)`` (for leaves), only the cells it accepts are built and their
        truth is set; ``stop_at_true`` returns at the first accepted cell, ``stop_at_false``
        returns None at the first rejected one. ``free``: the stack lies over a free cell, so its
        cells are part of the answer; a quantified leaf stack's are not: the sign vectors of its
        rejected cells are not kept (Cell.false_leaves), and its multiple roots may come from balls
        too (see _stack_over_field). Over a number field the roots come from certified balls where
        those isolate them; a section's exact coordinate is computed only if it is lifted or output
        (Cell.coords). ``rootless`` ({factor id: sign}, from rootless_signs) names factors without a
        real root over the sample: their roots are not isolated.
        """
        rootless = rootless or {}
        k = cell.level + 1
        factors = self.pset.levels[k]
        coords = cell.coords()
        rational = not any(isinstance(c, RealAlgebraic) for c in coords)
        K: NumberField | None = None
        reps: list[Rep] = []
        known: list[tuple[KPoly, tuple[int, ...]]] = []  # residues over a field, already computed
        powers: dict[tuple[int, int], fmpq_poly] = {}  # the coordinates' powers in K, for all residues
        if not rational:
            K, reps = cell.field()
            if K is not None:
                # certified balls first: a section's exact coordinate (a norm and its real roots) is
                # computed only for the sections that are lifted or output (Cell.coords); these
                # residues serve both paths
                known = [_field_residue_by_terms(self._terms(k, fac), fac.poly, K, reps, k, powers) for fac in factors]
                # below the top level a nullified factor may need a delineating derivative: norms then
                if keep is not None or not (self._delineate(cell, k) and any(any(nu) for _, nu in known)):
                    by_balls = self._stack_over_field(cell, K, known, keep, stop_at_true, stop_at_false, free,
                                                      rootless)
                    if by_balls is not False:
                        return by_balls  # type: ignore[return-value]
        residues: list = []
        nullified: dict[int, tuple[int, ...]] = {}
        roots_of: list[list[tuple]] = []
        multiplicities: list[dict[tuple, int]] = []
        values: dict[tuple, Coordinate] = {}
        degrees: list[int] = []
        plus_infinity: list[int | None] = []  # over a field: sign at +infinity of a square-free residue
        if rational:
            point = [to_fmpq(cast(Fraction, v)) for v in coords] + [fmpq(0)] * (len(self.names) - len(coords))
        for fac in factors:
            if rational:
                fixed = self._fixed_roots(k, fac)
                if fixed is not None:
                    (R, (lc_sign, found)), nu = fixed, (0,) * len(coords)
                else:
                    R, nu = _rational_residue_by_coefficients(self._coefficients(k, fac), fac.poly, self.names,
                                                              coords, point, k)  # type: ignore[arg-type]
                    if any(nu) and self._delineate(cell, k):
                        R, nu = _delineating_residue(
                            fac.poly, k, lambda d: _rational_residue(d, self.names, coords, k))  # type: ignore[arg-type]
                    lc_sign, found = (rootless[fac.id], []) if fac.id in rootless else self._rational_roots(R)
                degrees.append(R.degree())
                residues.append(lc_sign)
                mine = []
                mult: dict[tuple, int] = {}
                for key, r, e in found:
                    values[key] = r
                    mine.append(key)
                    mult[key] = e
                multiplicities.append(mult)
            else:
                assert K is not None
                KR, nu = known[fac.id]
                if any(nu) and self._delineate(cell, k):
                    KR, nu = _delineating_residue(fac.poly, k, lambda d: _field_residue(d, K, reps, k, powers))
                residues.append(KR)
                degrees.append(len(KR) - 1)
                mine = []
                simple = True
                if len(KR) > 1:
                    norm_factors, simple = _norm_factors(kpoly_norm(K, KR))
                    cands = [self._canon(r) for h in norm_factors for r in real_roots(h)]
                    for r in _roots_among(K, KR, cands):
                        key = _key(r)
                        values[key] = r
                        mine.append(key)
                # the sign far right (of the leading coefficient), for residues whose signs then follow
                # from their simple roots alone
                plus_infinity.append(K.sign(KR[-1]) if simple and KR else None)
            if any(nu):
                nullified[fac.id] = nu
            roots_of.append(mine)
        self._guard(k, nullified, cell, degrees)
        # order the distinct roots
        items = list(values.items())
        sort_exactly(items, key=_second)
        pos = {key: i for i, (key, _r) in enumerate(items)}
        infos = [RootInfo(r, [], []) for _k, r in items]
        for fid, mine in enumerate(roots_of):
            ordered = sorted(mine, key=pos.__getitem__)
            if fid in nullified:
                nu_f = nullified[fid]
                for idx, key in enumerate(ordered):
                    infos[pos[key]].nullified_describers.append((fid, idx + 1, nu_f))
            else:
                for idx, key in enumerate(ordered):
                    infos[pos[key]].describers.append((fid, idx + 1))
        root_sets = [set(m) for m in roots_of]
        m = len(infos)
        if rational:
            # the sign of a rational residue on the line follows from its roots and multiplicities: the
            # leading coefficient's sign far right, flipped at each root of odd multiplicity (a nullified
            # factor is 0 throughout)
            flips: list[list[int]] = [[] for _ in infos]
            s_left = list(residues)
            for fid, mult in enumerate(multiplicities):
                if fid in nullified:
                    s_left[fid] = 0
                    continue
                for key, e in mult.items():
                    if e % 2:
                        flips[pos[key]].append(fid)
                        s_left[fid] = -s_left[fid]
            by_sector: list[tuple[int, ...]] = [tuple(s_left)]
            for flip in flips:
                for fid in flip:
                    s_left[fid] = -s_left[fid]
                by_sector.append(tuple(s_left))
        else:
            # over a field, a square-free residue changes sign at each of its roots: its signs on the
            # sectors come from the sign at +infinity, without evaluating it at each sample
            field_sectors: list[list[int] | None] = []
            for fid in range(len(factors)):
                s0 = plus_infinity[fid]
                if s0 is None or fid in nullified:
                    field_sectors.append(None)
                    continue
                above = 0
                per = [0] * (m + 1)
                positions = {pos[key] for key in roots_of[fid]}
                for i in range(m, -1, -1):
                    per[i] = s0 if above % 2 == 0 else -s0
                    if i > 0 and (i - 1) in positions:
                        above += 1
                field_sectors.append(per)
        zero_at: list[list[int]] = [[] for _ in infos]
        for fid, mine in enumerate(roots_of):
            for key in mine:
                zero_at[pos[key]].append(fid)
        nf = len(factors)

        def sector_signs_at(i: int, x: Coordinate | None) -> list[int]:
            if rational:
                return list(by_sector[i])
            s = [0 if fid in nullified else
                 field_sectors[fid][i] if field_sectors[fid] is not None else  # type: ignore[index]
                 _sign_kpoly_at(K, residues[fid], x)  # type: ignore[arg-type]
                 for fid in range(nf)]
            for fid in nullified:
                s[fid] = 0
            return s

        def section_signs_at(i: int, _left: list[int]) -> list[int]:
            info = infos[i]
            if rational:
                s = list(by_sector[i + 1])
                for fid in zero_at[i]:
                    s[fid] = 0
                return s
            else:
                key = _key(info.value)
                s = [0 if key in root_sets[fid] else
                     field_sectors[fid][i + 1] if field_sectors[fid] is not None else  # type: ignore[index]
                     _sign_kpoly_at(K, residues[fid], info.value)  # type: ignore[arg-type]
                     for fid in range(nf)]
            for fid in nullified:
                s[fid] = 0
            return s

        def sample(i: int) -> Coordinate:
            lo, hi = infos[i - 1] if i else None, infos[i] if i < len(infos) else None
            return between(lo.value if lo else None, hi.value if hi else None)

        def relative(i: int) -> KPoly | None:
            info = infos[i]
            return residues[info.describers[0][0]] if not rational and info.describers else None

        plan = _StackPlan(infos, sample, sector_signs_at, section_signs_at, infos.__getitem__, relative,
                          eager=not rational)
        return self._assemble(cell, k, plan, nullified, keep, stop_at_true, stop_at_false, free)

    def _assemble(self, cell: Cell, k: int, plan: _StackPlan, nullified: dict[int, tuple[int, ...]],
                  keep: Callable[[list[int], str], bool] | None, stop_at_true: bool, stop_at_false: bool,
                  free: bool = True) -> list[Cell] | None:
        """The stack over ``cell`` from its plan: sectors and sections in ascending order. With
        ``keep``, cells it rejects are counted but not built, and their samples never computed
        unless the plan needs them for the signs."""
        if k in self.extremes:
            plan = _extreme_plan(plan, self.extremes[k])
        stack: list[Cell] = []
        infos = plan.infos
        # a kept cell is built; a false one over a free cell is only recorded (its sign vector, for the
        # solution formula)
        record = free and self.record_false
        m = len(infos)
        sections = self.sections
        # sector 0, section 0, sector 1, ...: one placement for both kinds (a section's signs follow from
        # the sector below it); j is the cell's index in this stack (its position). The cells seen (all, or up to the
        # one a stop returns at) are counted once, when the stack is left (budget and progress): the cell
        # budget and the deadline are checked once a stack, so a stack that passes them is finished first;
        # a stack left by an exception is not counted (the computation is abandoned, and the exception is
        # not replaced by the budget's)
        placed = 2 * m + 1 if sections else m + 1
        signs: list[int] = []
        for j in range(placed):
            i, kind = (j >> 1, "section" if j & 1 else "sector") if sections else (j, "sector")
            x = None
            if kind == "sector":
                x = plan.sample(i) if keep is None or plan.eager else None
                signs = plan.sector_signs(i, x)
            else:
                signs = plan.section_signs(i, signs)
            verdict = keep(signs, kind) if keep is not None else None
            if verdict is None or verdict:
                if kind == "sector":
                    stack.append(_stack_cell(k, cell, x if x is not None else plan.sample(i), "sector", nullified,
                                             signs, j, verdict, lower=infos[i - 1] if i else None,
                                             upper=infos[i] if i < m else None))
                else:
                    root = plan.section_root(i)
                    sc = _stack_cell(k, cell, root.value, "section", nullified, signs, j, verdict, root=root)
                    sc.relative = plan.relative(i)
                    stack.append(sc)
                if verdict and stop_at_true:
                    self._count(k, j + 1)
                    return stack
            elif stop_at_false:
                self._count(k, j + 1)
                return None
            elif record:
                self._note_false(cell, signs)
        self._count(k, placed)
        return stack

    def _stack_over_field(self, cell: Cell, K: NumberField, known: list[tuple[KPoly, tuple[int, ...]]],
                          keep: Callable[[list[int], str], bool] | None, stop_at_true: bool,
                          stop_at_false: bool, free: bool = True, rootless: Mapping[int, int] | None = None
                          ) -> list[Cell] | None | bool:
        """A stack over a point of a number field without norms (see leaves). A section keeps its
        root as a KRoot, which becomes Q-algebraic (one norm) only when the section is lifted or
        output (Cell.coords): a quantified leaf's never does.

        The roots come from certified balls when those isolate them (then each residue's signs
        follow from its leading coefficient and the parity of the multiplicities of its roots
        above); otherwise, for a leaf stack over a large field, from Sturm sequences over K with
        exact signs. Otherwise False: the caller's
        norm-based stack is cheaper there (or, below the top level, the only one).
        """
        # looked up at each call, so that the tests can replace the validated root isolation
        from .leaves import ball_roots, isolate_kroots, merge_roots

        k = cell.level + 1
        factors = self.pset.levels[k]
        residues: list[KPoly] = [R for R, _nu in known]
        nullified = {fac.id: nu for fac, (_R, nu) in zip(factors, known) if any(nu)}
        self._guard(k, nullified, cell, [len(R) - 1 for R in residues])
        nf = len(factors)
        # a multiple root split off exactly (square-free decomposition over K): over a small field, in a
        # stack whose cells are not output (elsewhere the norms' or Sturm's roots give its samples and labels)
        split = not free and K.degree < LARGE_FIELD
        # a rootless residue keeps the sign of its leading coefficient: no balls for it
        roots = ball_roots(K, [(fid, R) for fid, R in enumerate(residues) if not (rootless and fid in rootless)],
                           self.check_deadline, split)
        by_balls = roots is not None
        if roots is None:
            if K.degree < LARGE_FIELD or keep is None:
                return False
            groups = [isolate_kroots(K, R, fid, self.check_deadline) if len(R) > 1 else []
                      for fid, R in enumerate(residues)]
            roots = merge_roots(K, groups, self.check_deadline)
        infos = [RootInfo(r, [o for o in r.owners if o[0] not in nullified],  # type: ignore[arg-type]
                          [(o[0], o[1], nullified[o[0]]) for o in r.owners if o[0] in nullified])
                 for r in roots]
        if by_balls:
            # with validated roots, the sign far right and a flip at each root of odd multiplicity: the
            # signs of sector i from the parity of each residue's roots above it, with multiplicity
            far_right = [0 if fid in nullified else K.sign(residues[fid][-1]) if residues[fid] else 0
                         for fid in range(nf)]
            above = [0] * nf
            for r in roots:
                for fid, _index in r.owners:
                    above[fid] += r.multiplicity.get(fid, 1)
            by_sector: list[list[int]] = []
            for i in range(len(roots) + 1):
                if i:
                    below = roots[i - 1]
                    for fid, _index in below.owners:
                        above[fid] -= below.multiplicity.get(fid, 1)
                by_sector.append([far_right[fid] if above[fid] % 2 == 0 else -far_right[fid] for fid in range(nf)])

        def sample(i: int) -> Coordinate:
            return between(roots[i - 1].enclosure[1] if i else None, roots[i].enclosure[0] if i < len(roots) else None)

        def sector_signs(i: int, x: Coordinate | None) -> list[int]:
            if by_balls:
                return list(by_sector[i])
            assert isinstance(x, Fraction)
            return [0 if fid in nullified else K.sign(kpoly_eval_rational(K, residues[fid], x))
                    for fid in range(nf)]

        def section_signs(i: int, left: list[int]) -> list[int]:
            owners = {o[0] for o in roots[i].owners}
            if by_balls:  # a residue without a root here has the sign of the sectors beside it
                return [0 if (fid in nullified or fid in owners) else s for fid, s in enumerate(left)]
            return [0 if (fid in nullified or fid in owners) else
                    K.sign(kpoly_eval_rational(K, residues[fid], roots[i].lo)) for fid in range(nf)]

        def section_root(i: int) -> RootInfo:
            # the KRoot stands for the exact root until Cell.coords needs it (a norm over a large field
            # can take seconds)
            return RootInfo(roots[i], infos[i].describers, infos[i].nullified_describers)  # type: ignore[arg-type]

        plan = _StackPlan(infos, sample, sector_signs, section_signs, section_root, lambda i: None,
                          eager=not by_balls)
        return self._assemble(cell, k, plan, nullified, keep, stop_at_true, stop_at_false, free)


def _extreme_plan(plan: _StackPlan, sides: Mapping[int, str]) -> _StackPlan:
    """The extreme stack of a free variable (cad.onesided): of the roots of the one-sided
    bounds (factor id -> side) only the largest lower one (lambda, described as the max of them all)
    and the smallest upper one (mu, the min) stay; the cells between the remaining roots take their
    samples and signs from the full stack's cell just above their lower end."""
    infos = plan.infos

    def on(i: int, side: str) -> bool:
        return any(sides.get(fid) == side for fid, _ in infos[i].describers)

    lows = [i for i in range(len(infos)) if on(i, "L")]
    highs = [i for i in range(len(infos)) if on(i, "R")]
    lam = lows[-1] if lows else None
    mu = highs[0] if highs else None

    def extreme(side: str, at: list[int]) -> tuple[tuple[int, Coordinate], ...]:
        return tuple(sorted((fid, infos[i].value) for i in at for fid, _ in infos[i].describers
                            if sides.get(fid) == side))

    kept = [i for i, info in enumerate(infos)
            if i == lam or i == mu or info.nullified_describers or any(fid not in sides for fid, _ in info.describers)]
    # a bound's own root describes lambda only where lambda = mu: then some l_i = u_j there, a
    # coincidence the kept resultant of l_i and u_j makes hold on the whole cell below
    vinfos = [RootInfo(infos[i].value, [d for d in infos[i].describers if d[0] not in sides or lam == mu == i],
                       infos[i].nullified_describers,
                       max_of=extreme("L", lows) if i == lam else None,
                       min_of=extreme("R", highs) if i == mu else None) for i in kept]

    def full_sector(i: int) -> int:
        return kept[i - 1] + 1 if i else 0

    def section_signs(i: int, left: list[int]) -> list[int]:
        j = kept[i]
        if full_sector(i) != j:  # roots left out lie below: the signs just under root j
            left = plan.sector_signs(j, plan.sample(j) if plan.eager else None)
        return plan.section_signs(j, left)

    def section_root(i: int) -> RootInfo:
        v = vinfos[i]
        return RootInfo(plan.section_root(kept[i]).value, v.describers, v.nullified_describers, v.max_of, v.min_of)

    return _StackPlan(vinfos, lambda i: plan.sample(full_sector(i)),
                      lambda i, x: plan.sector_signs(full_sector(i), x), section_signs, section_root,
                      lambda i: plan.relative(kept[i]), plan.eager)


LARGE_FIELD = 6  # from this degree of Q(theta) on, leaf stacks avoid norms


def _key(r: Coordinate) -> tuple:
    # integers hash much faster than Fractions; the test of RealAlgebraic first: isinstance(r, Fraction)
    # goes through the ABCMeta check of numbers.Rational for every other type
    return ("a",) + r.key() if isinstance(r, RealAlgebraic) else ("q", r.numerator, r.denominator)


def _second(item: tuple[Any, Coordinate]) -> Coordinate:
    """The number of a (key, number) item."""
    return item[1]


__all__ = ["Cell", "InvalidProjection", "Lifter", "NotWellOriented", "NullifiedConstraint", "RootInfo", "fraction",
           "RealAlgebraic"]
