"""Real algebraic numbers, exact real root isolation and arithmetic in number fields Q(theta).

A real algebraic number is (irreducible integer polynomial h, isolating rational interval);
numbers of degree one are plain ``Fraction``. Signs are decided by ball arithmetic (arb)
with refinement of the isolating intervals; a ball that still contains zero never decides
anything: the exact zero test is done in Q(theta) = Q[t]/(m(t)), where elements are reduced
polynomials and zero means the zero polynomial.

>>> from flint import fmpz_poly
>>> [str(r) for r in real_roots(fmpz_poly([-2, 0, 1]))]
['root(x^2 - 2, 1)', 'root(x^2 - 2, 2)']
"""

from __future__ import annotations

from fractions import Fraction
from functools import cmp_to_key, lru_cache, reduce
from math import gcd, isqrt
from typing import Any, Callable, Iterator, Sequence, Union

from flint import arb, arb_poly, fmpq, fmpq_mat, fmpq_mpoly_ctx, fmpq_poly, fmpz_poly

from .approx import float_label
from .errors import CannotDecideError
from .flintbridge import arb_of_interval, arb_sign, ball_interval, fraction, to_fmpq, working_precision
from .rationals import fraction_text

Coordinate = Union[Fraction, "RealAlgebraic"]


# ---------------------------------------------------------------------------- isolation
def _sign_at(h: fmpz_poly, x: Fraction) -> int:
    v = h(to_fmpq(x))
    return (v > 0) - (v < 0)


@lru_cache(maxsize=20000)
def _isolate_irreducible(coeffs: tuple[int, ...]) -> tuple[tuple[Fraction, Fraction], ...]:
    """Disjoint rational isolating intervals of the real roots of an irreducible h, ascending."""
    if len(coeffs) == 2:
        r = Fraction(-coeffs[0], coeffs[1])
        return ((r, r),)
    if len(coeffs) == 3:
        return _isolate_quadratic(*coeffs)
    return _isolate_by_balls(coeffs)


def _isolate_by_balls(coeffs: tuple[int, ...]) -> tuple[tuple[Fraction, Fraction], ...]:
    """Disjoint isolating intervals of the real roots of an irreducible h of degree >= 2, ascending,
    from flint's certified complex root balls."""
    h = fmpz_poly(list(coeffs))
    roots: list = h.complex_roots()  # [(acb ball, multiplicity)]
    out: list[tuple[Fraction, Fraction]] = []
    for z, _mult in roots:
        if not z.imag.is_zero():
            continue
        lo, hi = ball_interval(z.real)
        # arb certifies one root per ball; the sign change makes the interval check exact
        if _sign_at(h, lo) * _sign_at(h, hi) >= 0:
            lo, hi = _fallback_widen(h, lo, hi)
        out.append((lo, hi))
    out.sort()
    for (a1, b1), (a2, b2) in zip(out, out[1:]):
        if b1 >= a2:
            raise CannotDecideError(f"isolating intervals of {h} overlap")
    return tuple(out)


QUADRATIC_BITS = 128  # isolating intervals of quadratic roots are narrower than 2^-128 |root|, as arb's


def _isolate_quadratic(c: int, b: int, a: int) -> tuple[tuple[Fraction, Fraction], ...]:
    """Isolating intervals of the real roots (-b -+ sqrt(D)) / 2a of an irreducible a x^2 + b x + c,
    D = b^2 - 4ac, from the integer square root s of D 4^p: s < sqrt(D) 2^p < s + 1 (D is no square).

    The width 1 / (|2a| 2^p) is below 2^-QUADRATIC_BITS |x| for both roots x: p adds the bits by which
    |x| >= |c| / (|c| + max(|a|, |b|)) can fall below 1 (c != 0 for an irreducible quadratic)."""
    D = b * b - 4 * a * c
    if D < 0:
        return ()
    p = QUADRATIC_BITS + max(0, max(abs(a).bit_length(), abs(b).bit_length()) + 2 - abs(c).bit_length())
    s = isqrt(D << (2 * p))
    if s * s == D << (2 * p):  # a square: reducible, not for this kernel
        return _isolate_by_balls((c, b, a))
    den = 2 * a << p
    mid = -b << p
    # sqrt(D) 2^p lies strictly between s and s + 1, and s >= 2^p > 0 separates the two roots
    lows = (Fraction(mid - s - 1, den), Fraction(mid - s, den))
    highs = (Fraction(mid + s, den), Fraction(mid + s + 1, den))
    if a < 0:
        lows, highs = (highs[1], highs[0]), (lows[1], lows[0])
    return (lows, highs)


def _fallback_widen(h: fmpz_poly, lo: Fraction, hi: Fraction) -> tuple[Fraction, Fraction]:
    # only reached if an endpoint hit the root exactly (impossible for degree >= 2) or rounding
    w = hi - lo or Fraction(1, 2**40)
    for _ in range(60):
        lo -= w
        hi += w
        if _sign_at(h, lo) * _sign_at(h, hi) < 0:
            return lo, hi
        w *= 2
    raise CannotDecideError(f"could not isolate a real root of {h}")


def real_roots(h: fmpz_poly) -> list[Coordinate]:
    """The real roots of an irreducible integer polynomial, ascending, as exact numbers."""
    return real_roots_of(tuple(int(c) for c in h.coeffs()))


def real_roots_of(coeffs: tuple[int, ...]) -> list[Coordinate]:
    """real_roots of the irreducible primitive polynomial sum c_i x^i (c_n > 0), from its coefficients."""
    if len(coeffs) == 2:
        return [Fraction(-coeffs[0], coeffs[1])]
    ivs = _isolate_irreducible(coeffs)
    return [RealAlgebraic(coeffs, i + 1, lo, hi) for i, (lo, hi) in enumerate(ivs)]


def low_degree_real_roots(coeffs: Sequence[int]) -> list[tuple[Coordinate, int]]:
    """The distinct real roots of c_0 + c_1 x (+ c_2 x^2), c_n != 0, each with its multiplicity: rational
    where the discriminant is a square, else those of the irreducible quadratic."""
    if len(coeffs) == 2:
        return [(Fraction(-coeffs[0], coeffs[1]), 1)]
    c, b, a = coeffs
    D = b * b - 4 * a * c
    if D < 0:
        return []
    s = isqrt(D)
    if s * s == D:
        if D == 0:
            return [(Fraction(-b, 2 * a), 2)]
        return [(Fraction(-b - s, 2 * a), 1), (Fraction(-b + s, 2 * a), 1)]
    g = gcd(gcd(a, b), c)
    if a < 0:
        g = -g
    return [(r, 1) for r in real_roots_of((c // g, b // g, a // g))]


# ---------------------------------------------------------------------------- numbers
class RealAlgebraic:
    """The ``index``-th real root of the irreducible polynomial with integer ``coeffs``."""

    __slots__ = ("coeffs", "index", "lo", "hi", "_poly", "_ball")

    def __init__(self, coeffs: tuple[int, ...], index: int, lo: Fraction, hi: Fraction):
        self.coeffs = coeffs
        self.index = index
        self.lo = lo
        self.hi = hi
        self._poly: fmpz_poly | None = None
        self._ball: arb | None = None

    @property
    def poly(self) -> fmpz_poly:
        if self._poly is None:
            self._poly = fmpz_poly(list(self.coeffs))
        return self._poly

    @property
    def degree(self) -> int:
        return len(self.coeffs) - 1

    def key(self) -> tuple:
        return (self.coeffs, self.index)

    def refine(self, times: int = 1) -> None:
        """Halve the isolating interval ``times`` times."""
        h = self.poly
        self._ball = None
        lo, hi = to_fmpq(self.lo), to_fmpq(self.hi)
        vlo = h(lo)
        slo = (vlo > 0) - (vlo < 0)
        half = fmpq(1, 2)
        for _ in range(times):
            mid = (lo + hi) * half
            v = h(mid)
            s = (v > 0) - (v < 0)
            if s == 0:  # cannot happen for irreducible degree >= 2
                lo = hi = mid
                break
            if s == slo:
                lo = mid
            else:
                hi = mid
        self.lo, self.hi = fraction(lo), fraction(hi)

    def refine_to(self, width: Fraction) -> None:
        while self.hi - self.lo > width:
            self.refine(4)

    def refine_to_bits(self, bits: int) -> None:
        """Refine until hi - lo <= 2^-bits (1 + |lo|)."""
        while True:
            a, b, c, d = self.lo.numerator, self.lo.denominator, self.hi.numerator, self.hi.denominator
            # (c/d - a/b) 2^bits <= 1 + |a|/b, on integers (b, d > 0)
            if (c * b - a * d) << bits <= d * (b + abs(a)):
                return
            self.refine(4)

    def ball(self) -> arb:
        if self._ball is None:
            self._ball = arb_of_interval(self.lo, self.hi)
        return self._ball

    def __float__(self) -> float:
        self.refine_to(Fraction(1, 2**60) * max(Fraction(1), abs(self.lo)))
        return float_label((self.lo + self.hi) / 2)

    def __str__(self) -> str:
        return f"root({poly_text(self.coeffs)}, {self.index})"

    __repr__ = __str__

    def approx(self) -> float:
        """The float nearest to the number (+-inf beyond the float range), from a bisected copy of the interval.

        Unlike ``float()`` it leaves the interval as it is, and does not depend on it: once both
        ends round to the same float, so does the number between them (an irrational number is
        never a rounding boundary, so the bisection ends).
        """
        h = self.poly
        lo, hi = to_fmpq(self.lo), to_fmpq(self.hi)
        v = h(lo)
        slo = (v > 0) - (v < 0)
        half = fmpq(1, 2)
        while float_label(fraction(lo)) != float_label(fraction(hi)):
            mid = (lo + hi) * half
            v = h(mid)
            if (v > 0) - (v < 0) == slo:
                lo = mid
            else:
                hi = mid
        return float_label(fraction(lo))

    # Exact order with other real algebraic numbers and with rationals (int or Fraction); a float
    # is refused (NotImplemented), so that no float decides an order.
    def __lt__(self, other: object) -> bool:
        o = _exact(other)
        return NotImplemented if o is None else compare(self, o) < 0

    def __le__(self, other: object) -> bool:
        o = _exact(other)
        return NotImplemented if o is None else compare(self, o) <= 0

    def __gt__(self, other: object) -> bool:
        o = _exact(other)
        return NotImplemented if o is None else compare(self, o) > 0

    def __ge__(self, other: object) -> bool:
        o = _exact(other)
        return NotImplemented if o is None else compare(self, o) >= 0

    def __eq__(self, other: object) -> bool:
        if isinstance(other, RealAlgebraic):
            # coefficients are primitive with a positive leading one: the key names the number
            return self.key() == other.key()
        if isinstance(other, (int, Fraction)):
            return False  # an irreducible polynomial of degree >= 2 has no rational root
        return NotImplemented

    def __hash__(self) -> int:
        return hash(self.key())


def _exact(x: object) -> Coordinate | None:
    if isinstance(x, (Fraction, RealAlgebraic)):
        return x
    if isinstance(x, int):
        return Fraction(x)
    return None


def poly_text(coeffs: Sequence[int], var: str = "x") -> str:
    """Integer polynomial as text in the formula language."""
    from .poly import Poly

    p = Poly()
    for i, c in enumerate(coeffs):
        if c:
            p = p + Poly({((var, i),) if i else (): Fraction(c)})
    return str(p)


def coord_text(c: Coordinate) -> str:
    if isinstance(c, Fraction):
        return fraction_text(c)
    return str(c)


def _below(x: Fraction, y: Fraction) -> bool:
    """x < y on numerators and denominators (positive): Fraction's own comparison is several times slower."""
    return x.numerator * y.denominator < y.numerator * x.denominator


def compare(a: Coordinate, b: Coordinate) -> int:
    """Exact comparison of two real algebraic numbers: -1, 0 or 1."""
    if isinstance(a, Fraction) and isinstance(b, Fraction):
        return (a > b) - (a < b)
    if isinstance(a, RealAlgebraic) and isinstance(b, RealAlgebraic):
        if a.key() == b.key():
            return 0
        while True:  # distinct numbers: the intervals separate eventually
            if _below(a.hi, b.lo):
                return -1
            if _below(b.hi, a.lo):
                return 1
            a.refine(4)
            b.refine(4)
    if isinstance(a, Fraction):
        return -compare(b, a)
    assert isinstance(a, RealAlgebraic) and isinstance(b, Fraction)
    while True:  # a is irrational, so a != b
        if _below(a.hi, b):
            return -1
        if _below(b, a.lo):
            return 1
        a.refine(4)


def sort_exactly(values: list[Any], key: Callable[[Any], Coordinate] | None = None) -> None:
    """Sort real algebraic numbers ascending, in place (or items by the number ``key`` gives): by the
    lower ends of their isolating intervals when that order separates them (each interval strictly
    below the next), else by exact comparison."""
    numbers = values if key is None else [key(v) for v in values]
    ends = [(c.lo, c.hi) if isinstance(c, RealAlgebraic) else (c, c) for c in numbers]
    # floor(lower end * 2^SORT_BITS), an integer key: it orders the lower ends except among equal keys,
    # whose misorder the separation test below catches (integer products, no Fraction comparisons)
    floors = [(lo.numerator << SORT_BITS) // lo.denominator for lo, _hi in ends]
    order = sorted(range(len(values)), key=floors.__getitem__)
    for i, j in zip(order, order[1:]):
        h, lo = ends[i][1], ends[j][0]
        if not h.numerator * lo.denominator < lo.numerator * h.denominator:
            of = key if key is not None else (lambda c: c)
            values.sort(key=cmp_to_key(lambda x, y: compare(of(x), of(y))))
            return
    values[:] = [values[i] for i in order]


SORT_BITS = 64


def simplest_between(lo: Fraction | None, hi: Fraction | None) -> Fraction:
    """The simplest rational strictly between lo and hi (None is unbounded)."""
    # on numerators and denominators (positive): a stack's samples are thousands of these, and Fraction's
    # comparisons were a tenth of the lifting on x_axis_ellipse
    if lo is None:
        if hi is None:
            return Fraction(0)
        hn, hd = hi.numerator, hi.denominator
        if hn > 0:
            return Fraction(0)
        f = hn // hd
        return Fraction(f - 1 if f * hd == hn else f)  # the largest integer below hi
    ln, ld = lo.numerator, lo.denominator
    if hi is None:
        return Fraction(0) if ln < 0 else Fraction(ln // ld + 1)
    hn, hd = hi.numerator, hi.denominator
    if ln < 0 < hn:
        return Fraction(0)
    if hn <= 0:
        return -_stern_brocot(-hn, hd, -ln, ld)
    return _stern_brocot(ln, ld, hn, hd)


def _stern_brocot(p: int, q: int, r: int, s: int) -> Fraction:
    """The simplest fraction in the open interval (p/q, r/s), 0 <= p/q < r/s, q and s > 0.

    The common prefix of the continued fractions of the ends, then the least next term that stays
    inside (the Stern-Brocot descent), on integers: (p/q, r/s), s = 0 meaning infinity.
    """
    terms = []
    while True:
        fl = p // q
        if s == 0 or (fl + 1) * s < r:
            terms.append(fl + 1)
            break
        terms.append(fl)
        # x in (p/q, r/s) with floor fl: x = fl + 1/y, y in (s/(r - fl s), q/(p - fl q))
        p, q, r, s = s, r - fl * s, q, p - fl * q
    num, den = terms[-1], 1
    for t in reversed(terms[:-1]):
        num, den = t * num + den, num
    return Fraction(num, den)


def between(a: Coordinate | None, b: Coordinate | None) -> Fraction:
    """A simple rational strictly between real algebraic numbers a < b (None unbounded)."""
    while True:
        lo = None if a is None else (a if isinstance(a, Fraction) else a.hi)
        hi = None if b is None else (b if isinstance(b, Fraction) else b.lo)
        if lo is None or hi is None or lo.numerator * hi.denominator < hi.numerator * lo.denominator:
            return simplest_between(lo, hi)
        if isinstance(a, RealAlgebraic):
            a.refine(4)
        if isinstance(b, RealAlgebraic):
            b.refine(4)


# ---------------------------------------------------------------------------- number fields
# a guard against a runaway loop, far above any precision a sign has needed (about 2^13 bits)
MAX_SIGN_BITS = 2**22


def growing_precision(refine: Callable[[int], None], bits: int = 64, least: int = 16) -> Iterator[int]:
    """Working precisions for a ball computation that must end: ``bits``, then ``least`` bits more
    (``refine(k)`` halving the exact inputs' intervals k = least/2 times in between), then a quarter
    more each round, up to MAX_SIGN_BITS; the caller raises once it is exhausted.

    Most certificates need a few more bits than the first try; one needing thousands takes tens of rounds.
    """
    while bits <= MAX_SIGN_BITS:
        yield bits
        step = max(least, bits // 4)
        refine(step // 2)
        bits += step


def certified_sign(ball: Callable[[], arb], refine: Callable[[int], None], what: Callable[[], str]) -> int:
    """The sign of a quantity known to be nonzero, from balls ``ball()`` at growing precision, the
    exact inputs' intervals refined between rounds (so the loop ends)."""
    for bits in growing_precision(refine):
        with working_precision(bits):
            s = arb_sign(ball())
        if s is not None:
            return s
    raise CannotDecideError(f"{what()} not certified with {MAX_SIGN_BITS} bits")


class NumberField:
    """Q(theta) = Q[t]/(m(t)) with theta a real root of the irreducible m; elements are fmpq_poly."""

    def __init__(self, theta: RealAlgebraic):
        self.theta = theta
        self.m = fmpq_poly([fmpq(c) for c in theta.coeffs])
        self.degree = theta.degree

    def reduce(self, a: fmpq_poly) -> fmpq_poly:
        return a % self.m if a.degree() >= self.degree else a

    def mul(self, a: fmpq_poly, b: fmpq_poly) -> fmpq_poly:
        return (a * b) % self.m

    def inv(self, a: fmpq_poly) -> fmpq_poly:
        if a.is_zero():
            raise ZeroDivisionError("inverse of zero in a number field")
        g, s, _ = a.xgcd(self.m)  # s*a + t*m = g, g a non-zero constant since m irreducible
        return s / g.coeffs()[0] if g.degree() == 0 else (s * (1 / g)) % self.m

    def sign(self, a: fmpq_poly) -> int:
        """Exact sign of a(theta).

        Reduced modulo the irreducible m, a is zero or has no zero at theta, so balls of growing
        precision (theta's interval refined with them) certify the sign of a nonzero value in
        finitely many rounds, however large its coefficients and their cancellation.
        """
        a = self.reduce(a)
        if a.is_zero():
            return 0
        if a.degree() <= 0:
            c = a.coeffs()[0]
            return (c > 0) - (c < 0)
        return certified_sign(lambda: eval_fmpq_poly_arb(a, self.theta.ball()), self.theta.refine,
                              lambda: f"sign of {a} at {self.theta}")

    def ball(self, a: fmpq_poly) -> arb:
        return eval_fmpq_poly_arb(a, self.theta.ball())


def eval_fmpq_poly_arb(p: fmpq_poly, x: arb) -> arb:
    """Ball enclosure of p(x): the integer numerator evaluated in arb, divided by the denominator."""
    return arb_poly(p.numer())(x) / p.denom()


KPoly = list  # univariate polynomial over a number field: list of fmpq_poly, ascending degree


def kpoly_trim(p: KPoly) -> KPoly:
    while p and p[-1].is_zero():
        p.pop()
    return p


def kpoly_divmod_rem(K: NumberField, a: KPoly, b: KPoly) -> KPoly:
    """Remainder of a by b in K[x]."""
    a = [c for c in a]
    b = kpoly_trim(list(b))
    inv_lc = K.inv(b[-1])
    db = len(b) - 1
    kpoly_trim(a)
    while len(a) - 1 >= db and a:
        q = K.mul(a[-1], inv_lc)
        shift = len(a) - 1 - db
        for i, c in enumerate(b):
            a[i + shift] = K.reduce(a[i + shift] - K.mul(q, c))
        a[-1] = fmpq_poly(0)
        kpoly_trim(a)
    return a


def kpoly_gcd(K: NumberField, a: KPoly, b: KPoly) -> KPoly:
    """Monic gcd in K[x]."""
    a = kpoly_trim(list(a))
    b = kpoly_trim(list(b))
    while b:
        a, b = b, kpoly_divmod_rem(K, a, b)
    if not a:
        return a
    inv = K.inv(a[-1])
    return [K.mul(c, inv) for c in a]


def kpoly_derivative(K: NumberField, a: KPoly) -> KPoly:
    return kpoly_trim([K.reduce(a[i] * i) for i in range(1, len(a))])


def kpoly_eval_rational(K: NumberField, a: KPoly, x: Fraction) -> fmpq_poly:
    acc = fmpq_poly(0)
    xq = to_fmpq(x)
    for c in reversed(a):
        acc = K.reduce(acc * xq + c)
    return acc


def kpoly_ball(K: NumberField, a: KPoly, x: arb) -> arb:
    acc = arb(0)
    th = K.theta.ball()
    for c in reversed(a):
        acc = acc * x + eval_fmpq_poly_arb(c, th)
    return acc


def kpoly_real_root_count(K: NumberField, a: KPoly) -> int:
    """Number of distinct real roots of a in K[x] (Sturm's theorem at -inf and +inf)."""
    seq = kpoly_sturm_sequence(K, a)

    def variations(at_plus: bool) -> int:
        signs = []
        for p in seq:
            if not p:
                continue
            s = K.sign(p[-1])
            if not at_plus and (len(p) - 1) % 2:
                s = -s
            if s:
                signs.append(s)
        return sum(1 for s, t in zip(signs, signs[1:]) if s != t)

    return variations(False) - variations(True)


def kpoly_sturm_sequence(K: NumberField, a: KPoly) -> list[KPoly]:
    """A Sturm sequence of a in K[x] without inverses in K.

    Each remainder is replaced by a pseudo-remainder scaled by an even power of the divisor's
    leading coefficient, a positive factor, so sign variations (Sturm's theorem, counting
    distinct roots even when a is not square-free) are unchanged.
    """
    seq = [kpoly_trim(list(a))]
    seq.append(kpoly_derivative(K, seq[0]))
    while seq[-1] and len(seq[-1]) > 1:
        r = kpoly_positive_prem(K, seq[-2], seq[-1])
        if not r:
            break
        seq.append([K.reduce(-c) for c in r])
    return seq


def kpoly_positive_prem(K: NumberField, num: KPoly, den: KPoly) -> KPoly:
    """c * (num mod den) with c an even power of lc(den), so c > 0; no inverse in K is needed."""
    r = [c for c in num]
    lc = den[-1]
    steps = 0
    while r and len(r) >= len(den):
        lead = r[-1]
        shift = len(r) - len(den)
        r = [K.mul(lc, c) for c in r]
        for i, d in enumerate(den):
            r[i + shift] = K.reduce(r[i + shift] - K.mul(lead, d))
        r[-1] = fmpq_poly(0)
        kpoly_trim(r)
        steps += 1
    if steps % 2:
        r = [K.mul(lc, c) for c in r]
    return _primitive_over_q(r)


def _primitive_over_q(r: KPoly) -> KPoly:
    """r times the positive rational that makes all its rational coefficients coprime integers.

    A positive factor changes neither roots nor signs; it stops the coefficient growth of
    repeated pseudo-remainders.
    """
    from math import lcm

    den = 1
    num = 0
    for c in r:
        if not c.is_zero():
            den = lcm(den, int(c.denom()))
            for x in c.numer().coeffs():
                num = gcd(num, int(x))
    if num == 0 or (den == 1 and num == 1):
        return r
    scale = fmpq(den, num)
    return [c * scale for c in r]


def kpoly_sign_variations(K: NumberField, seq: list[KPoly], x: Fraction) -> int:
    """Sign variations of the sequence at the rational x (exact signs in K)."""
    signs = [K.sign(kpoly_eval_rational(K, p, x)) for p in seq if p]
    signs = [s for s in signs if s]
    return sum(1 for s, t in zip(signs, signs[1:]) if s != t)


def kpoly_sturm_count(K: NumberField, a: KPoly, lo: Fraction, hi: Fraction) -> int:
    """Number of distinct real roots of a in (lo, hi], lo and hi not roots (Sturm's theorem)."""
    seq = kpoly_sturm_sequence(K, a)
    return kpoly_sign_variations(K, seq, lo) - kpoly_sign_variations(K, seq, hi)


def kpoly_of_integer_poly(h: fmpz_poly) -> KPoly:
    return [fmpq_poly([c]) for c in h.coeffs()]


def is_root_exact(K: NumberField, a: KPoly, beta: Coordinate) -> bool:
    """Whether beta is a root of a in K[x] (exact)."""
    if isinstance(beta, Fraction):
        return kpoly_eval_rational(K, a, beta).is_zero()
    h = kpoly_of_integer_poly(beta.poly)
    g = kpoly_gcd(K, a, h)
    if len(g) <= 1:
        return False
    if len(g) == len(h):
        return True
    # beta's interval isolates it among the roots of h, hence among the roots of g
    return kpoly_sturm_count(K, g, beta.lo, beta.hi) == 1


# ---------------------------------------------------------------------------- sample-point fields
Rep = Union[Fraction, fmpq_poly]  # a coordinate as a rational or as an element of Q(theta)


def extend_field(K: NumberField | None, reps: Sequence[Rep], beta: RealAlgebraic,
                 relative: KPoly | None = None) -> tuple[NumberField, list[Rep]]:
    """A primitive element of Q(theta, beta): the new field and every coordinate re-expressed in it.

    ``relative``, a polynomial over K = Q(theta) vanishing at beta, keeps the degrees small:
    [Q(theta, beta) : Q] <= deg(m) * deg(relative), often far below deg(m) * deg(beta).
    """

    if K is None:
        K2 = NumberField(RealAlgebraic(beta.coeffs, beta.index, beta.lo, beta.hi))
        return K2, [*reps, fmpq_poly([0, 1])]
    linear = kpoly_trim(list(relative)) if relative is not None else []
    if len(linear) == 2:  # beta = -a_0 / a_1 lies in K itself
        return K, [*reps, K.reduce(-K.mul(linear[0], K.inv(linear[1])))]
    if relative is None or len(relative) - 1 >= beta.degree:
        relative = kpoly_of_integer_poly(beta.poly)
    else:
        relative = kpoly_squarefree(K, relative)
    ctx = fmpq_mpoly_ctx.get(("t", "z"), "lex")
    t, z = ctx.gens()
    m_t = sum((fmpq(c) * t**i for i, c in enumerate(K.theta.coeffs)), ctx.from_dict({}))
    for c in _shifts():
        q_shift = _relative_in(ctx, relative, z - c * t)
        r = m_t.resultant(q_shift, "t")
        r_uni = _mpoly_to_poly(r, 1)
        if r_uni.gcd(r_uni.derivative()).degree() > 0:
            continue  # c does not separate the conjugates
        eta = _identify_root(r_uni, lambda: beta.ball() + c * K.theta.ball(), beta, K.theta)
        K2 = NumberField(eta)
        theta_rep = _theta_in_eta(K, relative, c, K2)
        beta_rep = K2.reduce(fmpq_poly([0, 1]) - theta_rep * c)
        new_reps: list[Rep] = []
        for a in reps:
            if isinstance(a, Fraction):
                new_reps.append(a)
            else:
                new_reps.append(K2.reduce(_compose_mod(a, theta_rep, K2.m)))
        new_reps.append(beta_rep)
        return K2, new_reps
    raise CannotDecideError("no separating element found for a primitive element")


def _theta_in_eta(K: NumberField, relative: KPoly, c: int, K2: NumberField) -> fmpq_poly:
    """theta as a polynomial in eta = beta + c*theta, beta a root of ``relative`` over Q(theta).

    In A = K[b]/(g), g = relative, of dimension N = deg(m) * deg(g) over Q, eta = b + c*theta
    generates A because Res_t(m(t), g(t, z - c*t)) is square-free (checked by the caller); so the
    coordinates of 1, eta, ..., eta^(N-1) in the basis theta^i b^j form an invertible matrix and
    solving it for the coordinates of theta gives P with theta = P(eta) in A, hence in K2.
    """
    dm = K.degree
    g = kpoly_trim(list(relative))
    dg = len(g) - 1
    inv = K.inv(g[-1])
    g = [K.mul(inv, a) for a in g]  # monic in b
    n = dm * dg
    c_theta = fmpq_poly([0, c])

    def times_eta(e: list[fmpq_poly]) -> list[fmpq_poly]:
        shifted = [fmpq_poly(0)] + e
        top = shifted.pop()
        out = [K.reduce(shifted[j] + K.mul(e[j], c_theta)) for j in range(dg)]
        if not top.is_zero():
            out = [K.reduce(out[j] - K.mul(top, g[j])) for j in range(dg)]
        return out

    def coordinates(e: list[fmpq_poly]) -> list[fmpq]:
        v: list[fmpq] = []
        for j in range(dg):
            cs = e[j].coeffs()
            v += [fmpq(cs[i]) if i < len(cs) else fmpq(0) for i in range(dm)]
        return v

    cur = [fmpq_poly([1])] + [fmpq_poly(0) for _ in range(dg - 1)]
    columns = []
    for _ in range(n):
        columns.append(coordinates(cur))
        cur = times_eta(cur)
    M = fmpq_mat(n, n, [columns[k][r] for r in range(n) for k in range(n)])
    theta = [fmpq_poly([0, 1])] + [fmpq_poly(0) for _ in range(dg - 1)]
    try:
        x = M.solve(fmpq_mat(n, 1, coordinates([K.reduce(a) for a in theta])))
    except ZeroDivisionError:
        return _theta_in_eta_by_resultant(K, relative, c, K2)
    return K2.reduce(fmpq_poly([x[k, 0] for k in range(n)]))


def _theta_in_eta_by_resultant(K: NumberField, relative: KPoly, c: int, K2: NumberField) -> fmpq_poly:
    """theta as a polynomial in eta = beta + c*theta, beta a root of ``relative`` over Q(theta).

    With R(z, s) = Res_t(m(t), g(t, z - s*t)), R(beta + s*theta, s) vanishes identically in s, so
    theta = -R_s(eta, c) / R_z(eta, c); R_z(eta, c) != 0 because eta is a simple root of R(z, c).
    """

    ctx = fmpq_mpoly_ctx.get(("t", "z", "s"), "lex")
    t, z, s = ctx.gens()
    m_t = sum((fmpq(a) * t**i for i, a in enumerate(K.theta.coeffs)), ctx.from_dict({}))
    g = _relative_in(ctx, relative, z - s * t)
    R = m_t.resultant(g, "t")
    Rz = _mpoly_to_poly(R.derivative("z").subs({"s": fmpq(c)}), 1)
    Rs = _mpoly_to_poly(R.derivative("s").subs({"s": fmpq(c)}), 1)
    return K2.reduce(-K2.mul(K2.reduce(Rs), K2.inv(K2.reduce(Rz))))


def _relative_in(ctx, relative: KPoly, x):
    """The polynomial sum_j a_j(t) x^j of Q[t][x] for relative = [a_0(theta), a_1(theta), ...]."""
    t = ctx.gens()[0]
    out = ctx.from_dict({})
    xp = ctx.from_dict({(0,) * len(ctx.names()): 1})
    for a in relative:
        coeff = sum((fmpq(v) * t**i for i, v in enumerate(a.coeffs()) if v), ctx.from_dict({}))
        out = out + coeff * xp
        xp = xp * x
    return out


def kpoly_squarefree(K: NumberField, a: KPoly) -> KPoly:
    """a / gcd(a, a') in K[x]: the same roots, each simple."""
    a = kpoly_trim(list(a))
    g = kpoly_gcd(K, a, kpoly_derivative(K, a))
    if len(g) <= 1:
        return a
    return kpoly_quotient(K, a, g)


def kpoly_squarefree_decomposition(K: NumberField, a: KPoly) -> list[tuple[KPoly, int]]:
    """Yun's square-free decomposition a = c * prod_i s_i^i in K[x]: the monic, square-free, pairwise
    coprime s_i of positive degree with their multiplicities i."""
    a = kpoly_trim(list(a))
    da = kpoly_derivative(K, a)
    g = kpoly_gcd(K, a, da)
    b, c = kpoly_quotient(K, a, g), kpoly_quotient(K, da, g)
    if len(b) == 2:  # one distinct root: a = c * (x - r)^deg(a)
        inv = K.inv(b[-1])
        return [([K.mul(x, inv) for x in b], len(a) - 1)]
    out: list[tuple[KPoly, int]] = []
    i = 1
    while len(b) > 1:
        d = kpoly_sub(c, kpoly_derivative(K, b))
        s = kpoly_gcd(K, b, d)
        if len(s) > 1:
            out.append((s, i))
        b, c = kpoly_quotient(K, b, s), kpoly_quotient(K, d, s)
        i += 1
    return out


def kpoly_sub(a: KPoly, b: KPoly) -> KPoly:
    """a - b in K[x] (differences of reduced elements stay reduced)."""
    zero = fmpq_poly(0)
    return kpoly_trim([(a[i] if i < len(a) else zero) - (b[i] if i < len(b) else zero)
                       for i in range(max(len(a), len(b)))])


def kpoly_quotient(K: NumberField, a: KPoly, b: KPoly) -> KPoly:
    """Quotient of a by b in K[x] (exact division expected)."""
    a = kpoly_trim(list(a))
    b = kpoly_trim(list(b))
    inv_lc = K.inv(b[-1])
    db = len(b) - 1
    q = [fmpq_poly(0) for _ in range(max(0, len(a) - db))]
    while a and len(a) - 1 >= db:
        c = K.mul(a[-1], inv_lc)
        shift = len(a) - 1 - db
        q[shift] = c
        for i, bc in enumerate(b):
            a[i + shift] = K.reduce(a[i + shift] - K.mul(c, bc))
        a[-1] = fmpq_poly(0)
        kpoly_trim(a)
    return kpoly_trim(q)


def _shifts():
    for k in range(1, 200):
        yield k
        yield -k


def _compose_mod(a: fmpq_poly, b: fmpq_poly, m: fmpq_poly) -> fmpq_poly:
    acc = fmpq_poly(0)
    for c in reversed(a.coeffs()):
        acc = (acc * b + c) % m
    return acc


def _mpoly_to_poly(f, k: int) -> fmpq_poly:
    coeffs: dict[int, fmpq] = {}
    for e, c in f.to_dict().items():
        coeffs[e[k]] = coeffs.get(e[k], fmpq(0)) + c
    if not coeffs:
        return fmpq_poly(0)
    return fmpq_poly([coeffs.get(i, fmpq(0)) for i in range(max(coeffs) + 1)])


def _identify_root(r: fmpq_poly, enclosure, *parts: RealAlgebraic) -> RealAlgebraic:
    """The real root of r lying in the shrinking enclosure() (refining ``parts``)."""
    from .flintbridge import univariate_factors

    cands: list[Coordinate] = []
    for h in univariate_factors(r):
        cands.extend(real_roots(h))

    def refine(k: int) -> None:
        for p in parts:
            p.refine(k)
        for c in cands:
            if isinstance(c, RealAlgebraic):
                c.refine(k)

    for bits in growing_precision(refine):  # the candidates are distinct numbers: one stays
        with working_precision(bits):
            ball = enclosure()
        lo, hi = ball_interval(ball)
        alive = []
        for c in cands:
            clo, chi = (c, c) if isinstance(c, Fraction) else (c.lo, c.hi)
            if chi >= lo and clo <= hi:
                alive.append(c)
        if len(alive) == 1 and isinstance(alive[0], RealAlgebraic):
            return alive[0]
        if len(alive) == 1:
            raise CannotDecideError("primitive element is rational")
        cands = alive
    raise CannotDecideError(f"could not identify the primitive element with {MAX_SIGN_BITS} bits")


def kpoly_norm(K: NumberField, R: KPoly) -> fmpq_poly:
    """The norm of R over Q: the characteristic polynomial of multiplication by x on K[x]/(R).

    A rational polynomial vanishing at every root of R (the same, up to a constant, as
    Res_t(m(t), R(t, x))); an N x N rational matrix, N = deg(m) * deg(R), instead of a
    bivariate resultant, whose cost explodes with the degrees.
    """
    R = kpoly_trim(list(R))
    if len(R) <= 1 or all(c.degree() <= 0 for c in R):
        return kpoly_norm_by_resultant(K, R)
    step = reduce(gcd, (j for j in range(1, len(R)) if not R[j].is_zero()), 0)
    if step > 1:
        # R(x) = S(x^step): N(R)(x) = N(S)(x^step), from a matrix step times smaller (the charpoly's cost
        # grows about with the fourth power of its size: x^2 + a(theta), theta of degree 32, 1.1 s before)
        half = kpoly_norm(K, R[::step]).coeffs()
        spread = [fmpq(0)] * ((len(half) - 1) * step + 1)
        spread[::step] = half
        return fmpq_poly(spread)
    dm, dr = K.degree, len(R) - 1
    inv = K.inv(R[-1])
    monic = [K.mul(inv, c) for c in R]
    n = dm * dr
    entries = [fmpq(0)] * (n * n)
    for j in range(dr):
        for i in range(dm):
            col = j * dm + i
            if j + 1 < dr:
                entries[((j + 1) * dm + i) * n + col] = fmpq(1)
                continue
            # x * theta^i x^(dr-1) = -theta^i * (monic(x) - x^dr)
            t_i = fmpq_poly([0] * i + [1])
            for l in range(dr):
                cs = K.reduce(-K.mul(t_i, monic[l])).coeffs()
                for i2, a in enumerate(cs):
                    if a:
                        entries[(l * dm + i2) * n + col] = fmpq(a)
    return fmpq_mat(n, n, entries).charpoly()


def kpoly_norm_by_resultant(K: NumberField, R: KPoly) -> fmpq_poly:
    """Res_t(m(t), R(t, x)): a rational polynomial vanishing at every root of R."""
    ctx = fmpq_mpoly_ctx.get(("t", "x"), "lex")
    d: dict[tuple[int, int], fmpq] = {}
    for j, c in enumerate(R):
        for i, a in enumerate(c.coeffs()):
            if a:
                d[(i, j)] = d.get((i, j), fmpq(0)) + a
    Rm = ctx.from_dict(d)  # type: ignore[arg-type]  # flint's stub wants a tuple[int, ...] key
    mm = ctx.from_dict({(i, 0): fmpq(a) for i, a in enumerate(K.theta.coeffs) if a})
    if Rm.degrees()[0] == 0:
        res = Rm
    else:
        res = mm.resultant(Rm, "t")
    coeffs: dict[int, fmpq] = {}
    for e, c in res.to_dict().items():
        coeffs[e[1]] = c
    if not coeffs:
        return fmpq_poly(0)
    return fmpq_poly([coeffs.get(i, fmpq(0)) for i in range(max(coeffs) + 1)])
