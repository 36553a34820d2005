"""Exact numbers as text: the one reader of the numbers users write and the one printer of rationals.

Every layer reads a user's number with :func:`read_number` and prints an exact rational with
:func:`fraction_text`, so ``"0.1"``, the JSON number ``0.1`` and ``"1/10"`` are all 1/10
wherever they are read, and 1/10 is printed ``1/10`` wherever it is shown. Strings are
constant expressions of the formula language (``"-3/7"``, ``"2.5e-3"``, ``"(1 + 1/2)^2"``),
read within :class:`~cad.formula.ParseLimits` when given or in force
(:func:`cad.formula.parse_limits`): a literal with too many digits or too large an exponent
is refused with :class:`~cad.errors.ParseLimitError` before any big-number arithmetic.

>>> read_number("-0.25"), read_number(0.1), fraction_text(Fraction(-6, 4)), fraction_text(Fraction(4, 2))
(Fraction(-1, 4), Fraction(1, 10), '-3/2', '2')
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import TYPE_CHECKING

from .errors import FormulaSyntaxError, NumberError, ParseLimitError

if TYPE_CHECKING:
    from .formula import ParseLimits

__all__ = ["NumberError", "fraction_text", "read_number"]


def fraction_text(q: Fraction | int) -> str:
    """The canonical exact text of a rational: ``-2`` for an integer, else ``-3/7`` (lowest terms, sign in front)."""
    num = _decimal(q.numerator)
    return num if q.denominator == 1 else f"{num}/{_decimal(q.denominator)}"


def _decimal(n: int) -> str:
    """n in decimal, also past Python's str() limit on digits (which guards parsing, not our results)."""
    try:
        return str(n)
    except ValueError:
        if n < 0:
            return "-" + _decimal(-n)
        half = max(1, int(n.bit_length() * 0.30103) // 2)  # about half the digits
        high, low = divmod(n, 10**half)
        return _decimal(high) + _decimal(low).rjust(half, "0")


def read_number(value: object, limits: ParseLimits | None = None, *, max_length: int | None = None) -> Fraction:
    """The exact rational written as an int, a Fraction, a float (its shortest repr) or a string such as ``"-3/7"``.

    A float stands for the decimal its shortest repr shows (``0.1`` is 1/10): the literal the
    writer of a JSON number most likely meant, not its binary value. Strings longer than
    ``max_length`` once stripped are refused unread. Raises :class:`~cad.errors.NumberError`
    for a value that is no number, :class:`~cad.errors.FormulaSyntaxError` for text that is
    not a constant expression (empty text included) and :class:`~cad.errors.ParseLimitError`
    for text beyond ``limits``; all three are ValueErrors.
    """
    # imported here: cad.poly prints its coefficients with fraction_text, and cad.formula builds on cad.poly
    from .formula import parse_number, parse_number_text

    if isinstance(value, bool):
        # bool is an int subclass: True would silently read as 1
        raise NumberError("boolean", "a boolean is not a number", value)
    if isinstance(value, Fraction):
        return value
    if isinstance(value, int):
        return Fraction(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise NumberError("not_finite", "not a finite number", value)
        return parse_number(repr(value), limits)
    if isinstance(value, str):
        if max_length is not None and len(value.strip()) > max_length:
            raise NumberError("too_long", f"number text longer than {max_length} characters", value)
        try:
            return parse_number_text(value, limits)
        except (FormulaSyntaxError, ParseLimitError):
            raise
        except ValueError as err:
            # Python converts literals of at most sys.get_int_max_str_digits() digits; the parse
            # limits, when given, refuse such literals first
            raise NumberError("too_long", str(err), value) from None
    raise NumberError("type", f"expected a number or a string holding an exact number, got {type(value).__name__}",
                      value)
