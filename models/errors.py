"""Exceptions of the model layer: one root, input problems also ``ValueError``, each naming the offending field."""

from __future__ import annotations


class ModelError(Exception):
    """Root of every error raised by :mod:`models`.

    ``field`` is a dotted path into the request (``"constraints.0.signal"``), ``value`` the
    offending value, ``position`` a 0-based offset into the field's text for syntax errors.
    """

    def __init__(self, message: str, field: str | None = None, value: object = None,
                 position: int | None = None):
        self.field = field
        self.value = value
        self.position = position
        where = f" ({field})" if field else ""
        super().__init__(f"{message}{where}")


class UnknownModelError(ModelError, ValueError):
    """No built-in model has the requested name."""


class InvalidModelError(ModelError, ValueError):
    """A model description (built-in or sent by the user) is malformed."""


class InvalidProblemError(ModelError, ValueError):
    """A trajectory request is malformed or inconsistent with its model."""
