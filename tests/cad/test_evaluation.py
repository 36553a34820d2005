"""evaluation: the compiled matrix's three-valued truth against a direct Kleene evaluation of the formula;
truth inherited by a refinement against lifting it again."""

from __future__ import annotations

import random
import sys
from fractions import Fraction
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parent))

from oracle import checked_against_z3  # noqa: E402

from cad.evaluation import InheritedTruth, Matrix  # noqa: E402
from cad.flintbridge import make_context  # noqa: E402
from cad.formula import RELOPS, And, Const, Formula, Or, Rel, parse_formula  # noqa: E402
from cad.lifting import Cell  # noqa: E402
from cad.poly import Poly  # noqa: E402
from cad.projection import ProjectionSet  # noqa: E402
from cad.qe import qe  # noqa: E402

_ATOMS = [Rel(Poly.var(f"x{i}"), op) for i in range(4) for op in RELOPS]


def _formulas() -> st.SearchStrategy[Formula]:
    leaves = st.one_of(st.sampled_from(_ATOMS), st.builds(Const, st.booleans()))
    return st.recursive(leaves, lambda kids: st.one_of(
        st.builds(lambda a: And(tuple(a)), st.lists(kids, min_size=1, max_size=4)),
        st.builds(lambda a: Or(tuple(a)), st.lists(kids, min_size=1, max_size=4))), max_leaves=12)


def _kleene(f: Formula, sign: dict[int, int | None]) -> bool | None:
    """Reference: Kleene's strong three-valued logic, written out on the formula itself."""
    if isinstance(f, Rel):
        s = sign[id(f)]
        return None if s is None else {"<": s < 0, "<=": s <= 0, ">": s > 0, ">=": s >= 0, "=": s == 0,
                                       "!=": s != 0}[f.op]
    if isinstance(f, Const):
        return f.value
    assert isinstance(f, (And, Or))
    vals = [_kleene(a, sign) for a in f.args]
    if isinstance(f, And):
        return False if False in vals else None if None in vals else True
    return True if True in vals else None if None in vals else False


@given(_formulas(), st.lists(st.sampled_from([-1, 0, 1, None]), min_size=len(_ATOMS), max_size=len(_ATOMS)))
def test_matrix_truth_is_kleene_truth(f: Formula, signs: list[int | None]) -> None:
    sign = {id(a): s for a, s in zip(_ATOMS, signs, strict=True)}
    # each atom is one factor (level 1, id = its position) with exponent 1 and constant sign +1
    atom_data = {id(a): (1, [(1, i, 1)]) for i, a in enumerate(_ATOMS)}
    m = Matrix(f, atom_data)
    order = {i: sign[id(_ATOMS[items[0][1]])] for i, (_sgn, items) in enumerate(m.atoms)}
    assert m.truth(lambda i: order[i]) == _kleene(f, sign)


# ---------------------------------------------------------------------------- inherited truth
# formulas whose first decomposition is not projection-definable (found by random search), so that
# Brown's derivative augmentation runs and its later rounds inherit the free cells' truth
AUGMENTED = [
    "forall x: x^4 + p*x^2 + q*x + r >= 0",
    "forall x: x^3 + b*x^2 + a*x - 2 >= 0 or x < b",
    "exists x: x^3 + x^2 + 2*a*x + 2*b >= 0 and x^2 < b + 1",
    "forall x: x^4 - 2*a*x^3 - 2*b*x - 1 >= 0 or x < b",
    "exists x: x^3 - 2*a*x^2 + 2*a*x + 1 <= 0 and x^2 < b + 1",
    "exists x: x^4 - b*x^2 + 2*b*x + 2*b >= 0 and x^2 < b + 1",
]


def _answer(res) -> tuple:
    d = res.to_dict()
    return d["cells"], d["formula"], d["formula_status"]


@pytest.mark.parametrize("text,projection", [(t, "auto") for t in AUGMENTED] + [(AUGMENTED[0], "lazard")])
def test_inherited_truth_gives_the_answer_of_lifting_every_round(text, projection, monkeypatch):
    """Two ways: the augmentation rounds with the free cells' truth inherited, and with every round
    lifted to the end (InheritedTruth.truth refusing each cell)."""
    names = sorted({"a", "b"} if "p" not in text else {"p", "q", "r"})
    options = {"projection": projection}
    inherited = qe(text, variables=names, options=options)
    assert inherited.stats["derivatives_added"] >= 1
    assert inherited.stats["free_cells_inherited"] > 0
    monkeypatch.setattr(InheritedTruth, "truth", lambda self, cell: None)
    lifted = qe(text, variables=names, options=options)
    assert "free_cells_inherited" in lifted.stats and lifted.stats["free_cells_inherited"] == 0
    assert _answer(inherited) == _answer(lifted)
    assert inherited.stats["cells_built"] < lifted.stats["cells_built"]


def test_augmentation_without_lifting_a_degree_60_field():
    """Regression: the third round of this formula lifted x over cells of (a, b) whose primitive element has
    degree 60, and ran for many minutes in certified signs; with the truth inherited it lifts only (a, b).
    The answer against z3 at rational points."""
    text = "forall x: x^4 - 2*b*x^3 - a*x^2 - 2*b >= 0"
    res = qe(text, variables=["a", "b"])
    assert res.formula_status == "exact" and res.stats["free_cells_inherited"] > 0
    rng = random.Random(5)
    pts = [{"a": Fraction(rng.randint(-16, 16), rng.choice((1, 2, 4))),
            "b": Fraction(rng.randint(-8, 8), rng.choice((1, 3, 8)))} for _ in range(100)]
    pts += [{"a": Fraction(0), "b": Fraction(0)}, {"a": Fraction(-1), "b": Fraction(-1, 2)}]
    assert checked_against_z3(parse_formula(text), pts, res.contains(pts), parse_formula(res.formula)) >= 90


def test_inherited_truth_binds_only_alike_decompositions():
    """bind refuses another order, another projection operator, factors pruned by the box in either round,
    and a refinement that lacks one of the earlier free-level factors."""
    ctx = make_context(["a", "x"])
    pset, _ = ProjectionSet.of_atoms(parse_formula("x^2 + a > 0 and a - 1 < 0"), ctx, 2)
    fewer, _ = ProjectionSet.of_atoms(parse_formula("x^2 + a > 0"), ctx, 2)
    assert len(pset.levels[1]) == 1 and not fewer.levels[1]
    t = InheritedTruth(Cell(0, None, None, "root"), pset, ["a", "x"], 1, "mccallum", False)
    assert t.bind(pset, ["a", "x"], "mccallum", False)
    assert not t.bind(pset, ["x", "a"], "mccallum", False)
    assert not t.bind(pset, ["a", "x"], "lazard", False)
    assert not t.bind(pset, ["a", "x"], "mccallum", True)
    assert not InheritedTruth(Cell(0, None, None, "root"), pset, ["a", "x"], 1, "mccallum", True).bind(
        pset, ["a", "x"], "mccallum", False)
    assert not t.bind(fewer, ["a", "x"], "mccallum", False)


# ---------------------------------------------------------------------------- closed sets
# closed answers with quantified levels: non-strict relations, existential variables bounded by constants
CLOSED = [
    # the strip family of QEPCAD B's application tests (classic.json qepcad_app_strip), in small
    "exists t: 0 <= t and t <= 2 and y + t*x >= 2*(t^2 + 1) and y + t*x <= 4*(t^2 + 1)",
    "exists t: -1 <= t and t <= 1 and x^2 + y^2 + t^2 <= 2 and x*t >= y",
    "exists t: 0 <= t and t <= 1 and (y - t^2 >= x or y + t >= x^2) and x*y <= 1",
    "forall t: x^2 + t^2 - 2*x*t*y >= 0 or t^2 <= 1",
    # an existential block outside a universal one: s stays bounded by the top-level conjuncts
    "exists s: 0 <= s and s <= 1 and (forall t: t^2 + s*x*t + y >= 0 or t >= 2)",
]


@pytest.mark.parametrize("text", CLOSED)
def test_closed_sets_decide_sections_beside_true_sectors(text, monkeypatch):
    """Two ways: free leaf sections beside a true sector taken as true (the set is closed), and every
    section lifted (the rule off); the same cells and formula, and the memberships against z3."""
    import cad.qe as qe_module

    ruled = qe(text, variables=["x", "y"])
    monkeypatch.setattr(qe_module, "_closed_answer", lambda matrix, blocks: False)
    lifted = qe(text, variables=["x", "y"])
    assert "sections_true_by_closure" not in lifted.stats
    assert _answer(ruled) == _answer(lifted)
    if ruled.stats.get("sections_true_by_closure"):
        assert ruled.stats["cells_built"] < lifted.stats["cells_built"]
    rng = random.Random(3)
    pts = [{"x": Fraction(rng.randint(-12, 12), rng.choice((1, 2, 4))),
            "y": Fraction(rng.randint(-12, 12), rng.choice((1, 2, 3)))} for _ in range(60)]
    assert checked_against_z3(parse_formula(text), pts, ruled.contains(pts), parse_formula(ruled.formula)) >= 50


def test_the_closed_set_rule_applies_to_some_and_needs_bounded_existentials(monkeypatch):
    import cad.qe as qe_module

    assert sum(bool(qe(t, variables=["x", "y"]).stats.get("sections_true_by_closure")) for t in CLOSED) >= 3
    # t unbounded: the projection {y > 0} of a closed set is open, so y = 0 (a section beside the true
    # sector y > 0) is false; the rule would call it true, which the bound check prevents
    text = "exists t: t*y >= 1 and t >= 0"
    res = qe(text, variables=["y"])
    assert "sections_true_by_closure" not in res.stats
    at = [{"y": Fraction(0)}, {"y": Fraction(1, 100)}, {"y": Fraction(-1)}]
    assert res.contains(at) == [False, True, False]
    monkeypatch.setattr(qe_module, "_closed_answer", lambda matrix, blocks: True)
    assert qe(text, variables=["y"]).contains(at)[0] is True  # the rule without its hypothesis is wrong


def test_leaf_verdicts_are_kept_per_signs_below_and_bounded(monkeypatch):
    """The memo of leaf truths: one per sign vector of the levels below, the same one on each request,
    a fresh one once it holds more than LEAF_VERDICTS truths (and all of them dropped past
    LEAF_CONTEXTS sign vectors below)."""
    import cad.evaluation as evaluation

    monkeypatch.setattr(evaluation, "LEAF_VERDICTS", 3)
    monkeypatch.setattr(evaluation, "LEAF_CONTEXTS", 4)
    m = Matrix(Const(True), {})
    a = m.leaf_verdicts((1, -1))
    assert m.leaf_verdicts((1, -1)) is a and m.leaf_verdicts((0, 1)) is not a
    a.update({(s,): True for s in range(4)})
    assert m.leaf_verdicts((1, -1)) is not a
    for i in range(5):
        m.leaf_verdicts((i,))
    assert len(m._verdicts) <= 4
