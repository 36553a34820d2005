"""Variable orders for the CAD: Brown's heuristic, and the smallest projection among candidate orders.

``sotd`` (Dolzmann, Seidl, Sturm 2004): the sum of the total degrees of all projection factors
predicts the cost of the lifting better than the degrees of the input. For at most
``MAX_PERMUTED`` free variables (after the parameters, which stay first) every order is projected,
the quantified variables staying innermost in their block order, and the smallest sotd wins. The
variables of a quantifier block commute, so each block of at most ``MAX_PERMUTED`` is then ordered
the same way (innermost block first, the chosen free order fixed). Brown's order is projected first; each later
candidate gets at most ``SLACK`` times the time the best one so far needed (at least
``MIN_CANDIDATE_SECONDS``), so a bad order costs little.

Parameters lead the order, so that an answer can be instantiated by restriction, unless that order's
plane is out of reach (:func:`trailing_parameters`): a symbolic bound u < Umax of a quantifier-free
conjunction is one-sided in Umax, so with Umax last its level needs no resultant between bounds (the
extreme stacks of cad.onesided) and the rest projects as if Umax were a number, while with Umax first
every pair of bounds meets in the projection (the degree-4 vehicle's plane: 1,655,290 resultants, against
171 with Umax last).
"""

from __future__ import annotations

import time
from itertools import permutations
from typing import Any, Callable, Sequence

from .errors import BudgetExceededError
from .estimate import plane_guard
from .evaluation import Matrix
from .flintbridge import make_context
from .formula import And, Formula, Rel, atoms, to_text
from .onesided import OneSidedBounds, free_extremes, keeps_pairs
from .projection import BoxPruner, ProjectionSet, project

MAX_PERMUTED = 3
# the leading parameters' plane is too costly above this many resultants, and the 4-dimensional
# lifting over it more so: the degree-3 vehicle with its torque bound and speed limit symbolic needs
# 33,930 (its decomposition ran past 300 s; 10 with both last: 0.16 s), the degree-4 one with the torque
# bound symbolic 1,655,290 (171 with it last: 2.3 s); the chapter's degree-3 one with the torque bound
# symbolic needs 406 (10 with it last) and stays first, for instantiation by restriction
TRAIL_PAIRS = 5_000
# the trailing order must need this many times fewer, or the parameters stay first
TRAIL_GAIN = 10
# seconds each probe of trailing_parameters may project before its plane (levels n .. 3)
TRAIL_PROBE_SECONDS = 2.0
SLACK = 3.0
MIN_CANDIDATE_SECONDS = 0.5
OVER_CELLS = "predicted over the cell budget"  # an order's plane estimate (cad.estimate) is too crowded


def brown_order(formula: Formula, names: Sequence[str]) -> list[str]:
    """Brown's heuristic: project first the variable of lowest degree, then lowest total degree
    of its terms, then fewest terms containing it; the CAD order is the reverse."""
    rels: list[Rel] = atoms(formula)

    def key(v: str) -> tuple[int, int, int]:
        deg = max((r.poly.degree(v) for r in rels), default=0)
        tdeg = 0
        nterms = 0
        for r in rels:
            for mono, _ in r.poly:
                if any(x == v for x, _ in mono):
                    nterms += 1
                    tdeg = max(tdeg, sum(e for _, e in mono))
        return (deg, tdeg, nterms)

    projected_first = sorted(names, key=lambda v: (key(v), v))
    return projected_first[::-1]


def block_orders(formula: Formula, blocks: Sequence[tuple[str, Sequence[str]]]) -> list[tuple[str, list[str]]]:
    """Each quantifier block in Brown's order (the variables of one block commute: exists x exists y
    is exists y exists x), so the order the formula happens to list them in does not decide the cost."""
    return [(kind, brown_order(formula, vs) if len(vs) > 1 else list(vs)) for kind, vs in blocks]


def _probe(matrix: Formula, order: Sequence[str], innermost: str | None
           ) -> tuple[ProjectionSet, dict, BoxPruner | None, Callable[[int, Any, Any], bool] | None]:
    """What a probe projects, as the decomposition would: the atoms' projection set in ``order`` (and
    their factor ids), the bounding box's pruner, and the pair filter that leaves out the one-sided
    bounds' same-side pairs (under ``innermost`` exists, and on the free trailing levels of a conjunction,
    whose stacks are extreme stacks)."""
    ctx = make_context(list(order))
    pset, atom_data = ProjectionSet.of_atoms(matrix, ctx, len(order))
    box = BoxPruner.of(matrix, {})
    pairs: Callable[[int, Any, Any], bool] | None = None
    if innermost == "exists":
        pairs = OneSidedBounds.of(matrix, ctx, box).keeps
    elif innermost is None and isinstance(matrix, And):
        pairs = keeps_pairs(free_extremes(matrix, ctx, box, [f.poly for f in pset.levels[len(order)]]))
    return pset, atom_data, box, pairs


class _OverBound(Exception):
    """A candidate's projection grew past the best sotd so far."""


def projection_sotd(matrix: Formula, order: Sequence[str], deadline: float | None,
                    operator: str = "mccallum", above: int | None = None, innermost: str | None = None,
                    cells: int | None = None, nfree: int = 0) -> int | None:
    """The sum of total degrees of the (box-pruned) projection set in this order, under ``operator``
    (McCallum's by default: the smaller and cheaper one on most inputs, and the default's choice);
    None as soon as the levels already final exceed ``above``. ``innermost`` is the kind of the
    last variable's quantifier (None when it is free): under ``exists``, and for a free last
    variable, the one-sided bounds' same-side pairs are left out, as in the decomposition. With the
    cell budget ``cells`` and ``nfree`` free variables the plane is estimated as in the
    decomposition (cad.estimate), and BudgetExceededError says it is too crowded."""
    pset, atom_data, box, pairs = _probe(matrix, order, innermost)

    def check() -> None:
        if deadline is not None and time.monotonic() > deadline:
            raise BudgetExceededError("time_budget", 0.0, "order candidate over its share of the time")

    def level_done(info: dict) -> None:
        # called as level k starts, once it is pruned: levels k..n are final, so their sum is a
        # lower bound of the whole
        k = info["level"]
        if above is not None and sum(int(f.poly.total_degree()) for level in pset.levels[k:] for f in level) > above:
            raise _OverBound

    plane = plane_guard(cells, nfree, len(order), Matrix(matrix, atom_data), box, check)
    try:
        project(pset, deadline, progress=level_done, check=check, needless=box, operator=operator, pair_filter=pairs,
                before_plane=plane)
    except _OverBound:
        return None
    return None if above is not None and pset.sotd() > above else pset.sotd()


class ProjectionMemo:
    """Candidate orders already projected, per formula: the rounds of one elimination (Brown's derivative
    augmentation) project the same matrix again, and replaying the first round's outcomes makes them choose
    the same orders at no cost (a candidate cut by time in one round could finish in another, and a changed
    order would keep the later round from inheriting the earlier one's truth). The winner of one choice is
    also the reference of the next (the free order's, then each quantifier block's)."""

    def __init__(self) -> None:
        self._seen: dict[tuple[str, tuple[str, ...], str | None], tuple[int | str, float]] = {}
        self._crowded: dict[tuple[str, tuple[str, ...], str | None, int], BudgetExceededError] = {}

    def get(self, text: str, order: Sequence[str], innermost: str | None) -> tuple[int | str, float] | None:
        """(sotd or the reason it has none, seconds it took) of this order, if projected before."""
        return self._seen.get((text, tuple(order), innermost))

    def put(self, text: str, order: Sequence[str], innermost: str | None, outcome: tuple[int | str, float]) -> None:
        self._seen[(text, tuple(order), innermost)] = outcome

    def crowd(self, text: str, order: Sequence[str], innermost: str | None, nfree: int,
              error: BudgetExceededError) -> None:
        """McCallum's plane of this order, ``nfree`` of its variables free, was estimated over the cell budget."""
        self._crowded[(text, tuple(order), innermost, nfree)] = error

    def crowded(self, text: str, order: Sequence[str], innermost: str | None, nfree: int) -> BudgetExceededError | None:
        """The error of crowd, if this order's plane was found over the cell budget."""
        return self._crowded.get((text, tuple(order), innermost, nfree))


def smallest_projection(matrix: Formula, orders: Sequence[Sequence[str]], labels: Sequence[str],
                        deadline: float | None, innermost: str | None = None, memo: ProjectionMemo | None = None,
                        cells: int | None = None, nfree: int = 0) -> tuple[int | None, dict[str, Any]]:
    """(index of the order whose projection has the smallest sotd, sotd or reason per label tried).

    ``orders[0]`` is the reference (Brown's), projected within ``deadline`` only: None when the budget
    runs out on it, or when every order's plane is too crowded for the cell budget ``cells`` (with
    ``nfree`` free variables, see projection_sotd). Each later order stops at the best sum so far and
    at ``SLACK`` times the best one's time."""
    text = to_text(matrix) if memo is not None else ""
    best: tuple[int, int] | None = None  # (sotd, index)
    best_seconds = 0.0
    crowded_seconds: float | None = None  # the first order over the cell budget took this long to say so
    tried: dict[str, Any] = {}
    for i, (order, label) in enumerate(zip(orders, labels, strict=True)):
        seen = memo.get(text, order, innermost) if memo is not None else None
        if seen is not None and best is None and not isinstance(seen[0], int) and seen[0] != OVER_CELLS:
            seen = None  # a reference without a sum (cut elsewhere) is projected within this choice's budget
        if seen is None:
            start = time.monotonic()
            # after orders over the cell budget only, the next gets a share of the time they needed: one
            # whose projection takes far longer would not leave the decomposition its time either
            scale = best_seconds if best is not None else crowded_seconds
            cap = None if scale is None else start + max(MIN_CANDIDATE_SECONDS, SLACK * scale)
            if deadline is not None:
                cap = deadline if cap is None else min(cap, deadline)
            outcome: int | str
            try:
                score = projection_sotd(matrix, list(order), cap, above=None if best is None else best[0],
                                        innermost=innermost, cells=cells, nfree=nfree)
            except BudgetExceededError as e:
                predicted = "predicted " if e.forecast else ""
                if e.limit == "cell_budget":
                    outcome = OVER_CELLS  # another order's plane may be less crowded
                    if memo is not None:
                        memo.crowd(text, order, innermost, nfree, e)
                elif best is None and crowded_seconds is None:
                    # the budget ran out on the reference order: keep it, the CAD reports the budget
                    return None, {**tried, label: f"{predicted}over the time budget"}
                else:
                    outcome = f"{predicted}over its time share"
            else:
                outcome = score if score is not None else f"above {best[0] if best else '?'} (stopped early)"
            seen = (outcome, time.monotonic() - start)
            if memo is not None:
                memo.put(text, order, innermost, seen)
        outcome, seconds = seen
        tried[label] = outcome
        if outcome == OVER_CELLS and crowded_seconds is None:
            crowded_seconds = seconds
        if isinstance(outcome, int) and (best is None or outcome < best[0]):
            best, best_seconds = (outcome, i), seconds
    return (None if best is None else best[1]), tried


def sotd_order(matrix: Formula, params: Sequence[str], brown: Sequence[str], bound: Sequence[str],
               deadline: float | None, innermost: str | None = None, memo: ProjectionMemo | None = None,
               cells: int | None = None) -> tuple[list[str], str, dict[str, Any]]:
    """(order of the free non-parameter variables, heuristic name, sotd per candidate tried);
    ``innermost`` is the kind of the last quantifier block (None without one), ``cells`` the cell
    budget."""
    if len(brown) > MAX_PERMUTED:
        return list(brown), "brown", {}
    candidates = [list(brown)] + [list(p) for p in permutations(brown) if list(p) != list(brown)]
    best, tried = smallest_projection(matrix, [list(params) + c + list(bound) for c in candidates],
                                      [",".join(c) for c in candidates], deadline, innermost, memo,
                                      cells, len(params) + len(brown))
    if best is None:
        return list(brown), "brown", tried
    return candidates[best], ("sotd" if best else "brown (smallest sotd)"), tried


def block_sotd_orders(matrix: Formula, free_order: Sequence[str], blocks: Sequence[tuple[str, Sequence[str]]],
                      deadline: float | None, memo: ProjectionMemo | None = None, cells: int | None = None
                      ) -> tuple[list[tuple[str, list[str]]], dict[str, Any]]:
    """The quantifier blocks, each of 2 to ``MAX_PERMUTED`` variables in the order (of its block, the
    free order and the other blocks fixed) whose projection has the smallest sotd, innermost block first;
    and the sotd per block order tried. The given blocks' orders (Brown's) are the reference; ``cells``
    is the cell budget."""
    out = [(kind, list(vs)) for kind, vs in blocks]
    tried: dict[str, Any] = {}
    innermost = out[-1][0] if out else None
    for b in reversed(range(len(out))):
        kind, vs = out[b]
        if not 1 < len(vs) <= MAX_PERMUTED:
            continue
        candidates = [vs] + [list(p) for p in permutations(vs) if list(p) != vs]
        before = [v for _, ws in out[:b] for v in ws]
        after = [v for _, ws in out[b + 1:] for v in ws]
        best, here = smallest_projection(matrix, [list(free_order) + before + c + after for c in candidates],
                                         [",".join(c) for c in candidates], deadline, innermost, memo,
                                         cells, len(free_order))
        tried.update(here)
        if best is None:  # out of time, or every order over the cell budget: the remaining blocks keep Brown's order
            break
        out[b] = (kind, candidates[best])
    return out, tried


class _PlaneReached(Exception):
    """The probe's projection reached its plane: levels 2 .. n are final."""

    def __init__(self, factors: int):
        super().__init__(factors)
        self.factors = factors


def plane_pairs(matrix: Formula, order: Sequence[str], seconds: float) -> int | None:
    """The resultants of the plane (level 2) of the projection in ``order`` (McCallum's, box-pruned,
    one-sided pairs of the free trailing levels left out as in the decomposition): the pairs of its
    factors, counted as its projection starts (or those of a level above it with more than TRAIL_PAIRS).
    None when the levels above it take more than ``seconds``."""
    pset, _, box, pairs = _probe(matrix, order, None)
    deadline = time.monotonic() + seconds

    def check() -> None:
        if time.monotonic() > deadline:
            raise BudgetExceededError("time_budget", seconds, "plane probe over its time")

    def reached(ps: ProjectionSet) -> None:
        raise _PlaneReached(len(ps.levels[2]))

    def level(info: dict) -> None:
        # a level above the plane with as many pairs is out of reach as well (counted, not timed, so
        # that the outcome does not depend on the machine's speed)
        n = len(pset.levels[info["level"]])
        if n * (n - 1) // 2 > TRAIL_PAIRS:
            raise _PlaneReached(n)

    try:
        project(pset, deadline, progress=level, check=check, needless=box, operator="mccallum", pair_filter=pairs,
                before_plane=reached)
    except _PlaneReached as e:
        return e.factors * (e.factors - 1) // 2
    except BudgetExceededError:
        return None
    return 0  # fewer than two levels: no plane


def trailing_parameters(matrix: Formula, params: Sequence[str], rest: Sequence[str], deadline: float | None
                        ) -> tuple[list[str], dict[str, Any]] | None:
    """The parameters in the order in which they follow ``rest`` (the other free variables, in their
    order), when the quantifier-free ``matrix`` with them leading needs more than TRAIL_PAIRS resultants
    for its plane and a trailing order TRAIL_GAIN times fewer; with the plane's resultants per order
    probed. None: the parameters lead."""
    if not params or not rest or not isinstance(matrix, And):
        return None
    # the cap is the budget's only where the budget is shorter: a probe cut by time counts as out of reach,
    # the one case where the choice depends on the machine's speed
    seconds = TRAIL_PROBE_SECONDS if deadline is None else min(TRAIL_PROBE_SECONDS,
                                                               max(0.0, deadline - time.monotonic()))
    lead = plane_pairs(matrix, [*params, *rest], seconds)
    probed: dict[str, Any] = {",".join([*params, *rest]): "over its time" if lead is None else lead}
    if lead is not None and lead <= TRAIL_PAIRS:
        return None
    tails = [list(p) for p in permutations(params)] if len(params) <= MAX_PERMUTED else [list(params)]
    best: tuple[int, list[str]] | None = None
    for tail in tails:
        n = plane_pairs(matrix, [*rest, *tail], seconds)
        probed[",".join([*rest, *tail])] = "over its time" if n is None else n
        if n is not None and (best is None or n < best[0]):
            best = (n, tail)
    if best is None or (lead is not None and best[0] * TRAIL_GAIN > lead):
        return None
    return best[1], probed


__all__ = ["OVER_CELLS", "TRAIL_GAIN", "TRAIL_PAIRS", "block_orders", "block_sotd_orders", "brown_order",
           "plane_pairs", "projection_sotd", "smallest_projection", "sotd_order", "trailing_parameters",
           "ProjectionMemo", "MAX_PERMUTED"]
