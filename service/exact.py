"""Exact reading of numbers in request bodies.

JSON numbers would become Python floats (``0.1`` is then 0.1000000000000000055...), so the
routes that need exact values re-read the raw body with :func:`loads_exact`, which keeps
each decimal literal as its text; :func:`to_fraction` then turns it, or a string such as
``"1/3"``, into a Fraction with the project's one number reader (:func:`cad.rationals.read_number`),
within the request's parse limits: those of the settings, set for each request by
:class:`ParseLimitsMiddleware` (validators cannot be handed the settings).
"""

from __future__ import annotations

import json
from contextvars import ContextVar
from fractions import Fraction
from typing import Annotated, Any

from pydantic import BeforeValidator, PlainSerializer, WithJsonSchema
from pydantic_core import PydanticCustomError
from starlette.types import ASGIApp, Receive, Scope, Send

from cad.errors import FormulaSyntaxError, ParseLimitError
from cad.formula import ParseLimits, parse_number
from cad.rationals import fraction_text, read_number

# A number string is a constant expression such as "-3/7": two literals of the longest kind
# and a little more. Longer strings are refused before parsing.
MAX_NUMBER_TEXT = 10_000

_DEFAULT_LIMITS = ParseLimits()  # frozen
_LIMITS: ContextVar[ParseLimits] = ContextVar("flatcad_request_parse_limits", default=_DEFAULT_LIMITS)


def request_limits() -> ParseLimits:
    """The parse limits of the request being served (the parser's defaults outside a request)."""
    return _LIMITS.get()


class ParseLimitsMiddleware:
    """Makes the settings' parse limits those of every request (see :func:`request_limits`)."""

    def __init__(self, app: ASGIApp, limits: ParseLimits):
        self.app = app
        self.limits = limits

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        token = _LIMITS.set(self.limits)
        try:
            await self.app(scope, receive, send)
        finally:
            _LIMITS.reset(token)


class DecimalText(str):
    """A JSON number literal kept as written (a str, so it also passes as formula-language text)."""


def _parse_float(text: str) -> DecimalText:
    # read now, so that a literal over the limits is refused before anything else sees it
    parse_number(text, request_limits())
    return DecimalText(text)


def _parse_int(text: str) -> int:
    return int(parse_number(text, request_limits()))


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number")


def loads_exact(raw: bytes | str) -> Any:
    """json.loads that keeps decimal literals as :class:`DecimalText` and rejects NaN/Infinity."""
    return json.loads(raw, parse_float=_parse_float, parse_int=_parse_int, parse_constant=_reject_constant)


def to_fraction(value: Any, limits: ParseLimits | None = None) -> Fraction:
    """Exact value of an int, a kept decimal literal, or a string like ``"-3/7"`` or ``"2.5e-3"``.

    :func:`cad.rationals.read_number` within ``limits`` (default: the request's), number text
    at most MAX_NUMBER_TEXT long; raises a ValueError (those of read_number, and "empty
    number" for blank text). A float is only met when a caller bypassed :func:`loads_exact`,
    and is read as its shortest repr.
    """
    lim = limits if limits is not None else request_limits()
    try:
        return read_number(value, lim, max_length=MAX_NUMBER_TEXT)
    except FormulaSyntaxError:
        if isinstance(value, str) and not value.strip():
            # the service's own word for it: a blank string is a missing number, not a formula
            raise ValueError("empty number") from None
        raise


def _validate(value: Any) -> Fraction:
    try:
        return to_fraction(value)
    except ParseLimitError as exc:
        # keeps the limit's own error code (see service.errors.validation_error)
        raise PydanticCustomError(exc.limit, "{reason}", {"reason": exc.reason, "limit": exc.limit,
                                                          "max": exc.maximum, "value": exc.value}) from None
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
