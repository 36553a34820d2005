"""Solution formula construction: refusals that keep the formula equivalent."""

from __future__ import annotations

from cad.solution import _agree_somewhere


def test_solution_formula_refuses_a_true_prefix_of_a_false_cube():
    # regression: a cell decided true at level 1 (short cube) and a false level-2 leaf with the same
    # level-1 signs must not yield a formula (the short cube would cover the false leaf)
    boundaries = [2, 3]  # two level-1 factors, one level-2 factor
    assert _agree_somewhere([(4, 1)], [(4, 1, 2)], boundaries)
    assert _agree_somewhere([(4, 1, 2)], [(4, 1)], boundaries)
    assert not _agree_somewhere([(4, 1)], [(4, 4, 2), (1, 1)], boundaries)
    assert not _agree_somewhere([(4, 1, 4)], [(4, 1, 2)], boundaries)
