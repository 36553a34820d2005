"""Exact reading of the numbers and expressions of a request (never through floats' binary values)."""

from __future__ import annotations

from dataclasses import fields, is_dataclass
from fractions import Fraction
from math import isfinite
from typing import Any, Mapping

from cad.errors import FormulaSyntaxError, NumberError
from cad.formula import parse_polynomial
from cad.poly import Poly
from cad.rationals import fraction_text, read_number

from .errors import InvalidProblemError, ModelError

__all__ = ["exact_number", "read_polynomial", "json_ready"]


def exact_number(value: object, field: str, error: type[ModelError] = InvalidProblemError) -> Fraction:
    """The exact rational given as an int, a Fraction, a string (``"1/3"``, ``"2.5e-3"``) or a float (its repr).

    Read by :func:`cad.rationals.read_number`; a value that is no number raises ``error`` at ``field``.
    """
    try:
        return read_number(value)
    except FormulaSyntaxError as err:
        raise error(f"expected an exact number: {err}", field, value, err.position) from None
    except NumberError as err:
        if err.kind == "boolean":
            message = "expected a number, got a boolean"
        elif err.kind == "not_finite":
            message = "expected a finite number"
        elif err.kind == "too_long":
            message = f"expected an exact number: {err}"
        else:
            message = f"expected a number, got {type(value).__name__}"
        raise error(message, field, value) from None


def read_polynomial(value: object, field: str, error: type[ModelError] = InvalidProblemError) -> Poly:
    """A polynomial written as a number or as an expression string of the formula language."""
    if isinstance(value, str):
        try:
            return parse_polynomial(value)
        except FormulaSyntaxError as err:
            raise error(f"expected an expression: {err}", field, value, err.position) from None
    return Poly.const(exact_number(value, field, error))


def json_ready(obj: Any) -> Any:
    """JSON-ready data: fractions as text, non-finite floats as None, dataclasses as dicts."""
    if isinstance(obj, float):
        return obj if isfinite(obj) else None
    if isinstance(obj, bool) or obj is None or isinstance(obj, (int, str)):
        return obj
    if isinstance(obj, Fraction):
        return fraction_text(obj)
    if isinstance(obj, Mapping):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [json_ready(v) for v in obj]
    if is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: json_ready(getattr(obj, f.name)) for f in fields(obj)}
    if hasattr(obj, "to_dict"):
        return json_ready(obj.to_dict())
    return str(obj)
