"""Solution formula construction: refusals that keep the formula equivalent."""

from __future__ import annotations

import random
import sys
from fractions import Fraction
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from oracle import checked_against_z3  # noqa: E402

from cad.formula import parse_formula  # noqa: E402
from cad.qe import qe  # noqa: E402
from cad.solution import _agree_somewhere, _drop_factors  # noqa: E402

F = Fraction


def test_solution_formula_refuses_a_true_prefix_of_a_false_cube():
    # regression: a cell decided true at level 1 (short cube) and a false level-2 leaf with the same
    # level-1 signs must not yield a formula (the short cube would cover the false leaf)
    boundaries = [2, 3]  # two level-1 factors, one level-2 factor
    assert _agree_somewhere([(4, 1)], [(4, 1, 2)], boundaries)
    assert _agree_somewhere([(4, 1, 2)], [(4, 1)], boundaries)
    assert not _agree_somewhere([(4, 1)], [(4, 4, 2), (1, 1)], boundaries)
    assert not _agree_somewhere([(4, 1, 4)], [(4, 1, 2)], boundaries)


# found by random testing: the signs of the projection factors do not separate true and false cells,
# so the derivatives of the free-variable factors are added (Brown's augmentation)
NOT_PROJECTION_DEFINABLE = [
    pytest.param("exists z: x - 2*x*y + 2*z + x^2*z >= 0 and 1 + 3*x^2*z - y*z > 0 and 3*x^2 + 2*y*z + 3*z^2 = 0",
                 marks=pytest.mark.slow),  # about 3.5 s on 2 cores
    "exists z: z^3 > 0 and -2*x*y + z^2 - x^2*z <= 0 and x*y + 3*y^2 - 2*z <= 0",
]


@pytest.mark.parametrize("text", NOT_PROJECTION_DEFINABLE)
def test_derivative_augmentation_gives_an_equivalent_formula(text):
    res = qe(text, variables=["x", "y"])
    assert res.formula_status == "exact"
    assert res.stats["derivatives_added"] >= 1
    f, g = parse_formula(text), parse_formula(res.formula)
    rng = random.Random(11)
    pts = [{"x": F(rng.randint(-12, 12), rng.randint(1, 4)), "y": F(rng.randint(-12, 12), rng.randint(1, 4))}
           for _ in range(120)]
    pts += [{"x": F(0), "y": F(0)}, {"x": F(1), "y": F(-1)}, {"x": F(-1), "y": F(1)}]
    assert checked_against_z3(f, pts, res.contains(pts), g) >= 100


def _drop_by_recounting(imp, cubes, positions):
    """The greedy drop step written plainly: re-count every cube's conflicts at every position."""

    imp = imp.copy()
    conflicts = ((cubes & imp) == 0).sum(axis=1)
    for i in positions:
        if imp[i] != 7:
            trial = conflicts - ((cubes[:, i] & imp[i]) == 0)
            if trial.all():
                imp[i], conflicts = 7, trial
    return imp


@pytest.mark.parametrize("m", [1, 5, 20, 43, 73])
def test_factor_dropping_matches_recounting(m):
    # the last-conflict bookkeeping of _drop_factors against re-counting, on random sign cubes
    # biased to few signs (so that cubes share signs and most drops are refused or allowed narrowly)
    import numpy as np

    rng = np.random.default_rng(m)
    for trial in range(30):
        choices = np.array([1, 2, 4, 7] if trial % 2 else [1, 2, 4, 3, 6, 5, 7], dtype=np.uint8)
        imp = rng.choice(np.array([1, 2, 4], dtype=np.uint8), size=m)
        cubes = rng.choice(choices, size=(int(rng.integers(1, 200)), m))
        cubes = cubes[((cubes & imp) == 0).any(axis=1)]  # false cubes are disjoint from the true one
        if not len(cubes):
            continue
        positions = list(rng.permutation(m))
        got = imp.copy()
        _drop_factors(got, np.asfortranarray(cubes), positions, None)
        assert (got == _drop_by_recounting(imp, cubes, positions)).all()
        assert ((cubes & got) == 0).any(axis=1).all()  # still meets no false cube
