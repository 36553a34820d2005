"""How many cells the plane of the first two variables needs, read off the order of its curves.

The resultants of level 2 (every pair of the plane's curves: 61,425 for the 351 curves of the
degree-5 vehicle with two control points eliminated) and the roots of their factors are the
costliest part of a decomposition whose plane is crowded, and the cells that follow are many more.
The curves' real roots over a few sample abscissae tell beforehand how often the curves meet: a
branch (a factor's j-th real root) whose vertical order against the others differs between two
consecutive abscissae meets another branch in between, over a root of level 1.

Counting those meetings: where several branches meet in one point they swap as a block (they
reverse, by their slopes), and a block reversal removes at most two *breakpoints* of the
permutation between the two orders (Kececioglu and Sankoff 1995, the lower bound of sorting by
reversals), so half the breakpoints bound the meetings below, pencils of curves through one point
included (the number of inverted pairs would count a pencil of k curves k(k-1)/2 times). The cells
depend on the meetings' abscissae, though: a column where two branches meet holds 2r - 1 cells (r
roots beside it) and the sector column next to it 2r + 1, so each abscissa adds 4r cells. In
general position each meeting has its own. Symmetric problems make many meet over one abscissa
(k pairs of curves mirrored about x = c), so every gap whose order changes is halved REFINE_DEPTH
times: meetings that all fall into one half, down to the last halving, count as one abscissa.

That makes a *lower estimate*, not a bound: branches are matched by their index (a factor whose
number of real roots differs between two abscissae is left out), a root may pass through infinity
where a leading coefficient vanishes, the roots between two abscissae are taken as the smaller of
their two counts, and the estimate is high where meetings share abscissae that the halving does not
separate, or where atoms of level 1 decide a strip between two lifted sample abscissae (its columns
are not lifted). It decides nothing about the answer; it only lets a decomposition that would run far
past its cell budget stop before the work, with CELLS_MARGIN for those errors.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Callable, Sequence

from flint import fmpq_mpoly

from .algebraic import Coordinate, real_roots, sort_exactly
from .errors import BudgetExceededError
from .evaluation import Matrix
from .flintbridge import substitute_rationals, to_fmpq, to_univariate, univariate_factors
from .projection import BoxPruner, ProjectionSet

__all__ = ["CELLS_MARGIN", "REFINE_DEPTH", "PlaneEstimate", "breakpoints", "plane_estimate", "plane_guard",
           "sample_abscissae"]

# The decomposition stops when the estimate exceeds this many times the cell budget: the estimate is
# low in general position, but the partial lifting builds fewer cells than the whole plane holds
# where the formula is decided early.
CELLS_MARGIN = 4
# Each gap between sample abscissae whose order changes is halved this many times (2^depth - 1 more
# columns where the meetings spread, one a halving where they concentrate).
REFINE_DEPTH = 2


@dataclass(frozen=True)
class PlaneEstimate:
    """Meetings of the plane's branches between ``abscissae`` sample abscissae of the range [lo, hi]
    of the first variable, the fewest roots over one of them, and the cells that makes."""

    curves: int
    abscissae: int
    meetings: int
    least_roots: int
    cells: int

    def text(self, name: str, lo: Fraction, hi: Fraction) -> str:
        """The estimate in words, for a budget message."""
        return (f"the {self.curves:,} curves of the plane meet at least about {self.meetings:,} times over "
                f"{name} in [{lo}, {hi}] (their order at {self.abscissae} abscissae), for about "
                f"{self.cells:,} cells or more")


def sample_abscissae(lo: Fraction, hi: Fraction, count: int) -> list[Fraction]:
    """``count`` rationals inside (lo, hi), evenly spread and offset off the simple fractions a
    problem's own roots tend to be."""
    return [lo + (hi - lo) * (Fraction(2 * i + 1, 2 * count) + Fraction(1, 9973 * count)) for i in range(count)]


def breakpoints(seq: Sequence[int]) -> int:
    """The breakpoints of the permutation of distinct ``seq``: neighbours, the two ends included
    (as -1 and len), whose ranks are not consecutive."""
    rank = {v: i for i, v in enumerate(sorted(seq))}
    framed = [-1] + [rank[v] for v in seq] + [len(seq)]
    return sum(abs(a - b) != 1 for a, b in zip(framed, framed[1:]))


def _branches(polys: Sequence[fmpq_mpoly], a: Fraction,
              check: Callable[[], None] | None = None) -> list[tuple[int, int, int]]:
    """The branches over x_1 = a, bottom to top: (factor index, root index, roots of the factor)."""
    found: list[tuple[Coordinate, tuple[int, int, int]]] = []
    for i, f in enumerate(polys):
        if check is not None:
            check()  # thousands of curves make one abscissa take seconds
        u = to_univariate(substitute_rationals(f, {0: to_fmpq(a)}), 1)
        if u.degree() <= 0:
            continue
        roots: list[Coordinate] = [r for h in univariate_factors(u) for r in real_roots(h)]
        sort_exactly(roots)
        found += [(r, (i, j, len(roots))) for j, r in enumerate(roots)]
    sort_exactly(found, key=lambda item: item[0])
    return [label for _, label in found]


def _meetings(low: list[tuple[int, int, int]], high: list[tuple[int, int, int]]) -> int:
    """Half the breakpoints of the permutation between two orders of the branches both have."""
    where = {label: i for i, label in enumerate(high)}
    return (breakpoints([where[label] for label in low if label in where]) + 1) // 2


def plane_estimate(polys: Sequence[fmpq_mpoly], lo: Fraction, hi: Fraction, abscissae: int = 5,
                   lifted: Callable[[Fraction], bool] | None = None,
                   check: Callable[[], None] | None = None, depth: int = REFINE_DEPTH,
                   limit: int | None = None) -> PlaneEstimate:
    """The lower estimate of the cells over x_1 in (lo, hi) of the decomposition of the curves
    ``polys`` (of level 2), from their branches over ``abscissae`` sample abscissae and the midpoints
    of gaps halved ``depth`` times; a gap counts only if ``lifted`` says the columns over both its
    ends are lifted. With ``limit`` the gaps stop as soon as their cells exceed it (the later
    abscissae's roots are not computed): the estimate of the gaps so far, above the limit."""
    seen: dict[Fraction, list[tuple[int, int, int]]] = {}
    least: list[int] = []

    def column(a: Fraction) -> list[tuple[int, int, int]]:
        if a not in seen:
            seen[a] = _branches(polys, a, check)
        return seen[a]

    def counted(a: Fraction) -> bool:
        return lifted is None or lifted(a)

    def abscissae_in(a: Fraction, b: Fraction, t: int, level: int, concentrated: bool) -> tuple[int, int]:
        # (meetings in (a, b), fewest roots of a column there): meetings that all fall into one half
        # of a gap are taken to share an abscissa (one column), as symmetric problems' do
        if t == 0:
            return 0, len(column(a))
        if level == 0:
            return (1 if concentrated else t), min(len(column(a)), len(column(b)))
        m = (a + b) / 2
        parts = [(a, m), (m, b)] if counted(m) else []
        found = [(x, y, _meetings(column(x), column(y))) for x, y in parts]
        busy = [(x, y, u) for x, y, u in found if u]
        if len(busy) == 1:
            x, y, u = busy[0]
            return abscissae_in(x, y, u, level - 1, True)
        if not busy:  # the midpoint is not lifted, or its branches are not matched: one column at least
            return 1, min(len(column(a)), len(column(b)))
        out = [abscissae_in(x, y, u, level - 1, False) for x, y, u in busy]
        return sum(u for u, _ in out), min(r for _, r in out)

    meetings = cells = 0
    points = sample_abscissae(lo, hi, abscissae)
    for a, b in zip(points, points[1:]):
        if not (counted(a) and counted(b)):
            continue
        here, r = abscissae_in(a, b, _meetings(column(a), column(b)), depth, False)
        least.append(r)
        meetings += here
        cells += 4 * here * r
        if limit is not None and cells > limit:
            break
    return PlaneEstimate(len(polys), len(seen), meetings, min(least, default=0), cells)


def _lifted(matrix: Matrix, pset: ProjectionSet) -> Callable[[Fraction], bool]:
    """Whether the columns over x_1 = a are lifted: the signs of the factors of level 1 at a (the
    atoms' among them) leave the matrix undecided."""
    n = len(pset.ctx.names())

    def lifted(a: Fraction) -> bool:
        point = [to_fmpq(a)] + [to_fmpq(0)] * (n - 1)
        signs = [int((v > 0) - (v < 0)) for v in (f.poly(*point) for f in pset.levels[1])]
        return matrix.truth_below(1, lambda _level, fid: signs[fid]) is None

    return lifted


def plane_guard(cell_budget: int | None, nfree: int, n: int, matrix: Matrix, box: BoxPruner | None,
                check: Callable[[], None] | None = None) -> Callable[[ProjectionSet], None] | None:
    """The check before the resultants of level 2 of a decomposition of ``n`` variables, the first
    ``nfree`` free: BudgetExceededError when the plane's estimate inside the bounding box exceeds
    CELLS_MARGIN times ``cell_budget``. None where it does not apply: no cell budget, a plane that
    is not free or is the last level (whose cells the lifting builds only where true), or no bound
    on the first variable."""
    if cell_budget is None or nfree < 2 or n < 3 or box is None:
        return None

    def guard(pset: ProjectionSet) -> None:
        name = pset.ctx.names()[0]
        if name not in box.box or len(pset.levels[2]) < 2:
            return
        lo, hi = box.box[name]
        # the level-1 factors of the atoms are all there before level 1 is projected, with their ids
        limit = CELLS_MARGIN * cell_budget
        est = plane_estimate([f.poly for f in pset.levels[2]], lo, hi, lifted=_lifted(matrix, pset), check=check,
                             limit=limit)
        if est.cells > limit:
            raise BudgetExceededError("cell_budget", cell_budget,
                                      f"cell_budget of {cell_budget} cells would be exceeded: "
                                      f"{est.text(name, lo, hi)}", "projection", est.text(name, lo, hi))

    return guard
