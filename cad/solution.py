"""Solution formula construction from the signs of the free-variable projection factors.

Each decided leaf cell over the free variables gives a sign vector (a cube in {-,0,+}^m, with
unknown positions free). When no true and false leaf share a sign vector, the true set is a
union of sign conditions; a greedy prime-implicant cover that meets no false cube is returned
(in the spirit of Brown's simple solution formulas). Otherwise no formula is claimed.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .flintbridge import from_flint
from .lifting import Cell
from .projection import ProjectionSet

_REL = {1: "< 0", 2: "= 0", 4: "> 0", 3: "<= 0", 6: ">= 0", 5: "!= 0"}


def _leaves(root: Cell, nfree: int) -> list[tuple[tuple[int, ...], bool]]:
    """(sign cube, truth) for every decided cell over the free variables."""
    out: list[tuple[tuple[int, ...], bool]] = []

    def walk(cell: Cell, prefix: list[int]) -> None:
        here = prefix + [1 << (s + 1) for s in cell.signs] if cell.level > 0 else prefix
        if cell.false_leaves and cell.level < nfree:
            for signs in cell.false_leaves:
                out.append((tuple(here + [1 << (s + 1) for s in signs]), False))
        if cell.children is None or cell.level >= nfree:
            if cell.level > 0 or cell.children is None:
                out.append((tuple(here), bool(cell.truth)))
            return
        for ch in cell.children:
            walk(ch, here)

    walk(root, [])
    return out


def solution_formula(root: Cell, pset: ProjectionSet, nfree: int,
                     text: Callable[[int, int], str]) -> tuple[str | None, str]:
    """An equivalent quantifier-free formula in the free variables, or (None, reason)."""
    factors = [(lvl, f.id) for lvl in range(1, nfree + 1) for f in pset.levels[lvl]]
    m = len(factors)
    leaves = _leaves(root, nfree)
    cubes_t = list({_pad(c, m) for c, t in leaves if t})
    cubes_f = list({_pad(c, m) for c, t in leaves if not t})
    if not cubes_t:
        return "false", "exact"
    if not cubes_f:
        return "true", "exact"
    full_t = {c for c in cubes_t if all(x in (1, 2, 4) for x in c)}
    full_f = {c for c in cubes_f if all(x in (1, 2, 4) for x in c)}
    clash = full_t & full_f
    if clash:
        return None, ("unavailable: true and false cells share a sign vector of the projection factors "
                      "(the set is not projection-definable; derivative augmentation is not implemented)")
    false_matrix = np.array(cubes_f, dtype=np.uint8).reshape(len(cubes_f), m)
    # order positions: try to drop high-level factors first, then low-level ones
    positions = sorted(range(m), key=lambda i: -factors[i][0])
    implicants: list[list[int]] = []
    for cube in sorted(set(cubes_t), key=lambda c: -sum(bin(x).count("1") for x in c)):
        if any(_inside(cube, imp) for imp in implicants):
            continue
        imp = list(cube)
        for i in positions:  # drop a factor entirely when possible
            if imp[i] == 7:
                continue
            old = imp[i]
            imp[i] = 7
            if _meets_any(imp, false_matrix):
                imp[i] = old
        for i in positions:  # then widen single signs to two
            if imp[i] in (1, 2, 4):
                for wider in (imp[i] | 2, imp[i] | 5 if imp[i] != 2 else 0, 3, 6):
                    if wider and wider != imp[i] and (wider & imp[i]) == imp[i] and wider != 7:
                        old = imp[i]
                        imp[i] = wider
                        if _meets_any(imp, false_matrix):
                            imp[i] = old
                        else:
                            break
        implicants.append(imp)
    # drop implicants covered by the others (on the true cubes they must cover)
    keep = list(implicants)
    for imp in list(implicants):
        rest = [x for x in keep if x is not imp]
        if rest and all(any(_inside(c, r) for r in rest) for c in cubes_t if _inside(c, imp)) and \
                all(any(_inside(c, r) for r in rest) for c in cubes_t):
            keep = rest
    terms = []
    for imp in keep:
        conj = [f"{text(*factors[i])} {_REL[imp[i]]}" for i in range(m) if imp[i] != 7]
        if not conj:
            return "true", "exact"
        terms.append(conj)
    parts = []
    for conj in terms:
        s = " and ".join(conj)
        parts.append(f"({s})" if len(conj) > 1 and len(terms) > 1 else s)
    return " or ".join(parts), "exact"


def _pad(c: tuple[int, ...], m: int) -> tuple[int, ...]:
    return c + (7,) * (m - len(c))


def _inside(c: tuple[int, ...] | list[int], imp: list[int]) -> bool:
    return all((x & ~y) == 0 for x, y in zip(c, imp))


def _meets_any(imp: list[int], cubes) -> bool:
    """Whether the cube imp meets one of the cubes (rows of a uint8 matrix)."""
    return bool(((cubes & np.array(imp, dtype=np.uint8)) != 0).all(axis=1).any())


__all__ = ["solution_formula", "from_flint"]
