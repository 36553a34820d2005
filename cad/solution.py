"""Solution formula construction from the signs of the free-variable projection factors.

Each decided leaf cell over the free variables gives a sign vector (a cube in {-,0,+}^m, with
unknown positions free). When no true and false leaf share a sign vector, the true set is a
union of sign conditions; a greedy prime-implicant cover that meets no false cube is returned
(in the spirit of Brown's simple solution formulas). Otherwise no formula is claimed.
"""

from __future__ import annotations

from typing import Callable, Mapping, Sequence

import numpy as np

from .flintbridge import from_flint
from .lifting import Cell
from .projection import ProjectionSet

_REL = {1: "< 0", 2: "= 0", 4: "> 0", 3: "<= 0", 6: ">= 0", 5: "!= 0"}


def _leaves(root: Cell, nfree: int) -> list[tuple[tuple[int, ...], bool]]:
    """(sign cube, truth) for every decided cell over the free variables."""
    out: list[tuple[tuple[int, ...], bool]] = []
    _collect_leaves(root, [], nfree, out)
    return out


def _collect_leaves(cell: Cell, prefix: list[int], nfree: int, out: list[tuple[tuple[int, ...], bool]]) -> None:
    """_leaves below ``cell``, whose ancestors' sign cubes are ``prefix``, appended to ``out``.

    A function of the module, not a recursive closure: such a closure is a reference cycle, and its
    list of every leaf would wait for the cycle collector."""
    here = prefix + [1 << (s + 1) for s in cell.signs] if cell.level > 0 else prefix
    if cell.false_leaves and cell.level < nfree:
        for signs in cell.false_leaves:
            out.append((tuple(here + [1 << (s + 1) for s in signs]), False))
    if cell.children is None or cell.level >= nfree:
        if cell.level > 0 or cell.children is None:
            out.append((tuple(here), bool(cell.truth)))
        return
    for ch in cell.children:
        _collect_leaves(ch, here, nfree, out)


def solution_formula(root: Cell, pset: ProjectionSet, nfree: int,
                     text: Callable[[int, int], str],
                     check: Callable[[], None] | None = None,
                     bounds: tuple[Mapping[tuple[int, int], int], Sequence[str]] | None = None
                     ) -> tuple[str | None, str]:
    """An equivalent quantifier-free formula in the free variables, or (None, reason).

    ``bounds`` = ((level, factor id) -> the signs its one-sided bound allows, as a mask; the
    bounds' texts) for extreme stacks (see cad.onesided), whose cells fix no sign of those factors:
    the formula is then B and Phi, with B the bounds and Phi a formula in the other factors that is
    false on every false cell where B holds (B has one truth on each cell; outside it, B decides).
    """
    factors = [(lvl, f.id) for lvl in range(1, nfree + 1) for f in pset.levels[lvl]]
    leaves = _leaves(root, nfree)
    if bounds is not None:
        leaves = _within(leaves, {sum(len(pset.levels[j]) for j in range(1, level)) + fid: mask
                                  for (level, fid), mask in bounds[0].items()})
        phi, status = _cover(leaves, pset, nfree, factors, text, check)
        if phi is None or phi == "false":
            return phi, status
        conj = " and ".join(bounds[1])
        return (conj if phi == "true" else f"{conj} and ({phi})"), status
    return _cover(leaves, pset, nfree, factors, text, check)


def _within(leaves: list[tuple[tuple[int, ...], bool]], allowed: Mapping[int, int]
            ) -> list[tuple[tuple[int, ...], bool]]:
    """The leaves that meet the bounds (a position -> the allowed signs' mask), those positions
    made free."""
    out = []
    where = sorted(allowed.items())
    for cube, truth in leaves:
        mine = [(i, mask) for i, mask in where if i < len(cube)]  # a lower level's cube has none
        if not mine:
            out.append((cube, truth))
            continue
        if not all(cube[i] & mask for i, mask in mine):
            assert not truth, "a true cell outside the one-sided bounds"
            continue  # a false cell outside the bounds: B excludes it
        free = list(cube)
        for i, _ in mine:
            free[i] = 7
        out.append((tuple(free), truth))
    return out


def _cover(leaves: list[tuple[tuple[int, ...], bool]], pset: ProjectionSet, nfree: int,
           factors: list[tuple[int, int]], text: Callable[[int, int], str],
           check: Callable[[], None] | None) -> tuple[str | None, str]:
    """A disjunction of sign conditions covering the true cubes and meeting no false one."""
    m = len(factors)
    cubes_t = list({_pad(c, m) for c, t in leaves if t})
    cubes_f = list({_pad(c, m) for c, t in leaves if not t})
    if not cubes_t:
        return "false", "exact"
    if not cubes_f:
        return "true", "exact"
    if _agree_somewhere([c for c, t in leaves if t], [c for c, t in leaves if not t],
                        [sum(len(pset.levels[j]) for j in range(1, lvl + 1)) for lvl in range(1, nfree + 1)]):
        return None, ("unavailable: a true and a false cell have the same signs on the projection factors "
                      "(the set is not defined by their signs)")
    true_matrix = np.array(cubes_t, dtype=np.uint8).reshape(len(cubes_t), m)
    false_rows = np.array(cubes_f, dtype=np.uint8).reshape(len(cubes_f), m)
    false_matrix = np.asfortranarray(false_rows)  # columns, for _misses and _drop_factors
    # order positions: try to drop high-level factors first, then low-level ones
    positions = sorted(range(m), key=lambda i: -factors[i][0])
    implicants: list[np.ndarray] = []
    covered = np.zeros(len(cubes_t), dtype=bool)
    widths = (-np.bitwise_count(true_matrix).sum(axis=1, dtype=np.int64)).tolist()  # signs allowed, negated
    for t in sorted(range(len(cubes_t)), key=lambda t: widths[t]):
        if covered[t]:
            continue
        if check:
            check()
        imp = true_matrix[t].copy()
        _drop_factors(imp, false_matrix, positions, check)
        conflicts = np.zeros(len(cubes_f), dtype=np.int32)
        for i in range(m):  # a padded position (7) meets every cube: only the kept ones count
            if imp[i] != 7:
                conflicts += _misses(false_matrix[:, i], imp[i])
        for i in positions:  # then widen single signs to two
            old = int(imp[i])
            if old not in (1, 2, 4):
                continue
            for wider in (old | 2, old | 5 if old != 2 else 0, 3, 6):
                if wider and wider != old and (wider & old) == old and wider != 7:
                    col = false_matrix[:, i]
                    trial = conflicts - _misses(col, old) + _misses(col, wider)
                    if trial.all():
                        imp[i], conflicts = wider, trial
                        break
        implicants.append(imp)
        covered |= _inside_rows(true_matrix, imp)
    # drop implicants whose true cubes the others cover
    cover = np.stack([_inside_rows(true_matrix, imp) for imp in implicants], axis=1)
    count = cover.sum(axis=1)
    keep = []
    for i, imp in enumerate(implicants):
        mine = cover[:, i]
        if (count[mine] >= 2).all():
            count = count - mine
        else:
            keep.append(imp)
    terms = []
    for imp in keep:
        conj = [f"{text(*factors[i])} {_REL[int(imp[i])]}" for i in range(m) if imp[i] != 7]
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


def _agree_somewhere(true: list[tuple[int, ...]], false: list[tuple[int, ...]],
                     boundaries: list[int]) -> bool:
    """Whether a true and a false cube meet: cubes fix whole levels, so one is a prefix of the other."""
    true_full = set(true)
    true_prefixes = {c[:b] for c in true for b in boundaries if b <= len(c)}
    for c in false:
        if c in true_prefixes or any(c[:b] in true_full for b in boundaries if b <= len(c)):
            return True
    return False


def _drop_factors(imp: np.ndarray, false_matrix: np.ndarray, positions: list[int],
                  check: Callable[[], None] | None) -> None:
    """Greedily widen ``imp`` to 7 (any sign) at each position in turn, unless that makes it meet a
    false cube; in place.

    Dropping position i is refused exactly when some false cube's only remaining conflict with
    ``imp`` is at i: it has no conflict at a position already kept, and i is its last conflict in
    the order. So each cube's last conflicting position is found once (walking the order
    backwards over the cubes still without one, which are few once the level-1 factors are
    passed), and a cube is marked settled when a position it
    conflicts at is kept; the decisions are those of re-counting every cube's conflicts at every
    step, at a cost proportional to the kept positions rather than to all of them.
    """
    rows = false_matrix.shape[0]
    last = np.full(rows, -1, dtype=np.int64)
    todo = np.arange(rows)
    for k in range(len(positions) - 1, -1, -1):
        i = positions[k]
        if imp[i] == 7:
            continue
        hit = (false_matrix[todo, i] & imp[i]) == 0
        if hit.any():
            last[todo[hit]] = k
            todo = todo[~hit]
            if not len(todo):
                break
    if len(todo):
        return  # a false cube meets imp already: no widening avoids it (the caller's conflicts say so)
    by_last = np.argsort(last, kind="stable")
    starts = np.searchsorted(last[by_last], np.arange(len(positions) + 1))
    settled = np.zeros(rows, dtype=bool)
    for k, i in enumerate(positions):
        if check and k % 32 == 31:
            check()
        if imp[i] == 7:
            continue
        mine = by_last[starts[k]:starts[k + 1]]
        if len(mine) and not settled[mine].all():
            settled |= (false_matrix[:, i] & imp[i]) == 0  # kept: these cubes now conflict here
        else:
            imp[i] = 7


def _misses(column: np.ndarray, signs: int) -> np.ndarray:
    """1 where a cube's sign set in this column is disjoint from ``signs``."""
    return ((column & np.uint8(signs)) == 0).astype(np.int32)


def _inside_rows(cubes: np.ndarray, imp: np.ndarray) -> np.ndarray:
    """Per cube (row), whether it lies inside the cube ``imp``."""
    return ((cubes & ~imp) == 0).all(axis=1)


__all__ = ["solution_formula", "from_flint"]
