"""The budget of one computation: its wall-clock deadline and its cell count, checked in one place.

Every phase (preprocessing, ordering, projection, lifting, the solution formula) asks the same
:class:`Budget`; a spent budget raises :class:`~cad.errors.BudgetExceededError` naming the phase.
"""

from __future__ import annotations

import time
from typing import Callable

from .errors import BudgetExceededError

__all__ = ["Budget", "seconds_text"]


def seconds_text(seconds: float) -> str:
    """A number of seconds as budget messages print it (%g; through float: a Fraction has no 'g'
    format before Python 3.12)."""
    return f"{float(seconds):g}"


class Budget:
    """``time_budget`` seconds from now (None: no limit) and at most ``cell_budget`` cells (None: no limit)."""

    def __init__(self, time_budget: float | None = None, cell_budget: int | None = None,
                 start: float | None = None):
        self.time_budget = time_budget
        self.cell_budget = cell_budget
        self.start = time.monotonic() if start is None else start
        self.deadline = None if time_budget is None else self.start + float(time_budget)
        self.cells = 0

    def remaining(self) -> float | None:
        """Seconds left (never negative), or None without a time budget."""
        return None if self.deadline is None else max(0.0, self.deadline - time.monotonic())

    def check(self, phase: str) -> None:
        """Raise if the deadline has passed."""
        if self.deadline is not None and time.monotonic() > self.deadline:
            raise BudgetExceededError("time_budget", self.time_budget or 0.0,
                                      f"time_budget of {seconds_text(self.time_budget or 0)} s exceeded during {phase}",
                                      phase)

    def checker(self, phase: str) -> Callable[[], None]:
        """:meth:`check` for ``phase`` as a function of no arguments (for long loops in other modules)."""
        return lambda: self.check(phase)

    def count_cells(self, n: int) -> None:
        """Count n more cells; raise past the cell budget or the deadline."""
        self.cells += n
        if self.cell_budget is not None and self.cells > self.cell_budget:
            raise BudgetExceededError("cell_budget", self.cell_budget,
                                      f"cell_budget of {self.cell_budget} cells exceeded")
        self.check("lifting")
