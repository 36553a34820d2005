r"""Piecewise Bézier curves and the linear conditions that fix their control points.

A piecewise curve is a sequence of Bézier segments on consecutive intervals
``[t_s, t_s + D_s]`` of ``[0, T]``, ``T = sum_s D_s``; segment s is a :class:`BezierCurve`
on its own duration D_s (local time ``t - t_s``). Values and derivatives at a time, and C^k
continuity at a junction, are linear equations on the named control points
(:class:`LinearCondition`); :func:`solve_conditions` solves them exactly (Gauss-Jordan over Q)
and writes the determined points in terms of the others.

>>> left, right = ["a0", "a1", "a2"], ["b0", "b1", "b2"]
>>> conds = continuity_conditions(left, 1, right, 2, 1, "junction 1")
>>> sol = solve_conditions(right + left, conds)
>>> {k: str(v) for k, v in sol.values.items() if k not in sol.free}
{'b0': 'a2', 'b1': '-2*a1 + 3*a2'}
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Iterable, Mapping, Sequence

from cad.poly import Poly

from .curve import BezierCurve, Rational, derivative_weights
from .errors import InconsistentConditionsError, InvalidCurveError

__all__ = ["LinearCondition", "LinearSolution", "PiecewiseCurve", "continuity_conditions", "derivative_condition",
           "solve_conditions"]


# ---------------------------------------------------------------------------- linear conditions
@dataclass(frozen=True)
class LinearCondition:
    """``sum_j weights[j] * x_j = value`` on named unknowns x_j; ``label`` says where the condition comes from.

    ``prefer``: unknowns this condition should determine if it still has one of them (else any).
    """

    weights: Mapping[str, Fraction]
    value: Poly
    label: str = ""
    prefer: frozenset[str] = frozenset()


def derivative_condition(names: Sequence[str], duration: Rational, order: int, t: Rational,
                         value: Poly | Rational, label: str = "") -> LinearCondition:
    """``y^(q)(t) = value`` for ``y = sum_j x_j B_{j,N}(t/D)`` on [0, D]: weights derivative_weights(N, q, t/D)/D^q."""
    D = Fraction(duration)
    if D <= 0:
        raise InvalidCurveError(f"a duration must be positive, got {D}", duration)
    if not 0 <= Fraction(t) <= D:
        raise InvalidCurveError(f"the time {t} is outside the segment [0, {D}]", t)
    w = derivative_weights(len(names) - 1, order, Fraction(t) / D)
    scale = D ** order
    v = value if isinstance(value, Poly) else Poly.const(value)
    return LinearCondition({x: c / scale for x, c in zip(names, w, strict=True) if c}, v, label)


def continuity_conditions(left: Sequence[str], left_duration: Rational, right: Sequence[str],
                          right_duration: Rational, order: int, label: str = "") -> list[LinearCondition]:
    """C^k at a junction: ``y_left^(q)(D_left) - y_right^(q)(0) = 0`` for q = 0..k (end and start differences)."""
    out = []
    for q in range(order + 1):
        a = derivative_condition(left, left_duration, q, left_duration, 0)
        b = derivative_condition(right, right_duration, q, 0, 0)
        weights = dict(a.weights)
        for x, c in b.weights.items():
            weights[x] = weights.get(x, Fraction(0)) - c
        out.append(LinearCondition({x: c for x, c in weights.items() if c}, Poly(), f"{label}, order {q}"))
    return out


@dataclass
class LinearSolution:
    """Every unknown as a polynomial in the free ones; ``residual``: conditions left on parameters only (p = 0)."""

    values: dict[str, Poly]
    free: list[str]
    residual: list[tuple[Poly, str]] = field(default_factory=list)


def solve_conditions(unknowns: Sequence[str], conditions: Iterable[LinearCondition]) -> LinearSolution:
    """Gauss-Jordan elimination over Q: each condition determines the earliest unknown (in ``unknowns``) it still has.

    Its earliest ``prefer`` unknown comes first, when it still has one. ``unknowns`` is thus the
    order of preference for being determined; the unknowns no condition determines are free. A
    condition that reduces to ``0 = c`` with a nonzero number c raises
    :class:`InconsistentConditionsError` naming it; one that reduces to ``0 = p`` with p a
    non-constant polynomial (in parameters) is returned in ``residual``.
    """
    order = {x: i for i, x in enumerate(unknowns)}
    pivots: dict[str, tuple[dict[str, Fraction], Poly]] = {}  # x_p + sum w_j x_j = rhs, no other pivot in w
    residual: list[tuple[Poly, str]] = []
    for cond in conditions:
        unknown = set(cond.weights) - set(order)
        if unknown:
            raise InvalidCurveError(f"condition {cond.label!r} uses unknowns not listed: {sorted(unknown)}",
                                    sorted(unknown))
        w = {x: Fraction(c) for x, c in cond.weights.items() if c}
        rhs = cond.value
        for p in [x for x in w if x in pivots]:  # eliminate the known pivots (their rows hold no other pivot)
            c = w.pop(p)
            pw, prhs = pivots[p]
            for x, d in pw.items():
                nw = w.get(x, Fraction(0)) - c * d
                if nw:
                    w[x] = nw
                else:
                    w.pop(x, None)
            rhs = rhs - prhs * c
        if not w:
            if rhs.is_constant() and rhs.constant_value() != 0:
                raise InconsistentConditionsError(
                    f"the condition {cond.label} contradicts the ones before it (it reduces to 0 = "
                    f"{rhs.constant_value()})", cond.label)
            if not rhs.is_zero():
                residual.append((rhs, cond.label))
            continue
        p = min([x for x in w if x in cond.prefer] or w, key=order.__getitem__)
        c = w.pop(p)
        row = ({x: d / c for x, d in w.items()}, rhs * (1 / c))
        # back-substitute the new pivot into the earlier rows, so that no row holds another pivot
        for q, (qw, qrhs) in list(pivots.items()):
            if p in qw:
                e = qw.pop(p)
                for x, d in row[0].items():
                    nw = qw.get(x, Fraction(0)) - e * d
                    if nw:
                        qw[x] = nw
                    else:
                        qw.pop(x, None)
                pivots[q] = (qw, qrhs - row[1] * e)
        pivots[p] = row
    free = [x for x in unknowns if x not in pivots]
    values: dict[str, Poly] = {}
    for x in unknowns:
        if x in pivots:
            w, rhs = pivots[x]
            values[x] = rhs - sum((d * Poly.var(y) for y, d in w.items()), Poly())
        else:
            values[x] = Poly.var(x)
    return LinearSolution(values, free, residual)


# ---------------------------------------------------------------------------- piecewise curves
class PiecewiseCurve:
    """Bézier segments on consecutive intervals ``[t_s, t_s + D_s]`` of ``[0, T]``, each on its own duration D_s.

    >>> y = PiecewiseCurve([BezierCurve([0, 1], 1), BezierCurve([1, 1, 3], 2)])
    >>> [str(y.evaluate(t)) for t in (Fraction(1, 2), 1, 2)], y.breakpoints
    (['1/2', '1', '3/2'], [Fraction(0, 1), Fraction(1, 1), Fraction(3, 1)])
    """

    __slots__ = ("segments", "starts", "horizon")

    def __init__(self, segments: Iterable[BezierCurve]):
        self.segments: tuple[BezierCurve, ...] = tuple(segments)
        if not self.segments:
            raise InvalidCurveError("a piecewise curve needs at least one segment", [])
        starts = [Fraction(0)]
        for s in self.segments:
            starts.append(starts[-1] + s.horizon)
        self.horizon: Fraction = starts.pop()
        self.starts: tuple[Fraction, ...] = tuple(starts)

    @property
    def breakpoints(self) -> list[Fraction]:
        """``[0, t_1, ..., T]``: the start of every segment and the end of the last."""
        return [*self.starts, self.horizon]

    def segments_at(self, t: Rational) -> list[int]:
        """The segments whose closed interval holds t (two at a junction)."""
        t = Fraction(t)
        if not 0 <= t <= self.horizon:
            raise InvalidCurveError(f"the time {t} is outside [0, {self.horizon}]", t)
        return [s for s, a in enumerate(self.starts) if a <= t <= a + self.segments[s].horizon]

    def evaluate(self, t: Rational, segment: int | None = None) -> Poly:
        """``y(t)`` on the given segment (default: the first one that holds t)."""
        s = self.segments_at(t)[0] if segment is None else segment
        return self.segments[s].evaluate(Fraction(t) - self.starts[s])

    def derivative(self, order: int = 1) -> PiecewiseCurve:
        """The q-th time derivative, segment by segment."""
        return PiecewiseCurve(s.derivative(order) for s in self.segments)

    def restrict(self, lo: Rational, hi: Rational) -> BezierCurve:
        """The curve on ``[lo, hi]`` (inside one segment) as a Bézier curve on [0, hi - lo], by de Casteljau splits."""
        lo, hi = Fraction(lo), Fraction(hi)
        if not lo < hi:
            raise InvalidCurveError(f"an interval [{lo}, {hi}] must have lo < hi", (lo, hi))
        inside = [s for s in self.segments_at(lo) if self.starts[s] + self.segments[s].horizon >= hi]
        if not inside:
            raise InvalidCurveError(f"[{lo}, {hi}] is not inside one segment", (lo, hi))
        s = inside[-1]
        curve = self.segments[s]
        a, b = lo - self.starts[s], hi - self.starts[s]
        if b < curve.horizon:
            curve = curve.subdivide(b)[0]
        if a > 0:
            curve = curve.subdivide(a)[1]
        return curve

    def pieces(self, breakpoints: Sequence[Rational]) -> list[BezierCurve]:
        """The curve on each interval between consecutive ``breakpoints`` (which include every junction)."""
        pts = [Fraction(b) for b in breakpoints]
        return [self.restrict(a, b) for a, b in zip(pts, pts[1:], strict=False)]

    def __repr__(self) -> str:
        return f"PiecewiseCurve({list(self.segments)!r})"


def common_breakpoints(curves: Iterable[PiecewiseCurve | BezierCurve]) -> list[Fraction]:
    """The union of the breakpoints of curves on the same horizon, sorted: the pieces a signal of them has."""
    out: set[Fraction] = set()
    horizons = set()
    for c in curves:
        pc = c if isinstance(c, PiecewiseCurve) else PiecewiseCurve([c])
        out |= set(pc.breakpoints)
        horizons.add(pc.horizon)
    if len(horizons) > 1:
        raise InvalidCurveError(f"curves on different horizons {sorted(horizons)}", sorted(horizons))
    return sorted(out)


__all__ += ["common_breakpoints"]
