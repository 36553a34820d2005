"""Stacks over sample points in a number field, without norms.

A stack's cells need only the order of its roots and the signs between them; a section's exact
coordinate is needed only when it is lifted or output, and only then computed (:func:`coordinate_of`,
from the norm; see Cell.coords in cad.lifting). First the
real roots of all residues R_f in K[x] are isolated from certified complex root balls
(:func:`ball_roots`, Strzebonski's validated numerics; linear and quadratic residues from their
closed formulas on balls), with exact arithmetic in K only for the gcd of two residues that share a
root and, in a quantified leaf stack over a small field, for the square-free decomposition of a
residue with a multiple root (its parts' roots carry their multiplicities). When the balls fail
otherwise, for a leaf stack over a large K = Q(theta), where the norm Res_t(m, R_f) is expensive,
the roots are isolated by Sturm sequences over K (exact signs of elements of K) on rational
intervals; roots of different factors are separated by bisection, and a shared root is recognised
exactly through gcd over K.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Callable

from flint import acb_poly, arb, arb_poly, fmpq_poly

from .algebraic import (
    MAX_SIGN_BITS,
    Coordinate,
    KPoly,
    NumberField,
    between,
    eval_fmpq_poly_arb,
    growing_precision,
    kpoly_derivative,
    kpoly_eval_rational,
    kpoly_norm,
    kpoly_positive_prem,
    kpoly_sign_variations,
    kpoly_squarefree_decomposition,
    kpoly_sturm_sequence,
    kpoly_trim,
    real_roots,
)
from .approx import float_label
from .errors import CannotDecideError
from .flintbridge import arb_sign, ball_grid, to_fmpq, univariate_factors, working_precision


def gcd_up_to_unit(K: NumberField, a: KPoly, b: KPoly) -> KPoly:
    """A gcd of a and b in K[x] (a non-zero multiple of the monic one).

    Remainders are pseudo-remainders made primitive over Q (see algebraic.kpoly_positive_prem).
    """
    a = kpoly_trim(list(a))
    b = kpoly_trim(list(b))
    if len(a) < len(b):
        a, b = b, a
    while b:
        a, b = b, kpoly_positive_prem(K, a, b)
    return a


_ZERO = Fraction(0)


class KRoot:
    """The unique root of R over K in (lo, hi] (lo == hi: a rational root)."""

    __slots__ = ("R", "_lo", "_hi", "owners", "multiplicity", "K", "seq", "approx", "_inner", "_grid", "norm_roots")

    def __init__(self, R: KPoly, lo: Fraction, hi: Fraction, owner: int, seq: list[KPoly] | None = None):
        self.R = R
        self.seq = seq
        self._lo = lo
        self._hi = hi
        # (lo, hi, inner lo, inner hi, e): the ends as integers over 3 * 2^e and 2^e, made Fractions when
        # first read (most roots of a leaf stack never are)
        self._grid: tuple[int, int, int, int, int] | None = None
        self.owners: list[tuple[int, int]] = [(owner, 0)]
        # an owner's multiplicity of the root where above one (known only from ball_roots)
        self.multiplicity: dict[int, int] = {}
        self.K: NumberField | None = None
        self.approx: float | None = None  # a float label known from the isolation, if narrow enough
        # the certified ball [a, b] inside (lo, hi] that isolated it (None: lo, hi): samples between
        # roots are the simplest rationals between these, as between arb's intervals over Q
        self._inner: tuple[Fraction, Fraction] | None = None
        # shared by the roots of one stack: the real roots of each residue's norm (by id of R), so that
        # several sections of one residue cost one norm (coordinate_of)
        self.norm_roots: dict[int, list[Coordinate]] | None = None

    @classmethod
    def on_grid(cls, R: KPoly, lo: int, hi: int, inner_lo: int, inner_hi: int, scale: int, owner: int) -> KRoot:
        """The root in (lo, hi] / (3 * 2^scale), certified in [inner_lo, inner_hi] / 2^scale."""
        r = cls(R, _ZERO, _ZERO, owner)
        r._grid = (lo, hi, inner_lo, inner_hi, scale)
        return r

    def _ends(self) -> None:
        if self._grid is not None:
            lo, hi, a, b, scale = self._grid
            self._grid = None
            self._lo, self._hi = Fraction(lo, 3 << scale), Fraction(hi, 3 << scale)
            self._inner = (Fraction(a, 1 << scale), Fraction(b, 1 << scale))

    @property
    def lo(self) -> Fraction:
        self._ends()
        return self._lo

    @lo.setter
    def lo(self, value: Fraction) -> None:
        self._ends()
        self._lo = value

    @property
    def hi(self) -> Fraction:
        self._ends()
        return self._hi

    @hi.setter
    def hi(self, value: Fraction) -> None:
        self._ends()
        self._hi = value

    @property
    def inner(self) -> tuple[Fraction, Fraction] | None:
        self._ends()
        return self._inner

    @property
    def enclosure(self) -> tuple[Fraction, Fraction]:
        """The tightest interval known to hold the root: the certified ball, else (lo, hi]."""
        return self.inner or (self.lo, self.hi)

    def __float__(self) -> float:
        """A float approximation (labelled as such wherever it is shown)."""
        K = self.K
        assert K is not None
        if self.lo == self.hi:
            return float_label(self.lo)
        if self.approx is not None:
            return self.approx
        balls = self._coefficient_balls(K)
        if balls is not None:
            approx = self._float_by_roots(balls)
            if approx is None:
                approx = self._float_by_balls(balls)
            if approx is None:
                approx = self._float_by_numpy(balls)
            if approx is not None:
                return approx
        # a label only: no exact refinement (a sign at a point extremely close to a root can
        # need theta to thousands of bits); the isolating interval's midpoint
        return float_label((self.lo + self.hi) / 2)

    def _coefficient_balls(self, K: NumberField) -> list[arb] | None:
        """Balls for the coefficients of R at theta, narrowed until they carry ~60 good bits."""
        prec, width = 160, Fraction(1, 2**90)
        for _ in range(5):
            K.theta.refine_to(width)
            with working_precision(prec):
                th = K.theta.ball()
                balls = [eval_fmpq_poly_arb(c, th) for c in self.R]
                scale = max(abs(arb(b.mid())) for b in balls)
                if all(b.rad() <= scale * arb(2) ** -60 for b in balls):
                    return balls
            prec, width = 2 * prec, width * width
        return None

    def _float_by_roots(self, balls: list[arb]) -> float | None:
        # certified complex root balls of a square-free R: the one real root in the interval
        with working_precision(160):
            try:
                zs = acb_poly(balls).roots(tol=2.0**-60 * (1 + abs(float_label(self.lo))), maxprec=640)
            except ValueError:  # R is not square-free: the bisection below
                return None
            lo, hi = arb(to_fmpq(self.lo)), arb(to_fmpq(self.hi))
            inside = [z.real.mid() for z in zs if 0 in z.imag and z.real.mid() >= lo and z.real.mid() <= hi]
        return float(inside[0]) if len(inside) == 1 else None

    def _float_by_numpy(self, balls: list[arb]) -> float | None:
        # a multiple root has no sign change: take the floating-point root inside the interval
        import numpy as np

        coeffs = [float(b.mid()) for b in balls]
        if not coeffs or coeffs[-1] == 0.0 or not all(np.isfinite(coeffs)):
            return None
        lo, hi = float_label(self.lo), float_label(self.hi)
        slack = 1e-9 * (1 + abs(lo) + abs(hi))
        inside = [z.real for z in np.roots(coeffs[::-1])
                  if abs(z.imag) <= 1e-6 * (1 + abs(z.real)) and lo - slack <= z.real <= hi + slack]
        return float(np.mean(inside)) if inside else None

    def _float_by_balls(self, balls: list[arb]) -> float | None:
        # bisection on the sign of R(theta, x) in ball arithmetic; needs a sign change at the ends
        with working_precision(160):
            P = arb_poly(balls)
            lo, hi = self.lo, self.hi
            slo, shi = arb_sign(P(arb(to_fmpq(lo)))), arb_sign(P(arb(to_fmpq(hi))))
            if slo is None or shi is None or slo == shi or 0 in (slo, shi):
                return None
            while hi - lo > Fraction(1, 2**54) * (1 + abs(lo)):
                mid = (lo + hi) / 2
                s = arb_sign(P(arb(to_fmpq(mid))))
                if s is None or s == 0:
                    return float_label(mid)
                if s == slo:
                    lo = mid
                else:
                    hi = mid
        return float_label((lo + hi) / 2)

    def refine(self, K: NumberField) -> None:
        if self.lo == self.hi:
            return
        mid = (self.lo + self.hi) / 2
        if kpoly_eval_rational(K, self.R, mid).is_zero():
            self.lo = self.hi = mid
            return
        if self.seq is None:  # isolated from balls: the Sturm sequence is only needed from here on
            self.seq = kpoly_sturm_sequence(K, self.R)
        if kpoly_sign_variations(K, self.seq, self.lo) - kpoly_sign_variations(K, self.seq, mid) == 1:
            self.hi = mid
        else:
            self.lo = mid


def _cauchy_bound(K: NumberField, R: KPoly) -> Fraction:
    """A rational B with every root of R in (-B, B): 1 + max |a_i / a_n|, from certified balls.

    The leading coefficient, reduced modulo theta's polynomial, is nonzero at theta, so balls of
    growing precision (cad.algebraic.growing_precision) exclude 0 in finitely many rounds.
    """
    R = kpoly_trim([K.reduce(c) for c in R])
    for bits in growing_precision(K.theta.refine, bits=128, least=64):
        with working_precision(bits):
            th = K.theta.ball()
            lead = abs(eval_fmpq_poly_arb(R[-1], th))
            if lead > 0:  # the leading coefficient is non-zero; its ball must exclude 0 first
                m = arb(0)
                for c in R[:-1]:
                    m = m.max(abs(eval_fmpq_poly_arb(c, th)))
                b = 1 + m / lead
                if b.is_finite():
                    mid, rad = b.mid(), b.rad()
                    mm, me = mid.man_exp()
                    rm, re_ = rad.man_exp() if not rad.is_zero() else (0, 0)
                    return (Fraction(int(mm)) * Fraction(2) ** int(me)
                            + Fraction(int(rm)) * Fraction(2) ** int(re_) + 1)
    raise CannotDecideError(f"no root bound certified with {MAX_SIGN_BITS} bits")


def isolate_kroots(K: NumberField, R: KPoly, owner: int, check: Callable[[], None] | None = None
                   ) -> list[KRoot]:
    """Disjoint rational isolating intervals of the distinct real roots of R in K[x], ascending."""
    R = kpoly_trim(list(R))
    if len(R) <= 1:
        return []
    seq = kpoly_sturm_sequence(K, R)
    B = _cauchy_bound(K, R)
    out: list[KRoot] = []
    todo = [(-B, B, kpoly_sign_variations(K, seq, -B), kpoly_sign_variations(K, seq, B))]
    while todo:
        if check:
            check()
        lo, hi, vlo, vhi = todo.pop()
        c = vlo - vhi
        if c == 0:
            continue
        if c == 1:
            out.append(KRoot(R, lo, hi, owner, seq))
            continue
        for w in (Fraction(1, 2), Fraction(1, 3), Fraction(2, 3), Fraction(1, 5), Fraction(4, 5)):
            mid = lo + (hi - lo) * w
            if not kpoly_eval_rational(K, R, mid).is_zero():
                break
        vm = kpoly_sign_variations(K, seq, mid)
        todo.append((lo, mid, vlo, vm))
        todo.append((mid, hi, vm, vhi))
    out.sort(key=lambda r: r.lo)
    for i, r in enumerate(out):
        r.owners = [(owner, i + 1)]
        r.K = K
    return out


BALL_ATTEMPTS = ((64, None), (160, 2.0**-48))  # (bits of theta, root radius wanted)


def ball_roots(K: NumberField, residues: list[tuple[int, KPoly]], check: Callable[[], None] | None = None,
               split: bool = False) -> list[KRoot] | None:
    """The distinct real roots of all residues over K, ascending, isolated from certified complex
    root balls (Strzebonski's validated numerics), exact arithmetic only to match shared roots and to
    recognise a multiple one; None when a residue has a multiple root (unless ``split``) or the
    precision tried does not separate the roots.

    Each residue's coefficients are balls at theta's ball; arb's root finder certifies that each
    output ball holds exactly one root of every polynomial inside the coefficient balls, so a
    success means the residue is square-free over K with that many roots. With ``split``, a residue
    that fails and is not square-free is replaced by the factors s_i of its square-free
    decomposition (exact, over K), which are square-free and pairwise coprime; its roots are theirs,
    of multiplicity i (KRoot.multiplicity). A ball meeting the real line whose mirror image meets no
    other ball holds a real root (the conjugate of its root is a root in the mirror image, so it is
    the root itself); a ball missing the real line holds none. Two polynomials whose real roots
    overlap get their gcd over K: each real root of the gcd is matched to the one root of each
    polynomial whose interval meets it. Every other pair of roots must fall in disjoint intervals.
    """
    # the polynomials whose roots are isolated, by part id: (residue id, multiplicity, polynomial)
    parts: dict[int, tuple[int, int, KPoly]] = {fid: (fid, 1, R) for fid, R in residues if len(R) > 1}
    if not parts:
        return []
    fresh = max(parts) + 1  # the next part id
    gcds: dict[tuple[int, int], KPoly] = {}
    square_free: set[int] = set()  # part ids known square-free
    attempt = 0
    while attempt < len(BALL_ATTEMPTS):
        bits, tol = BALL_ATTEMPTS[attempt]
        if check:
            check()
        K.theta.refine_to_bits(bits)
        clusters = None
        failed: int | None = None
        # ends on the grid 2^-scale, finer than the balls of this attempt, compare as integers
        scale = 2 * (bits + 32) + 64
        with working_precision(bits + 32):
            th = K.theta.ball()
            points: list[_Point] = []
            for pid, (_fid, _e, R) in parts.items():
                found = _real_root_intervals(R, th, bits, tol, scale)
                if found is None:
                    failed = pid
                    break
                points.extend(_Point(lo, hi, pid, label) for lo, hi, label in found)
            else:
                clusters = _clusters(K, {pid: R for pid, (_f, _e, R) in parts.items()}, points, gcds, th, bits,
                                     tol, scale)
        if failed is not None and failed not in square_free:
            fid, _e, R = parts[failed]
            if len(gcd_up_to_unit(K, R, kpoly_derivative(K, R))) <= 1:
                square_free.add(failed)
            elif not split:
                return None
            else:
                # more precision cannot isolate a multiple root: its square-free factors, at the same precision
                del parts[failed]
                for s, i in kpoly_squarefree_decomposition(K, R):
                    parts[fresh] = (fid, i, s)
                    square_free.add(fresh)
                    fresh += 1
                continue
        attempt += 1
        if clusters is None:
            continue
        out: list[KRoot] = []
        counts: dict[int, int] = {}
        norm_roots: dict[int, list[Coordinate]] = {}
        for i, c in enumerate(clusters):
            # widen a third into the gaps, so that the ends are no roots and (lo, hi] holds the root
            left = clusters[i - 1].hi if i else c.lo - (1 << scale)
            right = clusters[i + 1].lo if i + 1 < len(clusters) else c.hi + (1 << scale)
            R = min((parts[p][2] for p in c.owners), key=len)
            r = KRoot.on_grid(R, 2 * c.lo + left, 2 * c.hi + right, c.lo, c.hi, scale, parts[c.owners[0]][0])
            r.owners = []
            for p in c.owners:
                fid, e, _s = parts[p]
                counts[fid] = counts.get(fid, 0) + 1
                r.owners.append((fid, counts[fid]))
                if e > 1:
                    r.multiplicity[fid] = e
            r.K = K
            r.approx = c.label
            r.norm_roots = norm_roots
            out.append(r)
        return out
    return None


class _Point:
    """A real root known to lie in [lo, hi] / 2^scale (integer ends), of the residues of ``owners``."""

    __slots__ = ("lo", "hi", "owners", "label")

    def __init__(self, lo: int, hi: int, owner: int, label: float | None):
        self.lo, self.hi, self.owners, self.label = lo, hi, [owner], label


def _clusters(K: NumberField, todo: dict[int, KPoly], points: list[_Point], gcds: dict[tuple[int, int], KPoly],
              th: arb, bits: int, tol: float | None, scale: int) -> list[_Point] | None:
    """The points with shared roots merged, ascending and disjoint; None if more precision is needed."""
    points.sort(key=lambda p: p.lo)
    pairs = {(min(a.owners[0], b.owners[0]), max(a.owners[0], b.owners[0]))
             for i, a in enumerate(points) for b in points[i + 1:] if b.lo <= a.hi}
    for f, h in sorted(pairs):
        if f == h:
            return None
        g = gcds.get((f, h))
        if g is None:
            g = gcds[(f, h)] = kpoly_trim(gcd_up_to_unit(K, todo[f], todo[h]))
        if len(g) <= 1:
            continue  # coprime: overlapping roots of f and h are distinct, precision must separate them
        common = _real_root_intervals(g, th, bits, tol, scale)
        if common is None:
            return None
        for lo, hi, _label in common:
            of_f = [p for p in points if f in p.owners and p.lo <= hi and lo <= p.hi]
            of_h = [p for p in points if h in p.owners and p.lo <= hi and lo <= p.hi]
            if len(of_f) != 1 or len(of_h) != 1:
                return None
            a, b = of_f[0], of_h[0]
            if a is b:
                continue
            a.lo, a.hi = max(a.lo, b.lo, lo), min(a.hi, b.hi, hi)
            if a.lo > a.hi or set(a.owners) & set(b.owners):
                return None
            a.owners.extend(b.owners)
            a.label = a.label if a.label is not None else b.label
            points.remove(b)
    points.sort(key=lambda p: p.lo)
    if any(a.hi >= b.lo for a, b in zip(points, points[1:])):
        return None
    return points


def _real_root_intervals(R: KPoly, th: arb, bits: int, tol: float | None, scale: int
                         ) -> list[tuple[int, int, float | None]] | None:
    """(lo, hi, float label) of every real root of R at theta's ball, the root in [lo, hi] / 2^scale,
    or None if isolation fails."""
    balls = [eval_fmpq_poly_arb(c, th) for c in R]
    if 0 in balls[-1]:
        return None
    reals = _low_degree_real_roots(balls)
    if reals is None and len(balls) <= 3:
        return None
    if reals is None:
        try:
            # one precision per attempt: a multiple root makes every doubling fail
            zs = acb_poly(balls).roots(tol=tol, maxprec=2 * (bits + 32) if tol else bits + 32)
        except ValueError:  # a multiple root, or balls too wide
            return None
        reals = []
        for z in zs:
            if 0 not in z.imag:
                continue
            mirror = z.conjugate()
            if any(w is not z and w.overlaps(mirror) for w in zs):
                return None
            reals.append(z.real)
    found = []
    for x in reals:
        lo, hi = ball_grid(x, scale)
        # a label when the ball is narrower than 2^-50 (1 + |lo|)
        label = float(x.mid()) if (hi - lo) << 50 <= (1 << scale) + abs(lo) else None
        found.append((lo, hi, label))
    return found


def _low_degree_real_roots(balls: list[arb]) -> list[arb] | None:
    """Disjoint balls of the real roots, each holding one root of every polynomial of degree 1 or 2
    inside the coefficient balls (the leading one without 0): -a0/a1, and (-b -+ sqrt(D)) / 2a when
    the ball of D = b^2 - 4ac is positive (none when negative); None for a higher degree or when
    D's ball holds 0 or the two roots' balls overlap."""
    if len(balls) == 2:
        return [-balls[0] / balls[1]]
    if len(balls) != 3:
        return None
    c, b, a = balls
    D = b * b - 4 * a * c
    if D < 0:
        return []
    if not D > 0:
        return None
    s = D.sqrt()
    roots = [(-b - s) / (2 * a), (-b + s) / (2 * a)]
    if roots[0].overlaps(roots[1]):
        return None
    return roots if a > 0 else roots[::-1]


def _same_root(K: NumberField, a: KRoot, b: KRoot, common: tuple[KPoly, list[KPoly]] | None) -> bool:
    """Whether two overlapping isolated roots are equal, given g = gcd(a.R, b.R) over K and its
    Sturm sequence (None when g = 1).

    A root of g in the intersection of the intervals is the only root of a.R there and the only
    root of b.R there, so it is both roots; otherwise they differ.
    """
    lo, hi = max(a.lo, b.lo), min(a.hi, b.hi)
    if a.lo == a.hi and b.lo == b.hi:
        return a.lo == b.lo
    if common is None:
        return False
    g, seq = common
    if lo == hi:
        return kpoly_eval_rational(K, g, lo).is_zero()
    # endpoints might be roots of g only if they are the exact rational root of a or b
    if kpoly_eval_rational(K, g, lo).is_zero() or kpoly_eval_rational(K, g, hi).is_zero():
        return True
    return kpoly_sign_variations(K, seq, lo) - kpoly_sign_variations(K, seq, hi) == 1


PATIENCE = 8  # bisections of an overlapping pair before its gcd is computed


def merge_roots(K: NumberField, groups: list[list[KRoot]], check: Callable[[], None] | None = None
                ) -> list[KRoot]:
    """All roots of all factors, distinct, ascending, with pairwise disjoint intervals."""
    roots = [r for g in groups for r in g]
    gcds: dict[tuple[int, int], tuple[KPoly, list[KPoly]] | None] = {}

    def common(a: KRoot, b: KRoot) -> tuple[KPoly, list[KPoly]] | None:
        key = (min(id(a.R), id(b.R)), max(id(a.R), id(b.R)))
        if key not in gcds:
            g = gcd_up_to_unit(K, a.R, b.R)
            gcds[key] = (g, kpoly_sturm_sequence(K, g)) if len(g) > 1 else None
        return gcds[key]

    clashes: dict[tuple[int, int], int] = {}
    for _ in range(10000):
        if check:
            check()
        roots.sort(key=lambda r: r.lo)
        clash = None
        for a, b in zip(roots, roots[1:]):
            if b.lo <= a.hi:
                clash = (a, b)
                break
        if clash is None:
            return roots
        a, b = clash
        if a.R is b.R:
            a.refine(K)
            b.refine(K)
            continue
        wa, wb = a.hi - a.lo, b.hi - b.lo
        pair = (min(id(a.R), id(b.R)), max(id(a.R), id(b.R)))
        clashes[pair] = clashes.get(pair, 0) + 1
        # most overlaps separate after a few bisections; a gcd over K can be far more expensive
        if clashes[pair] >= PATIENCE and _same_root(K, a, b, common(a, b)):
            a.owners.extend(b.owners)
            if b.hi - b.lo < a.hi - a.lo:
                a.lo, a.hi = b.lo, b.hi
            roots.remove(b)
            continue
        if wa >= wb:
            a.refine(K)
        else:
            b.refine(K)
    raise RuntimeError("root separation did not terminate")


def coordinate_of(K: NumberField, root: KRoot) -> Coordinate:
    """The root as an exact Q-algebraic number (via the norm of its residue)."""
    if root.lo == root.hi:
        return root.lo
    cands = root.norm_roots.get(id(root.R)) if root.norm_roots is not None else None
    if cands is None:
        cands = [c for h in univariate_factors(kpoly_norm(K, root.R)) for c in real_roots(h)]
        if root.norm_roots is not None:
            root.norm_roots[id(root.R)] = cands
    while True:
        inside = [c for c in cands
                  if (root.lo <= c <= root.hi if isinstance(c, Fraction) else (c.hi >= root.lo and c.lo <= root.hi))]
        if len(inside) == 1:
            return inside[0]
        for c in inside:
            if not isinstance(c, Fraction):
                c.refine(4)
        root.refine(K)
        cands = inside


__all__ = ["KRoot", "ball_roots", "isolate_kroots", "merge_roots", "coordinate_of", "between", "fmpq_poly"]
