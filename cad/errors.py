"""Exceptions of the CAD engine: one root, specific subclasses carrying the offending value."""

from __future__ import annotations


class CadError(Exception):
    """Root of every error raised by :mod:`cad`."""


class FormulaSyntaxError(CadError, ValueError):
    """The formula text does not follow the grammar; ``position`` is a 0-based offset."""

    def __init__(self, message: str, text: str, position: int, expected: str | None = None):
        self.text = text
        self.position = position
        self.expected = expected
        self.reason = message
        where = f" at position {position}"
        snippet = text[max(0, position - 20): position + 20]
        exp = f"; expected {expected}" if expected else ""
        super().__init__(f"{message}{where}{exp} (near {snippet!r})")


class InvalidInputError(CadError, ValueError):
    """Well-formed input that the engine rejects (unknown variable, bad order, ...)."""

    def __init__(self, message: str, value: object = None):
        self.value = value
        super().__init__(message)


class NumberError(InvalidInputError):
    """A value that is no exact number, or number text too long to read (see :func:`cad.rationals.read_number`).

    ``kind`` says why, so that each layer can word the error its own way: ``"boolean"``,
    ``"not_finite"``, ``"type"`` (neither a number nor a string) or ``"too_long"``. Text that
    is not a number is a :class:`FormulaSyntaxError`, text beyond the parse limits a
    :class:`ParseLimitError`.
    """

    def __init__(self, kind: str, message: str, value: object = None):
        self.kind = kind
        super().__init__(message, value)


class NotSupportedError(CadError):
    """The input is valid but asks for something the engine does not implement."""

    def __init__(self, message: str, value: object = None):
        self.value = value
        super().__init__(message)


class CannotDecideError(CadError):
    """The engine could not decide a question it supports (kept separate from NotSupported)."""


class BudgetExceededError(CadError):
    """A computation exceeded a limit; ``limit`` names it ('time_budget' or 'cell_budget'), ``phase`` the
    step that found it spent (None when the message says it). ``forecast`` says why, when the step
    stopped early because its own rate predicted that it would overrun the limit."""

    def __init__(self, limit: str, value: float, message: str | None = None, phase: str | None = None,
                 forecast: str | None = None):
        self.limit = limit
        self.value = value
        self.phase = phase
        self.forecast = forecast
        super().__init__(message or (f"{limit} would be exceeded: {forecast}" if forecast
                                     else f"{limit} of {value} exceeded"))


class ParseLimitError(CadError, ValueError):
    """Text asks for more exact arithmetic than a parse limit allows (found before doing any of it).

    ``limit`` names the limit (a field of :class:`cad.formula.ParseLimits`), ``maximum`` its value,
    ``value`` what the text asks for, ``text`` the offending piece of text at ``position``.
    Not a FormulaSyntaxError: the parser must not backtrack over it and try another reading.
    """

    def __init__(self, limit: str, maximum: int, value: int | None, message: str, text: str = "",
                 position: int = 0):
        self.limit = limit
        self.maximum = maximum
        self.value = value
        self.text = text
        self.position = position
        self.reason = message
        super().__init__(message)
