"""Classic problems of benchmarks/classic.json (the repository's copy), each against an independent truth.

The truth is a closed form derived by hand (written beside each problem, with its argument), exact
evaluation of a quantifier-free input, or z3's nonlinear real arithmetic (tests/cad/oracle.py); the
points are random rationals biased to corners and zeros, points chosen on the set, and every output
cell's exact sample point (algebraic ones pinned in z3).
"""

from __future__ import annotations

import json
import sys
from fractions import Fraction
from functools import cache
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from oracle import checked_against_z3, decide, random_points, sample_of  # noqa: E402

from cad.formula import evaluate_at, parse_formula  # noqa: E402
from cad.qe import QeResult, qe  # noqa: E402

F = Fraction
CLASSIC = {p["name"]: p for p in json.loads(
    (Path(__file__).resolve().parents[2] / "benchmarks" / "classic.json").read_text())}


@cache
def solved(name: str) -> QeResult:
    p = CLASSIC[name]
    return qe(p["formula"], p["variables"], p.get("parameters") or None)


def box_of(name: str) -> dict[str, tuple[Fraction, Fraction]]:
    return {v: (F(str(lo)), F(str(hi))) for v, (lo, hi) in CLASSIC[name]["box"].items()}


def assert_answer(name: str, expected: str, extra: list[dict[str, Fraction]], n: int = 250) -> None:
    """Membership of the cells and the returned formula equal the expected closed form at every point."""
    res = solved(name)
    want_f = parse_formula(expected)
    pts = random_points(box_of(name), n, seed=7, extra=extra)
    qf = parse_formula(res.formula) if res.formula is not None and res.formula_status == "exact" else None
    for p, got in zip(pts, res.contains(pts), strict=True):
        want = evaluate_at(want_f, p)
        assert got == want, (name, p, got)
        if qf is not None:
            assert evaluate_at(qf, p) == want, (name, res.formula, p)


def assert_samples_in_the_set(name: str) -> None:
    """Every output cell's exact sample satisfies the input formula and the returned formula (z3 decides)."""
    res = solved(name)
    f = parse_formula(CLASSIC[name]["formula"])
    qf = parse_formula(res.formula) if res.formula is not None and res.formula_status == "exact" else None
    assert res.cells
    for cell in res.cells:
        s = sample_of(cell)
        assert decide(f, s) is True, (name, cell["sample"])
        if qf is not None:
            assert decide(qf, s) is True, (name, res.formula, cell["sample"])


def test_parametric_parabola() -> None:
    # a x^2 + b x + c has a real root iff a != 0 and b^2 >= 4ac, or a = 0 and (b != 0 or c = 0)
    on = [{"a": F(a), "b": F(b), "c": F(b * b, 4 * a) if a else F(0)} for a in (1, -2, F(1, 3)) for b in (0, 1, -3)]
    on += [{"a": F(0), "b": F(0), "c": F(c)} for c in (0, 1)]
    assert_answer("parametric_parabola", "(a != 0 and b^2 - 4*a*c >= 0) or (a = 0 and b != 0) or "
                  "(a = 0 and b = 0 and c = 0)", on)


def test_whitney_umbrella() -> None:
    # v = y and x = u v, z = u^2: for y != 0, u = x/y so x^2 = y^2 z; for y = 0, x = 0 and z = u^2 >= 0
    on = [{"x": F(a * b), "y": F(b), "z": F(a * a)} for a in (0, 1, -2, F(1, 2)) for b in (0, 1, -1, F(3, 2))]
    assert_answer("whitney_umbrella", "(y != 0 and x^2 = y^2*z) or (y = 0 and x = 0 and z >= 0)", on)


def test_real_implicitization() -> None:
    # x = u v, y = u v^2, z = u^2: x != 0 gives u = x^2/y and z = x^4/y^2; x = 0 needs u = 0 or v = 0,
    # either way y = 0 and z = u^2 >= 0
    on = [{"x": F(u * v), "y": F(u * v * v), "z": F(u * u)} for u in (0, 1, -2, F(1, 2)) for v in (0, 1, -1, F(3, 2))]
    assert_answer("real_implicitization", "(x != 0 and x^4 = y^2*z) or (x = 0 and y = 0 and z >= 0)", on)


def test_hong_2005() -> None:
    # a >= 0 fails for large x (a y^2 <= -x - b < 0); b <= 0 fails at x = 0; with a < 0 < b a y of the
    # sign of x and large |y| satisfies both relations
    assert_answer("hong_2005", "a < 0 and b > 0", [{"a": F(-1), "b": F(0)}, {"a": F(0), "b": F(1)}])


def test_range_of_lower_bounds() -> None:
    # the implication binds only where a > 0 and a z^2 + b z + c has no real root, i.e. for the positive
    # definite quadratics, whose minima take every value > 0: y must lie below all of them, y <= 0
    assert_answer("range_of_lower_bounds", "y <= 0", [{"y": F(0)}, {"y": F(1, 1000)}, {"y": F(-1, 1000)}], n=60)


def test_transportation_3x3() -> None:
    # a nonnegative plan with row sums a and column sums b exists iff a, b >= 0 and sum a = sum b
    # (the north-west corner rule builds one)
    names = ["a1", "a2", "a3", "b1", "b2", "b3"]
    balanced = [dict(zip(names, map(F, v), strict=True)) for v in ([1, 2, 3, 3, 2, 1], [0, 0, 1, 1, 0, 0], [0] * 6,
                                                       [2, 0, 0, 1, 1, 0], [1, 1, 1, 4, 0, -1])]
    assert_answer("transportation_3x3", "a1 >= 0 and a2 >= 0 and a3 >= 0 and b1 >= 0 and b2 >= 0 and b3 >= 0 "
                  "and a1 + a2 + a3 = b1 + b2 + b3", balanced)


def test_collins_johnson_against_z3() -> None:
    res = solved("collins_johnson")
    f = parse_formula(CLASSIC["collins_johnson"]["formula"])
    pts = random_points(box_of("collins_johnson"), 80, seed=3)
    pts += [{v: F(str(x)) for v, x in s.items()} for s in (sample_of(c) for c in res.cells)
            if all(isinstance(x, Fraction) for x in s.values())]
    assert checked_against_z3(f, pts, res.contains(pts)) >= 60


@pytest.mark.parametrize("name", ["sphere_catastrophe", "arnon_84", "arnon_84_2"])
def test_curves_and_points(name: str) -> None:
    """Quantifier-free sets of dimension at most one: every sample lies on them, random points do not
    unless the input says so."""
    assert_samples_in_the_set(name)
    res = solved(name)
    f = parse_formula(CLASSIC[name]["formula"])
    extra = [{"x": F(0), "y": F(0)}, {"x": F(0), "y": F(1)}] if name == "arnon_84" else []
    pts = random_points(box_of(name), 120, seed=5, extra=extra)
    for p, got in zip(pts, res.contains(pts), strict=True):
        assert got == evaluate_at(f, p), (name, p)


def test_sentences() -> None:
    # the weak form fails at a = 3/4, b = 1/2, c = 1/8: a^2 = b (c + 1) = 9/16, b = 4c, and
    # (a - 1)^2 = 1/16 = b c, so the strict conclusion fails
    weak = parse_formula("(a >= 3/4 and a^2 <= b*(c + 1) and b <= 4*c) implies (a - 1)^2 < b*c")
    assert evaluate_at(weak, {"a": F(3, 4), "b": F(1, 2), "c": F(1, 8)}) is False
    assert solved("nipkow_weak").truth is False
    # the strict form: z3 proves the universal sentence
    assert decide(parse_formula(CLASSIC["nipkow_strict"]["formula"]), {}) is True
    assert solved("nipkow_strict").truth is True
    # termination: r = 1 is a witness (z3 proves the universal part with r fixed)
    assert decide(parse_formula("forall x, y: (x - r > 0 and y - r > 0) implies "
                                "x^2*(1 + 2*y)^2 - y^2*(1 + 2*x^2) > 0"), {"r": F(1)}) is True
    assert solved("term_rewrite_termination").truth is True


# ---------------------------------------------------------------------------- QEPCAD B's application tests
# regressiontests/applicationTestSet with QEPCAD B's own answers (applicationTestSet.out): another
# system's output, independent of flatcad's


def test_qepcad_application_strip() -> None:
    # QEPCAD B's answer, and points on its boundary lines and corners
    recorded = ("x + 1 >= 0 and 8*y + x^2 - 16 >= 0 and y + 2*x - 20 <= 0 and 2*y - x + 5 >= 0 and "
                "4*y - x - 17 <= 0 and (2*y + x - 5 >= 0 or y - 2 >= 0 or (x - 1 >= 0 and x - 2 < 0) or "
                "(x - 1 < 0 and x > 0))")
    on = [{"x": F(x), "y": F(y)} for x, y in ((-1, 4), (0, 2), (1, 2), (2, F(3, 2)), (7, 6), (5, 0), (2, 2))]
    on += [{"x": F(x), "y": (16 - F(x) ** 2) / 8} for x in (-1, 0, F(1, 2), 1, F(3, 2), 2)]
    assert_answer("qepcad_app_strip", recorded, on)


def test_qepcad_application_forall_bx() -> None:
    assert_answer("qepcad_app_forall_bx", "x0 != 0 or y0 <= 0",
                  [{"x0": F(0), "y0": F(y)} for y in (0, F(1, 7), 1, -1)] + [{"x0": F(1, 9), "y0": F(1)}])


def test_qepcad_application_eta_xi() -> None:
    # QEPCAD B: true wherever a2 != 0 and a1^2 + a2^2 > 1; the other points make the formula true as written
    assert_answer("qepcad_app_eta_xi", "true", [{"a1": F(1), "a2": F(0)}, {"a1": F(0), "a2": F(1)}])
    inner = parse_formula(CLASSIC["qepcad_app_eta_xi"]["formula"].replace(
        "a2 = 0 or a1^2 + a2^2 - 1 <= 0 or ", ""))
    pts = [p for p in random_points(box_of("qepcad_app_eta_xi"), 40, seed=2)
           if p["a2"] != 0 and p["a1"] ** 2 + p["a2"] ** 2 > 1]
    assert sum(decide(inner, p) is True for p in pts) >= len(pts) // 2 > 5


def test_qepcad_application_sentences() -> None:
    # the sextic form is nonnegative (QEPCAD B: FALSE, and z3); z3 decides the degree-15 MetiTarski sentence
    assert decide(parse_formula(CLASSIC["qepcad_app_sextic_negative"]["formula"]), {}) is False
    assert solved("qepcad_app_sextic_negative").truth is False
    meti = parse_formula(CLASSIC["qepcad_app_metitarski"]["formula"])
    assert decide(meti, {}) is False
    assert solved("qepcad_app_metitarski").truth is False


def test_every_classic_problem_cites_its_source() -> None:
    for name, p in CLASSIC.items():
        assert p.get("citation"), name
        assert set(p["box"]) == set(p["variables"]), name
