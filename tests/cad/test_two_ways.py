"""Number-field kernels computed two ways: linear algebra (used) against resultants (reference).

The norm of R in K[x] is the characteristic polynomial of multiplication by x on K[x]/(R) and, up
to a constant, Res_t(m(t), R(t, x)); theta in terms of a primitive element eta comes from a
linear system in K[x]/(R) and from the partial derivatives of a trivariate resultant.
"""

from __future__ import annotations

from fractions import Fraction

from flint import fmpq, fmpq_poly, fmpz_poly
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import cad.algebraic as algebraic
from cad.algebraic import NumberField, extend_field, kpoly_norm, kpoly_norm_by_resultant, real_roots
from cad.lifting import _roots_among

# irreducible polynomials with real roots, ascending coefficients
MINIMAL = [[-2, 0, 1], [-1, -1, 0, 1], [1, 0, -10, 0, 1], [1, -3, 0, 0, 0, 1], [-3, 0, 1]]


def _field(i: int, j: int) -> NumberField:
    roots = real_roots(fmpz_poly(MINIMAL[i]))
    return NumberField(roots[j % len(roots)])  # type: ignore[arg-type]


_elem = st.lists(st.integers(-4, 4), min_size=1, max_size=5)


def _kpoly(K: NumberField, raw: list[list[int]]) -> list[fmpq_poly]:
    return [K.reduce(fmpq_poly([fmpq(c) for c in coeffs])) for coeffs in raw]


def _field_and_poly(i: int, j: int, raw: list[list[int]]) -> tuple[NumberField, list[fmpq_poly]]:
    K = _field(i, j)
    R = _kpoly(K, raw)
    assume(not R[-1].is_zero())
    return K, R


def _monic(p: fmpq_poly) -> fmpq_poly:
    return p / p.coeffs()[-1] if not p.is_zero() else p


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, len(MINIMAL) - 1), st.integers(0, 3), st.lists(_elem, min_size=2, max_size=4))
def test_norm_by_charpoly_equals_the_resultant(i, j, raw):
    K, R = _field_and_poly(i, j, raw)
    assert _monic(kpoly_norm(K, R)) == _monic(kpoly_norm_by_resultant(K, R))


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, len(MINIMAL) - 1), st.integers(0, 3), st.lists(_elem, min_size=2, max_size=3),
       st.integers(2, 3), st.sampled_from([None, 1, 2]))
def test_norm_of_a_polynomial_in_x_to_a_power_equals_the_resultant(i, j, raw, step, odd):
    # kpoly_norm's R(x) = S(x^step) shortcut (the norm of S at x^step), with a term that breaks the pattern
    # in a third of the cases (then the shortcut must not apply)
    K, S = _field_and_poly(i, j, raw)
    R = [fmpq_poly(0)] * ((len(S) - 1) * step + 1)
    R[::step] = S
    if odd is not None:
        R[min(odd, len(R) - 2)] += fmpq_poly([1, 1])
        assume(not R[-1].is_zero())
    assert _monic(kpoly_norm(K, R)) == _monic(kpoly_norm_by_resultant(K, R))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, len(MINIMAL) - 1), st.integers(0, 3), st.lists(_elem, min_size=2, max_size=3))
def test_primitive_element_two_ways(i, j, raw):
    K, R = _field_and_poly(i, j, raw)
    cands = [r for h in _factors(kpoly_norm(K, R)) for r in real_roots(h)]
    betas = [b for b in _roots_among(K, R, cands) if not isinstance(b, Fraction)]
    assume(betas)
    theta_rep = fmpq_poly([0, 1])
    got = extend_field(K, [theta_rep], betas[0], R)
    original = algebraic._theta_in_eta
    try:
        algebraic._theta_in_eta = algebraic._theta_in_eta_by_resultant
        want = extend_field(K, [theta_rep], betas[0], R)
    finally:
        algebraic._theta_in_eta = original
    assert got[0].m == want[0].m
    assert got[1] == want[1]


def _factors(p: fmpq_poly) -> list[fmpz_poly]:
    from cad.flintbridge import univariate_factors

    return univariate_factors(p)


def test_minimal_polynomials_are_irreducible():
    for coeffs in MINIMAL:
        _, facs = fmpz_poly(coeffs).factor()
        assert len(facs) == 1 and facs[0][1] == 1
        assert real_roots(fmpz_poly(coeffs))



# ---------------------------------------------------------------------------- quadratic roots
def _irreducible_quadratic(a: int, b: int, c: int) -> bool:
    _, facs = fmpz_poly([c, b, a]).factor()
    return len(facs) == 1 and facs[0][1] == 1 and facs[0][0].degree() == 2


# biased to corner cases: nearly double roots (a large a times a square, minus a small e), tiny and huge
# roots beside each other (x^2 + 2^k x + c), huge and negative coefficients, and no real roots
_quadratic = st.one_of(
    st.tuples(st.integers(-9, 9), st.integers(-20, 20), st.integers(-20, 20)),
    st.tuples(st.integers(-2**90, 2**90), st.integers(-2**90, 2**90), st.integers(-2**90, 2**90)),
    st.builds(lambda a, r, e: (a, 2 * a * r, a * r * r - e), st.integers(2**60, 2**90) | st.integers(-2**90, -2**60),
              st.integers(-2**20, 2**20), st.sampled_from([1, 2, 3, -1])),
    st.builds(lambda k, sign, c: (1, sign * 2**k, c), st.integers(1, 200), st.sampled_from([1, -1]),
              st.integers(-5, 5)),
)


@settings(max_examples=300, deadline=None)
@given(_quadratic)
def test_quadratic_isolation_two_ways(abc):
    """Two ways: the integer square root of the discriminant against flint's certified root balls; each
    interval isolates a root of its own (exact sign change at rational ends), in the same ascending order."""
    from cad.algebraic import QUADRATIC_BITS, _isolate_by_balls, _isolate_quadratic

    a, b, c = abc
    assume(a != 0 and _irreducible_quadratic(a, b, c))
    got = _isolate_quadratic(c, b, a)
    want = _isolate_by_balls((c, b, a))
    assert len(got) == len(want)
    h = fmpz_poly([c, b, a])
    for (lo, hi), (wlo, whi) in zip(got, want, strict=True):
        assert lo < hi and lo <= whi and wlo <= hi  # the same root: the intervals meet
        assert h(fmpq(lo.numerator, lo.denominator)) * h(fmpq(hi.numerator, hi.denominator)) < 0
        # narrow relative to the root, tiny roots included (an absolute width put 0 inside the interval of a
        # root near -1e-40, so the sample beside it and its float label changed)
        assert (hi - lo) * 2**QUADRATIC_BITS <= min(abs(lo), abs(hi))
    assert all(g[1] < n[0] for g, n in zip(got, got[1:], strict=False))


# ---------------------------------------------------------------------------- residues over a field
@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(st.integers(0, len(MINIMAL) - 1), st.integers(0, 3), st.lists(_elem, min_size=2, max_size=2),
       st.lists(st.tuples(st.integers(0, 2), st.integers(0, 2), st.integers(0, 3), st.integers(-5, 5)),
                min_size=1, max_size=8),
       st.sampled_from(["none", "x1", "x2", "both", "lead"]))
def test_field_residue_two_ways(i, j, raw, terms, vanish):
    """Two ways: each coefficient in x3 evaluated term by term at the point (used) against the
    substitution of one coordinate after the other in Q(theta), at points of Q(theta)^2, with f
    multiplied by factors vanishing on the point's fibre (Lazard valuations) in a share of the cases."""
    from flint import fmpq_mpoly_ctx

    from cad.flintbridge import coefficients_in
    from cad.lifting import _field_residue, _field_residue_by_terms

    K = _field(i, j)
    reps: list = [K.reduce(fmpq_poly([fmpq(c) for c in r])) for r in raw]
    if j == 3:  # a rational first coordinate
        reps[0] = Fraction(raw[0][0], 2)
    if vanish in ("x2", "both", "lead"):  # theta itself, whose minimal polynomial vanishes there
        reps[1] = fmpq_poly([0, 1])
    ctx = fmpq_mpoly_ctx.get(("x1", "x2", "x3", "x4"), "lex")
    f = ctx.from_dict({})
    for e1, e2, e3, c in terms:
        f += c * ctx.gens()[0] ** e1 * ctx.gens()[1] ** e2 * ctx.gens()[2] ** e3
    assume(not f.is_zero())
    # polynomials of Q[x1, x2] vanishing at the point: minimal polynomials of its coordinates, in terms of
    # theta only where the coordinate is theta itself
    x1, x2 = ctx.gens()[0], ctx.gens()[1]
    zero_at = []
    for xi, r in ((x1, reps[0]), (x2, reps[1])):
        if isinstance(r, Fraction):
            zero_at.append(xi - fmpq(r.numerator, r.denominator))
        elif r.degree() <= 0:
            zero_at.append(xi - r.coeffs()[0] if r.coeffs() else xi)
        elif r == fmpq_poly([0, 1]):
            zero_at.append(sum(fmpq(int(c)) * xi ** e for e, c in enumerate(K.theta.coeffs)))
        else:
            zero_at.append(None)
    if vanish in ("x1", "both") and zero_at[0] is not None:
        f *= zero_at[0]
    if vanish in ("x2", "both") and zero_at[1] is not None:
        f *= zero_at[1] ** 2
    if vanish == "lead" and zero_at[1] is not None:
        # leading coefficients in x3 that vanish at the point while a lower one does not: the residue's
        # degree drops (the composition must trim them), no valuation
        f = zero_at[1] * ctx.gens()[2] ** (f.degrees()[2] + 1) + f
    by_power = coefficients_in(f, 2)
    coefficients = [by_power.get(d, ctx.from_dict({})) for d in range(max(by_power) + 1)]
    by_terms = [[(e[:2], c) for e, c in coefficient.to_dict().items()] for coefficient in coefficients]
    got = _field_residue_by_terms(by_terms, f, K, reps, 3, {})
    want = _field_residue(f, K, reps, 3, {})
    assert got == want  # the same valuations and the same reduced coefficients


def test_a_square_discriminant_goes_to_the_balls():
    # the kernel's guard for a square-free reducible input (its callers pass irreducible factors): without
    # it the ends of x^2 - 1's intervals would be its roots; a double root is outside both kernels' contract
    from cad.algebraic import _isolate_by_balls, _isolate_quadratic

    assert _isolate_quadratic(-1, 0, 1) == _isolate_by_balls((-1, 0, 1))
    assert all(lo < r < hi for (lo, hi), r in zip(_isolate_quadratic(-1, 0, 1), (-1, 1), strict=True))
