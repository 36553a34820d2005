"""cad.coverings: the full-dimensional cells of existential strict formulas by open coverings, against the
CAD's full-dimensional cells and z3 at rational points off every curve either answer names; sentences
against the CAD's truth; the vehicle request the CAD cannot decompose, against z3."""

from __future__ import annotations

import json
import random
from fractions import Fraction
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from cad.cells import bound_entries, cell_contains
from cad.coverings import OpenCoverings
from cad.errors import InvalidInputError, NotSupportedError
from cad.formula import parse_formula, parse_polynomial
from cad.preprocess import prenex, to_nnf
from cad.qe import qe
from tests.cad.oracle import decide

F = Fraction
OPTIONS = {"full_dimensional_only": True, "open_coverings": True}
PLANNER = Path(__file__).resolve().parents[2] / "benchmarks" / "planner.json"


def _search(text: str, free: list[str], **kw) -> OpenCoverings:
    blocks, matrix = prenex(to_nnf(parse_formula(text)))
    return OpenCoverings(matrix, free + [v for _, vs in blocks for v in vs], len(free), **kw)


def _curves(text: str, results: list[list[dict]]) -> list:
    """The atoms' polynomials and every bound's polynomial of the cells given."""
    _, matrix = prenex(to_nnf(parse_formula(text)))
    from cad.formula import atoms

    polys = [a.poly for a in atoms(matrix)]
    for cells in results:
        for cell in cells:
            for cond in cell["conditions"]:
                for key in ("lower", "upper", "equals"):
                    if cond.get(key):
                        polys += [parse_polynomial(e["poly"]) for e, _ in bound_entries(cond[key], None)]
    return polys


def _off_curves(point: dict[str, Fraction], polys: list) -> bool:
    """Whether no polynomial that involves only the point's variables vanishes there."""
    for p in polys:
        if p.variables() <= set(point) and p.substitute(point).is_zero():
            return False
    return True


def _points(names: list[str], rng: random.Random, n: int) -> list[dict[str, Fraction]]:
    # prime denominators: a point on one of the low-degree curves is rare, and skipped when it happens
    return [{v: F(rng.randint(-3000, 3000), rng.choice((997, 1009, 1013))) for v in names} for _ in range(n)]


def _agree_with_cad(text: str, free: list[str], seed: int, n: int = 120) -> OpenCoverings:
    search = _search(text, free)
    cells = search.cells()
    ref = qe(text, variables=free, options={"full_dimensional_only": True})
    polys = _curves(text, [cells, ref.cells])
    pts = [p for p in _points(free, random.Random(seed), n) if _off_curves(p, polys)]
    mine = qe(text, variables=free, options=OPTIONS)  # after qe's preprocessing
    polys += _curves(text, [mine.cells])
    pts = [p for p in pts if _off_curves(p, polys)]
    from cad.cells import contains

    for p, a, b, c in zip(pts, contains(cells, free, pts), mine.contains(pts), ref.contains(pts), strict=False):
        assert a == b == c, (text, p)
    for cell in random.Random(seed).sample(cells, min(len(cells), 25)):
        sample = {e["var"]: F(e["exact"]) for e in cell["sample"]}
        assert cell_contains(cell, sample)
        assert decide(parse_formula(text), sample) is True, (text, cell)
    return search


@pytest.mark.parametrize("text,free", [
    ("exists y: x^2 + y^2 < 1 and y > x^2", ["x"]),
    ("exists z: x^2 + y^2 + z^2 < 1 and z > x*y", ["x", "y"]),
    ("exists y, z: x^2 + y^2 + z^2 < 1 and (y*z > x or x + y > 1/2)", ["x"]),
    ("exists z: x^2*z > 0", ["x"]),  # the set is x != 0: two cells, the line x = 0 not decided
    ("exists z: x*z > 1 and z^2 < 3 and (y - z)*(y + z) < 0", ["x", "y"]),
    ("exists z, w: z^2 + w^2 < 1 and x*z + y*w > 1/2 and z != w", ["x", "y"]),
])
def test_chosen_formulas_against_the_cads_full_dimensional_cells(text, free):
    _agree_with_cad(text, free, seed=len(text))


@pytest.mark.parametrize("text", ["exists w: y*w - x*y + 2 != 0", "exists w: y*(w - x) + 2 > 0 and w^2 < x^2 + 1"])
def test_a_witness_whose_polynomials_vanish_at_its_own_sample(text):
    """Regression (found by the review): the witness w = 0 made the characterization's leading coefficient
    -x vanish at the sample x = 0, and so at every later sample (each brought its own witness): "no sample
    off the reasons' roots". A resample first tries the same sample without witnesses."""
    _agree_with_cad(text, ["x", "y"], seed=9)


def test_a_zeno_sequence_of_witness_cells_is_cut_off():
    """Regression: with witness cells limited only per covering of y, the covering of x never closed (each
    witness z0 gave x < 1/z0, approaching -1/sqrt(3) and never reaching it); with the limit on intervals that
    end at a witness's root, x's covering rebuilds those without witnesses and closes."""
    search = _agree_with_cad("exists z: x*z > 1 and y*z < 2 and z^2 < 3", ["x", "y"], seed=3)
    assert search.stats["rebuilt_without_witnesses"] > 0
    assert search.stats["witness_cells"] > 0


def test_no_witness_cells_gives_the_same_set():
    text = "exists z, w: z^2 + w^2 < 1 and x*z + y*w > 1/2"
    a, b = _search(text, ["x", "y"]), _search(text, ["x", "y"], witnesses=0)
    ca, cb = a.cells(), b.cells()
    assert b.stats["witness_cells"] == 0 < a.stats["witness_cells"]
    pts = [p for p in _points(["x", "y"], random.Random(7), 150) if _off_curves(p, _curves(text, [ca, cb]))]
    ref = qe(text, variables=["x", "y"], options={"full_dimensional_only": True})
    from cad.cells import contains

    assert contains(ca, ["x", "y"], pts) == contains(cb, ["x", "y"], pts) == ref.contains(pts)


_coef = st.integers(-2, 2)
_term = st.sampled_from(["x", "y", "z", "w", "x*z", "y*w", "z*w", "z^2", "w^2", "x*y", "x^2"])


@st.composite
def _formulas(draw):
    nfree = draw(st.integers(1, 2))
    free = ["x", "y"][:nfree]
    quantified = draw(st.sampled_from([["z"], ["z", "w"]]))
    names = set(free) | set(quantified)
    atoms = []
    for _ in range(draw(st.integers(1, 4))):
        terms = [t for t in draw(st.lists(_term, min_size=1, max_size=3, unique=True))
                 if set(t.replace("^2", "").split("*")) <= names]
        if not terms:
            terms = [quantified[0]]
        poly = " + ".join(f"({draw(_coef) or 1})*{t}" for t in terms) + f" + ({draw(_coef)})"
        atoms.append(f"{poly} {draw(st.sampled_from(['<', '>', '!=']))} 0")
    body = atoms[0]
    for a in atoms[1:]:
        body = f"({body}) {draw(st.sampled_from(['and', 'and', 'or']))} ({a})"
    return f"exists {', '.join(quantified)}: {body}", free


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_formulas(), st.integers(0, 10**6))
def test_random_formulas_against_the_cads_full_dimensional_cells(case, seed):
    text, free = case
    search = _agree_with_cad(text, free, seed, n=60)
    event(f"witness cells: {min(search.stats['witness_cells'], 5)}")


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_formulas(), st.lists(st.fractions(-2, 2, max_denominator=3), min_size=2, max_size=2))
def test_sentences_against_the_cad(case, values):
    """The free variables fixed at rationals: a sentence, decided by the covering of its first level."""
    text, free = case
    prefix, body = text.split(":", 1)
    for v, x in zip(free, values, strict=False):
        body = body.replace(v, f"({x})")  # the matrix's only names are the single letters x, y, z, w
    sentence = f"{prefix}:{body}"
    got = qe(sentence, options=OPTIONS).truth
    assert got == qe(sentence).truth


def test_the_option_checks_its_conditions():
    with pytest.raises(InvalidInputError, match="full_dimensional_only"):
        qe("exists y: x*y > 1", variables=["x"], options={"open_coverings": True})
    with pytest.raises(NotSupportedError, match="strict"):
        qe("exists y: x*y >= 1", variables=["x"], options=OPTIONS)
    with pytest.raises(NotSupportedError, match="exists"):
        qe("forall y: x*y + y^2 + 1 > 0", variables=["x"], options=OPTIONS)


@pytest.mark.slow
def test_vehicle_with_two_control_points_eliminated_against_z3():
    """planner.json's vehicle_deg5_project_2, whose CAD's plane has some 2 million resultants: every cell's
    sample and random points of the implied box, in a cell exactly when z3 finds V_3, V_4."""
    from models.builder import build_problem

    request = next(p for p in json.loads(PLANNER.read_text()) if p["name"] == "vehicle_deg5_project_2")["request"]
    text = build_problem(request).formula
    res = qe(text, variables=["V_1", "V_2"], options=OPTIONS)
    f = parse_formula(text)
    assert res.cells and res.formula is None
    rng = random.Random(11)
    for cell in rng.sample(res.cells, 40):
        sample = {e["var"]: F(e["exact"]) for e in cell["sample"]}
        assert decide(f, sample) is True
    pts = [{"V_1": F(rng.randint(0, 2000), 1009), "V_2": F(rng.randint(-1000, 5000), 1013)} for _ in range(80)]
    truths = [decide(f, p) for p in pts]
    assert sum(t is True for t in truths) >= 10 and sum(t is False for t in truths) >= 10
    for p, inside, truth in zip(pts, res.contains(pts), truths, strict=False):
        if truth is not None:
            assert inside == truth, p


def _benchmark_problems() -> list[tuple[str, str, list[str] | None, list[str]]]:
    """(name, formula, variables, parameters) of every benchmark problem the coverings apply to, but two: the
    CAD does not decompose vehicle_deg5_project_2 (above) and the coverings do not finish
    vehicle_deg4_symbolic_umax (4 free variables) in a minute."""
    from cad.coverings import applies
    from models.builder import build_problem

    root = PLANNER.parent
    out = []
    for p in json.loads((root / "planner.json").read_text()):
        if p["name"] in ("vehicle_deg5_project_2", "vehicle_deg4_symbolic_umax"):
            continue
        prob = build_problem(p["request"])
        variables = list(prob.parameters) + list(prob.variables) if prob.variables else None
        out.append((p["name"], prob.formula, variables, list(prob.parameters)))
    for kind in ("problems", "classic"):
        for p in json.loads((root / f"{kind}.json").read_text()):
            out.append((p["name"], p["formula"], list(p["variables"]), list(p.get("parameters", []))))
    return [case for case in out if applies(parse_formula(case[1]))]


@pytest.mark.slow
@pytest.mark.parametrize("name,text,variables,parameters", _benchmark_problems(), ids=lambda v: v if isinstance(
    v, str) and " " not in v else "")
def test_benchmark_problems_against_the_cads_full_dimensional_cells(name, text, variables, parameters):
    cov = qe(text, variables=variables, parameters=parameters, options=OPTIONS)
    cad = qe(text, variables=variables, parameters=parameters, options={"full_dimensional_only": True})
    if cad.truth is not None:
        assert cov.truth == cad.truth
        return
    names = cad.free_variables
    polys = _curves(text, [cov.cells, cad.cells])
    # the cells' own samples (in the other answer too) and random points around them, off every curve
    rng = random.Random(name)
    pts = []
    for cell in cov.cells + cad.cells:
        sample = {e["var"]: F(e["exact"]) for e in cell["sample"]}
        pts.append(sample)
        pts.append({v: x + F(rng.randint(-50, 50), 997) for v, x in sample.items()})
    pts = [p for p in pts if set(p) == set(names) and _off_curves(p, polys)]
    assert pts
    assert cov.contains(pts) == cad.contains(pts)


def test_the_budget_is_checked_before_every_new_projection():
    """Regression (the review): the budget was checked between samples only, and one covering's
    characterization can take many resultants; now before each new one (no clock: the checks are counted)."""
    from cad.budget import Budget

    class Counting(Budget):
        def __init__(self) -> None:
            super().__init__()
            self.phases: list[str] = []

        def check(self, phase: str) -> None:
            self.phases.append(phase)

    budget = Counting()
    search = _search("exists z, w: z^2 + w^2 < 1 and x*z + y*w > 1/2", ["x", "y"], budget=budget)
    search.cells()
    projections = sum(1 for p in budget.phases if p == "the open coverings' projections")
    assert projections >= search.stats["resultants"] > 0  # and the leading coefficients and discriminants
