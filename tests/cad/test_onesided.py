"""Fourier-Motzkin's pairing rule: the projection of an innermost exists leaves out the resultants of
two one-sided bounds of the same side, and the set stays the same.

The sides are checked on fixed conjunctions; the sets three ways at random rational points: with the
rule, with every pair projected (the rule switched off) and with z3.
"""

from __future__ import annotations

import sys
from fractions import Fraction
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, reject, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parent))

from oracle import assert_same_set, grid_points  # noqa: E402

from cad.errors import BudgetExceededError  # noqa: E402
from cad.flintbridge import canonical, make_context, to_flint  # noqa: E402
from cad.formula import evaluate_at, parse_formula, parse_polynomial  # noqa: E402
from cad.onesided import OneSidedBounds  # noqa: E402
from cad.preprocess import prenex, simplify, to_nnf  # noqa: E402
from cad.projection import BoxPruner  # noqa: E402
from cad.qe import qe  # noqa: E402

F = Fraction
HANG_GUARD = 600.0
RANDOM_BUDGET = 5.0


def _sides(text: str, order: list[str], exclude: set[str] = frozenset()) -> dict[str, str]:
    """The sides of the last variable's one-sided factors, keyed by the factor's text."""
    _, matrix = prenex(to_nnf(parse_formula(text)))
    box = BoxPruner.of(matrix, {})
    return OneSidedBounds.of(matrix, make_context(order), box, exclude).sides


def _factor(text: str, order: list[str]) -> str:
    return str(canonical(to_flint(parse_polynomial(text), make_context(order))))


def test_sides_follow_the_relation_and_the_sign_of_the_coefficient():
    order = ["x", "y", "z"]
    sides = _sides("exists z: x < z and y + 1 < 2*z and 3 - z > 0 and -z <= x*y", order)
    assert sides == {_factor("z - x", order): "L", _factor("2*z - y - 1", order): "L",
                     _factor("z - 3", order): "R", _factor("z + x*y", order): "L"}


def test_a_parametric_coefficient_needs_a_fixed_sign_on_the_box():
    order = ["x", "y", "z"]
    # x + 1 > 0 on the box 0 <= x <= 1: x*z + z > y bounds z from below
    fixed = _sides("exists z: 0 <= x <= 1 and x*z + z > y and z < 5", order)
    assert fixed[_factor("x*z + z - y", order)] == "L"
    # x changes sign on -1 < x < 1: no side
    assert _factor("x*z - y", order) not in _sides("exists z: -1 < x < 1 and x*z > y and z < 5", order)
    # without a box only constant coefficients give a side
    assert _sides("exists z: x*z + z > y and z < 5", order) == {_factor("z - 5", order): "R"}


@pytest.mark.parametrize(("text", "factor"), [
    ("exists z: z > x and z^2 < y and z < 1", "z^2 - y"),           # degree 2 in z
    ("exists z: (z - x)*(z - y) > 0 and z < 1", "z - x"),           # a product of two factors in z
    ("exists z: (z - x)^3*(y^2 + 1) > 0 and z < 1", "z - x"),       # a second factor, of lower level
    ("exists z: (z - x)^2 > y and z < 1", "z - x"),                 # an even power
    ("exists z: (z > x or z < y) and z < 1", "z - x"),              # inside a disjunction
    ("exists z: z > x and z - x != 1 and z < 1", "z - x - 1"),      # != is no side
    ("exists z: z > x and x - z < 0 and z < 1", "z - x"),           # the same factor in two atoms
    ("exists z: z = x and z < 1", "z - x"),                         # an equation has both sides
])
def test_no_side_for_what_is_not_a_one_sided_bound(text: str, factor: str):
    order = ["x", "y", "z"]
    sides = _sides(text, order)
    assert _factor(factor, order) not in sides
    assert _factor("z - 1", order) in sides


def test_excluded_factors_and_other_levels_keep_every_pair():
    order = ["x", "y", "z"]
    _, matrix = prenex(to_nnf(parse_formula("exists z: z > x and z > y and z < 1")))
    ctx = make_context(order)
    zx, zy, z1 = (canonical(to_flint(parse_polynomial(t), ctx)) for t in ("z - x", "z - y", "z - 1"))
    rule = OneSidedBounds.of(matrix, ctx, None)
    assert not rule.keeps(3, zx, zy) and rule.keeps(3, zx, z1) and rule.keeps(3, zy, z1)
    assert rule.keeps(2, zx, zy)  # only the last level is pruned
    assert OneSidedBounds.of(matrix, ctx, None, {str(canonical(zx))}).keeps(3, zx, zy)


def _check(text: str, free: list[str], seed: int, monkeypatch, n: int = 60, budget: float = HANG_GUARD) -> dict:
    pruned = qe(text, variables=free, options={"time_budget": budget})
    with monkeypatch.context() as m:
        m.setattr(OneSidedBounds, "keeps", lambda self, level, f, g: True)
        full = qe(text, variables=free, options={"time_budget": budget})
    assert_same_set(parse_formula(text), [pruned, full], grid_points(free, n, seed))
    return {"pruned": pruned.stats, "full": full.stats}


def test_a_polygon_of_lower_and_upper_bounds(monkeypatch):
    stats = _check("exists z: z > x and z > 2*y - 1 and z > x*y and z < 3 - x and 2*z < y + 4 and "
                   "-2 < x < 2 and -2 < y < 2", ["x", "y"], 1, monkeypatch)
    assert stats["pruned"]["one_sided_bounds"] == 5
    pruned = stats["pruned"]["projection_factors_per_level"]
    full = stats["full"]["projection_factors_per_level"]
    assert pruned["y"] < full["y"]  # x - (2*y - 1), x - x*y, ... are never needed


def test_a_parabola_among_the_bounds(monkeypatch):
    # z^2 < x + 2 is not one-sided: every pair with it stays
    _check("exists z: z^2 < x + 2 and z > y and z > x - 1 and z < 1 - y and -3 < x < 3 and -3 < y < 3",
           ["x", "y"], 2, monkeypatch)


def test_closed_bounds_and_a_parametric_slope(monkeypatch):
    # (x^2 + 1)*z >= y and z <= x + y: the slope never vanishes; an equation of x and y touches the set
    _check("exists z: (x^2 + 1)*z >= y and z <= x + y and z >= -1 and x - y <= 1", ["x", "y"], 3, monkeypatch)


def test_a_universal_block_is_not_pruned():
    res = qe("forall z: z > x or z < y or z = 0", variables=["x", "y"], options={"time_budget": HANG_GUARD})
    assert "one_sided_bounds" not in res.stats


def test_the_projected_vehicle_needs_fewer_factors(monkeypatch):
    # the chapter's degree-4 vehicle with a3 eliminated: five one-sided bounds on a3
    import json

    problems = json.loads((Path(__file__).resolve().parents[2] / "benchmarks" / "problems.json").read_text())
    p = next(p for p in problems if p["name"] == "vehicle_deg4_project")
    from cad.ordering import projection_sotd

    _, matrix = prenex(to_nnf(parse_formula(p["formula"])))
    matrix = simplify(matrix, {"a1", "a2", "a3"})
    order = [*p["variables"], "a3"]
    assert projection_sotd(matrix, order, None, innermost="exists") < \
        projection_sotd(matrix, order, None, innermost="forall")
    # a free a3 (extreme stacks) leaves out the same pairs
    assert projection_sotd(matrix, order, None) == projection_sotd(matrix, order, None, innermost="exists")


_slope = st.sampled_from(["1", "2", "-1", "-3", "x^2 + 1", "-(y^2 + 2)", "x + 4", "1/2"])
_offset = st.sampled_from(["x", "y", "x*y", "x - y", "x^2 - 1", "2*y + 1", "0", "-1", "y^2 - x"])
_bounds = st.lists(st.tuples(_slope, _offset, st.sampled_from([">", ">=", "<", "<="])), min_size=2, max_size=5)


def _bounded(bounds: list[tuple[str, str, str]], parabola: str | None) -> str:
    """-4 < x, y < 4, the bounds (slope)*z - (offset) ~ 0, and the parabola if any."""
    parts = [f"({a})*z - ({b}) {op} 0" for a, b, op in bounds] + ([parabola] if parabola else [])
    return "-4 < x < 4 and -4 < y < 4 and " + " and ".join(parts)


@settings(max_examples=7, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_bounds, st.booleans(), st.integers(0, 10**6))
def test_random_bounds_agree_with_the_full_projection_and_z3(bounds, with_parabola, seed):
    text = "exists z: " + _bounded(bounds, "z^2 < x + 3" if with_parabola else None)
    with pytest.MonkeyPatch.context() as m:
        try:
            stats = _check(text, ["x", "y"], seed, m, n=30, budget=RANDOM_BUDGET)
        except BudgetExceededError:
            reject()
    event(f"one-sided bounds: {stats['pruned'].get('one_sided_bounds', 0)}")


# ---------------------------------------------------------------------------- a free last variable
def _free_sides(text: str, order: list[str]) -> dict[str, str]:
    matrix = to_nnf(parse_formula(text))
    return OneSidedBounds.of(matrix, make_context(order), BoxPruner.of(matrix, {}), uniform=True).sides


def test_a_free_side_keeps_one_strictness():
    order = ["x", "y", "z"]
    # two strict lower bounds and one closed: the closed one gets no side; upper: a tie keeps strict
    sides = _free_sides("z > x and z > y and z >= x*y and z < 3 and z <= 2 - x and -1 < x < 1", order)
    assert sides == {_factor("z - x", order): "L", _factor("z - y", order): "L", _factor("z - 3", order): "R"}
    # without ``uniform`` (an innermost exists) strictness does not matter
    assert len(_sides("exists z: z > x and z > y and z >= x*y and z < 3 and z <= 2 - x and -1 < x < 1",
                      order)) == 5


def _qe_two_ways(text: str, free: list[str], budget: float = HANG_GUARD):
    """The set with extreme stacks, and with every pair projected and plain stacks."""
    with_rule = qe(text, variables=free, options={"time_budget": budget})
    with pytest.MonkeyPatch.context() as m:
        m.setattr(OneSidedBounds, "paired", lambda self: {})
        m.setattr(OneSidedBounds, "keeps", lambda self, level, f, g: True)
        plain = qe(text, variables=free, options={"time_budget": budget})
    return with_rule, plain


def _check_free(text: str, free: list[str], seed: int, n: int = 80, extra: tuple[dict, ...] = (),
                budget: float = HANG_GUARD) -> dict:
    """Both sets agree with each other and with z3 at grid points, the cells' samples and ``extra``;
    the solution formula of the extreme stacks says the same as its cells."""
    with_rule, plain = _qe_two_ways(text, free, budget)
    pts = grid_points(free, n, seed) + [{v: F(x) for v, x in p.items()} for p in extra]
    for res in (with_rule, plain):
        for cell in res.cells:
            sample = {e["var"]: e["exact"] for e in cell["sample"]}
            if all("sqrt" not in s and "root" not in s.lower() and "RootOf" not in s for s in sample.values()):
                try:
                    pts.append({v: F(s) for v, s in sample.items()})
                except ValueError:
                    pass
    assert_same_set(parse_formula(text), [with_rule, plain], pts)
    if with_rule.formula is not None:
        g = parse_formula(with_rule.formula)
        assert [evaluate_at(g, p) for p in pts] == with_rule.contains(pts)
    return {"pruned": with_rule.stats, "full": plain.stats, "cells": with_rule.cells}


def _extremes(cells: list[dict]) -> set[str]:
    return {k for c in cells for cond in c["conditions"] for end in ("lower", "upper")
            if isinstance(cond.get(end), dict) for k in ("max", "min") if k in cond[end]}


def test_a_free_polygon_is_bounded_by_the_max_and_min_of_its_bounds():
    out = _check_free("z > x and z > 2*y - 1 and z > x*y and z < 3 - x and 2*z < y + 4 and "
                      "-2 < x < 2 and -2 < y < 2", ["x", "y", "z"], 1)
    assert out["pruned"]["extreme_stacks"] == 5
    assert out["pruned"]["cells_built"] < out["full"]["cells_built"]
    assert _extremes(out["cells"]) == {"max", "min"}  # three lower and two upper bounds


def test_a_free_parabola_among_the_bounds():
    # z^2 < x + 2 is no bound: its roots order themselves against lambda and mu, and end cells
    _check_free("z^2 < x + 2 and z > y and z > x - 1 and z < 1 - y and z < 2 - x and -3 < x < 3 and -3 < y < 3",
                ["x", "y", "z"], 2)


def test_free_closed_bounds_that_meet():
    # max(x, -x) = min(2 - y, y) on a curve of (x, y): there the fibre is one point, a cell of its own
    pts = ({"x": 1, "y": 1, "z": 1}, {"x": -1, "y": 1, "z": 1}, {"x": 0, "y": 1, "z": 1},
           {"x": F(1, 2), "y": 1, "z": F(1, 2)}, {"x": 1, "y": F(3, 2), "z": 1}, {"x": 1, "y": 1, "z": F(101, 100)})
    out = _check_free("z >= x and z >= -x and z <= 2 - y and z <= y and z^2 <= 1 + x/2 and "
                      "-3 <= x <= 3 and -3 <= y <= 3", ["x", "y", "z"], 3, extra=pts)
    assert out["pruned"]["extreme_stacks"] == 4
    assert _extremes(out["cells"]) == {"max", "min"}


def test_a_free_bound_that_meets_a_root_of_another_factor():
    # lambda = x meets the root z = 1 of z^2 - 1 on the line x = 1, and z = y on the diagonal
    pts = ({"x": 1, "y": 0, "z": 1}, {"x": 1, "y": 1, "z": 1}, {"x": 0, "y": 0, "z": 0}, {"x": F(1, 2), "y": 1, "z": 1})
    _check_free("z >= x and z >= y and z <= 3 and z <= x + y + 2 and (z^2 - 1)*(z - 2) <= 0 and "
                "-2 <= x <= 2 and -2 <= y <= 2", ["x", "y", "z"], 4, extra=pts)


def test_free_mixed_strictness():
    # strict and closed lower bounds: the closed ones are projected with every factor
    _check_free("z > x and z > y - 1 and z >= x*y and z < 2 and z <= 3 - y and -2 < x < 2 and -2 < y < 2",
                ["x", "y", "z"], 5)


def test_free_extreme_stacks_without_merging():
    text = "z >= x and z >= y and z <= 1 + x*y/4 and z <= 2 and -1 <= x <= 1 and -1 <= y <= 1"
    merged = qe(text, variables=["x", "y", "z"])
    split = qe(text, variables=["x", "y", "z"], options={"merge": False})
    assert merged.stats["extreme_stacks"] == 4
    pts = grid_points(["x", "y", "z"], 150, 6)
    assert_same_set(parse_formula(text), [merged, split], pts)
    assert len(split.cells) >= len(merged.cells)


@settings(max_examples=7, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_bounds, st.booleans(), st.integers(0, 10**6))
def test_random_free_bounds_agree_with_plain_stacks_and_z3(bounds, with_parabola, seed):
    text = _bounded(bounds, "z^2 <= x + 3" if with_parabola else None)
    try:
        out = _check_free(text, ["x", "y", "z"], seed, n=40, budget=RANDOM_BUDGET)
    except BudgetExceededError:
        reject()
    event(f"extreme stacks: {out['pruned'].get('extreme_stacks', 0)}")


def test_where_lambda_meets_mu_the_cell_is_a_section_of_a_bound():
    # regression: lambda = mu over x = 1 and x = -1 was written as an interval with equal ends, on
    # which instantiate looked for a sample between them forever; a bound's own root describes it
    text = "y >= x^2 and y >= -x and y <= 2 - x^2 and y <= x + 3"
    res = qe(text, variables=["x", "y"], options={"time_budget": HANG_GUARD})
    assert res.stats["extreme_stacks"] == 4
    points = [c for c in res.cells if c["dimension"] == 0]
    assert len(points) == 2 and all(c["conditions"][1].get("equals") for c in points)
    for x in (1, -1):
        inst = res.instantiate({"x": x})
        assert [c["dimension"] for c in inst.cells] == [0]
        assert inst.contains([{"y": 1}, {"y": F(101, 100)}]) == [True, False]
    assert_same_set(parse_formula(text), [res], grid_points(["x", "y"], 200, 11))


# ---------------------------------------------------------------------------- two free bounded levels
def test_two_independent_bounded_levels_both_get_extreme_stacks():
    # w's bounds do not involve z, so z's level gets extreme stacks as well (two symbolic bounds, each
    # in its own variable, as u < Umax and V <= Vmax)
    text = ("z >= x and z >= y^2 - 1 and z <= 3 - x*y and w > x + y and w > x*y and w < 4 - y and "
            "-2 < x < 2 and -2 < y < 2")
    out = _check_free(text, ["x", "y", "z", "w"], 7, n=60)
    assert out["pruned"]["extreme_stacks"] == 4  # two lower bounds of z, two of w (a lone bound pairs with none)
    assert out["pruned"]["cells_built"] < out["full"]["cells_built"]
    levels = {cond["var"] for c in out["cells"] for cond in c["conditions"] for end in ("lower", "upper")
              if isinstance(cond.get(end), dict) and ("max" in cond[end] or "min" in cond[end])}
    assert levels == {"z", "w"}


def test_a_last_level_that_involves_the_one_below_keeps_it_plain():
    # w > z couples the two levels: only w's stacks are extreme
    text = "z >= x*y and z >= y and z <= 2 and w > z and w > x^2 and w < 3 and -1 < x < 1 and -1 < y < 1"
    out = _check_free(text, ["x", "y", "z", "w"], 8, n=60)
    assert out["pruned"]["extreme_stacks"] == 2  # w's two lower bounds; z's level is projected whole


_wide = st.lists(st.tuples(_slope, _offset, st.sampled_from([">", ">=", "<", "<="])), min_size=1, max_size=3)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_wide, _wide, st.integers(0, 10**6))
def test_random_independent_bounded_levels_agree_with_plain_stacks_and_z3(z_bounds, w_bounds, seed):
    """Bounds (slope)*z - (offset) ~ 0 and (slope)*w - (offset) ~ 0, slopes and offsets in x and y: the
    extreme stacks of both levels against plain stacks, z3 and the solution formula."""
    parts = [f"({a})*z - ({b}) {op} 0" for a, b, op in z_bounds] + \
        [f"({a})*w - ({b}) {op} 0" for a, b, op in w_bounds]
    text = "-3 < x < 3 and -3 < y < 3 and -5 < z < 5 and " + " and ".join(parts)
    try:
        out = _check_free(text, ["x", "y", "z", "w"], seed, n=40, budget=RANDOM_BUDGET)
    except BudgetExceededError:
        reject()
    event(f"extreme stacks: {out['pruned'].get('extreme_stacks', 0)}")
