r"""The constraint builder: from a trajectory request to the semi-algebraic system on Bézier control points.

Each flat output y described in the request gets a Bézier curve of the given degree N on
[0, T] with control points ``y_0 .. y_N``; initial and final derivative values fix the first
and last ones (the chapter's procedure: y(0) fixes y_0, y'(0) then fixes y_1, ...).  Every
constrained signal is a polynomial (or rational N/D) function of the flat outputs and
their derivatives, hence a Bézier curve whose control points are polynomials in the free
``y_j``; the bounds on those control points (optionally after degree elevation) form the
system, and the interior points not kept are existentially quantified.

A flat output may instead be piecewise (``"segments"``): Bézier segments joined with C^k
continuity, with waypoints at the junctions; its control points are ``y_<s>_<j>``, every linear
condition is solved exactly (:mod:`bezier.piecewise`), and each constraint holds on every
segment (see :func:`_piecewise_spec` and :func:`signal_pieces`).

>>> prob = build_problem({
...     "model": "double_integrator", "horizon": "1",
...     "flat_outputs": {"y": {"degree": 3, "initial": ["0", "0"], "final": ["1"]}},
...     "constraints": [{"signal": "u", "lower": "-10", "upper": "10"}]})
>>> prob.signals["u"]
['6*y_2', '-12*y_2 + 6']
>>> prob.formula
'6*y_2 >= -10 and 6*y_2 <= 10 and -12*y_2 + 6 >= -10 and -12*y_2 + 6 <= 10'
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Mapping

from bezier.curve import BezierCurve, bernstein_to_monomial, end_condition_points, evaluate_on_curves
from bezier.errors import InconsistentConditionsError, InvalidCurveError
from bezier.piecewise import (
    LinearCondition,
    PiecewiseCurve,
    common_breakpoints,
    continuity_conditions,
    derivative_condition,
    solve_conditions,
)
from cad.formula import Expr
from cad.poly import Poly
from cad.rationals import fraction_text

from .errors import InvalidProblemError
from .expressions import SignalContext, derivative_name
from .registry import _NAME, RESERVED_NAMES, get_model, validate_model
from .values import exact_number, read_polynomial

__all__ = ["build_problem", "Problem", "parse_request", "ParsedRequest", "OutputSpec", "ConstraintSpec",
           "Segment", "SignalPiece", "signal_pieces", "output_curve", "MAX_DEGREE", "MAX_ELEVATION", "MAX_SEGMENTS",
           "MAX_PIECEWISE_POINTS"]

MAX_DEGREE = 64
MAX_ELEVATION = 256
MAX_SEGMENTS = 64
MAX_PIECEWISE_POINTS = 256  # control points of all segments of one output: 64 cubics, or 16 of degree 15

_REQUEST_OUTPUT_KEYS = {"degree", "initial", "final", "bounds", "via", "segments", "continuity", "waypoints"}
_SEGMENT_KEYS = {"duration", "degree"}
_VIA_KEYS = {"t", "value", "derivative"}
_CONSTRAINT_KEYS = {"signal", "lower", "upper", "strict", "elevate", "semantics"}
SEMANTICS = ("control_polygon", "exact")


# ---------------------------------------------------------------------------- parsed request
@dataclass
class OutputSpec:
    """One flat output of the request: its curve's control points (fixed values or free names)."""

    name: str
    degree: int
    initial: list[Poly]
    final: list[Poly]
    bounds: dict[int, tuple[Poly | None, Poly | None]]
    via: list[tuple[Fraction, int, Poly]] = field(default_factory=list)  # y^(k)(t) = value
    control_points: list[Poly] = field(default_factory=list)
    free: list[str] = field(default_factory=list)
    # a piecewise output (``segments`` given): its segments, C^k order and junction values (y, y', ...)
    segments: list[Segment] | None = None
    continuity: int = 0
    waypoints: list[list[Poly]] = field(default_factory=list)
    segment_bounds: dict[tuple[int, int], tuple[Poly | None, Poly | None]] = field(default_factory=dict)
    residual: list[tuple[Poly, str]] = field(default_factory=list)  # conditions left on parameters: p = 0

    def curve(self, horizon: Fraction) -> BezierCurve:
        return BezierCurve(self.control_points, horizon)

    @property
    def piecewise(self) -> bool:
        return self.segments is not None


@dataclass
class Segment:
    """One Bézier segment of a piecewise output: its duration, degree, control-point names and values."""

    duration: Fraction
    degree: int
    names: list[str]
    control_points: list[Poly] = field(default_factory=list)


_INDEX = re.compile(r"0|[1-9][0-9]*")  # ASCII digits, no leading zero: one spelling per index


def bound_key_point(name: str, key: object, piecewise: bool) -> tuple[int, ...] | None:
    """The control point a key of ``bounds`` names: (j,) for ``j`` or ``name_j``; on a piecewise output
    (s, j) for ``s_j`` or ``name_s_j``; None when the key has neither form."""
    text = str(key)
    if text.startswith(f"{name}_"):
        text = text[len(name) + 1:]
    parts = text.split("_")
    if len(parts) != (2 if piecewise else 1) or not all(_INDEX.fullmatch(part) for part in parts):
        return None
    return tuple(int(part) for part in parts)


def output_curve(spec: OutputSpec, horizon: Fraction) -> PiecewiseCurve:
    """The curve of a flat output as a piecewise curve (one segment for the single-curve form)."""
    if spec.segments is None:
        return PiecewiseCurve([spec.curve(horizon)])
    return PiecewiseCurve(BezierCurve(seg.control_points, seg.duration) for seg in spec.segments)


@dataclass
class ConstraintSpec:
    """One constraint ``lower (<|<=) signal (<|<=) upper`` of the request."""

    index: int
    signal: str
    expr: Expr
    lower: Poly | None
    upper: Poly | None
    strict: bool
    elevate: int
    semantics: str = "control_polygon"

    @property
    def rational(self) -> bool:
        return not self.expr.den.is_constant()

    @property
    def varies_with_time(self) -> bool:
        """Whether a bound is a polynomial in the time t."""
        return any(b is not None and TIME in b.variables() for b in (self.lower, self.upper))


@dataclass
class ParsedRequest:
    """A validated request: model, parameter values, horizon, flat-output curves and constraints."""

    model: dict[str, Any]
    values: dict[str, Fraction]
    symbolic: list[str]
    horizon: Fraction
    outputs: dict[str, OutputSpec]
    constraints: list[ConstraintSpec]
    context: SignalContext
    horizon_symbol: str | None = None  # a symbolic horizon (minimum time): curves are then on [0, 1] in tau


def _require_dict(value: object, fld: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise InvalidProblemError("expected an object", fld, value)
    return value


def _require_list(value: object, fld: str) -> list[Any]:
    if not isinstance(value, list):
        raise InvalidProblemError("expected a list", fld, value)
    return value


def _known_keys(d: Mapping[str, Any], known: set[str] | frozenset[str], fld: str, expected: str | None = None) -> None:
    """Refuse keys of ``d`` outside ``known``, naming the first of them."""
    extra = set(d) - known
    if extra:
        raise InvalidProblemError(f"unknown keys {sorted(extra)} ({expected or f'expected {sorted(known)}'})",
                                  f"{fld}.{sorted(extra)[0]}", None)


def _count(value: object, fld: str, top: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= top:
        raise InvalidProblemError(f"expected an integer in 0..{top}", fld, value)
    return value


def _model_of(request: Mapping[str, Any]) -> dict[str, Any]:
    m = request.get("model")
    if isinstance(m, str):
        return get_model(m)
    if isinstance(m, dict):
        return validate_model(m, "model")
    raise InvalidProblemError("model must be a built-in model name or a model object", "model", m)


def _parameters(request: Mapping[str, Any], model: dict[str, Any],
                numeric_symbolic: bool) -> tuple[dict[str, Fraction], list[str]]:
    outputs = model["flat_outputs"]
    taken = set(outputs) | set(model["signals"])
    model_params = {p["name"]: p for p in model["parameters"]}

    symbolic_in = _require_list(request.get("symbolic_parameters", []), "symbolic_parameters")
    symbolic: list[str] = []
    for i, s in enumerate(symbolic_in):
        fld = f"symbolic_parameters.{i}"
        if not isinstance(s, str) or not _NAME.match(s) or s in RESERVED_NAMES:
            raise InvalidProblemError(f"a symbolic parameter must be an identifier, got {s!r}", fld, s)
        if s in taken:
            raise InvalidProblemError(f"{s!r} is a flat output or a signal of the model, not a parameter", fld, s)
        head, sep, tail = s.rpartition("_")
        if sep and head in outputs and tail.isdigit():
            raise InvalidProblemError(f"{s!r} is the name of a control point", fld, s)
        if s in symbolic:
            raise InvalidProblemError(f"{s!r} is listed twice", fld, s)
        symbolic.append(s)

    given = _require_dict(request.get("parameters", {}), "parameters")
    values: dict[str, Fraction] = {}
    for name, p in model_params.items():
        if p["default"] is not None:
            values[name] = exact_number(p["default"], f"model.parameters.{name}.default")
    for name, v in given.items():
        if name not in model_params and name not in symbolic:
            known = ", ".join(sorted(model_params)) or "none"
            raise InvalidProblemError(f"unknown parameter {name!r} (model parameters: {known}; other names "
                                      "must be listed in symbolic_parameters)", f"parameters.{name}", name)
        values[name] = exact_number(v, f"parameters.{name}")
    if numeric_symbolic:
        # checking a trajectory: every symbolic parameter needs a value
        for s in symbolic:
            if s not in values or (s in model_params and s not in given):
                raise InvalidProblemError(f"give a value to the symbolic parameter {s!r} in parameters",
                                          f"parameters.{s}", s)
        symbolic = []
    else:
        for s in symbolic:
            values.pop(s, None)
    for name in model_params:
        if name not in values and name not in symbolic:
            raise InvalidProblemError(f"parameter {name!r} has no default: give a value or list it in "
                                      "symbolic_parameters", f"parameters.{name}", name)
    return values, symbolic


def _bound_poly(value: object, fld: str, values: Mapping[str, Fraction], symbolic: list[str],
                time: bool = False) -> Poly:
    p = read_polynomial(value, fld).substitute(dict(values))
    extra = p.variables() - set(symbolic) - ({TIME} if time else set())
    if extra:
        also = " and the time t" if time else ""
        raise InvalidProblemError(f"unknown names {sorted(extra)}: a value here may only use parameters{also}",
                                  fld, value)
    return p


# A constraint's bound may vary with the time t (a name no model may use: see models.registry).
TIME = "t"


def bound_curve(bound: Poly, horizon: Fraction, start: Fraction = Fraction(0)) -> BezierCurve:
    """A time-varying bound b(t) on [start, start + D] as a Bézier curve in t - start on [0, D], of its own degree."""
    if start:
        bound = bound.substitute({TIME: Poly.var(TIME) + start})
    co = bound.coefficients(TIME)
    # a zero bound has no coefficients at all: it is the constant curve 0
    return BezierCurve.from_monomial([co.get(k, Poly()) for k in range(max(co, default=0) + 1)], horizon)


def _fix_control_points(spec: OutputSpec, horizon: Fraction | Poly, fld: str) -> None:
    try:
        cps = end_condition_points(spec.degree, horizon, spec.initial, spec.final)
    except InvalidCurveError as e:
        raise InvalidProblemError(str(e), fld, spec.degree) from None
    spec.control_points = []
    spec.free = []
    for j, c in enumerate(cps):
        if c is None:
            name = f"{spec.name}_{j}"
            spec.control_points.append(Poly.var(name))
            spec.free.append(name)
        else:
            spec.control_points.append(c)


def _output_spec(name: str, raw: object, fld: str, values: Mapping[str, Fraction], symbolic: list[str],
                 degree: int | list[int] | None, horizon: Fraction,
                 horizon_symbol: str | None = None) -> OutputSpec:
    # an explicit null is an absent key, as in the service's schema (generated clients send them)
    d = {key: v for key, v in _require_dict(raw if raw is not None else {}, fld).items() if v is not None}
    _known_keys(d, _REQUEST_OUTPUT_KEYS, fld)
    if "segments" in d or isinstance(degree, list):
        return _piecewise_spec(name, d, fld, values, symbolic, degree, horizon, horizon_symbol)
    for key in ("continuity", "waypoints"):
        if key in d:
            raise InvalidProblemError(f"{key} belongs to a piecewise output: give its segments "
                                      "[{\"duration\", \"degree\"}, ...] instead of one degree", f"{fld}.{key}", d[key])
    n = _degree_of(d, degree if isinstance(degree, int) else None, fld, "Bézier curve")
    initial = [_bound_poly(v, f"{fld}.initial.{i}", values, symbolic)
               for i, v in enumerate(_require_list(d.get("initial", []), f"{fld}.initial"))]
    final = [_bound_poly(v, f"{fld}.final.{i}", values, symbolic)
             for i, v in enumerate(_require_list(d.get("final", []), f"{fld}.final"))]
    bounds: dict[int, tuple[Poly | None, Poly | None]] = {}
    for key, box in _require_dict(d.get("bounds", {}), f"{fld}.bounds").items():
        bf = f"{fld}.bounds.{key}"
        point = bound_key_point(name, key, piecewise=False)
        if point is None or point[0] > n:
            raise InvalidProblemError(f"a bound key must be a control point index 0..{n} or a name {name}_j",
                                      bf, key)
        if point[0] in bounds:
            raise InvalidProblemError(f"two bound keys name the control point {name}_{point[0]}", bf, key)
        bounds[point[0]] = _bound_pair(box, bf, values, symbolic)
    via: list[tuple[Fraction, int, Poly]] = []
    for i, w in enumerate(_require_list(d.get("via", []), f"{fld}.via")):
        wf = f"{fld}.via.{i}"
        if horizon_symbol is not None:
            raise InvalidProblemError("via conditions need a numeric horizon", wf, w)
        w, t_i = _via_time(w, wf, horizon)
        order = _count(w.get("derivative", 0), f"{wf}.derivative", n)
        via.append((t_i, order, _bound_poly(w["value"], f"{wf}.value", values, symbolic)))
    spec = OutputSpec(name, n, initial, final, bounds, via)
    _fix_control_points(spec, Poly.var(horizon_symbol) if horizon_symbol else horizon, fld)
    for j in bounds:
        if f"{name}_{j}" not in spec.free:
            raise InvalidProblemError(f"control point {name}_{j} is fixed by the initial/final conditions; "
                                      "bound only free control points", f"{fld}.bounds.{j}", j)
    return spec


def _degree_of(d: Mapping[str, Any], given: int | None, fld: str, what: str, least: int = 0) -> int:
    """The degree in ``d["degree"]``, in least..MAX_DEGREE, which must agree with ``given`` (the count of
    control points given minus one), or ``given`` alone (in the same range)."""
    if "degree" in d:
        n = _count(d["degree"], f"{fld}.degree", MAX_DEGREE)
        if given is not None and given != n:
            raise InvalidProblemError(f"degree {n} but {given + 1} control points were given", f"{fld}.degree", n)
    elif given is not None:
        n = given
    else:
        raise InvalidProblemError(f"the degree of the {what} is required", f"{fld}.degree", None)
    if not least <= n <= MAX_DEGREE:
        raise InvalidProblemError(f"the degree of a {what} is {least}..{MAX_DEGREE}", f"{fld}.degree", n)
    return n


def _via_time(w: object, wf: str, horizon: Fraction) -> tuple[dict[str, Any], Fraction]:
    """A via condition {"t", "value", "derivative"} read, and its time, in [0, horizon]."""
    w = _require_dict(w, wf)
    extra = set(w) - _VIA_KEYS
    if extra or "t" not in w or "value" not in w:
        raise InvalidProblemError(f"a via condition is {{\"t\", \"value\", \"derivative\"}} (unknown or "
                                  f"missing keys: {sorted(extra) or sorted({'t', 'value'} - set(w))})", wf, w)
    t_i = exact_number(w["t"], f"{wf}.t")
    if not 0 <= t_i <= horizon:
        raise InvalidProblemError(f"the time of a via condition must lie in [0, T] = [0, {horizon}]", f"{wf}.t", w["t"])
    return w, t_i


def _bound_pair(box: object, bf: str, values: Mapping[str, Fraction], symbolic: list[str]
                ) -> tuple[Poly | None, Poly | None]:
    """A bound [lower, upper] of a control point, either may be null."""
    pair = _require_list(box, bf)
    if len(pair) != 2:
        raise InvalidProblemError("a bound is a pair [lower, upper] (either may be null)", bf, box)
    lo = None if pair[0] is None else _bound_poly(pair[0], f"{bf}.0", values, symbolic)
    hi = None if pair[1] is None else _bound_poly(pair[1], f"{bf}.1", values, symbolic)
    return lo, hi


def _values_list(raw: object, fld: str, values: Mapping[str, Fraction], symbolic: list[str]) -> list[Poly]:
    return [_bound_poly(v, f"{fld}.{i}", values, symbolic) for i, v in enumerate(_require_list(raw, fld))]


def _piecewise_spec(name: str, d: dict[str, Any], fld: str, values: Mapping[str, Fraction], symbolic: list[str],
                    degrees: int | list[int] | None, horizon: Fraction, horizon_symbol: str | None) -> OutputSpec:
    """A flat output made of Bézier segments joined with C^k continuity (see the README, "Piecewise outputs").

    Control point j of segment s is named ``<output>_<s>_<j>`` (both 0-based). Every condition
    (initial, final, continuity, waypoints, via) is a linear equation on those points; they are
    solved exactly (:func:`bezier.piecewise.solve_conditions`), so determined points are
    polynomials in the free ones and the parameters. Preferred as determined, in this order: the
    first k+1 points of each later segment (continuity), the first points of segment 0 (initial),
    the last points of the last segment (final), the last points of a segment before a waypoint,
    then, for a via condition, the first point of its segment no other condition determines.
    """
    if "degree" in d:  # also when the degrees come from control points (a check): the same rule
        raise InvalidProblemError("give one degree (a single curve) or segments, not both", f"{fld}.degree",
                                  d["degree"])
    sf = f"{fld}.segments"
    if "segments" not in d:
        raise InvalidProblemError("a piecewise output needs its segments [{\"duration\", \"degree\"}, ...] "
                                  "(the durations are not implied by control points)", sf, None)
    raw_segments = _require_list(d["segments"], sf)
    if not 1 <= len(raw_segments) <= MAX_SEGMENTS:
        raise InvalidProblemError(f"expected 1..{MAX_SEGMENTS} segments", sf, len(raw_segments))
    if horizon_symbol is not None:
        raise InvalidProblemError("a piecewise output needs a numeric horizon (the sum of its durations)", sf, None)
    if isinstance(degrees, list) and len(degrees) != len(raw_segments):
        raise InvalidProblemError(f"{len(raw_segments)} segments but control points for {len(degrees)} were given",
                                  f"control_points.{name}", len(degrees))
    segments: list[Segment] = []
    for s, raw in enumerate(raw_segments):
        f = f"{sf}.{s}"
        seg = _require_dict(raw, f)
        _known_keys(seg, _SEGMENT_KEYS, f, "a segment is {\"duration\", \"degree\"}")
        if "duration" not in seg:
            raise InvalidProblemError("a segment needs its duration", f"{f}.duration", None)
        duration = exact_number(seg["duration"], f"{f}.duration")
        if duration <= 0:
            raise InvalidProblemError("a duration must be positive", f"{f}.duration", seg["duration"])
        n = _degree_of(seg, degrees[s] if isinstance(degrees, list) else None, f, "segment", least=1)
        segments.append(Segment(duration, n, [f"{name}_{s}_{j}" for j in range(n + 1)]))
    points = sum(g.degree + 1 for g in segments)
    if points > MAX_PIECEWISE_POINTS:
        raise InvalidProblemError(f"{points} control points in the segments of one output; at most "
                                  f"{MAX_PIECEWISE_POINTS} (building grows with segments times degree)", sf, points)
    total = sum((g.duration for g in segments), Fraction(0))
    if total != horizon:
        raise InvalidProblemError(f"the segments' durations sum to {fraction_text(total)} but the horizon is "
                                  f"{fraction_text(horizon)}", sf, fraction_text(total))
    last = len(segments) - 1
    if last and "continuity" not in d:
        raise InvalidProblemError("continuity is required with several segments: the order k of the C^k "
                                  "continuity at every junction (0: position only)", f"{fld}.continuity", None)
    k = _count(d.get("continuity", 0), f"{fld}.continuity", MAX_DEGREE)
    low = min(g.degree for g in segments)
    if k > low:
        s_low = next(i for i, g in enumerate(segments) if g.degree == low)
        raise InvalidProblemError(f"C^{k} continuity needs every segment of degree at least {k}; segment {s_low} "
                                  f"has degree {low}", f"{fld}.continuity", k)
    initial = _values_list(d.get("initial", []), f"{fld}.initial", values, symbolic)
    final = _values_list(d.get("final", []), f"{fld}.final", values, symbolic)
    for key, vals, g in (("initial", initial, segments[0]), ("final", final, segments[-1])):
        if len(vals) > g.degree + 1:
            raise InvalidProblemError(f"{len(vals)} {key} values, but a segment of degree {g.degree} has derivatives "
                                      f"of order 0..{g.degree} only", f"{fld}.{key}", len(vals))
    raw_wp = _require_list(d.get("waypoints", []), f"{fld}.waypoints")
    if raw_wp and len(raw_wp) != last:
        raise InvalidProblemError(f"waypoints has one entry per junction: {last} for {last + 1} segments (use [] for "
                                  "a junction without one)", f"{fld}.waypoints", len(raw_wp))
    waypoints: list[list[Poly]] = []
    for i, w in enumerate(raw_wp):
        wf = f"{fld}.waypoints.{i}"
        vals = _values_list(w, wf, values, symbolic)
        top = min(segments[i].degree, segments[i + 1].degree)
        if len(vals) > top + 1:
            raise InvalidProblemError(f"a waypoint gives y, y', ... up to the degree of its segments ({top})", wf,
                                      len(vals))
        waypoints.append(vals)
    curve_starts = [Fraction(0)]
    for g in segments:
        curve_starts.append(curve_starts[-1] + g.duration)
    via: list[tuple[Fraction, int, Poly]] = []
    via_at: list[tuple[list[int], str]] = []
    for i, w in enumerate(_require_list(d.get("via", []), f"{fld}.via")):
        wf = f"{fld}.via.{i}"
        w, t_i = _via_time(w, wf, horizon)
        inside = [s for s in range(last + 1) if curve_starts[s] <= t_i <= curve_starts[s + 1]]
        order = _count(w.get("derivative", 0), f"{wf}.derivative", min(segments[s].degree for s in inside))
        via.append((t_i, order, _bound_poly(w["value"], f"{wf}.value", values, symbolic)))
        via_at.append((inside, wf))
    spec = OutputSpec(name, segments[0].degree, initial, final, {}, via, segments=segments, continuity=k,
                      waypoints=waypoints)
    _solve_piecewise(spec, curve_starts, via_at, fld)
    for key, box in _require_dict(d.get("bounds", {}), f"{fld}.bounds").items():
        bf = f"{fld}.bounds.{key}"
        point = bound_key_point(name, key, piecewise=True)
        if point is None or point[0] > last or point[1] > segments[point[0]].degree:
            raise InvalidProblemError(f"a bound key of a piecewise output is a control point {name}_<s>_<j> (or "
                                      "<s>_<j>): segment s, index j", bf, key)
        s_i, j = point
        if (s_i, j) in spec.segment_bounds:
            raise InvalidProblemError(f"two bound keys name the control point {name}_{s_i}_{j}", bf, key)
        pair = _bound_pair(box, bf, values, symbolic)
        if segments[s_i].names[j] not in spec.free:
            raise InvalidProblemError(f"control point {segments[s_i].names[j]} is determined by the output's "
                                      "conditions; bound only free control points", bf, key)
        spec.segment_bounds[(s_i, j)] = pair
    return spec


def _solve_piecewise(spec: OutputSpec, starts: list[Fraction], via_at: list[tuple[list[int], str]],
                     fld: str) -> None:
    """Every linear condition of a piecewise output, solved exactly: the control points in terms of the free ones."""
    segs = spec.segments or []
    last, k = len(segs) - 1, spec.continuity
    conds: list[LinearCondition] = []
    for i, v in enumerate(spec.initial):
        conds.append(derivative_condition(segs[0].names, segs[0].duration, i, 0, v, f"{fld}.initial.{i}"))
    for s in range(last):
        a, b = segs[s], segs[s + 1]
        conds += continuity_conditions(a.names, a.duration, b.names, b.duration, k,
                                       f"{fld}.continuity (junction {s + 1} at t = {fraction_text(starts[s + 1])})")
    for s, vals in enumerate(spec.waypoints):
        a, b = segs[s], segs[s + 1]
        for q, v in enumerate(vals):
            # both sides: an order above k is not implied by the continuity, so it holds from the left and the right
            conds.append(derivative_condition(a.names, a.duration, q, a.duration, v, f"{fld}.waypoints.{s}.{q}"))
            conds.append(derivative_condition(b.names, b.duration, q, 0, v, f"{fld}.waypoints.{s}.{q}"))
    for i, v in enumerate(spec.final):
        g = segs[-1]
        conds.append(derivative_condition(g.names, g.duration, i, g.duration, v, f"{fld}.final.{i}"))
    for (t_i, q, v), (inside, wf) in zip(spec.via, via_at, strict=True):
        for s in inside:
            c = derivative_condition(segs[s].names, segs[s].duration, q, t_i - starts[s], v, wf)
            # a via condition determines a point of its own segment, not one of a neighbour it reaches
            conds.append(LinearCondition(c.weights, c.value, c.label, frozenset(segs[s].names)))
    preference: list[str] = []
    for s in range(1, last + 1):
        preference += segs[s].names[:k + 1]
    preference += segs[0].names[:len(spec.initial)]
    preference += segs[-1].names[::-1][:len(spec.final)]
    for s, vals in enumerate(spec.waypoints):
        preference += segs[s].names[::-1][:len(vals)]
    natural = [x for g in segs for x in g.names]
    order = list(dict.fromkeys(preference + natural))
    try:
        sol = solve_conditions(order, conds)
    except InconsistentConditionsError as e:
        label = str(e.value)
        raise InvalidProblemError(str(e), label.split(" (")[0], None) from None
    for g in segs:
        g.control_points = [sol.values[x] for x in g.names]
    free = set(sol.free)
    spec.free = [x for x in natural if x in free]
    spec.residual = sol.residual
    spec.control_points = []


def _check_names(outputs: Mapping[str, OutputSpec], model: Mapping[str, Any], symbolic: list[str]) -> None:
    """Control-point names must be no other name of the problem: y_1_2 (segment 1 of a piecewise y) is also point 2
    of an output named y_1, and may be a parameter's name."""
    taken: dict[str, str] = {}
    for y in model["flat_outputs"]:
        taken[y] = f"the flat output {y!r}"
    for p in model["parameters"]:
        taken[p["name"]] = f"the parameter {p['name']!r}"
    for sname in model["signals"]:
        taken[sname] = f"the signal {sname!r}"
    for sp in symbolic:
        taken.setdefault(sp, f"the symbolic parameter {sp!r}")
    for y, spec in outputs.items():
        names = ([x for g in spec.segments for x in g.names] if spec.segments is not None
                 else [f"{y}_{j}" for j in range(spec.degree + 1)])
        where = "segments" if spec.segments is not None else "degree"
        for x in names:
            if x in taken:
                raise InvalidProblemError(f"control point {x} of {y} would have the name of {taken[x]}; rename it",
                                          f"flat_outputs.{y}.{where}", x)
        for x in names:
            taken[x] = f"a control point of {y!r}"


def parse_request(request: Mapping[str, Any], numeric: bool = False,
                  degrees: Mapping[str, int | list[int]] | None = None) -> ParsedRequest:
    """Validate a trajectory request.

    ``numeric`` (trajectory check): symbolic parameters must have values. ``degrees`` gives
    the degrees implied by numeric control points, for outputs the request may leave undescribed
    (a list of degrees, one per segment, for a piecewise output).
    """
    if not isinstance(request, Mapping):
        raise InvalidProblemError("the request must be an object", None, request)
    model = _model_of(request)
    values, symbolic = _parameters(request, model, numeric)
    raw_horizon = request.get("horizon", 1)
    horizon_symbol: str | None = None
    if isinstance(raw_horizon, str) and raw_horizon.strip() in symbolic:
        # minimum time: the curves live on [0, 1] in tau = t/T and every d/dt is (1/T) d/dtau
        horizon_symbol = raw_horizon.strip()
        horizon = Fraction(1)
    else:
        horizon = exact_number(raw_horizon, "horizon")
        if horizon <= 0:
            raise InvalidProblemError("the horizon T must be positive", "horizon", raw_horizon)

    outputs_in = _require_dict(request.get("flat_outputs", {}), "flat_outputs")
    names = list(outputs_in) + [y for y in (degrees or {}) if y not in outputs_in]
    outputs: dict[str, OutputSpec] = {}
    for y in names:
        fld = f"flat_outputs.{y}" if y in outputs_in else f"control_points.{y}"
        if y not in model["flat_outputs"]:
            known = ", ".join(model["flat_outputs"])
            raise InvalidProblemError(f"{y!r} is not a flat output of the model ({known})", fld, y)
        outputs[y] = _output_spec(y, outputs_in.get(y), fld, values, symbolic, (degrees or {}).get(y), horizon,
                                  horizon_symbol)

    if any(spec.piecewise for spec in outputs.values()):
        # single-curve names y_j were always checked against parameters; y_s_j may meet other names
        _check_names(outputs, model, symbolic)
    context = SignalContext(model, values, set(symbolic))
    constraints: list[ConstraintSpec] = []
    raw_constraints = _require_list(request.get("constraints"), "constraints")
    if not raw_constraints:
        raise InvalidProblemError("at least one constraint is needed", "constraints", raw_constraints)
    for i, c in enumerate(raw_constraints):
        fld = f"constraints.{i}"
        c = _require_dict(c, fld)
        _known_keys(c, _CONSTRAINT_KEYS, fld)
        text = c.get("signal")
        if not isinstance(text, str) or not text.strip():
            raise InvalidProblemError("signal must be a signal name or an expression", f"{fld}.signal", text)
        expr = context.parse(text, f"{fld}.signal")
        for y in SignalContext.outputs_of(expr):
            if y not in outputs:
                raise InvalidProblemError(f"the signal uses the flat output {y!r}, which the request does not "
                                          f"describe (add flat_outputs.{y})", f"{fld}.signal", text)
        lower = None if c.get("lower") is None else _bound_poly(c["lower"], f"{fld}.lower", values, symbolic, True)
        upper = None if c.get("upper") is None else _bound_poly(c["upper"], f"{fld}.upper", values, symbolic, True)
        if lower is None and upper is None:
            raise InvalidProblemError("a constraint needs a lower or an upper bound", fld, c)
        strict = c.get("strict", False)
        if not isinstance(strict, bool):
            raise InvalidProblemError("strict must be true or false", f"{fld}.strict", strict)
        elevate = _count(c.get("elevate", 0), f"{fld}.elevate", MAX_ELEVATION)
        semantics = c.get("semantics") or request.get("semantics") or "control_polygon"
        if semantics not in SEMANTICS:
            where = f"{fld}.semantics" if "semantics" in c else "semantics"
            raise InvalidProblemError(f"semantics must be one of {', '.join(SEMANTICS)}", where, semantics)
        constraints.append(ConstraintSpec(i, text, expr, lower, upper, strict, elevate, semantics))
    if horizon_symbol is not None and any(c.varies_with_time for c in constraints):
        raise InvalidProblemError("a bound that varies with t needs a numeric horizon", "horizon", raw_horizon)
    return ParsedRequest(model, values, symbolic, horizon, outputs, constraints, context, horizon_symbol)


# ---------------------------------------------------------------------------- symbolic horizon
def inverse_name(horizon_symbol: str) -> str:
    """The name standing for 1/T while signals are built (cleared before any relation is kept)."""
    return f"{horizon_symbol}__inv"


def clear_inverse(p: Poly, horizon_symbol: str) -> Poly:
    """T^d * p with every (1/T)^j T^d written T^(d-j): the same sign as p, since T > 0."""
    inv = inverse_name(horizon_symbol)
    d = p.degree(inv) if inv in p.variables() else 0
    if d == 0:
        return p
    T = Poly.var(horizon_symbol)
    out = Poly()
    for j, c in p.coefficients(inv).items():
        out = out + c * T ** (d - j)
    return out


# ---------------------------------------------------------------------------- signal curves
def signal_curves(parsed: ParsedRequest, expr: Expr) -> tuple[BezierCurve, BezierCurve | None]:
    """The Bézier curves of the numerator and (for a rational signal) the denominator of ``expr``."""
    T = parsed.horizon
    curves: dict[str, BezierCurve] = {}
    inverse = Poly.var(inverse_name(parsed.horizon_symbol)) if parsed.horizon_symbol else None
    for y, top in SignalContext.outputs_of(expr).items():
        base = parsed.outputs[y].curve(T)
        for k in range(top + 1):
            d = base.derivative(k)
            curves[derivative_name(y, k)] = d if inverse is None or k == 0 else d * inverse ** k
    num = evaluate_on_curves(expr.num, curves, T)
    if expr.den.is_constant():
        return num / expr.den.constant_value(), None
    return num, evaluate_on_curves(expr.den, curves, T)


@dataclass(frozen=True)
class SignalPiece:
    """A signal on ``[start, end]``: the Bézier curves (in t - start, on [0, end - start]) of its numerator and
    denominator (None for a polynomial signal)."""

    start: Fraction
    end: Fraction
    num: BezierCurve
    den: BezierCurve | None


def signal_pieces(parsed: ParsedRequest, expr: Expr) -> list[SignalPiece]:
    """``expr`` piece by piece: one piece between consecutive breakpoints of the flat outputs it uses.

    A signal of single-curve outputs is one piece on [0, T] (:func:`signal_curves`); one of a piecewise
    output has a piece per segment; one of several piecewise outputs a piece per interval of the union of
    their breakpoints (each output's segment cut there by de Casteljau, exactly).
    """
    T = parsed.horizon
    used = SignalContext.outputs_of(expr)
    if parsed.horizon_symbol is not None or not any(parsed.outputs[y].piecewise for y in used):
        num, den = signal_curves(parsed, expr)
        return [SignalPiece(Fraction(0), T, num, den)]
    whole = {y: output_curve(parsed.outputs[y], T) for y in used}
    cuts = common_breakpoints(whole.values())
    out: list[SignalPiece] = []
    for a, b in zip(cuts, cuts[1:], strict=False):
        curves: dict[str, BezierCurve] = {}
        for y, top in used.items():
            base = whole[y].restrict(a, b)
            for k in range(top + 1):
                curves[derivative_name(y, k)] = base.derivative(k)
        num = evaluate_on_curves(expr.num, curves, b - a)
        if expr.den.is_constant():
            out.append(SignalPiece(a, b, num / expr.den.constant_value(), None))
        else:
            out.append(SignalPiece(a, b, num, evaluate_on_curves(expr.den, curves, b - a)))
    return out


# ---------------------------------------------------------------------------- the problem
@dataclass(frozen=True)
class Problem:
    """The semi-algebraic description of the feasible control points, ready for :func:`cad.qe.qe`."""

    model: str
    horizon: Fraction
    control_points: dict[str, Any]  # output -> [texts], or [[texts] per segment] for a piecewise output
    signals: dict[str, Any]  # signal -> Bernstein coefficients, or a list of them per piece
    denominators: dict[str, Any]
    system: list[str]
    formula: str
    variables: list[str] | None
    parameters: list[str]
    free_variables: list[str]
    quantified: list[str]
    horizon_symbol: str | None = None  # minimum time: the horizon is this parameter (signals use NAME__inv = 1/T)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "model": self.model,
            "horizon": self.horizon_symbol or fraction_text(self.horizon),
            "horizon_symbol": self.horizon_symbol,
            "control_points": {k: _copy(v) for k, v in self.control_points.items()},
            "signals": {k: _copy(v) for k, v in self.signals.items()},
            "denominators": {k: _copy(v) for k, v in self.denominators.items()},
            "system": list(self.system),
            "formula": self.formula,
            "variables": None if self.variables is None else list(self.variables),
            "parameters": list(self.parameters),
            "free_variables": list(self.free_variables),
            "quantified": list(self.quantified),
        }


def _copy(v: list[Any]) -> list[Any]:
    return [list(x) if isinstance(x, list) else x for x in v]


def _control_point_texts(spec: OutputSpec) -> list[Any]:
    if spec.segments is None:
        return [str(p) for p in spec.control_points]
    return [[str(p) for p in g.control_points] for g in spec.segments]


class _System:
    """Relations ``lhs op rhs`` in order, without duplicates, true constant ones dropped."""

    def __init__(self, horizon_symbol: str | None = None) -> None:
        self.texts: list[str] = []
        self.variables: set[str] = set()
        self._keys: set[tuple[frozenset[Any], str]] = set()
        self.everywhere: list[tuple[Poly, str]] = []  # p(tau) op 0 for every tau in [0, 1]
        self.horizon_symbol = horizon_symbol

    def add_everywhere(self, curve: BezierCurve, op: str, rhs: Poly | int = 0) -> None:
        """``curve(t) op rhs`` for every t in [0, T] (exact semantics), in normalised time tau = t/T."""
        coeffs = bernstein_to_monomial(curve.control_points)  # in tau = t/T, not in t
        p = sum((c * Poly.var(TAU) ** k for k, c in enumerate(coeffs)), Poly()) - rhs
        if self.horizon_symbol is not None:
            p = clear_inverse(p, self.horizon_symbol)
        if p.is_constant():
            self.add(p, op)
            return
        self.everywhere.append((p, op))
        self.variables |= p.variables() - {TAU}

    def everywhere_text(self) -> str:
        """The exact-in-time relations as one universally quantified formula ("" when there are none)."""
        if not self.everywhere:
            return ""
        body = " and ".join(f"{p} {op} 0" for p, op in self.everywhere)
        return f"(forall {TAU}: {TAU} < 0 or {TAU} > 1 or ({body}))"

    def add(self, lhs: Poly, op: str, rhs: Poly | int = 0) -> None:
        if self.horizon_symbol is not None:
            inv = inverse_name(self.horizon_symbol)
            if inv in (lhs - rhs).variables():
                lhs, rhs = clear_inverse(lhs - rhs, self.horizon_symbol), 0
        diff = lhs - rhs
        if diff.is_constant():
            v = diff.constant_value()
            holds = {">": v > 0, ">=": v >= 0, "<": v < 0, "<=": v <= 0, "=": v == 0}[op]
            if holds:
                return
        scale, prim = diff.primitive_integer()
        key_op = op if scale >= 0 else {">": "<", ">=": "<=", "<": ">", "<=": ">=", "=": "="}[op]
        key = (frozenset(prim.terms.items()), key_op)
        if key in self._keys:
            return
        self._keys.add(key)
        self.texts.append(f"{lhs} {op} {rhs}")
        self.variables |= diff.variables()


def _add_constraint(system: _System, parsed: ParsedRequest, c: ConstraintSpec) -> list[SignalPiece]:
    """The relations of one constraint, on every piece of its signal (each piece a Bézier curve of its own)."""
    pieces = signal_pieces(parsed, c.expr)
    for piece in pieces:
        _add_piece(system, c, piece)
    return pieces


def _add_piece(system: _System, c: ConstraintSpec, piece: SignalPiece) -> None:
    num, den = piece.num, piece.den
    duration = piece.end - piece.start
    r = c.elevate
    gt, lt = (">", "<") if c.strict else (">=", "<=")
    exact = c.semantics == "exact"
    if c.varies_with_time:
        # b(t) is a Bézier curve of its own degree: the polygon of s - b (or N - b*D, with D > 0) is bounded
        den_c = den if den is not None else BezierCurve.constant(1, duration)
        sides = [(c.lower, gt, 1), (c.upper, lt, -1)]
        if den is not None and exact:
            system.add_everywhere(den, ">", 0)
        elif den is not None:
            for p in den.elevate_degree(r).control_points:
                system.add(p, ">", 0)
        for bound, op, _ in sides:
            if bound is None:
                continue
            diff = num - den_c * bound_curve(bound, duration, piece.start)
            if exact:
                system.add_everywhere(diff, op, 0)
            else:
                for p in diff.elevate_degree(r).control_points:
                    system.add(p, op, 0)
        return
    if den is None:
        if exact:
            if c.lower is not None:
                system.add_everywhere(num, gt, c.lower)
            if c.upper is not None:
                system.add_everywhere(num, lt, c.upper)
            return
        for p in num.elevate_degree(r).control_points:
            if c.lower is not None:
                system.add(p, gt, c.lower)
            if c.upper is not None:
                system.add(p, lt, c.upper)
        return
    # N/D within bounds with D > 0:  N - lower*D (>|>=) 0  and  N - upper*D (<|<=) 0
    if exact:
        system.add_everywhere(den, ">", 0)
        if c.lower is not None:
            system.add_everywhere(num - den * c.lower, gt, 0)
        if c.upper is not None:
            system.add_everywhere(num - den * c.upper, lt, 0)
        return
    for p in den.elevate_degree(r).control_points:
        system.add(p, ">", 0)
    low = [] if c.lower is None else list((num - den * c.lower).elevate_degree(r).control_points)
    up = [] if c.upper is None else list((num - den * c.upper).elevate_degree(r).control_points)
    for j in range(max(len(low), len(up))):
        if low:
            system.add(low[j], gt, 0)
        if up:
            system.add(up[j], lt, 0)


# The normalised time of exact-in-time constraints: tau = t/T in [0, 1]; a name no control point has
# (control points are named output_index, and model names are identifiers without a trailing "__").
TAU = "tau__"


def build_problem(request: Mapping[str, Any]) -> Problem:
    """The system of control-point relations of a trajectory request and the formula handed to the CAD engine.

    See issue 3 / docs/interfaces.md for the request shape.  Rational signals N/D add D > 0
    (on D's control points) and are cross-multiplied; constant relations that hold are dropped.
    A parameter listed in ``symbolic_parameters`` stays symbolic even if ``parameters`` gives
    it a value (so that one body serves both this and :func:`models.check.check_trajectory`).
    Only the symbolic parameters occurring in the system are reported in ``parameters``.

    A horizon naming a symbolic parameter (``"horizon": "T"``, ``"symbolic_parameters": ["T"]``)
    asks for minimum time: the curves live on [0, 1] in tau = t/T, every time derivative brings a
    factor 1/T, and each relation is multiplied by the power of T > 0 that clears it; T is ordered
    first, so the first level of the answer is the set of feasible horizons.

    A constraint (or the request) with ``"semantics": "exact"`` holds for every t in [0, T]: it
    becomes ``forall tau__: tau__ < 0 or tau__ > 1 or (s(tau__) op bound)`` in normalised time,
    the true feasible set; the default ``"control_polygon"`` bounds the Bernstein coefficients
    (the chapter's sufficient condition, tighter with ``elevate``), a subset of it. A bound may be
    a polynomial in the time ``t``: under control_polygon it is a Bézier curve of its own degree in t
    and the polygon of the difference is bounded; under exact it holds pointwise.
    """
    parsed = parse_request(request)
    system = _System(parsed.horizon_symbol)
    if parsed.horizon_symbol is not None:
        system.add(Poly.var(parsed.horizon_symbol), ">", 0)
    signals: dict[str, Any] = {}
    denominators: dict[str, Any] = {}
    for c in parsed.constraints:
        pieces = _add_constraint(system, parsed, c)
        if len(pieces) == 1:
            signals[c.signal] = [str(p) for p in pieces[0].num.control_points]
        else:  # a piecewise signal: the Bernstein coefficients of each piece, in time order
            signals[c.signal] = [[str(p) for p in piece.num.control_points] for piece in pieces]
        if pieces[0].den is not None:
            dens = [[str(p) for p in piece.den.control_points] for piece in pieces if piece.den is not None]
            denominators[c.signal] = dens[0] if len(pieces) == 1 else dens
    for spec in parsed.outputs.values():
        if spec.segments is not None:
            # piecewise: conditions are solved into the control points; what is left constrains parameters
            for p, _label in spec.residual:
                system.add(p, "=", 0)
            for (s_i, j), (lo, hi) in sorted(spec.segment_bounds.items()):
                point = spec.segments[s_i].control_points[j]
                if lo is not None:
                    system.add(point, ">=", lo)
                if hi is not None:
                    system.add(point, "<=", hi)
            continue
        curve = spec.curve(parsed.horizon)
        for t_i, k, value in spec.via:  # waypoints: y^(k)(t_i) = value, linear in the control points
            system.add(curve.derivative(k).evaluate(t_i), "=", value)
        for j, (lo, hi) in sorted(spec.bounds.items()):
            if lo is not None:
                system.add(spec.control_points[j], ">=", lo)
            if hi is not None:
                system.add(spec.control_points[j], "<=", hi)

    free = [v for spec in parsed.outputs.values() for v in spec.free]
    keep_in = request.get("keep")
    if keep_in is None:
        keep = list(free)
    else:
        keep = []
        for i, v in enumerate(_require_list(keep_in, "keep")):
            if v not in free:
                raise InvalidProblemError(f"{v!r} is not a free control point (free: {', '.join(free) or 'none'})",
                                          f"keep.{i}", v)
            if v in keep:
                raise InvalidProblemError(f"{v!r} is listed twice", f"keep.{i}", v)
            keep.append(v)
    variables: list[str] | None = None
    if request.get("variables") is not None:
        order = _require_list(request["variables"], "variables")
        if sorted(map(str, order)) != sorted(keep) or len(set(order)) != len(order):
            raise InvalidProblemError(f"variables must order exactly the kept control points {keep}",
                                      "variables", order)
        variables = [str(v) for v in order]
    quantified = [v for v in free if v not in keep and v in system.variables]
    parts = list(system.texts) + ([system.everywhere_text()] if system.everywhere else [])
    body = " and ".join(parts) if parts else "true"
    formula = f"exists {', '.join(quantified)}: {body}" if quantified else body
    parameters = [s for s in parsed.symbolic if s in system.variables]
    if parsed.horizon_symbol in parameters:  # the horizon comes first: its set is the first level
        parameters.remove(parsed.horizon_symbol)
        parameters.insert(0, parsed.horizon_symbol)
    return Problem(
        model=str(parsed.model.get("name", "custom")),
        horizon=parsed.horizon,
        control_points={y: _control_point_texts(spec) for y, spec in parsed.outputs.items()},
        signals=signals,
        denominators=denominators,
        system=parts,
        formula=formula,
        variables=variables,
        parameters=parameters,
        free_variables=keep,
        quantified=quantified,
        horizon_symbol=parsed.horizon_symbol,
    )

