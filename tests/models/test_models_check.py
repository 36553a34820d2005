"""Trajectory checks against an independent exact computation (sympy's real roots of the derivative)."""

from __future__ import annotations

import doctest
from fractions import Fraction
from math import comb

import pytest

import models.check
from cad.formula import parse_polynomial
from models.check import check_trajectory
from models.errors import InvalidProblemError

sympy = pytest.importorskip("sympy")
t = sympy.Symbol("t")


def R(q: Fraction | int | str) -> sympy.Rational:
    q = Fraction(q)
    return sympy.Rational(q.numerator, q.denominator)


def bezier_expr(cps: list[str], T: Fraction | int) -> sympy.Expr:
    """sum_j c_j binom(N,j) (1 - t/T)^(N-j) (t/T)^j, built directly from the definition."""
    n = len(cps) - 1
    tau = t / R(T)
    return sympy.expand(sum(R(c) * comb(n, j) * (1 - tau) ** (n - j) * tau ** j for j, c in enumerate(cps)))


def in_interval(value: sympy.Expr, interval: list[str]) -> bool:
    return bool(R(interval[0]) <= value <= R(interval[1]))


def independent_range(num: sympy.Expr, den: sympy.Expr, T) -> tuple:
    """(min, argmin, max, argmax) of num/den on [0, T] from sympy's exact real roots of the derivative's numerator."""
    f = num / den
    crit = sympy.Poly(sympy.expand(sympy.diff(num, t) * den - num * sympy.diff(den, t)), t)
    times = [sympy.Integer(0), R(T)]
    if not crit.is_zero:
        times += [r for r in sympy.real_roots(crit) if 0 < r < R(T)]
    values = [(sympy.nsimplify(f.subs(t, r)) if r.is_Rational else f.subs(t, r), r) for r in times]
    key = lambda vr: (sympy.N(vr[0], 60), sympy.N(vr[1], 60))  # noqa: E731
    lo = min(values, key=key)
    hi = max(values, key=lambda vr: (sympy.N(vr[0], 60), -sympy.N(vr[1], 60)))
    return lo[0], lo[1], hi[0], hi[1]


def assert_matches(reported: dict, value: sympy.Expr, at: sympy.Expr) -> None:
    """The reported exact number is ``value`` (attained at ``at``)."""
    assert abs(reported["approx"] - float(sympy.N(value, 40))) <= 1e-12 * max(1.0, abs(reported["approx"]))
    if "exact" in reported:
        assert R(reported["exact"]) == sympy.nsimplify(sympy.N(value, 80), rational=True, tolerance=1e-60)
    else:
        assert in_interval(sympy.N(value, 80), reported["interval"])
        v = sympy.Symbol("v")
        p = sympy.Poly(_poly_from_text(reported["poly"], v), v)
        assert abs(sympy.N(p.eval(sympy.N(value, 80)), 30)) < sympy.Float(10) ** -40 * max(1, p.max_norm())
        below = [r for r in sympy.Poly(p, v).real_roots() if sympy.N(r, 60) < sympy.N(value, 60)]
        assert reported["index"] == len(below) + 1
    tt = reported["t"]
    if "exact" in tt:
        assert R(tt["exact"]) == at
    else:
        assert in_interval(at, tt["interval"])
        q = sympy.Poly(_poly_from_text(tt["poly"], t), t)
        assert sympy.Poly(sympy.minimal_polynomial(at, t), t).monic() == q.monic()


def _poly_from_text(text: str, var: sympy.Symbol) -> sympy.Expr:
    # read the answer with the project's own parser, then rebuild it in sympy from exact coefficients
    p = parse_polynomial(text)
    name = str(var)
    total = sympy.Integer(0)
    for mono, c in p:
        e = dict(mono).get(name, 0)
        total += R(c) * var ** e
    return total


def first_failure(f: sympy.Expr, lower, upper, T) -> sympy.Expr:
    """First t in [0, T] with f(t) <= lower or f(t) >= upper (strict bounds), by sympy's exact roots."""
    cands = []
    for g in (f - R(lower), f - R(upper)):
        roots = [r for r in sympy.real_roots(sympy.Poly(g, t)) if 0 <= r <= R(T)]
        cands += roots
    f0 = f.subs(t, 0)
    if f0 <= R(lower) or f0 >= R(upper):
        return sympy.Integer(0)
    return min(cands, key=lambda r: sympy.N(r, 60)) if cands else None


def vehicle_check(cps: list[str]) -> dict:
    return check_trajectory({
        "model": "vehicle_longitudinal", "parameters": {"M": "1", "r": "1", "Ca": "1"}, "horizon": "1",
        "flat_outputs": {"V": {"degree": 4, "initial": ["0"], "final": ["1"]}},
        "control_points": {"V": cps},
        "constraints": [{"signal": "u", "lower": "0", "upper": "10", "strict": True}],
        "sample_count": 201})


@pytest.mark.parametrize("cps", [["0", "2", "2.3", "1.3", "1"],   # the chapter's simulation choice
                                 ["0", "5.5", "2.3", "1.3", "1"]])  # a1 = 5.5, outside the region
def test_vehicle_checks_match_the_independent_computation(cps):
    out = vehicle_check(cps)
    V = bezier_expr(cps, 1)
    u = sympy.expand(sympy.diff(V, t) + V ** 2)
    umin, tmin, umax, tmax = independent_range(u, sympy.Integer(1), 1)
    c = out["constraints"][0]
    assert_matches(c["min"], umin, tmin)
    assert_matches(c["max"], umax, tmax)
    holds = bool(umin > 0 and umax < 10)
    assert c["satisfied"] is holds and out["satisfied"] is holds
    fail = first_failure(u, 0, 10, 1)
    if fail is None:
        assert c["first_violation"] is None
    else:
        fv = c["first_violation"]
        assert fv["attained"] is True  # strict bounds: the failure set is closed
        at = fv["t"]
        if "exact" in at:
            assert R(at["exact"]) == fail
        else:
            assert in_interval(fail, at["interval"])
        value_there = u.subs(t, fail)
        assert fv["bound"] == ("lower" if sympy.N(value_there, 50) < 5 else "upper")
    # dense exact evaluation never leaves the reported range
    lo = R(c["min"].get("exact") or c["min"]["interval"][0])
    hi = R(c["max"].get("exact") or c["max"]["interval"][1])
    for k in range(201):
        assert lo <= u.subs(t, sympy.Rational(k, 200)) <= hi
    assert out["conditions"] == [
        {"output": "V", "kind": "initial", "order": 0, "expected": "0", "actual": "0", "satisfied": True},
        {"output": "V", "kind": "final", "order": 0, "expected": "1", "actual": "1", "satisfied": True}]
    samples = out["samples"]
    assert len(samples["t"]) == 201 and samples["t"][-1] == 1.0
    assert samples["u"][100] == pytest.approx(float(u.subs(t, sympy.Rational(1, 2))), rel=1e-15)
    assert samples["V"][0] == 0.0


def test_the_chapters_choice_violates_u_at_the_end():
    # U_8 = 5 - 4*a3 = -0.2: the input is negative at t = 1, so the check must fail
    out = vehicle_check(["0", "2", "2.3", "1.3", "1"])
    c = out["constraints"][0]
    assert not c["satisfied"] and not c["control_polygon_satisfied"]
    assert c["first_violation"]["bound"] == "lower"
    assert c["max"] == {"exact": "8", "approx": 8.0, "t": {"exact": "0", "approx": 0.0}}


def test_a1_5_5_exceeds_the_upper_bound_at_the_start():
    c = vehicle_check(["0", "5.5", "2.3", "1.3", "1"])["constraints"][0]
    assert c["first_violation"] == {"bound": "upper", "t": {"exact": "0", "approx": 0.0}, "attained": True}
    assert c["max"]["exact"] == "22"


def test_a_feasible_choice_passes():
    out = vehicle_check(["0", "0.5", "0.8", "1", "1"])
    c = out["constraints"][0]
    assert out["satisfied"] and c["satisfied"] and c["first_violation"] is None and c["control_polygon_satisfied"]


def line(cps: list[str], lower=None, upper=None, strict=False) -> dict:
    return check_trajectory({"model": "double_integrator", "horizon": "1", "control_points": {"y": cps},
                             "constraints": [{"signal": "y", "lower": lower, "upper": upper, "strict": strict}]})


def test_touching_a_bound_is_allowed_only_when_not_strict():
    # y = 4 t (1 - t) peaks at 1 at t = 1/2
    assert line(["0", "2", "0"], upper="1")["satisfied"]
    strict = line(["0", "2", "0"], upper="1", strict=True)["constraints"][0]
    assert strict["first_violation"] == {"bound": "upper", "t": {"exact": "1/2", "approx": 0.5}, "attained": True}
    # y = 1/2 - t: y >= 0 holds up to t = 1/2 and fails right after it
    after = line(["1/2", "-1/2"], lower="0")["constraints"][0]
    assert after["first_violation"] == {"bound": "lower", "t": {"exact": "1/2", "approx": 0.5}, "attained": False}
    assert after["min"] == {"exact": "-1/2", "approx": -0.5, "t": {"exact": "1", "approx": 1.0}}


def test_an_irrational_first_violation_is_isolated_exactly():
    # y = t^2 (control points 0, 0, 1) crosses 1/2 at t = sqrt(2)/2
    c = line(["0", "0", "1"], upper="1/2")["constraints"][0]
    at = c["first_violation"]["t"]
    assert at["poly"] == "2*t^2 - 1" and at["index"] == 2
    assert in_interval(sympy.sqrt(2) / 2, at["interval"])
    assert c["first_violation"]["attained"] is False


def test_rational_signals_against_the_independent_computation():
    x = ["0", "0", "0", "8", "12.5", "9", "2", "2", "2"]
    z = ["0", "0", "0", "1", "2", "2", "2"]
    out = check_trajectory({"model": "quadrotor_simplified", "horizon": "10",
                            "control_points": {"x": x, "z": z},
                            "constraints": [{"signal": "theta", "lower": "-0.25", "upper": "0.25"}]})
    X, Z = bezier_expr(x, 10), bezier_expr(z, 10)
    num, den = sympy.diff(X, t, 2), sympy.diff(Z, t, 2) + sympy.Rational(981, 100)
    tmin_v, tmin, tmax_v, tmax = independent_range(num, den, 10)
    c = out["constraints"][0]
    assert_matches(c["min"], tmin_v, tmin)
    assert_matches(c["max"], tmax_v, tmax)
    assert c["satisfied"] is bool(tmin_v >= -sympy.Rational(1, 4) and tmax_v <= sympy.Rational(1, 4))
    assert set(out["samples"]) >= {"t", "x", "z", "u1", "theta", "u2"}


def test_a_vanishing_denominator_is_reported():
    model = {"flat_outputs": ["y"], "signals": {"w": "1/y"}}
    out = check_trajectory({"model": model, "horizon": "2", "control_points": {"y": ["-1", "1"]},
                            "constraints": [{"signal": "w", "upper": "5"}], "sample_count": 3})
    c = out["constraints"][0]
    assert c["first_violation"] == {"bound": "denominator", "t": {"exact": "1", "approx": 1.0}, "attained": True}
    assert c["min"] is None and not out["satisfied"]
    assert out["samples"]["w"] == [-1.0, None, 1.0]


def test_conditions_of_the_request_are_checked():
    out = check_trajectory({
        "model": "double_integrator", "horizon": "1",
        "flat_outputs": {"y": {"degree": 2, "initial": ["0", "1"], "bounds": {"2": ["0", "1/2"]}}},
        "control_points": {"y": ["0", "1", "1"]},
        "constraints": [{"signal": "u", "lower": "-10", "upper": "10"}]})
    assert out["constraints"][0]["satisfied"]
    kinds = [(c["kind"], c["satisfied"]) for c in out["conditions"]]
    assert kinds == [("initial", True), ("initial", False), ("bound", False)]
    assert out["conditions"][1]["actual"] == "2" and not out["satisfied"]


def test_symbolic_parameters_need_values():
    req = {"model": "vehicle_longitudinal", "horizon": "1", "symbolic_parameters": ["Umax"],
           "control_points": {"V": ["0", "0.5", "0.8", "1", "1"]},
           "constraints": [{"signal": "u", "lower": "0", "upper": "Umax"}]}
    with pytest.raises(InvalidProblemError) as err:
        check_trajectory(req)
    assert err.value.field == "parameters.Umax"
    out = check_trajectory(req | {"parameters": {"Umax": "10"}})
    assert out["constraints"][0]["upper"] == "10" and out["satisfied"]


@pytest.mark.parametrize("change, field", [
    ({"control_points": {}}, "control_points"),
    ({"control_points": {"V": ["0", "a"]}}, "control_points.V.1"),
    ({"control_points": {"W": ["0", "1"]}}, "control_points.W"),
    ({"flat_outputs": {"V": {"degree": 3}}}, "flat_outputs.V.degree"),
    ({"sample_count": 1}, "sample_count"),
])
def test_invalid_check_requests(change, field):
    req = {"model": "vehicle_longitudinal", "horizon": "1", "control_points": {"V": ["0", "1", "1"]},
           "constraints": [{"signal": "u", "lower": "0"}]}
    with pytest.raises(InvalidProblemError) as err:
        check_trajectory(req | change)
    assert err.value.field == field


def test_doctests():
    assert doctest.testmod(models.check).failed == 0
