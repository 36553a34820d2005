"""The one reader and printer of exact numbers (cad.rationals): round trips, refusals, limits, and its users."""

from __future__ import annotations

import re
import tracemalloc
from decimal import Decimal
from fractions import Fraction
from math import gcd
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import cad.rationals
from cad.boxes import parse_box
from cad.cells import exact_number as cad_exact_number
from cad.errors import FormulaSyntaxError, InvalidInputError, NumberError, ParseLimitError
from cad.formula import ParseLimits, parse_limits
from cad.rationals import fraction_text, read_number
from models.errors import InvalidProblemError
from models.values import exact_number as model_exact_number
from service.exact import MAX_NUMBER_TEXT, to_fraction

ROOT = Path(__file__).resolve().parents[2]
LIMITS = ParseLimits()
CANONICAL = re.compile(r"-?(0|[1-9]\d*)(/[1-9]\d*)?")

# numerators and denominators up to about 3300 bits: past a float's range, within the default limits
big = st.integers(min_value=-(10 ** 1000), max_value=10 ** 1000)
fractions = st.builds(Fraction, big, st.integers(min_value=1, max_value=10 ** 1000)) | st.fractions()
fast = settings(max_examples=200, deadline=None)


def test_the_module_exports_the_reader_and_the_printer() -> None:
    assert cad.rationals.__all__ == ["NumberError", "fraction_text", "read_number"]


# ---------------------------------------------------------------------------- the printer
@fast
@given(fractions)
def test_print_then_read_gives_the_same_fraction(q: Fraction) -> None:
    text = fraction_text(q)
    assert read_number(text) == q
    assert read_number(text, LIMITS) == q
    assert Fraction(text) == q  # the engine reads its own stored texts back with Fraction


@fast
@given(fractions)
def test_printed_text_is_canonical(q: Fraction) -> None:
    text = fraction_text(q)
    assert CANONICAL.fullmatch(text), text
    num, _, den = text.partition("/")
    assert (den == "") == (q.denominator == 1)
    if den:
        assert gcd(int(num), int(den)) == 1
    assert text.startswith("-") == (q < 0)


@fast
@given(big)
def test_integers_print_without_a_denominator(n: int) -> None:
    assert fraction_text(Fraction(n)) == str(n) == fraction_text(n)


@fast
@given(fractions)
def test_negation_only_adds_a_sign(q: Fraction) -> None:
    if q > 0:
        assert fraction_text(-q) == "-" + fraction_text(q)


def test_known_texts() -> None:
    assert fraction_text(Fraction(-6, 4)) == "-3/2"
    assert fraction_text(Fraction(0)) == "0"
    assert fraction_text(Fraction(10 ** 30, 3)) == "1" + "0" * 30 + "/3"


# ---------------------------------------------------------------------------- the reader
@pytest.mark.parametrize("value, expected", [
    (3, Fraction(3)),
    (Fraction(-2, 6), Fraction(-1, 3)),
    (0.1, Fraction(1, 10)),  # the shortest repr, not the binary double
    (-0.8, Fraction(-4, 5)),
    (1e300, Fraction(10 ** 300)),
    ("-3/7", Fraction(-3, 7)),
    ("  2.5e-3 ", Fraction(1, 400)),
    ("1E3", Fraction(1000)),
    ("(1 + 1/2)^2", Fraction(9, 4)),
])
def test_reads_exactly(value: object, expected: Fraction) -> None:
    assert read_number(value) == expected
    assert read_number(value, LIMITS) == expected


@fast
@given(st.floats(allow_nan=False, allow_infinity=False))
def test_floats_read_as_their_shortest_repr(x: float) -> None:
    assert read_number(x) == Fraction(repr(x)) == Fraction(Decimal(repr(x)))


@pytest.mark.parametrize("value, kind", [
    (True, "boolean"),
    (False, "boolean"),
    (float("nan"), "not_finite"),
    (float("-inf"), "not_finite"),
    (None, "type"),
    ([1], "type"),
    (Decimal("0.5"), "type"),
    ("9" * 5000, "too_long"),  # without limits: more digits than Python converts
])
def test_values_that_are_no_number_say_why(value: object, kind: str) -> None:
    with pytest.raises(NumberError) as info:
        read_number(value)
    err = info.value
    assert err.kind == kind and err.value is value
    assert isinstance(err, InvalidInputError) and isinstance(err, ValueError)


@pytest.mark.parametrize("text, position", [("", 0), ("   ", 0), ("x", 0), ("1/0", 1), ("1 < 2", 2),
                                            ("   1 +* 2", 6)])
def test_text_that_is_no_number_is_a_syntax_error_placed_in_the_text_as_given(text: str, position: int) -> None:
    with pytest.raises(FormulaSyntaxError) as info:
        read_number(text)
    assert info.value.position == position


# ---------------------------------------------------------------------------- limits
@pytest.mark.parametrize("text, limit", [
    ("1e999999999", "max_decimal_exponent"),
    ("-1e-1000000", "max_decimal_exponent"),
    ("1e" + "9" * 5000, "max_decimal_exponent"),
    ("9" * 5000, "max_number_digits"),
    ("7" * 3500, "max_number_bits"),
    ("1/" + "3" * 3900, "max_number_bits"),  # the denominator of a quotient is a literal too
    ("(((9^99)^99)^99)", "max_number_bits"),
])
def test_limits_refuse_oversized_literals_before_the_arithmetic(text: str, limit: str) -> None:
    # refused before the big-number arithmetic: unbounded, some of these take minutes or all memory, so
    # the memory the refusal allocates is bounded far below any of those numbers (the time it takes is
    # measured in benchmarks/parse_limits_bench.py, not here)
    tracemalloc.start()
    try:
        with pytest.raises(ParseLimitError) as info:
            read_number(text, LIMITS)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert info.value.limit == limit
    assert peak < 1_000_000


def test_limits_in_force_apply_and_given_limits_win() -> None:
    with parse_limits(ParseLimits(max_decimal_exponent=10)):
        assert read_number("1e10") == 10 ** 10
        with pytest.raises(ParseLimitError):
            read_number("1e11")
        assert read_number("1e11", LIMITS) == 10 ** 11
        assert read_number(1e300, LIMITS) == 10 ** 300
        with pytest.raises(ParseLimitError):
            read_number(1e300)  # a float is read as the literal of its repr, within the same limits


def test_long_text_is_refused_unread(monkeypatch: pytest.MonkeyPatch) -> None:
    import cad.formula

    def unread(*args: object) -> None:
        raise AssertionError("the text was parsed")

    text = "1" * 10_000_000
    with monkeypatch.context() as m:
        m.setattr(cad.formula, "parse_number_text", unread)
        with pytest.raises(NumberError) as info:
            read_number(text, LIMITS, max_length=MAX_NUMBER_TEXT)
    assert info.value.kind == "too_long" and str(MAX_NUMBER_TEXT) in str(info.value)
    assert read_number(" " * 20_000 + "7", LIMITS, max_length=MAX_NUMBER_TEXT) == 7  # measured once stripped


# ---------------------------------------------------------------------------- its users keep their words
def test_model_errors() -> None:
    cases = [
        (True, "expected a number, got a boolean", None),
        (float("inf"), "expected a finite number", None),
        ([], "expected a number, got list", None),
        ("1/x", "expected an exact number: division by a non-constant expression at position 1", 1),
        ("", "expected an exact number: empty expression at position 0", 0),
    ]
    for value, message, position in cases:
        with pytest.raises(InvalidProblemError) as info:
            model_exact_number(value, "horizon")
        assert str(info.value).startswith(message), (value, str(info.value))
        assert info.value.field == "horizon" and info.value.position == position
    assert model_exact_number("1/3", "horizon") == Fraction(1, 3)


def test_a_model_number_of_too_many_digits_is_a_model_error() -> None:
    # regression: without parse limits, models.values.exact_number let Python's ValueError for
    # literals of more than 4300 digits escape instead of reporting the field
    with pytest.raises(InvalidProblemError) as info:
        model_exact_number("9" * 5000, "horizon")
    assert info.value.field == "horizon" and str(info.value).startswith("expected an exact number: ")


def test_engine_errors() -> None:
    cases = [
        (True, "x: expected a number, got True"),
        (float("nan"), "x: nan is not a finite number"),
        ("1/x", "x: '1/x' is not a rational number"),
        (b"1", "x: expected a number, got bytes"),
        ("9" * 5000, "is not a rational number"),
    ]
    for value, message in cases:
        with pytest.raises(InvalidInputError, match=re.escape(message)):
            cad_exact_number(value, "x")
    box_cases = [
        (True, "lower bound of x: expected a number, got True"),
        (float("inf"), "lower bound of x: inf is not a finite number"),
        ("", "lower bound of x: '' is not a rational number"),
        (None, "lower bound of x: expected a number, got NoneType"),
    ]
    for value, message in box_cases:
        with pytest.raises(InvalidInputError, match=re.escape(message)):
            parse_box({"x": [value, 1]})
    assert parse_box({"x": [-0.8, "1/3"]}) == {"x": (Fraction(-4, 5), Fraction(1, 3))}


def test_engine_readers_report_a_limit_as_a_limit() -> None:
    # regression: cad.cells.exact_number and cad.boxes.parse_box turned a ParseLimitError into
    # "... is not a rational number", losing the limit's name that the service maps to its error code
    with parse_limits(ParseLimits(max_decimal_exponent=10)):
        with pytest.raises(ParseLimitError) as info:
            cad_exact_number("1e11", "x")
        assert info.value.limit == "max_decimal_exponent"
        with pytest.raises(ParseLimitError):
            parse_box({"x": [0, "1e11"]})


def test_service_errors() -> None:
    cases = [
        (True, "a boolean is not a number"),
        (float("nan"), "not a finite number"),
        ("  ", "empty number"),
        ("1" * (MAX_NUMBER_TEXT + 1), f"number text longer than {MAX_NUMBER_TEXT} characters"),
        ({}, "expected a number or a string holding an exact number, got dict"),
    ]
    for value, message in cases:
        # a client error, never a plain ValueError (the service answers those with a 500)
        with pytest.raises(InvalidInputError) as info:
            to_fraction(value, LIMITS)
        assert str(info.value) == message
    with pytest.raises(ParseLimitError):
        to_fraction("1e1001", LIMITS)
    # regression: an int past Python's 4300-digit str() limit raised a plain ValueError
    with pytest.raises(ParseLimitError) as limit:
        to_fraction(10**5000, LIMITS)
    assert limit.value.limit == "max_number_bits"
    # regression: positions used to count in the stripped text, not in the text the client sent
    with pytest.raises(FormulaSyntaxError, match="at position 4"):
        to_fraction("  1+*2", LIMITS)


def test_no_other_copy_of_the_printer() -> None:
    copies = []
    for pkg in ("cad", "bezier", "models", "service"):
        for path in (ROOT / pkg).rglob("*.py"):
            if path.name != "rationals.py" and "numerator}/{" in path.read_text():
                copies.append(str(path.relative_to(ROOT)))
    assert copies == []


@pytest.mark.parametrize("q", [Fraction(10**5000), Fraction(-(3**12000) - 1, 7), Fraction(1, 2**20000 + 1)])
def test_results_past_pythons_digit_limit_are_printed(q: Fraction) -> None:
    # regression: fraction_text used str(), which refuses integers over 4300 digits, so a large exact
    # result (a control point 1e400 in a check request) became a 500 when printed
    import sys

    text = fraction_text(q)
    old = sys.get_int_max_str_digits()
    sys.set_int_max_str_digits(0)
    try:
        assert Fraction(text) == q
    finally:
        sys.set_int_max_str_digits(old)
