"""Equational constraints: the reduced projection gives the same set as the full one.

For ``exists z: f = 0 and ...`` the projection at the level of z keeps only the resultants with the
factors of f (and their discriminants); the lifting checks that f is never nullified on a fibre and
otherwise starts again with the full projection. Checked three ways at random rational points: with
the reduced projection, with the full one (``equational_constraints: False``) and with z3.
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
from cad.formula import parse_formula  # noqa: E402
from cad.qe import qe  # noqa: E402

F = Fraction


# A fixed problem must be solved, so its budget is only a hang guard (each takes seconds); the random
# formulas get a short budget, and one that runs out is rejected (not failed): a loaded machine only means
# that more of them are rejected.  A rejected formula costs up to twice its budget (two qe calls), so the
# budget is kept short (most of these formulas take well under a second).
HANG_GUARD = 600.0
RANDOM_BUDGET = 5.0


def _check(text: str, free: list[str], seed: int, n: int = 60, budget: float = HANG_GUARD) -> dict:
    with_ec = qe(text, variables=free, options={"time_budget": budget})
    without = qe(text, variables=free, options={"time_budget": budget, "equational_constraints": False})
    assert "equational_constraint" not in without.stats
    assert_same_set(parse_formula(text), [with_ec, without], grid_points(free, n, seed))
    return with_ec.stats


def test_sphere_section_uses_the_constraint():
    stats = _check("exists z: x^2 + y^2 + z^2 - 1 = 0 and x + y + z > 1 and x*y*z < 1/10", ["x", "y"], 1)
    assert stats["equational_constraint"] == "x^2 + y^2 + z^2 - 1 = 0"


def test_constraint_with_a_curtain_is_not_used():
    # a*x^2 + b*x + c vanishes identically over a = b = c = 0: decided before any projection
    stats = _check("exists x: a*x^2 + b*x + c = 0 and x > 0", ["a", "b", "c"], 2)
    assert stats["equational_constraint"].startswith("not used: a*x^2 + b*x + c = 0 vanishes identically in x")


def test_nullified_constraint_falls_back_to_the_full_projection(monkeypatch):
    # the lifting's own check, behind the curtain test: with that test disabled it must still hold
    import cad.qe as engine

    monkeypatch.setattr(engine, "_has_curtain", lambda *args: False)
    stats = _check("exists x: a*x^2 + b*x + c = 0 and x > 0", ["a", "b", "c"], 2)
    assert stats["equational_constraint"].startswith("not used: the equational constraint vanishes identically")


def test_universal_implication_uses_the_dual_constraint():
    # forall z: (f = 0 implies psi) is not exists z: (f = 0 and not psi): f is the constraint of both
    stats = _check("forall z: x^2 + y^2 + z^2 - 1 = 0 implies x + y + z < 3/2 and x*z < y", ["x", "y"], 4)
    assert stats["equational_constraint"] == "x^2 + y^2 + z^2 - 1 = 0"
    stats = _check("forall z: x > y and (x*z^2 + y - 1 = 0 implies z > x or y > 0)", ["x", "y"], 5)
    assert stats["equational_constraint"] == "x*z^2 + y - 1 = 0"


def test_a_curtain_outside_the_other_conjuncts_does_not_block():
    # a*x^2 + b*x + c vanishes identically only at a = b = c = 0, where a > 0 fails: that fibre is
    # decided false below x and never lifted, so the constraint is used (for both quantifiers)
    stats = _check("exists x: a > 0 and a*x^2 + b*x + c = 0 and x > 0", ["a", "b", "c"], 6)
    assert stats["equational_constraint"] == "a*x^2 + b*x + c = 0"
    stats = _check("forall x: a > 0 and (a*x^2 + b*x + c = 0 implies x > b)", ["a", "b", "c"], 7)
    assert stats["equational_constraint"] == "a*x^2 + b*x + c = 0"


def test_a_universal_block_without_the_shape_has_no_constraint():
    for text in ("forall z: x^2 + z^2 - 1 = 0 or z > x",          # an equation, not its negation
                 "forall z: (x*z - 1 = 0 implies z > 0) and z^2 > x"):  # a conjunct without f != 0
        assert "equational_constraint" not in qe(text, variables=["x"]).stats, text


def test_two_quantified_variables():
    stats = _check("exists y, z: x^2 + y^2 + z^2 = 1 and x*y + z > 1/2 and x - y < z", ["x"], 3)
    assert stats["equational_constraint"] == "x^2 + y^2 + z^2 - 1 = 0"


_MONOS = ["", "x", "y", "z", "x^2", "x*y", "x*z", "y*z", "z^2", "y^2"]


@st.composite
def _poly(draw, need_z: bool) -> str:
    monos = draw(st.lists(st.sampled_from(_MONOS), min_size=1, max_size=4, unique=True))
    if need_z and not any("z" in m for m in monos):
        monos.append(draw(st.sampled_from(["z", "z^2", "x*z", "y*z"])))
    terms = [f"({draw(st.sampled_from([1, -1, 2, -2, 3]))})" + (f"*{m}" if m else "") for m in monos]
    return " + ".join(terms)


@pytest.mark.slow  # 12-30 s on 2 cores (Hypothesis draws differ between runs)
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_poly(True), st.lists(st.tuples(_poly(False), st.sampled_from(["<", "<=", ">", ">=", "!="])),
                             min_size=1, max_size=2), st.integers(0, 10**6))
def test_random_constraints_agree(eq, rels, seed):
    text = f"exists z: {eq} = 0 and " + " and ".join(f"{p} {op} 0" for p, op in rels)
    try:
        stats = _check(text, ["x", "y"], seed, n=30, budget=RANDOM_BUDGET)
    except BudgetExceededError:
        reject()
    event(str(stats.get("equational_constraint", "none"))[:8])


@pytest.mark.slow  # about 12 s on 2 cores
@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_poly(True), st.lists(st.tuples(_poly(False), st.sampled_from(["<", "<=", ">", ">=", "!="])),
                             min_size=1, max_size=2), st.sampled_from([" and ", " or "]), st.integers(0, 10**6))
def test_random_universal_constraints_agree(eq, rels, joint, seed):
    text = f"forall z: {eq} = 0 implies (" + joint.join(f"{p} {op} 0" for p, op in rels) + ")"
    try:
        stats = _check(text, ["x", "y"], seed, n=30, budget=RANDOM_BUDGET)
    except BudgetExceededError:
        reject()
    event(str(stats.get("equational_constraint", "none"))[:8])


@pytest.mark.slow  # about 10 s on 2 cores
def test_regression_overlapping_leaf_roots_separate_before_any_gcd():
    # regression (found by test_random_constraints_agree): computing the gcd over Q(theta) of every
    # overlapping pair of leaf roots at once, instead of bisecting first, did not finish in minutes
    stats = _check("exists z: 2 - 2*x*z + y*z - y^2 = 0 and x*z + 3*z^2 - x^2 + 3 < 0 and 2*y + x*z < 0",
                   ["x", "y"], 4)
    assert "equational_constraint" in stats
