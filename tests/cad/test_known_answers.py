"""Known answers of the CAD/QE engine (issue 2) and invariants of its output.

Every answer is checked against an independent truth: direct exact evaluation of the input
(quantifier-free inputs), or z3's nonlinear real arithmetic (tests/cad/oracle.py) for quantified
ones, at random rational points biased to the corner cases (points on the curves, zero coordinates,
degenerate parameter values).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from fractions import Fraction
from functools import cache
from pathlib import Path

import pytest
import sympy

sys.path.insert(0, str(Path(__file__).resolve().parent))

from oracle import (  # noqa: E402
    Algebraic,
    bound_value,
    breakpoints,
    checked_against_z3,
    decide,
    random_points,
    sample_of,
)

from cad.cells import cell_contains  # noqa: E402
from cad.errors import BudgetExceededError  # noqa: E402
from cad.formula import atoms, evaluate_at, free_variables, parse_formula, parse_polynomial  # noqa: E402
from cad.qe import QeResult, qe  # noqa: E402

F = Fraction
ROOT = Path(__file__).resolve().parents[2]
PROBLEMS_PATH = ROOT / "benchmarks" / "problems.json"


def problem(name: str) -> dict:
    if not PROBLEMS_PATH.exists():
        raise AssertionError(f"benchmark problems not found at {PROBLEMS_PATH}")
    for p in json.loads(PROBLEMS_PATH.read_text()):
        if p["name"] == name:
            return p
    raise AssertionError(f"problem {name} not in {PROBLEMS_PATH}")


@cache
def solve(formula: str, variables: tuple[str, ...] | None = None, parameters: tuple[str, ...] | None = None
          ) -> QeResult:
    return qe(formula, variables=list(variables) if variables is not None else None,
              parameters=list(parameters) if parameters is not None else None)


def truth(f, point) -> bool | None:
    """Independent truth of the input formula at a point: exact evaluation, or z3 when quantified."""
    return decide(f, point)


def check_membership(text: str, res: QeResult, points: list[dict]) -> int:
    """res.contains must equal the independent truth at every point (z3-unknown points skipped);
    the returned formula, when exact, must agree too.  Returns the number of points checked."""
    qf = parse_formula(res.formula) if res.formula is not None and res.formula_status == "exact" else None
    return checked_against_z3(parse_formula(text), points, res.contains(points), qf)


def box(names, lo=-2, hi=2) -> dict:
    return {v: (F(lo), F(hi)) for v in names}


# ---------------------------------------------------------------------------- the quadratics
def test_forall_quadratic_gives_discriminant():
    text = "forall x: x^2 + b*x + c > 0"
    r = solve(text, ("b", "c"))
    assert r.free_variables == ["b", "c"]
    assert r.truth is None
    assert r.formula_status == "exact"
    qf = parse_formula(r.formula)
    assert not free_variables(qf) - {"b", "c"}
    disc = parse_polynomial("4*c - b^2").primitive_integer()[1]
    assert atoms(qf)
    for a in atoms(qf):
        assert a.poly.primitive_integer()[1] == disc, f"atom {a.poly} of {r.formula!r} is not the discriminant"
    expected = parse_formula("4*c - b^2 > 0")
    on_parabola = [{"b": b, "c": b * b / 4} for b in (F(0), F(1), F(-2), F(3, 7), F(5))]
    pts = random_points({"b": (F(-6), F(6)), "c": (F(-6), F(12))}, 300, seed=1, extra=on_parabola)
    got = r.contains(pts)
    for p, g in zip(pts, got, strict=True):
        want = evaluate_at(expected, p)
        assert g == want, p
        assert evaluate_at(qf, p) == want, p
    # and the independent oracle agrees with the expected formula on a subset
    f = parse_formula(text)
    for p in pts[:40]:
        assert decide(f, p) == evaluate_at(expected, p), p


def _quadratic_points() -> list[dict]:
    extra = []
    for a in (F(0), F(1), F(-1), F(1, 2), F(-3)):
        for b in (F(0), F(2), F(-1), F(3, 2)):
            cs = [F(0), F(1), F(-1)]
            if a != 0:
                cs.append(b * b / (4 * a))  # discriminant zero
            for c in cs:
                extra.append({"a": a, "b": b, "c": c})
    extra.append({"a": F(1), "b": F(2), "c": F(1)})
    return random_points(box("abc", -3, 3), 320, seed=2, extra=extra)


def test_exists_quadratic_all_cases():
    text = "exists x: a*x^2 + b*x + c = 0"
    r = solve(text, ("a", "b", "c"))
    expected = parse_formula("(a != 0 and b^2 - 4*a*c >= 0) or (a = 0 and b != 0) or (a = 0 and b = 0 and c = 0)")
    pts = _quadratic_points()
    got = r.contains(pts)
    qf = parse_formula(r.formula) if r.formula_status == "exact" else None
    for p, g in zip(pts, got, strict=True):
        want = evaluate_at(expected, p)
        assert g == want, p
        if qf is not None:
            assert evaluate_at(qf, p) == want, (r.formula, p)
    assert r.contains([{"a": 1, "b": 2, "c": 1}, {"a": 0, "b": 0, "c": 0}, {"a": 0, "b": 0, "c": 1}]) == [
        True, True, False]
    # the oracle agrees with the expected formula (a sanity check of the oracle itself)
    f = parse_formula(text)
    for p in pts[:60]:
        assert decide(f, p) == evaluate_at(expected, p), p


def test_exists_quadratic_has_lower_dimensional_cells():
    r = solve("exists x: a*x^2 + b*x + c = 0", ("a", "b", "c"))
    dims = [c["dimension"] for c in r.cells]
    assert any(d < 3 for d in dims), dims
    assert any(d == 0 for d in dims), dims  # the point a = b = c = 0
    assert 3 in dims


# ---------------------------------------------------------------------------- breakpoints of the chapter
def _first_breakpoints(res: QeResult) -> list:
    """Exact values (sympy) of every bound of the first variable over all cells."""
    v = res.free_variables[0]
    out = []
    for cell in res.cells:
        cond = cell["conditions"][0]
        for key in ("lower", "upper", "equals"):
            b = cond.get(key)
            if b is not None:
                val = bound_value(b, v)
                assert val is not None, b
                out.append(val)
    uniq: list = []
    for x in sorted(out, key=lambda t: sympy.N(t, 50)):
        if not uniq or sympy.N(x - uniq[-1], 50) != 0:
            uniq.append(x)
    return uniq


def test_dabbene_henrion_breakpoints():
    p = problem("dabbene_henrion_2d")
    r = solve(p["formula"], tuple(p["variables"]))
    bps = _first_breakpoints(r)
    assert [sympy.nsimplify(x) for x in bps] == [sympy.Rational(-5, 8), sympy.Rational(-1, 6), sympy.Rational(1, 2)]
    assert all(x.is_rational for x in bps)
    pts = random_points({v: (F(str(a)), F(str(b))) for v, (a, b) in p["box"].items()}, 200, seed=3)
    check_membership(p["formula"], r, pts)


def test_vehicle_chapter_breakpoints():
    p = problem("vehicle_chapter_deg3_2d")
    r = solve(p["formula"], tuple(p["variables"]))
    # the chapter's breakpoints of a1: the cells' ends, and where the lower bound of a2 passes from
    # one bound to another inside a cell (a max of bounds, see cad.onesided)
    bps = breakpoints(r.cells, r.free_variables)
    for want in (0.115563, 0.376808, 1.52983, 2.0):
        assert any(abs(b - want) < 5e-6 for b in bps), (want, bps)
    # nothing else but the lower end a1 > 0 of the set
    for b in bps:
        assert any(abs(b - w) < 5e-6 for w in (0.0, 0.115563, 0.376808, 1.52983, 2.0)), bps
    # a2 < 4/3 everywhere: every cell's a2 upper bound is the first root of 3*a2 - 4, open
    target = parse_polynomial("3*a2 - 4")
    assert r.cells
    for cell in r.cells:
        cond = cell["conditions"][1]
        assert cond.get("equals") is None
        up = cond["upper"]
        assert up is not None and "min" not in up and int(up["index"]) == 1
        assert parse_polynomial(up["poly"]).primitive_integer()[1] == target, up
        assert not cond["upper_closed"]
    pts = random_points({v: (F(str(a)), F(str(b))) for v, (a, b) in p["box"].items()}, 200, seed=4,
                        extra=[{"a1": F(1, 2), "a2": F(4, 3)}, {"a1": F(2), "a2": F(1)}, {"a1": F(0), "a2": F(1)}])
    check_membership(p["formula"], r, pts)


# ---------------------------------------------------------------------------- closed formulas
@pytest.mark.parametrize("text, value", [
    ("forall x: x^2 >= 0", True),
    ("exists x: x^2 < 0", False),
    ("exists x: x^2 = 2", True),
    ("forall x: exists y: y^3 = x", True),
    ("exists x: forall y: x*y^2 + 1 > 0", True),
    ("forall x: x^2 > 0", False),
])
def test_closed_formulas(text, value):
    r = qe(text)
    assert r.truth is value
    assert r.free_variables == []
    assert decide(parse_formula(text), {}) is value
    assert r.contains([{}]) == [value]
    if r.formula is not None and r.formula_status == "exact":
        assert evaluate_at(parse_formula(r.formula), {}) is value


# ---------------------------------------------------------------------------- degenerate inputs
def _circle_points() -> list[dict]:
    out = []
    for t in (F(0), F(1), F(1, 2), F(2), F(-1, 3), F(3, 7), F(-5)):
        x, y = (1 - t * t) / (1 + t * t), 2 * t / (1 + t * t)
        out += [{"x": x, "y": y}, {"x": -x, "y": y}, {"x": y, "y": -x}]
    out += [{"x": F(3, 5), "y": F(4, 5)}, {"x": F(0), "y": F(1)}, {"x": F(1), "y": F(0)}, {"x": F(-1), "y": F(0)},
            {"x": F(0), "y": F(0)}, {"x": F(0), "y": F(-1)}, {"x": F(5, 13), "y": F(12, 13)}]
    return out


def _umbrella_points() -> list[dict]:
    out = []
    for x in (F(0), F(1), F(-2), F(1, 3)):
        for y in (F(0), F(1), F(-1, 2), F(2)):
            zs = [F(0), F(1), F(-1)]
            if y != 0:
                zs.append(x * x / (y * y))  # on the surface
            out += [{"x": x, "y": y, "z": z} for z in zs]
    return out


def _asymptote_points() -> list[dict]:
    out = []
    for x in (F(0), F(1), F(-1), F(1, 2), F(-3), F(2, 7)):
        out += [{"x": x, "y": y} for y in (F(0), F(1), F(-1), F(2))]
        if x != 0:
            out.append({"x": x, "y": 1 / x})
    return out


def _yz_points() -> list[dict]:
    out = []
    for y in (F(0), F(1), F(-1), F(1, 2), F(-2)):
        for z in (F(0), F(1), F(-1), 4 * y * y, y, -y):
            out.append({"y": y, "z": z})
    return out


DEGENERATE = [
    # nullified: y*x^2 + z*x + y*z vanishes identically over y = z = 0
    ("exists x: y*x^2 + z*x + y*z = 0", ("y", "z"), box("yz"), _yz_points()),
    # nullified: x*y - z vanishes identically in x over y = z = 0
    ("exists x: x*y - z = 0 and x^2 <= 1", ("y", "z"), box("yz"), _yz_points()),
    # Whitney umbrella: x^2 - y^2*z is nullified (in z) over x = y = 0
    ("x^2 - y^2*z = 0", ("x", "y", "z"), box("xyz"), _umbrella_points()),
    ("x^2 - y^2*z > 0", ("x", "y", "z"), box("xyz"), _umbrella_points()),
    ("exists z: x^2 - y^2*z = 0 and z^2 < 1", ("x", "y"), box("xy"),
     [{"x": x, "y": y} for x in (F(0), F(1), F(1, 2)) for y in (F(0), F(1), F(-1), F(1, 2))]),
    # repeated factor
    ("(x - 1)^2*(y + 1) > 0", ("x", "y"), box("xy"),
     [{"x": F(1), "y": y} for y in (F(-1), F(0), F(2))] + [{"x": x, "y": F(-1)} for x in (F(0), F(1), F(3))]),
    ("(x - 1)^2*(y + 1) >= 0", ("x", "y"), box("xy"),
     [{"x": F(1), "y": y} for y in (F(-2), F(-1), F(0))] + [{"x": F(0), "y": F(-3, 2)}]),
    # a variable that does not occur
    ("x^2 - 2 < 0", ("x", "y"), box("xy"), [{"x": F(0), "y": F(5)}, {"x": F(3, 2), "y": F(0)}]),
    ("y^2 - 1 = 0", ("x", "y"), box("xy"), [{"x": F(7), "y": F(1)}, {"x": F(0), "y": F(-1)}]),
    # vertical asymptote
    ("x*y - 1 > 0", ("x", "y"), box("xy"), _asymptote_points()),
    ("x*y - 1 = 0", ("x", "y"), box("xy"), _asymptote_points()),
    # explicit equation and its closed / open disc
    ("x^2 + y^2 = 1", ("x", "y"), box("xy"), _circle_points()),
    ("x^2 + y^2 <= 1", ("x", "y"), box("xy"), _circle_points()),
    ("x^2 + y^2 < 1 and y != x", ("x", "y"), box("xy"), _circle_points() + [{"x": F(1, 3), "y": F(1, 3)}]),
]


@pytest.mark.parametrize("text, variables, bx, extra", DEGENERATE, ids=[d[0] for d in DEGENERATE])
def test_degenerate_inputs(text, variables, bx, extra):
    r = solve(text, variables)
    assert r.free_variables == list(variables)
    pts = random_points(bx, 150 + len(extra), seed=5, extra=extra)
    n = check_membership(text, r, pts)
    assert n >= len(pts) * 0.9, f"the oracle decided only {n} of {len(pts)} points"


def test_circle_has_one_dimensional_cells_only():
    r = solve("x^2 + y^2 = 1", ("x", "y"))
    assert r.cells and all(c["dimension"] <= 1 for c in r.cells)
    assert r.contains([{"x": F(3, 5), "y": F(4, 5)}, {"x": F(3, 5), "y": F(-4, 5)}, {"x": F(3, 5), "y": F(0)}]) == [
        True, True, False]


# ---------------------------------------------------------------------------- instantiation
@pytest.mark.parametrize("b", [F(2), F(0), F(-3), F(1, 2), F(-7, 3)])
def test_instantiate_parameter(b):
    text = "exists x: x^2 + b*x + c = 0"
    r = qe(text, parameters=["b"], variables=["c"])
    assert r.free_variables == ["b", "c"]
    inst = r.instantiate({"b": b})
    assert inst.free_variables == ["c"]
    f = parse_formula(text)
    cs = [b * b / 4, F(0), F(1), F(-1), b * b / 4 + F(1, 1000), b * b / 4 - F(1, 1000)]
    pts = random_points({"c": (F(-5), F(5))}, 80, seed=6, extra=[{"c": c} for c in cs])
    got = inst.contains(pts)
    for p, g in zip(pts, got, strict=True):
        want = evaluate_at(parse_formula("b^2 - 4*c >= 0"), {"b": b, **p})
        assert decide(f, {"b": b, **p}) == want
        assert g == want, (b, p)
    assert r.contains([{"b": b, **p} for p in pts]) == got
    if inst.formula is not None and inst.formula_status == "exact":
        qf = parse_formula(inst.formula)
        for p, g in zip(pts, got, strict=True):
            assert evaluate_at(qf, p) == g, (inst.formula, p)


# ---------------------------------------------------------------------------- output invariants
INVARIANT_CASES = [
    ("forall x: x^2 + b*x + c > 0", ("b", "c"), box("bc", -6, 6)),
    ("exists x: a*x^2 + b*x + c = 0", ("a", "b", "c"), box("abc", -3, 3)),
] + [(d[0], d[1], d[2]) for d in DEGENERATE]


def _is_rational(v) -> bool:
    return not isinstance(v, Algebraic)


@pytest.mark.parametrize("text, variables, bx", INVARIANT_CASES, ids=[c[0] for c in INVARIANT_CASES])
def test_samples_satisfy_formula_and_cells_disjoint(text, variables, bx):
    r = solve(text, variables)
    f = parse_formula(text)
    for cell in r.cells:
        assert [c["var"] for c in cell["conditions"]] == r.free_variables
        assert [s["var"] for s in cell["sample"]] == r.free_variables
        assert 0 <= cell["dimension"] <= len(r.free_variables)
        sample = sample_of(cell)
        for s in cell["sample"]:
            assert abs(float(sample[s["var"]]) - s["approx"]) <= 1e-9 * (1 + abs(s["approx"])), s
        # the sample has the truth value of the cell (true: the output lists the true set)
        assert decide(f, sample) is not False, (text, cell)  # None: z3 could not decide, skipped
        if all(_is_rational(v) for v in sample.values()):
            assert cell_contains(cell, sample), (text, cell)
            assert r.contains([sample]) == [True]
        # the dimension is the number of sector conditions
        assert cell["dimension"] == sum(1 for c in cell["conditions"] if c.get("equals") is None), cell
    pts = random_points(bx, 200, seed=7)
    for c in r.cells:  # rational samples are good test points for disjointness too
        s = sample_of(c)
        if all(_is_rational(v) for v in s.values()):
            pts.append(s)
    for p in pts:
        inside = [i for i, c in enumerate(r.cells) if cell_contains(c, p)]
        assert len(inside) <= 1, f"{text}: {p} lies in cells {inside}"


@pytest.mark.parametrize("text, variables, bx", INVARIANT_CASES[:6], ids=[c[0] for c in INVARIANT_CASES[:6]])
def test_from_dict_round_trip(text, variables, bx):
    r = solve(text, variables)
    d = json.loads(json.dumps(r.to_dict()))
    r2 = QeResult.from_dict(d)
    assert r2.free_variables == r.free_variables
    assert r2.formula == r.formula and r2.formula_status == r.formula_status
    pts = random_points(bx, 150, seed=8)
    assert r2.contains(pts) == r.contains(pts)


# ---------------------------------------------------------------------------- budgets
def test_cell_budget():
    p = problem("vehicle_chapter_deg3_2d")
    with pytest.raises(BudgetExceededError) as info:
        qe(p["formula"], variables=p["variables"], options={"cell_budget": 5})
    assert info.value.limit == "cell_budget"


def test_time_budget():
    # Kahan's ellipse problem (classic.json): neither flatcad nor QEPCAD B answers it in 120 s
    # (vehicle_chapter_3d, used before, now takes about a second: too close to a budget on a fast machine)
    p = next(q for q in json.loads((ROOT / "benchmarks" / "classic.json").read_text()) if q["name"] == "kahan_ellipse")
    with pytest.raises(BudgetExceededError) as info:
        qe(p["formula"], variables=p["variables"], options={"time_budget": 0.05})
    assert info.value.limit == "time_budget"


# a small formula (trivially true by its last disjunct) whose lifting has single steps of 25-55 s between two
# deadline checks: with a 4 s time_budget the engine raised only after 36-119 s on the 2-core test machine
SLOW_STEP_FORMULA = ("exists z: (3*z^2 - 3*x*z + 3*z + 1 <= 0 and -x^2 - 2*y^2 + z - 2*y > 0 and "
                     "3*z^2 + y*z - x^2 - 2 >= 0) or 3*x*z + 3*y - x^2 - y^2 <= 0 or z >= 0")

# The overrun is measured in CPU time, which a loaded machine does not inflate: the engine's budget is
# wall-clock, so on a loaded machine it only stops sooner in CPU terms, while a step that ignores the deadline
# costs the same CPU time anywhere.  The child prints the CPU time of its qe call; where the platform allows,
# it also limits its own CPU time (RLIMIT_CPU), so a runaway is stopped by the kernel after that much work,
# whatever the load.  The parent's wall-clock timeout is only a hang guard.
_BUDGET_WORKER = r"""
import sys, time
try:
    import resource
    limit = int(sys.argv[4])
    resource.setrlimit(resource.RLIMIT_CPU, (limit, limit + 5))
except (ImportError, ValueError, OSError):
    pass
from cad.qe import qe
from cad.errors import BudgetExceededError
t = time.process_time()
try:
    qe(sys.argv[1], variables=sys.argv[3].split(","), options={"time_budget": float(sys.argv[2])})
    print("solved", time.process_time() - t)
except BudgetExceededError as e:
    print("budget", e.limit, time.process_time() - t)
"""


@pytest.mark.slow
@pytest.mark.parametrize("formula, variables", [
    # one lifting step over a number field ran 25-55 s past a 4 s budget (norms in lifting._norm)
    pytest.param(SLOW_STEP_FORMULA, "x,y", id="norm-in-lifting"),
    # found by random stress runs: a trivariate resultant for a primitive element, 180 s past 3 s
    pytest.param("exists z: -2*x^2*z + y - x*y - 7*x*y*z - z > 0 and y + 2*x*z - x*y - x^2 != 0 and "
                 "2*z^3 + 2*y^2 + 5 = 0", "x,y", id="primitive-element-resultant"),
    # found by random stress runs: a norm by resultant and exact refinement for a float label, 70 s past 3 s
    pytest.param("5*x - 7*x^3 >= 0 and 2*z - 2*x*y + 2*y^2*z^2 - x >= 0 and "
                 "5*y^2*z^2 - x^2 + 2*y*z + 2*y - x*y*z < 0", "x,y,z", id="leaf-norm-and-float-label"),
    # found by random stress runs: exact refinement of a root for its float label, 70 s past 3 s
    pytest.param("x*y*z + 5*y^2*z^2 + z^2 + y + x^2*z != 0 and -x*z + x^2 - 2*z^2 != 0", "x,y,z",
                 id="float-label-refinement"),
])
def test_time_budget_is_honoured_promptly(formula, variables):
    budget, grace = 4.0, 20.0  # CPU seconds past the budget; the old bugs overran by 25-180 s
    cpu_limit = int(budget + grace + 15)  # + importing the engine in the child
    hang_guard = 600.0  # wall-clock seconds: only a hang, never a slow machine, should reach it
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-c", _BUDGET_WORKER, formula, str(budget), variables, str(cpu_limit)],
                            cwd=str(ROOT), stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        out, _ = proc.communicate(timeout=hang_guard)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        pytest.fail(f"time_budget={budget} s: still running after {time.monotonic() - t0:.1f} s (killed)")
    if proc.returncode in {-getattr(signal, n) for n in ("SIGXCPU", "SIGKILL") if hasattr(signal, n)}:
        pytest.fail(f"time_budget={budget} s: stopped by its {cpu_limit} s CPU-time limit (the deadline was ignored)")
    word = out.split()[0] if out.split() else "nothing"
    assert word in ("solved", "budget"), (proc.returncode, out)
    if word == "budget":
        assert out.split()[1] == "time_budget"
    cpu = float(out.split()[-1])
    assert cpu <= budget + grace, f"time_budget={budget} s: the qe call used {cpu:.1f} s of CPU time"


# ---------------------------------------------------------------------------- regressions found by the tests
REGRESSIONS = [
    pytest.param("exists z: -2*x*z + y^2 + 3*x*y + 2 < 0 or 3*y*z + 2*x^2 - 3*x*y - y < 0", ("x", "y"),
                 box("xy"), [{"x": F(0), "y": y} for y in (F(0), F(1), F(-1, 3))], id="nullified-at-x=0"),
    pytest.param("forall z: x^2 + 2*z^2 - 3*y + 3*x*z > 0 and y^2 + 3*y*z - 3*y + 2*z > 0", ("x", "y"),
                 box("xy", -5, 5), [{"x": x, "y": F(-2, 3)} for x in (F(-4), F(0), F(4), F(7, 2))],
                 id="forall-two-quadrics"),
    # found by test_properties: a ValueError from flint ('man_exp requires an exact, finite value') in
    # cad/leaves.py _cauchy_bound (isolate_kroots over a number field) instead of an answer
    pytest.param("(y^2 - 2*z + 2*x - 3)*(y^2 - 2*x*z + 3*x*y + 2)*(3*y*z + 2*x^2 - 3*x*y - y) > 0",
                 ("x", "y", "z"), box("xyz"), [],
                 id="leaves-cauchy-bound-crash", marks=pytest.mark.slow),  # about 7 s on 2 cores
]


@pytest.mark.parametrize("text, variables, bx, extra", REGRESSIONS)
def test_regressions(text, variables, bx, extra):
    r = solve(text, variables)
    pts = random_points(bx, 150 + len(extra), seed=9, extra=extra)
    n = check_membership(text, r, pts)
    assert n >= len(pts) * 0.9, f"the oracle decided only {n} of {len(pts)} points"
