"""Partial CAD evaluation (Collins and Hong 1991): the formula's truth over the CAD tree, lifting a cell
only while its truth is undecided.

A cell's truth is three-valued from the signs known at its level (:func:`eval3`); leaves are
evaluated from the signs of their stack and only the true ones are built; quantified levels
short-circuit (``exists`` stops at the first true cell, ``forall`` at the first false one); over
an open set (strict relations, existential quantifiers only) sections are decided from their
neighbouring sectors.
"""

from __future__ import annotations

from typing import Callable

from .formula import And, Const, Formula, Or, Rel
from .lifting import Cell, Lifter

__all__ = ["build_tree", "eval3"]


def eval3(f: Formula, signs_of: Callable[[int], int | None]) -> bool | None:
    """Three-valued truth of an NNF formula from the atom signs known so far."""
    if isinstance(f, Rel):
        s = signs_of(id(f))
        return None if s is None else f.holds(s)
    if isinstance(f, Const):
        return f.value
    if isinstance(f, (And, Or)):
        decisive = isinstance(f, Or)  # one true argument decides a disjunction, one false a conjunction
        unknown = False
        for a in f.args:
            v = eval3(a, signs_of)
            if v is decisive:
                return decisive
            if v is None:
                unknown = True
        return None if unknown else not decisive
    raise TypeError(f"unexpected node {type(f).__name__} in the matrix")


def build_tree(cell: Cell, matrix: Formula, atom_data: dict, lifter: Lifter, quant: list, n: int, nfree: int,
               open_set: bool = False) -> bool:
    """Decide ``cell`` (its truth, set on it), lifting its stack only while the formula is undecided."""
    path = cell.path()
    j = cell.level

    def sign_of(aid: int) -> int | None:
        sgn, items = atom_data[aid]
        s = sgn
        unknown = False
        for lvl, fid, e in items:
            if lvl > j:
                unknown = True
                continue
            v = path[lvl - 1].signs[fid]
            if v == 0:
                return 0
            if v < 0 and e % 2:
                s = -s
        return None if unknown else s

    t = eval3(matrix, sign_of)
    if t is not None:
        cell.truth = t
        return t
    if j == n:
        raise AssertionError("formula undecided at a full-dimensional sample point")
    q = quant[j + 1]
    if j + 1 == n:
        # leaves: evaluate from the signs and build only the true cells
        def keep(signs: list[int], kind: str) -> bool:
            def leaf_sign(aid: int) -> int | None:
                sgn, items = atom_data[aid]
                s = sgn
                for lvl, fid, e in items:
                    v = signs[fid] if lvl == n else path[lvl - 1].signs[fid]
                    if v == 0:
                        return 0
                    if v < 0 and e % 2:
                        s = -s
                return s

            t = eval3(matrix, leaf_sign)
            assert t is not None
            return t

        if q == "forall":
            got = lifter.lift(cell, keep, stop_at_false=True)
            res = got is not None
            cell.children = None
        else:
            got = lifter.lift(cell, keep, stop_at_true=(q == "exists"), need_coordinates=j < nfree)
            assert got is not None
            res = bool(got)
            cell.children = got if j < nfree else None
        cell.truth = res
        return res
    children = lifter.lift(cell)
    assert children is not None
    cell.children = children

    def build(ch: Cell) -> bool:
        return build_tree(ch, matrix, atom_data, lifter, quant, n, nfree, open_set)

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
            if build(ch):
                res = True
    if j >= nfree:
        cell.children = None  # quantified stacks are not part of the answer: free the memory
    cell.truth = res
    return res
