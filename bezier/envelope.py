r"""Geometry of the control polygon of a numeric Bézier curve: Greville abscissae, min-max box, envelopes.

The control polygon Gamma_f joins the points (t*_j, c_j) at the Greville abscissae
t*_j = j/N.  Nairn, Peters and Lutterkort (1999, Theorem 3.1) bound the distance from the
curve to it by ``D = mu(N) max_j |Delta^2 c_j|`` with ``mu(N) = floor(N/2) ceil(N/2) / (2N)``.
The envelope offsets the interior polygon vertices by D, keeps the end vertices on c_0 and
c_N (the curve interpolates them), and is clipped by the min-max box.

>>> env = bezier_envelope([0, 1, 0])
>>> env.distance, env.lower(Fraction(1, 2)), env.upper(Fraction(1, 2))
(Fraction(1, 2), Fraction(1, 2), Fraction(1, 1))
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Sequence, Union

from cad.poly import Poly
from cad.rationals import fraction_text

from .curve import BezierCurve
from .errors import InvalidCurveError, NotNumericError

Rational = Union[Fraction, int]

__all__ = [
    "Envelope",
    "bezier_envelope",
    "greville_abscissae",
    "min_max_box",
    "second_differences",
    "nairn_peters_lutterkort_constant",
    "polygon_distance_bound",
    "control_polygon_value",
]


def _numbers(points: BezierCurve | Sequence[object]) -> list[Fraction]:
    if isinstance(points, BezierCurve):
        return points.numeric_control_points()
    out: list[Fraction] = []
    for c in points:
        if isinstance(c, Poly):
            if not c.is_constant():
                raise NotNumericError(f"the control point {c} is symbolic", str(c))
            out.append(c.constant_value())
        elif isinstance(c, (int, Fraction)) and not isinstance(c, bool):
            out.append(Fraction(c))
        else:
            raise InvalidCurveError(f"a numeric control point must be an int or a Fraction, not {type(c).__name__}", c)
    if not out:
        raise InvalidCurveError("a Bézier curve needs at least one control point", [])
    return out


def greville_abscissae(degree: int, horizon: Rational = 1) -> list[Fraction]:
    """``t*_j = T j / N`` for j = 0..N (the single abscissa 0 for N = 0).

    >>> [str(t) for t in greville_abscissae(4)]
    ['0', '1/4', '1/2', '3/4', '1']
    """
    if isinstance(degree, bool) or not isinstance(degree, int) or degree < 0:
        raise InvalidCurveError(f"the degree must be a non-negative integer, got {degree!r}", degree)
    T = Fraction(horizon)
    if degree == 0:
        return [Fraction(0)]
    return [T * j / degree for j in range(degree + 1)]


def min_max_box(points: BezierCurve | Sequence[object]) -> tuple[Fraction, Fraction]:
    """``(min_j c_j, max_j c_j)``: by the convex-hull property the curve stays in this band.

    The end points are included: the curve passes through c_0 and c_N.
    """
    c = _numbers(points)
    return min(c), max(c)


def second_differences(points: BezierCurve | Sequence[object]) -> list[Fraction]:
    """``Delta^2 c_j = c_{j-1} - 2 c_j + c_{j+1}`` for 0 < j < N."""
    c = _numbers(points)
    return [c[j - 1] - 2 * c[j] + c[j + 1] for j in range(1, len(c) - 1)]


def nairn_peters_lutterkort_constant(degree: int) -> Fraction:
    """``mu(N) = floor(N/2) ceil(N/2) / (2N)`` (0 for N = 0, where the curve is its polygon).

    >>> [str(nairn_peters_lutterkort_constant(n)) for n in range(1, 6)]
    ['0', '1/4', '1/3', '1/2', '3/5']
    """
    if isinstance(degree, bool) or not isinstance(degree, int) or degree < 0:
        raise InvalidCurveError(f"the degree must be a non-negative integer, got {degree!r}", degree)
    if degree == 0:
        return Fraction(0)
    return Fraction((degree // 2) * ((degree + 1) // 2), 2 * degree)


def polygon_distance_bound(points: BezierCurve | Sequence[object]) -> Fraction:
    """``D = mu(N) max_j |Delta^2 c_j|``, a sharp bound of ``max |f - Gamma_f|`` on the horizon."""
    c = _numbers(points)
    d2 = second_differences(c)
    if not d2:
        return Fraction(0)
    return nairn_peters_lutterkort_constant(len(c) - 1) * max(abs(x) for x in d2)


def control_polygon_value(points: BezierCurve | Sequence[object], tau: Rational) -> Fraction:
    """``Gamma_f(tau) = sum_j c_j H_j(tau)``: the piecewise-linear interpolant of (j/N, c_j), tau in [0, 1]."""
    return _polyline(_numbers(points), Fraction(tau))


def _polyline(values: Sequence[Fraction], tau: Fraction) -> Fraction:
    n = len(values) - 1
    if not 0 <= tau <= 1:
        raise InvalidCurveError(f"the parameter must lie in [0, 1], got {tau}", tau)
    if n == 0:
        return values[0]
    x = tau * n
    j = min(int(x), n - 1)  # int() floors a non-negative Fraction
    w = x - j
    return (1 - w) * values[j] + w * values[j + 1]


@dataclass(frozen=True)
class Envelope:
    """Piecewise-linear lower and upper bounds of a numeric Bézier curve on [0, T].

    ``lower_points``/``upper_points`` are the envelope vertices at the Greville abscissae
    (``c_j -+ D`` inside, ``c_0`` and ``c_N`` at the ends); the bounds are these polylines
    clipped by the min-max ``box``.
    """

    horizon: Fraction
    abscissae: tuple[Fraction, ...]
    control_points: tuple[Fraction, ...]
    lower_points: tuple[Fraction, ...]
    upper_points: tuple[Fraction, ...]
    box: tuple[Fraction, Fraction]
    distance: Fraction

    def _tau(self, t: Rational) -> Fraction:
        s = Fraction(t)
        if not 0 <= s <= self.horizon:
            raise InvalidCurveError(f"the time must lie in [0, {self.horizon}], got {s}", t)
        return s / self.horizon

    def polygon(self, t: Rational) -> Fraction:
        """The control polygon at the time t."""
        return _polyline(self.control_points, self._tau(t))

    def lower(self, t: Rational) -> Fraction:
        """``max(lower polyline(t), min_j c_j)``: a lower bound of the curve at the time t."""
        # clip pointwise: clipping the vertices first would cut corners above the true bound
        return max(_polyline(self.lower_points, self._tau(t)), self.box[0])

    def upper(self, t: Rational) -> Fraction:
        """``min(upper polyline(t), max_j c_j)``: an upper bound of the curve at the time t."""
        return min(_polyline(self.upper_points, self._tau(t)), self.box[1])

    def contains(self, t: Rational, value: Rational) -> bool:
        """Whether ``lower(t) <= value <= upper(t)``."""
        return self.lower(t) <= value <= self.upper(t)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready form with exact rational strings."""
        return {
            "horizon": fraction_text(self.horizon),
            "abscissae": [fraction_text(x) for x in self.abscissae],
            "control_points": [fraction_text(x) for x in self.control_points],
            "lower": [fraction_text(x) for x in self.lower_points],
            "upper": [fraction_text(x) for x in self.upper_points],
            "box": [fraction_text(self.box[0]), fraction_text(self.box[1])],
            "distance": fraction_text(self.distance),
        }


def bezier_envelope(curve: BezierCurve | Sequence[object], horizon: Rational | None = None) -> Envelope:
    """The Nairn–Peters–Lutterkort envelope of a numeric curve, pinned at both ends and clipped by the min-max box.

    For a bare control-point sequence the horizon defaults to 1.
    """
    c = _numbers(curve)
    if horizon is None:
        T = curve.horizon if isinstance(curve, BezierCurve) else Fraction(1)
    else:
        T = Fraction(horizon)
    if T <= 0:
        raise InvalidCurveError(f"the horizon T must be positive, got {T}", horizon)
    d = polygon_distance_bound(c)
    lo = [x - d for x in c]
    hi = [x + d for x in c]
    # pinning the ends is valid: on the first leg t <= T/N, |f - Gamma| <= max|Delta^2 c| N(N-1)tau^2/2,
    # which stays below the linear ramp D N tau from 0 to D (and symmetrically on the last leg)
    lo[0] = hi[0] = c[0]
    lo[-1] = hi[-1] = c[-1]
    return Envelope(
        horizon=T,
        abscissae=tuple(greville_abscissae(len(c) - 1, T)),
        control_points=tuple(c),
        lower_points=tuple(lo),
        upper_points=tuple(hi),
        box=(min(c), max(c)),
        distance=d,
    )
