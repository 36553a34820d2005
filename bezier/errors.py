"""Exceptions of the Bézier layer: one root, input errors also ``ValueError``, each carrying the offending value."""

from __future__ import annotations


class BezierError(Exception):
    """Root of every error raised by :mod:`bezier`."""

    def __init__(self, message: str, value: object = None):
        self.value = value
        super().__init__(message)


class InvalidCurveError(BezierError, ValueError):
    """A curve or an operation argument is malformed (no control points, non-positive horizon, bad order...)."""


class IncompatibleCurvesError(BezierError, ValueError):
    """Two curves cannot be combined because they live on different horizons."""


class NotNumericError(BezierError, ValueError):
    """A numeric operation (envelope, root isolation) met a symbolic control point."""


class InconsistentConditionsError(BezierError, ValueError):
    """Linear conditions on control points contradict each other (``value`` names the condition)."""
