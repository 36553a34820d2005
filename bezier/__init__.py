"""Exact Bézier trajectory algebra: curves with symbolic control points, control-polygon envelopes, real roots.

No knowledge of flat systems or of HTTP; control points are :class:`cad.poly.Poly`, and
exact numbers those of the engine (:data:`cad.algebraic.Coordinate`: ``Fraction`` or
:class:`cad.algebraic.RealAlgebraic`).
"""

from .curve import (
    BezierCurve,
    bernstein,
    bernstein_to_monomial,
    de_casteljau,
    de_casteljau_split,
    derivative_points,
    derivative_weights,
    elevate_degree,
    end_condition_points,
    evaluate_on_curves,
    monomial_to_bernstein,
    product_points,
)
from .envelope import (
    Envelope,
    bezier_envelope,
    control_polygon_value,
    greville_abscissae,
    min_max_box,
    nairn_peters_lutterkort_constant,
    polygon_distance_bound,
    second_differences,
)
from .errors import (
    BezierError,
    IncompatibleCurvesError,
    InconsistentConditionsError,
    InvalidCurveError,
    NotNumericError,
)
from .piecewise import (
    LinearCondition,
    LinearSolution,
    PiecewiseCurve,
    common_breakpoints,
    continuity_conditions,
    derivative_condition,
    solve_conditions,
)
from .realroots import number_dict, real_roots, value_at

__all__ = [
    "BezierCurve",
    "bernstein",
    "bernstein_to_monomial",
    "de_casteljau",
    "de_casteljau_split",
    "derivative_points",
    "derivative_weights",
    "elevate_degree",
    "end_condition_points",
    "evaluate_on_curves",
    "monomial_to_bernstein",
    "product_points",
    "Envelope",
    "control_polygon_value",
    "bezier_envelope",
    "greville_abscissae",
    "min_max_box",
    "nairn_peters_lutterkort_constant",
    "polygon_distance_bound",
    "second_differences",
    "BezierError",
    "IncompatibleCurvesError",
    "InvalidCurveError",
    "InconsistentConditionsError",
    "LinearCondition",
    "LinearSolution",
    "PiecewiseCurve",
    "common_breakpoints",
    "continuity_conditions",
    "derivative_condition",
    "solve_conditions",
    "NotNumericError",
    "number_dict",
    "real_roots",
    "value_at",
]
