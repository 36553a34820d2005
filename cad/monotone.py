"""Leading variables in which the set is monotone: decompose only where the set can change.

Let the leading free variable p occur only in relations ``a*p + g op 0`` of the top-level
conjunction (a a nonzero constant, op one of < <= > >=), all bounding p on the same side, and let
every quantifier be existential. Then the set is monotone in p: with direction d = +1 (every such
relation holds for all large p) the slice over p only grows as p grows. Write Q for the p-free
conjuncts and A(c) for the p-relations at p = c.

- If ``exists: Q and not A(H)`` is false (a decided sentence), every p-relation holds at p = H,
  and so for all d*p >= d*H, wherever Q does: there the slice is the set of ``exists: Q``, the
  same for every such p.
- If ``exists: Q and A(L)`` is false, the slice is empty for every d*p <= d*L.

The set is then the decomposition of the set with p strictly between L and H (whose level-1
projection factors without a root in that interval are dropped, see
:meth:`cad.projection.ProjectionSet.drop_rootless`) together with the cylinder over d*p >= d*H of
the decomposition of ``exists: Q``. The cuts come from an exponential search and a bisection on
dyadic rationals, each step one sentence decided by the engine, so they are exact; how close they
come to the true critical values changes only the number of cells. This is the structure the
reference chapter's symbolic bounds have (a torque bound Umax above every coefficient).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Callable

from .errors import BudgetExceededError
from .formula import NEGATED, And, Formula, Quantified, Rel, conj, disj, free_variables
from .poly import Poly

# Bisection stops once the bracket is this fraction of the cut's size (and at most MAX_STEPS
# bisection steps): a tighter cut only removes the critical values between it and the truth. The
# search for a bracket doubles its step at most SEARCH_STEPS times (cuts beyond 2^20 are not sought).
RELATIVE_WIDTH = Fraction(1, 1024)
MAX_STEPS = 40
SEARCH_STEPS = 20
SIMPLE_DENOMINATOR = 4
# The fewest sentences still to come for cuts worth having (a bracket and a few halvings): once their mean
# cost so far, times this, exceeds the time left to the cuts, the search stops, and no sentence may take
# more than this fraction of that time (the degree-4 vehicle with a symbolic torque bound spent its 30 s
# share on five sentences without a bracket, where the degree-3 one's take 30 ms each)
MIN_SENTENCES = 10


@dataclass(frozen=True)
class MonotoneSplit:
    """The p-free conjuncts and the p-relations of a set monotone in ``var`` (direction +1: it
    grows with ``var``; -1: it grows as ``var`` decreases), under existential ``blocks``."""

    var: str
    direction: int
    rest: tuple[Formula, ...]
    bounds: tuple[Rel, ...]
    blocks: tuple[tuple[str, tuple[str, ...]], ...]

    @staticmethod
    def of(matrix: Formula, blocks: list[tuple[str, list[str]]], var: str) -> MonotoneSplit | None:
        """The split of ``blocks: matrix`` in ``var``, or None when the set is not of that shape
        (or ``var`` bounds it in fewer than two relations, where there is little to gain)."""
        if any(kind != "exists" for kind, _ in blocks):
            return None
        args = matrix.args if isinstance(matrix, And) else (matrix,)
        rest: list[Formula] = []
        bounds: list[Rel] = []
        directions = set()
        for a in args:
            if var not in free_variables(a):  # the matrix is quantifier-free: its variables are free
                rest.append(a)
                continue
            if not isinstance(a, Rel) or a.op not in ("<", "<=", ">", ">=") or a.poly.degree(var) != 1:
                return None
            coeff = a.poly.coefficients(var)[1]
            if not coeff.is_constant():
                return None
            c = coeff.constant_value()
            directions.add((1 if c > 0 else -1) * (1 if a.op in (">", ">=") else -1))
            bounds.append(a)
        if len(bounds) < 2 or len(directions) != 1:
            return None
        return MonotoneSplit(var, directions.pop(), tuple(rest), tuple(bounds),
                             tuple((k, tuple(vs)) for k, vs in blocks))

    def others(self) -> list[str]:
        """Every variable but ``var`` (free or bound): the sentences quantify them all."""
        names: set[str] = set()
        for f in (*self.rest, *self.bounds):
            names |= free_variables(f)
        for _, vs in self.blocks:
            names |= set(vs)
        return sorted(names - {self.var})

    def at(self, c: Fraction) -> list[Rel]:
        """The p-relations at p = c."""
        return [Rel(r.poly.substitute({self.var: c}), r.op) for r in self.bounds]

    def violated_at(self, c: Fraction) -> Formula:
        """The sentence 'a point of Q violates a p-relation at p = c' (false: the slice is Q from c on)."""
        bad = disj([Rel(r.poly, NEGATED[r.op]) for r in self.at(c)])
        return _closed(self.others(), conj([*self.rest, bad]))

    def nonempty_at(self, c: Fraction) -> Formula:
        """The sentence 'the slice at p = c is not empty'."""
        return _closed(self.others(), conj([*self.rest, *self.at(c)]))

    def rest_formula(self) -> Formula:
        """``exists: Q``, the slice beyond the upper cut."""
        f = conj(list(self.rest))
        for kind, vs in reversed(self.blocks):
            f = Quantified(kind, vs, f)
        return f

    def between(self, lo: Fraction | None, hi: Fraction) -> Formula:
        """The set with p strictly between the cuts (``lo`` None: no lower cut)."""
        p = Poly.var(self.var)
        cuts = [Rel(p - hi, "<")] if self.direction > 0 else [Rel(p - hi, ">")]
        if lo is not None:
            cuts.append(Rel(p - lo, ">") if self.direction > 0 else Rel(p - lo, "<"))
        f = conj([*self.rest, *self.bounds, *cuts])
        for kind, vs in reversed(self.blocks):
            f = Quantified(kind, vs, f)
        return f

    def cuts(self, decide: Callable[[Formula, float | None], bool], deadline: float | None,
             clock: Callable[[], float] = time.monotonic, stopped: list[str] | None = None
             ) -> tuple[Fraction | None, Fraction] | None:
        """(L, H): the slice is empty for d*p <= d*L (L None: no such cut was found) and equal to
        Q's for d*p >= d*H; None when no H was found (Q unbounded in the p-relations, or the sentences
        ran out of time before one, or their pace said they would: MIN_SENTENCES). Out of time while
        bisecting, a bracket is as valid, only wider. ``decide(sentence, deadline)`` is the engine's
        truth; ``clock`` the time the deadline is on; ``stopped`` receives the reason of each search
        (H's, L's) that time ended before it had a bracket."""
        d = self.direction
        started = clock()
        asked = 0

        def paced(sentence: Formula) -> bool:
            nonlocal asked
            if deadline is None:
                return decide(sentence, None)
            now = clock()
            if asked and (now - started) / asked * MIN_SENTENCES > deadline - now:
                raise BudgetExceededError(
                    "time_budget", deadline - started, phase="the cuts of a monotone parameter",
                    forecast=f"{MIN_SENTENCES} more sentences at {(now - started) / asked:.2f} s each "
                             f"would take longer than the {max(0.0, deadline - now):.1f} s left to the cuts")
            # nor may one sentence take more than its share of those still to come (they grow with the
            # slice: 0.2 s, 2.8 s three times, then over 20 s, on that vehicle)
            truth = decide(sentence, now + (deadline - now) / MIN_SENTENCES)
            asked += 1
            return truth

        def constant(c: Fraction) -> bool:
            return not paced(self.violated_at(d * c))

        def empty(c: Fraction) -> bool:
            return not paced(self.nonempty_at(d * c))

        try:
            high = _threshold(constant)
        except BudgetExceededError as e:
            if stopped is not None:
                stopped.append(f"upper cut: {e}")
            return None
        if high is None:
            return None
        try:
            # the slice is empty below some c iff it is empty at a point under the upper cut
            low = _threshold(lambda c: not empty(c), start=high[1])
        except BudgetExceededError as e:
            if stopped is not None:
                stopped.append(f"lower cut: {e}")
            low = None  # no lower cut found in time: the decomposition starts at the upper cut's side
        lower = None if low is None else d * low[0]
        return lower, d * high[1]


def cylinder_beyond(var: str, cut: Fraction, direction: int, rest_cells: list[dict], merge: bool) -> list[dict]:
    """The cells over d*var >= d*cut whose slices are ``rest_cells`` (cells of the other variables):
    one closed half-line each when merged, else the section at the cut and the open half-line."""
    poly = Poly.var(var) * cut.denominator - cut.numerator
    root: dict[str, Any] = {"poly": str(poly), "index": 1, "approx": float(cut)}
    beyond = math.floor(cut) + 1 if direction > 0 else math.ceil(cut) - 1
    side: list[tuple[dict[str, Any], Fraction, int]]
    if merge:
        side = [({"var": var, "lower": root, "upper": None, "lower_closed": True, "upper_closed": False}
                 if direction > 0 else
                 {"var": var, "lower": None, "upper": root, "lower_closed": False, "upper_closed": True},
                 cut, 1)]
    else:
        section = ({"var": var, "equals": root}, cut, 0)
        open_side = ({"var": var, "lower": root, "upper": None, "lower_closed": False, "upper_closed": False}
                     if direction > 0 else
                     {"var": var, "lower": None, "upper": root, "lower_closed": False, "upper_closed": False},
                     Fraction(beyond), 1)
        side = [section, open_side] if direction > 0 else [open_side, section]
    out = []
    for condition, sample, dim in side:
        entry = {"var": var, "exact": str(sample), "approx": float(sample)}
        for c in rest_cells:
            out.append({"dimension": dim + c["dimension"], "conditions": [condition, *c["conditions"]],
                        "sample": [entry, *c["sample"]]})
    return out


def formula_beyond(var: str, cut: Fraction, direction: int, between: str | None, rest: str | None) -> str | None:
    """The text of (between) or (d*var >= d*cut and rest); None when either formula is unknown."""
    if between is None or rest is None:
        return None
    from .formula import to_text

    edge = to_text(Rel(Poly.var(var) * cut.denominator - cut.numerator, ">=" if direction > 0 else "<="))
    parts = [] if between == "false" else [between]
    if rest == "true":
        parts.append(edge)
    elif rest != "false":
        parts.append(f"{edge} and ({rest})")
    if not parts:
        return "false"
    return parts[0] if len(parts) == 1 else " or ".join(f"({x})" for x in parts)


def _threshold(pred: Callable[[Fraction], bool], start: Fraction = Fraction(0)
               ) -> tuple[Fraction, Fraction] | None:
    """(a, b) with pred(a) false and pred(b) true, b - a small, for pred monotone (false below some
    point, true above it); None when pred is true or false everywhere searched (2^SEARCH_STEPS away).
    BudgetExceededError from pred while bisecting ends it with the bracket so far; before a bracket
    is found it propagates."""
    step = Fraction(1)
    if pred(start):
        b, a = start, start - step
        while pred(a):
            step *= 2
            b, a = a, start - step
            if step > 2 ** SEARCH_STEPS:
                return None
    else:
        a, b = start, start + step
        while not pred(b):
            step *= 2
            a, b = b, start + step
            if step > 2 ** SEARCH_STEPS:
                return None
    try:
        for _ in range(MAX_STEPS):
            width = RELATIVE_WIDTH * max(Fraction(1), abs(a), abs(b))
            if b - a <= width:
                break
            m = (a + b) / 2
            if pred(m):
                b = m
                # critical values are often simple numbers (the box's ends): when a midpoint of small
                # denominator holds, one sentence just below it may close the bracket at once
                width = RELATIVE_WIDTH * max(Fraction(1), abs(b))  # within the loop's own stopping width
                if m.denominator <= SIMPLE_DENOMINATOR and b - width > a and not pred(b - width):
                    return b - width, b
            else:
                a = m
    except BudgetExceededError:
        pass  # out of time while bisecting: the bracket so far is as valid, only wider
    return a, b


def _closed(names: list[str], body: Formula) -> Formula:
    return Quantified("exists", tuple(names), body) if names else body


def deadline_for_cuts(deadline: float | None) -> float | None:
    """The cuts may spend a fifth of what is left (at most 30 s): they only save work."""
    now = time.monotonic()
    share = 30.0 if deadline is None else min(30.0, max(0.0, (deadline - now) / 5))
    return now + share


__all__ = ["MonotoneSplit", "cylinder_beyond", "deadline_for_cuts", "formula_beyond"]
