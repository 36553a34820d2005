"""Partial CAD evaluation (Collins and Hong 1991): the formula's truth over the CAD tree, lifting a cell
only while its truth is undecided.

A cell's truth is three-valued from the signs known at its level (:class:`Matrix`); leaves are
evaluated from the signs of their stack and only the true ones are built; quantified levels
short-circuit (``exists`` stops at the first true cell, ``forall`` at the first false one), and a
quantified leaf stack whose top-level factors without a real root (on the line, or between the
top-level conjunction's constant bounds: cad.rootless) fix the truth is not built; over an open set
(strict relations, existential quantifiers only) sections are decided from their neighbouring
sectors, and over a closed set (non-strict relations, existential variables bounded by constants) a
free leaf section beside a true sector is true without lifting its quantified levels.

:class:`InheritedTruth` reads the truth of the free cells of a refined decomposition (Brown's
derivative augmentation) off the earlier one, so that its quantified levels are not lifted again.
"""

from __future__ import annotations

from typing import Callable

from .formula import And, Const, Formula, Or, Rel, sign_satisfies
from .lifting import Cell, Lifter, RootInfo
from .projection import ProjectionSet

__all__ = ["InheritedTruth", "Matrix", "build_tree"]

_ATOM, _AND, _OR, _CONST = 0, 1, 2, 3
# bound the memory of Matrix.leaf_verdicts: contexts (signs below the top level) times verdicts in each
LEAF_CONTEXTS = 64
LEAF_VERDICTS = 4096


def _mask(op: str) -> int:
    """Bit s + 1 is set for each sign s in {-1, 0, 1} that satisfies ``op``."""
    return sum(1 << (s + 1) for s in (-1, 0, 1) if sign_satisfies(s, op))


class Matrix:
    """An NNF matrix compiled for three-valued evaluation from projection-factor signs.

    Nodes are tuples: (ATOM, atom index, mask of satisfying signs), (AND | OR, children),
    (CONST, value). An atom's sign is its constant sign times the signs of its factors with odd
    exponent, zero when one factor is zero; ``atoms[i]`` is (constant sign, ((level, factor id,
    exponent), ...)).
    """

    __slots__ = ("root", "atoms", "_verdicts")

    def __init__(self, f: Formula, atom_data: dict[int, tuple[int, list[tuple[int, int, int]]]]):
        self.atoms: list[tuple[int, tuple[tuple[int, int, int], ...]]] = []
        self.root = _compile(f, atom_data, self.atoms, {})
        self._verdicts: dict[tuple[int, ...], dict[tuple[int, ...], bool]] = {}

    def leaf_verdicts(self, below: tuple[int, ...]) -> dict[tuple[int, ...], bool]:
        """The memo of leaf truths (by the top level's sign vector) under the atoms' signs ``below``
        from the levels under the top one; a memo past LEAF_VERDICTS entries starts again, and all of
        them past LEAF_CONTEXTS contexts (a stack adds at most its own cells before the next check)."""
        memo = self._verdicts.get(below)
        if memo is None or len(memo) > LEAF_VERDICTS:
            if len(self._verdicts) >= LEAF_CONTEXTS:
                self._verdicts.clear()
            memo = self._verdicts[below] = {}
        return memo

    def truth(self, sign_of: Callable[[int], int | None]) -> bool | None:
        """Three-valued truth from the atoms' signs (``sign_of(i)`` is None while unknown)."""
        return _truth(self.root, sign_of)

    def truth_below(self, level: int, factor_sign: Callable[[int, int], int]) -> bool | None:
        """Three-valued truth from the signs ``factor_sign(level, id)`` of the factors of the levels up
        to ``level``: an atom is its constant sign times its odd-exponent factors' signs, 0 when one of
        them is 0 (whatever the levels above say), unknown when a factor above is not."""
        atoms = self.atoms

        def sign_of(aid: int) -> int | None:
            sgn, items = atoms[aid]
            s = sgn
            unknown = False
            for lvl, fid, e in items:
                if lvl > level:
                    unknown = True
                    continue
                v = factor_sign(lvl, fid)
                if v == 0:
                    return 0
                if v < 0 and e % 2:
                    s = -s
            return None if unknown else s

        return _truth(self.root, sign_of)


def _compile(g: Formula, atom_data: dict[int, tuple[int, list[tuple[int, int, int]]]],
             atoms: list[tuple[int, tuple[tuple[int, int, int], ...]]], index: dict[int, int]) -> tuple:
    """The matrix ``g`` as nested tuples; its atoms numbered in ``atoms`` (``index``: id of a Rel -> number).

    A function of the module, not a recursive closure in Matrix: that closure would hold the matrix,
    and its cache of verdicts, in a reference cycle until the cycle collector's next pass."""
    if isinstance(g, Rel):
        if id(g) not in index:
            index[id(g)] = len(atoms)
            sgn, items = atom_data[id(g)]
            atoms.append((sgn, tuple(items)))
        return (_ATOM, index[id(g)], _mask(g.op))
    if isinstance(g, Const):
        return (_CONST, g.value)
    if isinstance(g, (And, Or)):
        return (_AND if isinstance(g, And) else _OR, tuple(_compile(a, atom_data, atoms, index) for a in g.args))
    raise TypeError(f"unexpected node {type(g).__name__} in the matrix")


def _truth(node: tuple, sign_of: Callable[[int], int | None]) -> bool | None:
    tag = node[0]
    if tag == _ATOM:
        s = sign_of(node[1])
        return None if s is None else bool(node[2] >> (s + 1) & 1)
    if tag == _CONST:
        return bool(node[1])
    decisive = tag == _OR  # one true argument decides a disjunction, one false a conjunction
    unknown = False
    for a in node[1]:
        if a[0] == _ATOM:  # inline: most children of a trajectory problem's conjunction are atoms
            s = sign_of(a[1])
            v = None if s is None else bool(a[2] >> (s + 1) & 1)
        else:
            v = _truth(a, sign_of)
        if v is decisive:
            return decisive
        if v is None:
            unknown = True
    return None if unknown else not decisive


class InheritedTruth:
    """The truth of the free cells of a refinement, read off an earlier truth-invariant CAD of the same
    free variables whose free-level projection factors are all among the refinement's.

    Over a cell of the earlier CAD its factors are delineable, so over any smaller cell their roots
    keep their number and order: a cell of the refinement lies in the earlier stack's cell that has
    as many earlier-factor roots below it (in a sector or on a section of its own), and, level by
    level, in one cell of the earlier CAD, whose truth it has. Brown's derivative augmentation only
    adds factors, so its rounds need no lifting of the quantified levels.

    Only where the stacks are alike: the same order and projection operator (a nullified factor's
    roots over a cell depend on the operator's residue), no factor nullified on either stack, no
    factor pruned by the bounding box in either round (outside the box the stacks may differ), and
    each earlier stack the alternation of its roots' sections and sectors. Elsewhere the cell is
    lifted as usual.
    """

    def __init__(self, root: Cell, pset: ProjectionSet, order: list[str], nfree: int, operator: str,
                 pruned: bool):
        self.root = root
        self.order = list(order)
        self.nfree = nfree
        self.operator = operator
        self.pruned = pruned
        self._pset = pset  # its factors are named only if a refinement binds (most decompositions have none)
        self._ids: list[set[int]] = []
        # per stack of the refinement: for each cell, the earlier roots below it and whether it is one
        self._ends: dict[Cell, list[tuple[int, bool]]] = {}
        self.cells = 0  # free cells whose truth was inherited

    def bind(self, pset: ProjectionSet, order: list[str], operator: str, pruned: bool) -> bool:
        """Name the earlier factors by their ids in ``pset``; False when the stacks may not be alike (above)."""
        self.cells = 0
        self._ends = {}
        if order != self.order or operator != self.operator or pruned or self.pruned:
            return False
        ids: list[set[int]] = [set()]
        for k in range(1, self.nfree + 1):
            index = {str(f.poly): f.id for f in pset.levels[k]}
            keys = {str(f.poly) for f in self._pset.levels[k]}
            if not keys <= index.keys():
                return False
            ids.append({index[key] for key in keys})
        self._ids = ids
        return True

    def truth(self, cell: Cell) -> bool | None:
        """The truth of the earlier cell containing the free cell ``cell``; None when the earlier tree does
        not decide it (then it is lifted as usual)."""
        old = self.root
        for c in cell.path():
            if old.children is None:
                break  # decided at a lower level: constant on the whole earlier cell
            assert c.parent is not None and c.parent.children is not None
            stack = c.parent.children
            if c.nullified or old.children[0].nullified:
                return None
            ends = self._ends.get(c.parent)
            if ends is None:
                own, below, ends = self._ids[c.level], 0, []
                for s in stack:
                    mine = s.kind == "section" and s.root is not None and _root_of(s.root, own)
                    ends.append((below, mine))
                    below += mine
                self._ends[c.parent] = ends
            below, mine = ends[stack.index(c)]
            roots = ends[-1][0] + ends[-1][1]
            if len(old.children) != 2 * roots + 1:
                return None  # not the earlier stack refined (sections left out): lift instead
            old = old.children[2 * below + 1 if mine else 2 * below]
            if old.kind != ("section" if mine else "sector"):
                return None  # the earlier stack does not alternate sectors and sections: lift instead
        if old.truth is None:
            return None
        self.cells += 1
        return old.truth


def _root_of(root: RootInfo, ids: set[int]) -> bool:
    """Whether a factor among ``ids`` vanishes at the section."""
    return any(d[0] in ids for d in root.describers)


def build_tree(cell: Cell, matrix: Matrix, lifter: Lifter, quant: list, n: int, nfree: int,
               open_set: bool = False, inherited: InheritedTruth | None = None, closed_set: bool = False) -> bool:
    """Decide ``cell`` (its truth, set on it), lifting its stack only while the formula is undecided.

    ``open_set``: the free variables' set is open (sections are decided from their neighbours when
    one is false); ``closed_set``: it is closed (a free leaf section next to a true sector is true)."""
    path = cell.path()
    j = cell.level
    atoms = matrix.atoms
    t = matrix.truth_below(j, lambda lvl, fid: path[lvl - 1].signs[fid])
    if t is not None:
        cell.truth = t
        return t
    if j == n:
        raise AssertionError("formula undecided at a full-dimensional sample point")
    if inherited is not None and j == nfree:
        t = inherited.truth(cell)
        if t is not None:
            cell.truth = t
            return t
    q = quant[j + 1]
    if j + 1 == n:
        # leaves: evaluate from the signs and build only the true cells. Over the stack the
        # factors below the top level keep their signs: each atom's sign is that part (0 if one
        # of them vanishes) times its top-level factors' signs, odd exponents flipping it.
        below: list[int] = []
        top: list[tuple[tuple[int, bool], ...]] = []
        for sgn, items in atoms:
            s, mine = sgn, []
            for lvl, fid, e in items:
                if lvl == n:
                    mine.append((fid, bool(e % 2)))
                    continue
                v = path[lvl - 1].signs[fid]
                if v == 0:
                    s = 0
                elif v < 0 and e % 2:
                    s = -s
            below.append(s)
            top.append(tuple(mine))

        # a leaf's truth is a function of its stack's sign vector, given the signs below: leaf stacks
        # over many cells see the same few vectors
        verdicts = matrix.leaf_verdicts(tuple(below))

        def keep(signs: list[int], kind: str) -> bool:
            key = tuple(signs)
            t = verdicts.get(key)
            if t is None:
                t = verdicts[key] = evaluate(signs)
            return t

        def atom_sign(aid: int, top_sign: Callable[[int], int | None]) -> int | None:
            # the sign below times the top-level factors' signs (None while one of them is unknown)
            s = below[aid]
            if s == 0:
                return 0
            for fid, odd in top[aid]:
                v = top_sign(fid)
                if v is None or v == 0:
                    return v
                if v < 0 and odd:
                    s = -s
            return s

        def evaluate(signs: list[int]) -> bool:
            t = matrix.truth(lambda aid: atom_sign(aid, signs.__getitem__))
            assert t is not None
            return t

        fixed: dict[int, int] = {}
        if j >= nfree:
            # a quantified leaf stack whose rootless factors already fix the matrix's truth has that
            # truth in every cell: it is not built (otherwise their roots are not isolated); the signs
            # that hold between the top-level conjunction's bounds decide it only when they make the
            # matrix false (beyond the bounds a bound is false; the tightest bounds' own atoms stay
            # unknown, so they could not make it true either)
            fixed, between = lifter.rootless_signs(path)

            def known(signs: dict[int, int]) -> Callable[[int], int | None]:
                return lambda aid: atom_sign(aid, signs.get)

            t = matrix.truth(known(fixed)) if fixed else None
            if t is None and len(between) > len(fixed) and matrix.truth(known(between)) is False:
                t = False
            if t is not None:
                lifter.rootless_stacks += 1
                cell.truth = t
                return t
        if q == "forall":
            got = lifter.lift(cell, keep, stop_at_false=True, free=j < nfree, rootless=fixed)
            res = got is not None
            cell.children = None
        else:
            got = lifter.lift(cell, keep, stop_at_true=(q == "exists"), free=j < nfree, rootless=fixed)
            assert got is not None
            res = bool(got)
            cell.children = got if j < nfree else None
        cell.truth = res
        return res
    children = lifter.lift(cell)
    assert children is not None
    cell.children = children

    def build(ch: Cell) -> bool:
        return build_tree(ch, matrix, lifter, quant, n, nfree, open_set, inherited, closed_set)

    if q == "exists":
        # over an open set a true section has true neighbouring sectors: sectors suffice
        order_ = [c for c in children if c.kind == "sector"] if open_set else children
        res = any(build(ch) for ch in order_)
    elif q == "forall":
        res = all(build(ch) for ch in children)
    else:
        res = False
        for ch in children:
            if ch.kind == "sector" and build(ch):
                res = True
        for i, ch in enumerate(children):
            if ch.kind != "section":
                continue
            if open_set and not (children[i - 1].truth and children[i + 1].truth):
                # a point of an open set has a neighbourhood inside it, which meets both neighbours
                ch.truth = False
                lifter.skipped.append(ch)
                continue
            if closed_set and j + 1 == nfree and (children[i - 1].truth or children[i + 1].truth):
                # a section lies in the closure of the sectors beside it in its stack: in a closed set
                # with one of them, so its quantified levels need no lifting
                ch.truth = True
                lifter.closure_true += 1
                res = True
                continue
            if build(ch):
                res = True
    if j >= nfree:
        cell.children = None  # quantified stacks are not part of the answer: free the memory
    cell.truth = res
    return res
