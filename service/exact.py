"""Exact reading of numbers in request bodies.

JSON numbers would become Python floats (``0.1`` is then 0.1000000000000000055...), so the
routes that need exact values re-read the raw body with :func:`loads_exact`, which keeps
each decimal literal as its text; :func:`to_fraction` then turns it, or a string such as
``"1/3"``, into a Fraction with the project's own number parser.
"""

from __future__ import annotations

import json
import re
from fractions import Fraction
from typing import Annotated, Any

from pydantic import BeforeValidator, PlainSerializer, WithJsonSchema

from cad.formula import parse_number_text

# An exponent like 1e999999999 is a valid literal whose exact value does not fit in memory.
MAX_EXPONENT = 400
MAX_NUMBER_TEXT = 1000
_EXPONENT = re.compile(r"[eE]([+-]?\d+)")


class DecimalText(str):
    """A JSON number literal kept as written (a str, so it also passes as formula-language text)."""


def _check_literal(text: str) -> None:
    if len(text) > MAX_NUMBER_TEXT:
        raise ValueError(f"number literal longer than {MAX_NUMBER_TEXT} characters")
    for m in _EXPONENT.finditer(text):
        if abs(int(m.group(1))) > MAX_EXPONENT:
            raise ValueError(f"exponent {m.group(1)} is outside -{MAX_EXPONENT}..{MAX_EXPONENT}")


def _parse_float(text: str) -> DecimalText:
    _check_literal(text)
    return DecimalText(text)


def _parse_int(text: str) -> int:
    if len(text) > MAX_NUMBER_TEXT:
        raise ValueError(f"number literal longer than {MAX_NUMBER_TEXT} characters")
    return int(text)


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number")


def loads_exact(raw: bytes | str) -> Any:
    """json.loads that keeps decimal literals as :class:`DecimalText` and rejects NaN/Infinity."""
    return json.loads(raw, parse_float=_parse_float, parse_int=_parse_int, parse_constant=_reject_constant)


def to_fraction(value: Any) -> Fraction:
    """Exact value of an int, a kept decimal literal, or a string like ``"-3/7"`` or ``"2.5e-3"``."""
    if isinstance(value, bool):
        raise ValueError("a boolean is not a number")
    if isinstance(value, Fraction):
        return value
    if isinstance(value, int):
        return Fraction(value)
    if isinstance(value, DecimalText):
        return Fraction(str(value))
    if isinstance(value, float):
        # Only reached when a caller bypassed loads_exact: the shortest repr is the literal
        # the client most likely wrote.
        if value != value or value in (float("inf"), float("-inf")):
            raise ValueError("not a finite number")
        return Fraction(repr(value))
    if isinstance(value, str):
        text = value.strip()
        _check_literal(text)
        if not text:
            raise ValueError("empty number")
        return parse_number_text(text)
    raise ValueError(f"expected a number or a string holding an exact number, got {type(value).__name__}")


def fraction_text(q: Fraction) -> str:
    """``3/7`` or ``-2``: the canonical exact form used in ids and responses."""
    return str(q.numerator) if q.denominator == 1 else f"{q.numerator}/{q.denominator}"


def _validate(value: Any) -> Fraction:
    try:
        return to_fraction(value)
    except ValueError as exc:
        # pydantic reports ValueError as a validation error at the field's location
        raise ValueError(f"not an exact number: {exc}") from None


ExactNumber = Annotated[
    Fraction,
    BeforeValidator(_validate),
    PlainSerializer(fraction_text, return_type=str, when_used="json"),
    WithJsonSchema(
        {
            "anyOf": [
                {"type": "number"},
                {"type": "string", "pattern": r"^\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?(\s*/\s*[-+]?\d+)?\s*$"},
            ],
            "description": "An exact rational: a JSON number (read as the exact decimal written) "
            "or a string such as \"1/3\", \"-0.25\" or \"2e-3\".",
            "examples": ["1/3", 0.5],
        }
    ),
]


def decimal_texts_to_str(obj: Any) -> Any:
    """Plain JSON-like copy where kept decimal literals become ordinary strings of their text."""
    if isinstance(obj, DecimalText):
        return str(obj)
    if isinstance(obj, dict):
        return {k: decimal_texts_to_str(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [decimal_texts_to_str(v) for v in obj]
    return obj
