"""Float approximations (cad.approx): labels never overflow, and the vectorised root functions of cell
bounds agree with the exact roots (cad.cells.root_value) where those are known."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cad.approx import approx_float, float_label, poly_values, root_values
from cad.cells import root_value
from cad.formula import parse_polynomial


def test_labels_of_numbers_beyond_the_float_range() -> None:
    assert approx_float(Fraction(10**400)) is None and float_label(Fraction(-10**400)) == -float("inf")
    assert approx_float(Fraction(1, 3)) == pytest.approx(1 / 3)


def test_polynomial_values_with_a_huge_coefficient_do_not_raise() -> None:
    v = poly_values(parse_polynomial("10^400*x + 1"), {"x": np.array([1.0, -1.0])}, 2)
    assert v.tolist() == [float("inf"), -float("inf")]


@pytest.mark.parametrize("poly, index, x, expected", [
    ("b^2 - 4*c", 1, "2", "1"),                        # c = b^2 / 4
    ("x^2 + y^2 - 1", 1, "3/5", "-4/5"),
    ("x^2 + y^2 - 1", 2, "3/5", "4/5"),
    ("(y - x)^2*(y + 1)", 2, "1/2", "1/2"),            # a double root counts once
])
def test_root_values_matches_the_exact_root(poly: str, index: int, x: str, expected: str) -> None:
    var = "c" if "c" in poly else "y"
    prev = "b" if var == "c" else "x"
    bound = {"poly": poly, "index": index}
    got = root_values(bound, var, {prev: np.array([float(Fraction(x))])}, 1)[0]
    exact = root_value(bound, var, ((prev, Fraction(x)),))
    assert exact is not None and got == pytest.approx(float(Fraction(expected)), abs=1e-7)


def test_root_values_of_max_and_min_bounds() -> None:
    xs = np.array([0.0, 0.5, 1.0])
    lo = root_values({"max": [{"poly": "y", "index": 1}, {"poly": "y - x", "index": 1}]}, "y", {"x": xs}, 3)
    hi = root_values({"min": [{"poly": "y - 1", "index": 1}, {"poly": "y - 2*x", "index": 1}]}, "y",
                            {"x": xs}, 3)
    assert lo.tolist() == [0.0, 0.5, 1.0] and hi.tolist() == [0.0, 1.0, 1.0]


def test_missing_root_is_nan() -> None:
    v = root_values({"poly": "x^2 + y^2 + 1", "index": 1}, "y", {"x": np.array([0.0])}, 1)
    assert np.isnan(v[0])



@given(st.integers(-20, 20), st.integers(1, 20), st.integers(-20, 20), st.integers(1, 6))
def test_root_values_of_a_line_and_a_circle_match_the_exact_ones(a: int, b: int, c: int, x_den: int) -> None:
    x = Fraction(c, x_den)
    for poly, index in ((f"{b}*y - ({a})*x", 1), ("x^2 + y^2 - 400", 1), ("x^2 + y^2 - 400", 2)):
        bound = {"poly": poly, "index": index}
        exact = root_value(bound, "y", (("x", x),))
        got = root_values(bound, "y", {"x": np.array([float(x)])}, 1)[0]
        if exact is None:
            assert np.isnan(got)
        else:
            assert got == pytest.approx(float(exact), rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("text, variables", [
    ("0 < 4*x < 10 and y^2 + x^2 < 4 and y > x^2 - 1", ["x", "y"]),
    ("exists z: z^2 = x*y - 1 and x + y < 3", ["x", "y"]),   # lower-dimensional parts included
])
def test_float_membership_agrees_with_exact_membership_where_it_answers(text: str, variables: list[str]) -> None:
    from cad.cells import contains_float
    from cad.qe import qe

    res = qe(text, variables=variables)
    rng = np.random.default_rng(1)
    pts = np.round(rng.uniform(-3, 3, size=(300, 2)), 3)
    floats = contains_float(res.to_dict()["cells"], variables, pts)
    exact = res.contains([{v: Fraction(str(p[i])) for i, v in enumerate(variables)} for p in pts])
    answered = floats != -1
    assert answered.mean() > 0.9
    assert [bool(f) for f in floats[answered]] == [e for e, a in zip(exact, answered, strict=True) if a]
