"""Lazard projection: the complete projection operator (McCallum, Parusinski, Paunescu 2019).

For a set F of irreducible polynomials of level k (main variable x_k), the projection is
{leading and trailing coefficients, discriminants of every f in F} together with
{resultants of every pair}; its irreducible factors populate the lower levels.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from itertools import combinations
from typing import Callable

from flint import fmpq_mpoly, fmpq_mpoly_ctx

from .flintbridge import coefficients_in, degree_in, discriminant, irreducible_factors, main_level, resultant


@dataclass
class ProjectionFactor:
    """An irreducible projection factor of level ``level`` with a stable ``id`` inside it."""

    poly: fmpq_mpoly
    level: int
    id: int
    origin: str = "input"


@dataclass
class ProjectionSet:
    """The square-free basis of irreducible factors, level by level (levels[k], k = 1..n)."""

    ctx: fmpq_mpoly_ctx
    n: int
    levels: list[list[ProjectionFactor]] = field(default_factory=list)
    index: dict[str, tuple[int, int]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.levels:
            self.levels = [[] for _ in range(self.n + 1)]

    def add(self, p: fmpq_mpoly, origin: str = "input") -> tuple[int, int] | None:
        """Add the irreducible canonical p; returns its (level, id)."""
        lvl = main_level(p)
        if lvl == 0:
            return None
        key = str(p)
        if key in self.index:
            return self.index[key]
        fac = ProjectionFactor(p, lvl, len(self.levels[lvl]), origin)
        self.levels[lvl].append(fac)
        self.index[key] = (lvl, fac.id)
        return (lvl, fac.id)

    def count(self) -> int:
        return sum(len(lv) for lv in self.levels)


def lazard_projection(polys: list[fmpq_mpoly], k: int) -> list[fmpq_mpoly]:
    """Lazard's projection of irreducible polynomials of level k (0-based generator k-1)."""
    g = k - 1
    out: list[fmpq_mpoly] = []
    for f in polys:
        co = coefficients_in(f, g)
        out.append(co[max(co)])          # leading coefficient
        out.append(co[min(co)])          # trailing coefficient
        if degree_in(f, g) >= 2:
            out.append(discriminant(f, g))
    for f, h in combinations(polys, 2):
        out.append(resultant(f, h, g))
    return out


def project(pset: ProjectionSet, deadline: float | None = None,
            progress: Callable[[dict], None] | None = None,
            check: Callable[[], None] | None = None,
            pair_filter: Callable[[int, fmpq_mpoly, fmpq_mpoly], bool] | None = None) -> ProjectionSet:
    """Close pset under the Lazard projection, from level n down to level 2."""
    for k in range(pset.n, 1, -1):
        polys = [f.poly for f in pset.levels[k]]
        if progress:
            progress({"phase": "projection", "level": k, "factors": pset.count()})
        g = k - 1
        for f in polys:
            if check:
                check()
            co = coefficients_in(f, g)
            for p in (co[max(co)], co[min(co)]):
                for q in irreducible_factors(p):
                    pset.add(q, f"coefficient of level {k}")
            if degree_in(f, g) >= 2:
                for q in irreducible_factors(discriminant(f, g)):
                    pset.add(q, f"discriminant of level {k}")
        for f, h in combinations(polys, 2):
            if check:
                check()
            if pair_filter is not None and not pair_filter(k, f, h):
                continue
            for q in irreducible_factors(resultant(f, h, g)):
                pset.add(q, f"resultant of level {k}")
    return pset


__all__ = ["ProjectionFactor", "ProjectionSet", "lazard_projection", "project", "time"]
