"""The one budget of a computation: deadline and cell count."""

from __future__ import annotations

from fractions import Fraction

import pytest

from cad.budget import Budget
from cad.errors import BudgetExceededError
from cad.qe import qe


def test_no_budget_never_raises():
    b = Budget()
    for _ in range(1000):
        b.count_cells(1)
    b.check("anything")
    assert b.remaining() is None and b.cells == 1000


def test_a_spent_time_budget_names_the_phase():
    b = Budget(time_budget=0.0, start=0.0)  # a deadline long past, whatever the clock
    with pytest.raises(BudgetExceededError, match="during the solution formula") as info:
        b.checker("the solution formula")()
    assert info.value.limit == "time_budget" and info.value.phase == "the solution formula"
    assert b.remaining() == 0.0


def test_the_cell_budget_counts_cells():
    b = Budget(cell_budget=3)
    for _ in range(3):
        b.count_cells(1)
    with pytest.raises(BudgetExceededError, match="cell_budget of 3 cells"):
        b.count_cells(1)


def test_qe_counts_its_cells_against_the_budget():
    # the lifter's count is the budget's: the cells of an unlimited run, then one fewer is refused
    free = qe("x^2 + y^2 < 1 and y > x^3", variables=["x", "y"])
    built = free.stats["cells_built"]
    assert qe("x^2 + y^2 < 1 and y > x^3", variables=["x", "y"],
              options={"cell_budget": built}).stats["cells_built"] == built
    with pytest.raises(BudgetExceededError):
        qe("x^2 + y^2 < 1 and y > x^3", variables=["x", "y"], options={"cell_budget": built - 1})


def test_qe_names_the_budget_its_caller_gave(monkeypatch):
    # the steps after a monotone split's cuts get what is left of the budget; a spent remainder was
    # reported as the budget ("time_budget of 2.39 s exceeded" for a call given 3 s)
    import cad.qe as qe_module

    def spent(*args, **kwargs):
        raise BudgetExceededError("time_budget", 1.25, "time_budget of 1.25 s exceeded during lifting", "lifting")

    monkeypatch.setattr(qe_module, "_solve", spent)
    with pytest.raises(BudgetExceededError) as info:
        qe("x > 0", options={"time_budget": 2})
    assert (info.value.value, info.value.phase) == (2, "lifting")
    assert str(info.value) == "time_budget of 2 s exceeded during lifting"
    # a remainder spent in a step that names no phase keeps its own words beside the budget
    monkeypatch.setattr(qe_module, "_solve", lambda *a, **k: (_ for _ in ()).throw(
        BudgetExceededError("time_budget", -0.1, "the cuts of a monotone parameter ran out of time")))
    with pytest.raises(BudgetExceededError, match=r"^time_budget of 2 s exceeded: the cuts of a monotone"):
        qe("x > 0", options={"time_budget": 2})
    # an exact budget prints as its float (regression: format 'g' raised TypeError on a Fraction in
    # Python 3.11), and a forecast keeps its reason
    monkeypatch.setattr(qe_module, "_solve", lambda *a, **k: (_ for _ in ()).throw(
        BudgetExceededError("time_budget", 0.5, phase="projection", forecast="the projection of level 2 needs ...")))
    with pytest.raises(BudgetExceededError) as info:
        qe("x > 0", options={"time_budget": Fraction(5, 2)})
    assert str(info.value) == "time_budget of 2.5 s would be exceeded: the projection of level 2 needs ..."
    assert info.value.forecast == "the projection of level 2 needs ..."


def test_the_budget_names_an_exact_budget_as_its_float():
    with pytest.raises(BudgetExceededError, match=r"^time_budget of 0\.25 s exceeded during lifting$"):
        Budget(Fraction(1, 4), start=0.0).check("lifting")
