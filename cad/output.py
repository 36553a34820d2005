"""Output cells: the true cells of the CAD over the free variables, described by indexed roots of the
projection factors, with adjacent cells merged where their descriptions agree (Mathematica-style
cylindrical output), each with an exact sample point.
"""

from __future__ import annotations

from typing import Any

from .algebraic import Coordinate, coord_text
from .approx import approx_float
from .flintbridge import from_flint
from .lifting import Cell, RootInfo
from .projection import ProjectionSet

__all__ = ["Describer", "output_cells", "sample_entry", "unbounded"]


def unbounded(v: str) -> dict:
    return {"var": v, "lower": None, "upper": None, "lower_closed": False, "upper_closed": False}


# (candidate descriptions, approximate value; for a max / min also each entry's)
Bound = tuple[frozenset, Any]


class Describer:
    """Texts of projection factors (and of the derivatives used at nullified points)."""

    def __init__(self, pset: ProjectionSet, order: list[str]):
        self.pset = pset
        self.order = order
        self._cache: dict[tuple, str] = {}

    def text(self, level: int, fid: int, nu: tuple[int, ...] = ()) -> str:
        key = (level, fid, nu)
        if key not in self._cache:
            p = self.pset.levels[level][fid].poly
            names = p.context().names()
            for i, k in enumerate(nu):
                for _ in range(k):
                    p = p.derivative(names[i])
            self._cache[key] = str(from_flint(p))
        return self._cache[key]

    def bound(self, level: int, info: RootInfo, end: str | None = None) -> Bound:
        """The descriptions of a root as the ``end`` ("lower", "upper", None for a section) of a
        cell: an indexed root of a factor; else, in an extreme stack, the max (or min) of the
        one-sided bounds' roots, a single candidate ("max" or "min", their texts)."""
        cands: set = {(self.text(level, fid), idx) for fid, idx in info.describers}
        if not cands:
            extreme = info.max_of if end == "lower" else info.min_of if end == "upper" else \
                info.max_of or info.min_of
            if extreme is not None:
                kind = "max" if extreme is info.max_of else "min"
                entries = sorted((self.text(level, fid), approx_float(v)) for fid, v in extreme)
                return (frozenset({(kind, tuple(t for t, _ in entries))}),
                        (approx_float(info.value), tuple(a for _, a in entries)))
            cands = {(self.text(level, fid, nu), idx) for fid, idx, nu in info.nullified_describers}
        return frozenset(cands), approx_float(info.value)


def _extreme(b: Bound | None) -> str | None:
    """"max" or "min" when the bound is an extreme of one-sided bounds (see Describer.bound)."""
    if b is None or len(b[0]) != 1:
        return None
    kind = next(iter(b[0]))[0]
    return kind if kind in ("max", "min") else None


def _pick(cands: frozenset) -> tuple[str, int]:
    return min(cands, key=lambda c: (len(c[0]), c[0], c[1]))


class _Piece:
    """A run of consecutive true cells of one stack with the same description above them."""

    __slots__ = ("kind", "lower", "upper", "lower_closed", "upper_closed", "equals", "sub", "sample_cell",
                 "first", "last", "dimension")

    def __init__(self) -> None:
        self.kind = "interval"
        self.lower: Bound | None = None
        self.upper: Bound | None = None
        self.lower_closed = False
        self.upper_closed = False
        self.equals: Bound | None = None
        self.sub: list[_Piece] | None = None  # None: every value of the later variables
        self.sample_cell: Cell | None = None
        self.first = 0
        self.last = 0
        self.dimension = 0


def _pieces(cell: Cell, nfree: int, describe: Describer, merge: bool) -> list[_Piece] | None:
    """Description of the true part over ``cell`` (None means: all of the cylinder)."""
    if cell.children is None or cell.level >= nfree:
        return None
    out: list[_Piece] = []
    k = cell.level + 1
    for ch in cell.children:
        if not ch.truth:
            continue
        sub = _pieces(ch, nfree, describe, merge)
        p = _Piece()
        p.first = p.last = ch.position
        p.sample_cell = ch
        p.sub = sub
        p.dimension = (1 if ch.kind == "sector" else 0) + _sub_dimension(sub, nfree - k)
        if ch.kind == "section":
            assert ch.root is not None
            p.kind = "equals"
            p.equals = describe.bound(k, ch.root)
        else:
            p.lower = describe.bound(k, ch.lower, "lower") if ch.lower else None
            p.upper = describe.bound(k, ch.upper, "upper") if ch.upper else None
        # a section at an extreme alone is no cell of its own: it joins the sector it bounds (the
        # one above lambda, below mu: the only true ones beside it)
        if (merge or _extreme(p.equals) or (out and _extreme(out[-1].equals))) and out and \
                out[-1].last + 1 == p.first:
            m = _merge(out[-1], p)
            if m is not None:
                out[-1] = m
                continue
        out.append(p)
    return out


def _sub_dimension(sub: list[_Piece] | None, remaining: int) -> int:
    if sub is None:
        return remaining
    return max((p.dimension for p in sub), default=0)


def _same_sub(a: list[_Piece] | None, b: list[_Piece] | None) -> list[_Piece] | None | bool:
    """Merged common description of two neighbouring subtrees, or False if they differ."""
    if a is None or b is None:
        return None if (a is None and b is None) else False
    if len(a) != len(b):
        return False
    merged: list[_Piece] = []
    for x, y in zip(a, b):
        if x.kind != y.kind or x.lower_closed != y.lower_closed or x.upper_closed != y.upper_closed:
            return False
        m = _Piece()
        m.kind = x.kind
        m.lower_closed, m.upper_closed = x.lower_closed, x.upper_closed
        m.first, m.last = x.first, x.last
        m.dimension = max(x.dimension, y.dimension)
        m.sample_cell = x.sample_cell if x.dimension >= y.dimension else y.sample_cell
        for attr in ("lower", "upper", "equals"):
            u, v = getattr(x, attr), getattr(y, attr)
            if (u is None) != (v is None):
                return False
            if u is not None:
                inter = u[0] & v[0]
                if not inter:
                    return False
                setattr(m, attr, (inter, u[1]))
        sub = _same_sub(x.sub, y.sub)
        if sub is False:
            return False
        m.sub = sub  # type: ignore[assignment]
        merged.append(m)
    return merged


def _merge(a: _Piece, b: _Piece) -> _Piece | None:
    sub = _same_sub(a.sub, b.sub)
    if sub is False:
        return None
    # below lambda and above mu every cell is false: no true cell meets them on that side
    assert _extreme(a.equals) != "min" and _extreme(b.equals) != "max", "a cell beyond an extreme"
    m = _Piece()
    m.kind = "interval"
    # lower end from a, upper end from b
    if a.kind == "equals":
        m.lower, m.lower_closed = a.equals, True
    else:
        m.lower, m.lower_closed = a.lower, a.lower_closed
    if b.kind == "equals":
        m.upper, m.upper_closed = b.equals, True
    else:
        m.upper, m.upper_closed = b.upper, b.upper_closed
    m.sub = sub  # type: ignore[assignment]
    m.first, m.last = a.first, b.last
    m.dimension = max(a.dimension, b.dimension)
    m.sample_cell = a.sample_cell if a.dimension >= b.dimension else b.sample_cell
    return m


def _bound_json(b: Bound | None, closed: bool = False) -> tuple[dict | None, bool | None]:
    """A bound as JSON and the condition's closedness (None for a max / min, whose entries carry it)."""
    if b is None:
        return None, closed
    kind = _extreme(b)
    if kind is not None:
        texts = next(iter(b[0]))[1]
        value, approxes = b[1]
        return {kind: [{"poly": t, "index": 1, "closed": closed, "approx": a} for t, a in zip(texts, approxes)],
                "approx": value}, None
    poly, idx = _pick(b[0])
    return {"poly": poly, "index": idx, "approx": b[1]}, closed


def output_cells(root: Cell, nfree: int, describe: Describer, merge: bool, names: list[str]) -> list[dict]:
    if root.children is None:
        if root.truth:
            return [{"dimension": nfree, "conditions": [unbounded(v) for v in names],
                     "sample": [{"var": v, "exact": "0", "approx": 0.0} for v in names]}]
        return []
    top = _pieces(root, nfree, describe, merge) or []
    out: list[dict] = []
    _append_cells(top, [], names, out)
    return out


def _append_cells(pieces: list[_Piece], conds: list[dict], names: list[str], out: list[dict]) -> None:
    """The cells of ``pieces`` (below the conditions ``conds``) in the output format, appended to ``out``."""
    for p in pieces:
        lvl = len(conds)
        v = names[lvl]
        c: dict[str, Any]
        if p.kind == "equals":
            # lambda's section alone (no other factor's root there) has the truth of the
            # sector above it, so it was merged into that sector
            assert not _extreme(p.equals), "a section at an extreme of one-sided bounds was left alone"
            c = {"var": v, "equals": _bound_json(p.equals)[0]}
        else:
            lower, lower_closed = _bound_json(p.lower, p.lower_closed)
            upper, upper_closed = _bound_json(p.upper, p.upper_closed)
            c = {"var": v, "lower": lower, "upper": upper, "lower_closed": lower_closed,
                 "upper_closed": upper_closed}
        here = conds + [c]
        if p.sub is None:
            full = here + [unbounded(w) for w in names[lvl + 1:]]
            assert p.sample_cell is not None
            coords = p.sample_cell.coords()
            sample = [sample_entry(names[i], coords[i]) for i in range(len(coords))]
            sample += [{"var": w, "exact": "0", "approx": 0.0} for w in names[len(coords):]]
            dim = sum(1 for c in full if c.get("equals") is None)
            out.append({"dimension": dim, "conditions": full, "sample": sample})
        else:
            _append_cells(p.sub, here, names, out)


def sample_entry(v: str, c: Coordinate) -> dict:
    return {"var": v, "exact": coord_text(c), "approx": approx_float(c)}
