r"""Bézier curves on a time horizon [0, T] with exact, possibly symbolic, control points.

A curve of degree N is ``f(t) = sum_j c_j B_{j,N}(t/T)`` with the Bernstein polynomials
``B_{j,N}(tau) = binom(N, j) (1 - tau)^(N-j) tau^j``.  Control points are
:class:`cad.poly.Poly` (rational numbers are the constant case), so states and inputs of a
flat system come out as polynomials in the flat-output control points.

The module-level functions work on bare control-point sequences on the unit interval; the
:class:`BezierCurve` methods add the time scaling of the horizon T.

>>> a1 = Poly.var("a1")
>>> y = BezierCurve([0, a1, 1], horizon=2)
>>> [str(c) for c in y.derivative().control_points]
['a1', '-a1 + 1']
>>> str(y.evaluate(1))
'1/2*a1 + 1/4'
"""

from __future__ import annotations

from fractions import Fraction
from math import comb, factorial
from typing import Iterable, Mapping, Sequence, Union

from cad.poly import Poly

from .errors import IncompatibleCurvesError, InvalidCurveError, NotNumericError

Scalar = Union[Poly, Fraction, int]
Rational = Union[Fraction, int]

__all__ = [
    "BezierCurve",
    "bernstein",
    "de_casteljau",
    "de_casteljau_split",
    "elevate_degree",
    "derivative_points",
    "product_points",
    "bernstein_to_monomial",
    "monomial_to_bernstein",
    "evaluate_on_curves",
    "end_condition_points",
    "derivative_weights",
]


def _poly(c: object) -> Poly:
    if isinstance(c, Poly):
        return c
    if isinstance(c, bool) or not isinstance(c, (int, Fraction)):
        raise InvalidCurveError(
            f"a control point must be a Poly, an int or a Fraction, not {type(c).__name__}", c)
    return Poly.const(c)


def _rational(x: object, what: str) -> Fraction:
    # floats are refused: every decision of this layer is exact
    if isinstance(x, bool) or not isinstance(x, (int, Fraction)):
        raise InvalidCurveError(f"{what} must be an int or a Fraction, not {type(x).__name__}", x)
    return Fraction(x)


def _count(x: object, what: str) -> int:
    if isinstance(x, bool) or not isinstance(x, int) or x < 0:
        raise InvalidCurveError(f"{what} must be a non-negative integer, got {x!r}", x)
    return x


def _points(points: Iterable[object]) -> list[Poly]:
    out = [_poly(c) for c in points]
    if not out:
        raise InvalidCurveError("a Bézier curve needs at least one control point", [])
    return out


# ---------------------------------------------------------------------------- unit-interval core
def bernstein(j: int, n: int, tau: Rational) -> Fraction:
    """The Bernstein polynomial ``B_{j,n}(tau) = binom(n, j) (1-tau)^(n-j) tau^j`` (0 outside 0..n).

    >>> bernstein(1, 2, Fraction(1, 2))
    Fraction(1, 2)
    """
    if j < 0 or j > n:
        return Fraction(0)
    t = Fraction(tau)
    return comb(n, j) * (1 - t) ** (n - j) * t ** j


def de_casteljau(points: Sequence[Scalar], tau: Rational) -> Poly:
    """Value ``sum_j c_j B_{j,N}(tau)`` by the de Casteljau recursion ``c_j <- (1-tau) c_j + tau c_{j+1}``.

    >>> str(de_casteljau([0, 1, 0], Fraction(1, 2)))
    '1/2'
    """
    t = _rational(tau, "tau")
    row = _points(points)
    s = 1 - t
    while len(row) > 1:
        row = [s * row[j] + t * row[j + 1] for j in range(len(row) - 1)]
    return row[0]


def de_casteljau_split(points: Sequence[Scalar], tau: Rational) -> tuple[list[Poly], list[Poly]]:
    """Control points of the pieces on [0, tau] and [tau, 1] (the two edges of the de Casteljau triangle).

    >>> [[str(c) for c in piece] for piece in de_casteljau_split([0, 1, 0], Fraction(1, 2))]
    [['0', '1/2', '1/2'], ['1/2', '1/2', '0']]
    """
    t = _rational(tau, "tau")
    row = _points(points)
    s = 1 - t
    left = [row[0]]
    right = [row[-1]]
    while len(row) > 1:
        row = [s * row[j] + t * row[j + 1] for j in range(len(row) - 1)]
        left.append(row[0])
        right.append(row[-1])
    return left, right[::-1]


def elevate_degree(points: Sequence[Scalar], r: int) -> list[Poly]:
    """Degree elevation by r: ``b_j = sum_i binom(n,i) binom(r,j-i) / binom(n+r,j) g_i``.

    >>> [str(c) for c in elevate_degree([0, 1], 1)]
    ['0', '1/2', '1']
    """
    g = _points(points)
    _count(r, "the elevation r")
    if r == 0:
        return g
    n = len(g) - 1
    out = []
    for j in range(n + r + 1):
        total = Poly()
        for i in range(max(0, j - r), min(n, j) + 1):
            total = total + Fraction(comb(n, i) * comb(r, j - i), comb(n + r, j)) * g[i]
        out.append(total)
    return out


def derivative_points(points: Sequence[Scalar], horizon: Rational = 1, order: int = 1) -> list[Poly]:
    """Control points of the q-th time derivative: ``c_j^(q) = (N-q+1)/T (c_{j+1}^(q-1) - c_j^(q-1))``.

    Beyond the degree the derivative is the zero curve of degree 0.

    >>> [str(c) for c in derivative_points([0, 0, 1], 2, 2)]
    ['1/2']
    """
    c = _points(points)
    T = _positive_horizon(horizon)
    _count(order, "the derivative order")
    n = len(c) - 1
    if order > n:
        return [Poly()]
    for q in range(1, order + 1):
        k = Fraction(n - q + 1) / T
        c = [k * (c[j + 1] - c[j]) for j in range(len(c) - 1)]
    return c


def derivative_weights(degree: int, order: int, tau: Rational) -> list[Fraction]:
    """Weights w with ``y^(q)(tau) = sum_j w_j c_j`` on [0, 1]: ``y^(q) = N!/(N-q)! sum_i Delta^q c_i B_{i,N-q}``.

    On [0, D] the q-th time derivative is these weights divided by D^q. At tau = 0 only c_0..c_q
    count, at tau = 1 only c_{N-q}..c_N (the q-th forward difference of the first or last q+1 points).

    >>> [str(w) for w in derivative_weights(3, 1, 0)], [str(w) for w in derivative_weights(3, 2, 1)]
    (['-3', '3', '0', '0'], ['0', '6', '-12', '6'])
    """
    n, q = _count(degree, "the degree"), _count(order, "the derivative order")
    t = _rational(tau, "tau")
    w = [Fraction(0)] * (n + 1)
    if q > n:
        return w
    scale = Fraction(factorial(n), factorial(n - q))
    for i in range(n - q + 1):
        b = bernstein(i, n - q, t)
        if b:
            for k in range(q + 1):
                w[i + k] += scale * (-1) ** (q - k) * comb(q, k) * b
    return w


def end_condition_points(degree: int, horizon: Scalar, initial: Sequence[Scalar], final: Sequence[Scalar]
                         ) -> list[Poly | None]:
    """The control points of a degree-N curve on [0, T] fixed by y^(i)(0) = initial[i] and
    y^(i)(T) = final[i], None where a point stays free.

    y^(i)(0) = (derivative_weights(N, i, 0) . c) / T^i involves c_0..c_i only, and y^(i)(T) involves
    c_{N-i}..c_N only: solved for c_i and c_{N-i} in turn (T may be symbolic: the points are then
    polynomials in it).

    >>> [str(c) for c in end_condition_points(4, 2, [0, 1], [3])]
    ['0', '1/2', 'None', 'None', '3']
    """
    n, T = degree, horizon
    p, q = len(initial), len(final)
    if p + q > n + 1:
        raise InvalidCurveError(f"{p} initial and {q} final conditions fix {p + q} control points, but a "
                                f"curve of degree {n} has only {n + 1}", n)
    cps: list[Poly | None] = [None] * (n + 1)
    for side, values in ((0, initial), (1, final)):
        for i, v in enumerate(values):
            w = derivative_weights(n, i, side)
            pivot = i if side == 0 else n - i  # the one point of this row not fixed by the rows before it
            known = [j for j in range(n + 1) if w[j] and j != pivot]
            rest = sum((w[j] * cps[j] for j in known), Poly())  # type: ignore[operator]
            cps[pivot] = (_poly(v) * _poly(T) ** i - rest) * Fraction(1, w[pivot])
    return cps


def product_points(f: Sequence[Scalar], g: Sequence[Scalar]) -> list[Poly]:
    """Control points of the product: ``sum_i binom(m,i) binom(n,j-i) / binom(m+n,j) f_i g_{j-i}``.

    >>> [str(c) for c in product_points([0, 1], [0, 1])]
    ['0', '0', '1']
    """
    a, b = _points(f), _points(g)
    m, n = len(a) - 1, len(b) - 1
    out = []
    for j in range(m + n + 1):
        total = Poly()
        for i in range(max(0, j - n), min(m, j) + 1):
            total = total + Fraction(comb(m, i) * comb(n, j - i), comb(m + n, j)) * (a[i] * b[j - i])
        out.append(total)
    return out


def bernstein_to_monomial(points: Sequence[Scalar]) -> list[Poly]:
    """Power-basis coefficients in tau: ``b_k = binom(N,k) sum_i (-1)^(k-i) binom(k,i) c_i``.

    >>> [str(c) for c in bernstein_to_monomial([0, 1, 0])]
    ['0', '2', '-2']
    """
    c = _points(points)
    n = len(c) - 1
    out = []
    for k in range(n + 1):
        total = Poly()
        for i in range(k + 1):
            total = total + (-1) ** (k - i) * comb(k, i) * c[i]
        out.append(comb(n, k) * total)
    return out


def monomial_to_bernstein(coefficients: Sequence[Scalar], degree: int | None = None) -> list[Poly]:
    """Bernstein control points of ``sum_k b_k tau^k``: ``c_j = sum_{k<=j} binom(j,k)/binom(N,k) b_k``.

    >>> [str(c) for c in monomial_to_bernstein([0, 2, -2])]
    ['0', '1', '0']
    """
    b = _points(coefficients)
    while len(b) > 1 and b[-1].is_zero():
        b.pop()
    n = len(b) - 1 if degree is None else _count(degree, "the degree")
    if n < len(b) - 1:
        raise InvalidCurveError(f"a polynomial of degree {len(b) - 1} has no Bézier form of degree {n}", degree)
    b = b + [Poly()] * (n + 1 - len(b))
    return [_sum_scaled((Fraction(comb(j, k), comb(n, k)), b[k]) for k in range(j + 1)) for j in range(n + 1)]


def _sum_scaled(items: Iterable[tuple[Fraction, Poly]]) -> Poly:
    """``sum_i a_i p_i`` for rational a_i."""
    total = Poly()
    for a, p in items:
        if a:
            total = total + a * p
    return total


def _positive_horizon(horizon: object) -> Fraction:
    T = _rational(horizon, "the horizon T")
    if T <= 0:
        raise InvalidCurveError(f"the horizon T must be positive, got {T}", horizon)
    return T


# ---------------------------------------------------------------------------- curves in time
class BezierCurve:
    """``f(t) = sum_{j=0}^N c_j B_{j,N}(t/T)`` for t in [0, T], with polynomial control points c_j."""

    __slots__ = ("control_points", "horizon", "_hash")

    def __init__(self, control_points: Iterable[Scalar], horizon: Rational = 1):
        self.control_points: tuple[Poly, ...] = tuple(_points(control_points))
        self.horizon: Fraction = _positive_horizon(horizon)
        self._hash: int | None = None

    # -- construction -------------------------------------------------------
    @classmethod
    def constant(cls, value: Scalar, horizon: Rational = 1) -> BezierCurve:
        """The constant curve ``f(t) = value`` (degree 0)."""
        return cls([value], horizon)

    @classmethod
    def from_monomial(cls, coefficients: Sequence[Scalar], horizon: Rational = 1,
                      degree: int | None = None) -> BezierCurve:
        """The curve ``sum_k a_k t^k`` on [0, T] (coefficients in the time t, not in t/T).

        >>> [str(c) for c in BezierCurve.from_monomial([0, 1], horizon=2).control_points]
        ['0', '2']
        """
        T = _positive_horizon(horizon)
        scaled = [_poly(a) * T ** k for k, a in enumerate(coefficients)]
        return cls(monomial_to_bernstein(scaled, degree), T)

    # -- queries ------------------------------------------------------------
    @property
    def degree(self) -> int:
        return len(self.control_points) - 1

    def variables(self) -> set[str]:
        """Names occurring in the control points."""
        out: set[str] = set()
        for c in self.control_points:
            out |= c.variables()
        return out

    def is_numeric(self) -> bool:
        return all(c.is_constant() for c in self.control_points)

    def numeric_control_points(self) -> list[Fraction]:
        """The control points as rationals (raises NotNumericError if one is symbolic)."""
        if not self.is_numeric():
            raise NotNumericError(f"the curve has symbolic control points in {sorted(self.variables())}",
                                  sorted(self.variables()))
        return [c.constant_value() for c in self.control_points]

    def _same_horizon(self, other: BezierCurve) -> None:
        if other.horizon != self.horizon:
            raise IncompatibleCurvesError(
                f"curves on horizons {self.horizon} and {other.horizon} cannot be combined",
                (self.horizon, other.horizon))

    # -- evaluation ---------------------------------------------------------
    def evaluate(self, t: Rational) -> Poly:
        """``f(t)`` for a time t (de Casteljau at tau = t/T)."""
        return de_casteljau(self.control_points, _rational(t, "the time t") / self.horizon)

    __call__ = evaluate

    def substitute(self, values: Mapping[str, Scalar]) -> BezierCurve:
        """The curve with the given variables of the control points replaced."""
        return BezierCurve([c.substitute(values) for c in self.control_points], self.horizon)

    # -- calculus -----------------------------------------------------------
    def derivative(self, order: int = 1) -> BezierCurve:
        """The q-th time derivative, of degree N - q: ``c_j^(q) = (N-q+1)/T (c_{j+1}^(q-1) - c_j^(q-1))``."""
        return BezierCurve(derivative_points(self.control_points, self.horizon, order), self.horizon)

    def integral(self, initial: Scalar = 0) -> BezierCurve:
        """``F(t) = initial + int_0^t f``, of degree N + 1: ``C_0 = initial, C_{j+1} = C_j + T/(N+1) c_j``.

        >>> [str(c) for c in BezierCurve([1], horizon=3).integral().control_points]
        ['0', '3']
        """
        step = self.horizon / (self.degree + 1)
        out = [_poly(initial)]
        for c in self.control_points:
            out.append(out[-1] + step * c)
        return BezierCurve(out, self.horizon)

    def definite_integral(self) -> Poly:
        """``int_0^T f = T/(N+1) sum_j c_j``."""
        return self.horizon / (self.degree + 1) * sum(self.control_points, Poly())

    # -- degree -------------------------------------------------------------
    def elevate_degree(self, r: int) -> BezierCurve:
        """The same curve written with degree N + r (the augmented control polygon)."""
        return BezierCurve(elevate_degree(self.control_points, r), self.horizon)

    def elevate_to(self, degree: int) -> BezierCurve:
        """The same curve written with the given degree (at least the current one)."""
        if degree < self.degree:
            raise InvalidCurveError(f"cannot lower the degree {self.degree} to {degree} by elevation", degree)
        return self.elevate_degree(degree - self.degree)

    # -- arithmetic ---------------------------------------------------------
    def _combine(self, other: BezierCurve, sign: int) -> BezierCurve:
        self._same_horizon(other)
        n = max(self.degree, other.degree)
        a = self.elevate_to(n).control_points
        b = other.elevate_to(n).control_points
        return BezierCurve([x + sign * y for x, y in zip(a, b, strict=True)], self.horizon)

    def __add__(self, other: object) -> BezierCurve:
        if isinstance(other, BezierCurve):
            return self._combine(other, 1)
        if isinstance(other, (Poly, int, Fraction)) and not isinstance(other, bool):
            # partition of unity: a constant shifts every control point
            return BezierCurve([c + other for c in self.control_points], self.horizon)
        return NotImplemented

    __radd__ = __add__

    def __neg__(self) -> BezierCurve:
        return BezierCurve([-c for c in self.control_points], self.horizon)

    def __sub__(self, other: object) -> BezierCurve:
        if isinstance(other, BezierCurve):
            return self._combine(other, -1)
        if isinstance(other, (Poly, int, Fraction)) and not isinstance(other, bool):
            return BezierCurve([c - other for c in self.control_points], self.horizon)
        return NotImplemented

    def __rsub__(self, other: object) -> BezierCurve:
        if isinstance(other, (Poly, int, Fraction)) and not isinstance(other, bool):
            return BezierCurve([other - c for c in self.control_points], self.horizon)
        return NotImplemented

    def __mul__(self, other: object) -> BezierCurve:
        if isinstance(other, BezierCurve):
            self._same_horizon(other)
            return BezierCurve(product_points(self.control_points, other.control_points), self.horizon)
        if isinstance(other, (Poly, int, Fraction)) and not isinstance(other, bool):
            return BezierCurve([c * other for c in self.control_points], self.horizon)
        return NotImplemented

    __rmul__ = __mul__

    def __truediv__(self, other: object) -> BezierCurve:
        if isinstance(other, (int, Fraction)) and not isinstance(other, bool):
            if other == 0:
                raise ZeroDivisionError("division of a curve by zero")
            return BezierCurve([c / other for c in self.control_points], self.horizon)
        return NotImplemented

    def __pow__(self, k: int) -> BezierCurve:
        """``f^k`` by repeated squaring with the product formula (degree k N)."""
        _count(k, "the exponent")
        result = BezierCurve([1], self.horizon)
        base = self
        while k:
            if k & 1:
                result = result * base
            k >>= 1
            if k:
                base = base * base
        return result

    # -- subdivision and bases ----------------------------------------------
    def subdivide(self, t: Rational) -> tuple[BezierCurve, BezierCurve]:
        """Split at the time t in (0, T): the pieces on [0, t] and on [t, T], the latter re-timed to [0, T - t]."""
        s = _rational(t, "the split time t")
        if not 0 < s < self.horizon:
            raise InvalidCurveError(f"the split time must lie strictly inside (0, {self.horizon}), got {s}", t)
        left, right = de_casteljau_split(self.control_points, s / self.horizon)
        return BezierCurve(left, s), BezierCurve(right, self.horizon - s)

    def to_monomial(self) -> list[Poly]:
        """Coefficients a_k of ``f(t) = sum_k a_k t^k`` in the time t (a_k = b_k / T^k)."""
        b = bernstein_to_monomial(self.control_points)
        return [bk / self.horizon ** k for k, bk in enumerate(b)]

    def to_poly(self, variable: str = "t") -> Poly:
        """``f`` as a polynomial in the time variable (its control points' variables kept)."""
        tv = Poly.var(variable)
        if variable in self.variables():
            raise InvalidCurveError(f"the time variable {variable!r} already occurs in the control points", variable)
        return sum((a * tv ** k for k, a in enumerate(self.to_monomial())), Poly())

    # -- comparison and printing --------------------------------------------
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, BezierCurve):
            return NotImplemented
        return self.horizon == other.horizon and self.control_points == other.control_points

    def __hash__(self) -> int:
        if self._hash is None:
            self._hash = hash((self.horizon, self.control_points))
        return self._hash

    def __repr__(self) -> str:
        pts = ", ".join(repr(str(c)) for c in self.control_points)
        return f"BezierCurve([{pts}], horizon={self.horizon})"


def evaluate_on_curves(p: Poly, curves: Mapping[str, BezierCurve], horizon: Rational | None = None) -> BezierCurve:
    """The curve ``t -> p(curves(t))``: the named variables become curves, the others stay in the control points.

    >>> y = BezierCurve([0, 1])
    >>> [str(c) for c in evaluate_on_curves(Poly.var("y") ** 2 + Poly.var("k"), {"y": y}).control_points]
    ['k', 'k', 'k + 1']
    """
    horizons = {c.horizon for c in curves.values()}
    if horizon is not None:
        horizons.add(_positive_horizon(horizon))
    if len(horizons) > 1:
        raise IncompatibleCurvesError(f"curves on different horizons {sorted(horizons)}", sorted(horizons))
    T = horizons.pop() if horizons else Fraction(1)
    powers: dict[tuple[str, int], BezierCurve] = {}

    def power(name: str, e: int) -> BezierCurve:
        key = (name, e)
        if key not in powers:
            powers[key] = curves[name] ** e
        return powers[key]

    pieces: list[BezierCurve] = []
    for mono, coeff in p:
        scalar = Poly.const(coeff)
        curve = BezierCurve([1], T)
        for v, e in mono:
            if v in curves:
                curve = curve * power(v, e)
            else:
                scalar = scalar * Poly.var(v) ** e
        pieces.append(curve * scalar)
    if not pieces:
        return BezierCurve([0], T)
    n = max(c.degree for c in pieces)
    total = [Poly()] * (n + 1)
    for c in pieces:
        total = [a + b for a, b in zip(total, c.elevate_to(n).control_points, strict=True)]
    return BezierCurve(total, T)
