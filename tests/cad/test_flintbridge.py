"""flintbridge: exact ends of arb balls, on their own and on an integer grid."""

from __future__ import annotations

from fractions import Fraction

from flint import arb
from hypothesis import given
from hypothesis import strategies as st

from cad.flintbridge import ball_grid, ball_interval, to_fmpq, working_precision

# mids and radii from huge to tiny, signs of both kinds, exact zeros included
_dyadic = st.builds(lambda m, e: Fraction(m) * Fraction(2) ** e,
                    st.integers(-(2**70), 2**70), st.integers(-300, 40))


def _ball(mid: Fraction, rad: Fraction) -> arb:
    with working_precision(600):
        return arb(to_fmpq(mid), to_fmpq(abs(rad)))


@given(_dyadic, _dyadic)
def test_ball_interval_is_the_ball(mid: Fraction, rad: Fraction) -> None:
    b = _ball(mid, rad)
    lo, hi = ball_interval(b)
    # arb may round the radius up, never the interval inwards
    assert lo <= mid - abs(rad) and mid + abs(rad) <= hi
    # the ends are symmetric about the ball's exact midpoint (an exact point has lo == hi)
    centre, same = ball_interval(b.mid())
    assert centre == same and (lo + hi) / 2 == centre


@given(_dyadic, _dyadic, st.integers(0, 400))
def test_ball_grid_contains_the_ball_within_one_step(mid: Fraction, rad: Fraction, scale: int) -> None:
    b = _ball(mid, rad)
    lo, hi = ball_interval(b)
    glo, ghi = ball_grid(b, scale)
    step = Fraction(1, 2**scale)
    assert glo * step <= lo and hi <= ghi * step
    assert lo - glo * step < step and ghi * step - hi < step


@given(st.lists(st.fractions(max_denominator=50), min_size=1, max_size=4),
       st.fractions(min_value=-20, max_value=20, max_denominator=50).filter(lambda a: a != 0))
def test_factors_with_multiplicity_two_ways(coeffs: list[Fraction], lead: Fraction) -> None:
    """Two ways: a polynomial of degree 1 is its own irreducible factor (used) against flint's
    factorisation of the primitive integer polynomial; higher degrees as flint factors them."""
    from flint import fmpq_poly

    from cad.flintbridge import primitive_integer, univariate_factors_with_multiplicity

    p = fmpq_poly([to_fmpq(c) for c in coeffs] + [to_fmpq(lead)])
    sign, facs = univariate_factors_with_multiplicity(p)
    assert sign == (1 if lead > 0 else -1)
    _, theirs = primitive_integer(p).factor()
    assert sorted((str(g if g.leading_coefficient() > 0 else -g), int(e)) for g, e in theirs if g.degree() >= 1) \
        == sorted((str(g), e) for g, e in facs)
