"""Certified inner and outer box approximations of semi-algebraic sets by Bernstein expansion.

For a formula ``phi`` and a box ``A`` the search returns disjoint closed boxes on which ``phi`` is
proven true everywhere (the inner approximation ``I``) and the boxes still undecided (``I`` plus
them is the outer approximation ``O``, which contains every feasible point of ``A``).  A box is
decided from the exact Bernstein coefficients of the atoms' polynomials (their minimum and maximum
enclose the range; affine polynomials use the closed form of their corner values), combined
three-valued through the Boolean structure.  Undecided boxes are halved by exact de Casteljau
subdivision of the integer coefficient tensors, so a box at depth ``d`` has relative volume ``2^-d``.
The order alternates breadth first with a best-first dive; a run that ends on ``max_depth`` gives
the same boxes in any order, early stops (``max_boxes``, ``time_budget``, ``tolerance``) do not.

Without quantifiers each undecided box is also cut (cad.cuts): two planes enclose each undecided
atom's polynomial on the box, with a gap that shrinks as the square of the box's width, so the part
of the box on the inner side of the planes is proven inside the set and the outer side bounds it.
Their exact volumes (rounded outwards to 2^-64 of a box) give the bounds under ``volume.cut``: the
undecided shell of a smooth boundary shrinks quadratically instead of linearly with the depth. (Up to
cad.cuts.MAX_CUT_AXES free variables; a disjunction's outer bound adds its parts' bounds, which no
listed halfspace expresses.) Under an existential block the inner part is the matrix's at a corner
y0 of the quantified piece likeliest to be feasible (the face's coefficients are those of psi(x, y0)),
with y0 as its witness; there is no outer part.

Existential blocks ``exists y: psi(x, y)`` with bounded ``y`` approximate the projection: a free box
``X`` is inner when ``psi`` is certified on ``X x Y'`` for a sub-box ``Y'`` of the quantified box,
or, for equations, when the intermediate value theorem applies (``p > 0`` on one piece and ``p < 0``
on another, or the Poincare-Miranda sign conditions on the faces of one piece); it is outside when
every part of ``X x Y`` is certified false.  ``forall y: psi`` is ``not exists y: not psi``, with
``y`` ranging over its box bounds.

>>> out = approximate("x^2 + y^2 < 1", {"x": ("-1", "1"), "y": ("-1", "1")}, BoxLimits(max_depth=6))
>>> out["volume"]["inner"], out["stopped_by"]
('2', 'max_depth')
"""

from __future__ import annotations

import gc
import heapq
import math
import time
from collections import deque
from dataclasses import dataclass
from fractions import Fraction
from typing import Callable, Mapping, Sequence, Sized, Union

from .approx import approx_float
from .bernstein import (
    axis_layout,
    axis_variation,
    bernstein_coefficients,
    gather_rows,
    reduce_content,
    split_coefficients,
)
from .cells import exact_number
from .collector import collector_paused
from .cuts import MAX_CUT_AXES, Halfspace, affine_enclosure, halfspace_fraction, halfspace_units
from .errors import InvalidInputError, NotSupportedError
from .formula import (
    NEGATED,
    And,
    Const,
    Formula,
    Iff,
    Implies,
    Not,
    Or,
    Quantified,
    Rel,
    free_variables,
    normalize_atoms,
    parse_formula,
)
from .poly import Poly
from .rationals import fraction_text

__all__ = ["BoxLimits", "approximate", "certify_box", "split_box", "box_volume", "parse_box"]

Box = dict[str, tuple[Fraction, Fraction]]
ProgressCallback = Callable[[dict], None]
# a residual formula: True, False, a literal (0, poly id, op code) or (1 | 2, children) for and | or
Residual = Union[bool, tuple]
# a tensor, or one half of a deferred de Casteljau split: ([parent, layout, left, right], side)
TensorSlot = Union[list[int], tuple[list, int]]

_OPS = {">": 0, ">=": 1, "<": 2, "<=": 3, "=": 4, "!=": 5}
_GT, _GE, _LT, _LE, _EQ, _NE = range(6)
_LIT, _AND, _OR = 0, 1, 2
_INNER, _OUTSIDE, _UNDECIDED = True, False, None  # verdicts on a free box
_SPLIT_RULES = ("variation", "widest")
_ORDERS = ("mixed", "breadth", "gap")
_PROGRESS_EVERY = 0.5  # seconds between progress reports
_EXACT_VARIATION_SIZE = 32  # larger nonlinear tensors score directions by the cheaper root estimate
_DIVE_SIDE_POWER = 6  # measured on the 5- and 6-point quadrotor: finds inner boxes early, and large ones
_REDUCE_BITS = 128  # divide a tensor by its content once its corner coefficients outgrow this
_CUT_BITS = 64  # a cut's volume fraction is rounded (down for inner, up for outer) to this many bits
MAX_SLICE_AXES = 3  # quantified variables up to which a projection's boxes are cut at corners


@dataclass(frozen=True)
class BoxLimits:
    """When refinement stops: box depth, boxes examined, undecided volume fraction, pieces per free box,
    and boxes written out (inner and undecided; None: no limit)."""

    max_depth: int = 12
    max_boxes: int = 20000
    tolerance: Fraction = Fraction(0)
    max_pieces: int = 64
    max_output: int | None = None

    def validated(self) -> BoxLimits:
        """The same limits with an exact tolerance; InvalidInputError for values out of range."""
        names = ("max_depth", "max_boxes", "max_pieces") + (("max_output",) if self.max_output is not None else ())
        for name in names:
            v = getattr(self, name)
            least = 0 if name == "max_depth" else 1
            if not isinstance(v, int) or isinstance(v, bool) or v < least:
                raise InvalidInputError(f"limit {name} must be an integer >= {least}, got {v!r}", v)
        tol = exact_number(self.tolerance, "tolerance")
        if not 0 <= tol <= 1:
            raise InvalidInputError(f"tolerance must lie in [0, 1], got {tol}", self.tolerance)
        return BoxLimits(self.max_depth, self.max_boxes, tol, self.max_pieces, self.max_output)


# ---------------------------------------------------------------------------- boxes
def parse_box(box: Mapping[str, Sequence[object]]) -> Box:
    """Exact box {var: (lo, hi)} with lo < hi from numbers or strings like ``"-5/8"``."""
    if not isinstance(box, Mapping):
        raise InvalidInputError("box must be a mapping {variable: [lo, hi]}", box)
    out: Box = {}
    for var, bounds in box.items():
        if not isinstance(var, str) or not var.isidentifier():
            raise InvalidInputError(f"bad variable name {var!r} in the box", var)
        if var == "approx":
            raise InvalidInputError("the variable name 'approx' is reserved for the float twins of a box", var)
        if isinstance(bounds, (str, bytes)) or not isinstance(bounds, Sequence) or len(bounds) != 2:
            raise InvalidInputError(f"bounds of {var!r} must be a pair [lo, hi]", bounds)
        lo = exact_number(bounds[0], f"lower bound of {var}")
        hi = exact_number(bounds[1], f"upper bound of {var}")
        if not lo < hi:
            raise InvalidInputError(f"bad box for {var!r}: lower bound {lo} is not below upper bound {hi}", bounds)
        out[var] = (lo, hi)
    return out


def box_volume(box: Mapping[str, tuple[Fraction, Fraction]]) -> Fraction:
    """prod (hi - lo): the volume of a box (1 for the empty product)."""
    v = Fraction(1)
    for lo, hi in box.values():
        v *= Fraction(hi) - Fraction(lo)
    return v


def split_box(box: Mapping[str, tuple[Fraction, Fraction]], var: str) -> tuple[Box, Box]:
    """The two halves of a box cut at the midpoint of ``var``."""
    lo, hi = box[var]
    mid = (Fraction(lo) + Fraction(hi)) / 2
    left, right = dict(box), dict(box)
    left[var] = (Fraction(lo), mid)
    right[var] = (mid, Fraction(hi))
    return left, right


def _box_json(intervals: Mapping[str, tuple[Fraction, Fraction]]) -> dict:
    out: dict = {v: [fraction_text(lo), fraction_text(hi)] for v, (lo, hi) in intervals.items()}
    out["approx"] = {v: [approx_float(lo), approx_float(hi)] for v, (lo, hi) in intervals.items()}
    return out


def _or_inf(x: float | None) -> float:
    return math.inf if x is None else x


# ---------------------------------------------------------------------------- formulas
def _prenex(f: Formula) -> tuple[str | None, tuple[str, ...], Formula]:
    """(kind, variables, matrix) with f equivalent to ``kind variables: matrix`` over non-empty domains."""
    if isinstance(f, (Rel, Const)):
        return None, (), f
    if isinstance(f, Not):
        kind, vs, m = _prenex(f.arg)
        return ({"exists": "forall", "forall": "exists"}.get(kind or "") or None), vs, Not(m)
    if isinstance(f, Implies):
        return _prenex(Or((Not(f.lhs), f.rhs)))
    if isinstance(f, Iff):
        parts = [_prenex(f.lhs), _prenex(f.rhs)]
        if any(p[0] for p in parts):
            raise NotSupportedError("a quantifier under 'iff' mixes exists and forall; rewrite the formula", f)
        return None, (), f
    if isinstance(f, (And, Or)):
        parts = [_prenex(a) for a in f.args]
        kinds = {p[0] for p in parts if p[0]}
        if len(kinds) > 1:
            raise NotSupportedError("alternating quantifiers (exists and forall) are not supported", f)
        seen: set[str] = set()
        for i, (_, vs, _) in enumerate(parts):
            others = set().union(*(free_variables(a) for j, a in enumerate(f.args) if j != i))
            if set(vs) & (others | seen):
                raise NotSupportedError(f"quantified variables {sorted(set(vs) & (others | seen))} also occur "
                                        "elsewhere; rename them", f)
            seen |= set(vs)
        body = tuple(p[2] for p in parts)
        return (kinds.pop() if kinds else None), tuple(v for p in parts for v in p[1]), \
            (And(body) if isinstance(f, And) else Or(body))
    if isinstance(f, Quantified):
        kind, vs, m = _prenex(f.body)
        if kind is not None and kind != f.kind:
            raise NotSupportedError("alternating quantifiers (exists and forall) are not supported", f)
        if len(set(f.variables)) != len(f.variables) or set(f.variables) & set(vs):
            raise NotSupportedError(f"variables {list(f.variables)} are quantified twice; rename them", f)
        return f.kind, tuple(f.variables) + vs, m
    raise InvalidInputError(f"not a formula: {f!r}", f)


class _Compiler:
    """Negation normal form with literals ``(0, poly id, op code)`` and ``(1|2, children)`` for and/or."""

    def __init__(self) -> None:
        self.polys: list[Poly] = []
        self.ids: dict[Poly, int] = {}

    def literal(self, p: Poly, op: str) -> Residual:
        if p.is_constant():
            return _sign_ok(p.constant_value(), op)
        pid = self.ids.get(p)
        if pid is None:
            pid = self.ids[p] = len(self.polys)
            self.polys.append(p)
        return (_LIT, pid, _OPS[op])

    def nnf(self, f: Formula, positive: bool = True) -> Residual:
        if isinstance(f, Rel):
            return self.literal(f.poly, f.op if positive else NEGATED[f.op])
        if isinstance(f, Const):
            return f.value == positive
        if isinstance(f, Not):
            return self.nnf(f.arg, not positive)
        if isinstance(f, Implies):
            return self.nnf(Or((Not(f.lhs), f.rhs)), positive)
        if isinstance(f, Iff):
            a, b = f.lhs, f.rhs
            both = Or((And((a, b)), And((Not(a), Not(b)))))
            return self.nnf(both, positive)
        if isinstance(f, (And, Or)):
            conj = isinstance(f, And) == positive
            kids = [self.nnf(a, positive) for a in f.args]
            return _combine(_AND if conj else _OR, kids)
        raise NotSupportedError("quantifiers must form one prefix block", f)


def _sign_ok(v: Fraction, op: str) -> bool:
    return {">": v > 0, ">=": v >= 0, "<": v < 0, "<=": v <= 0, "=": v == 0, "!=": v != 0}[op]


def _combine(tag: int, kids: list[Residual]) -> Residual:
    absorbing = tag == _OR  # True absorbs an 'or', False absorbs an 'and'
    flat: list[Residual] = []
    for k in kids:
        if k is absorbing:
            return absorbing
        if k is (not absorbing):
            continue
        if isinstance(k, tuple) and k[0] == tag:
            flat.extend(k[1])
        else:
            flat.append(k)
    if not flat:
        return not absorbing
    return flat[0] if len(flat) == 1 else (tag, tuple(flat))


def _literal_status(op: int, mn: int, mx: int) -> bool | None:
    """Truth of ``p op 0`` on a box from min and max Bernstein coefficient (None: undecided)."""
    if op == _GT:
        return True if mn > 0 else (False if mx <= 0 else None)
    if op == _GE:
        return True if mn >= 0 else (False if mx < 0 else None)
    if op == _LT:
        return True if mx < 0 else (False if mn >= 0 else None)
    if op == _LE:
        return True if mx <= 0 else (False if mn > 0 else None)
    if op == _EQ:  # on a full-dimensional box only the zero polynomial vanishes everywhere
        return True if mn == 0 == mx else (False if mn > 0 or mx < 0 else None)
    return True if mn > 0 or mx < 0 else (False if mn == 0 and mx == 0 else None)


def _simplify(node: tuple, ranges: Mapping[int, tuple[int, int]]) -> Residual:
    """Three-valued truth of a residual formula on a box: True, False, or the still undecided part."""
    if node[0] == _LIT:
        rg = ranges.get(node[1])
        if rg is None:
            return node
        st = _literal_status(node[2], rg[0], rg[1])
        return node if st is None else st
    tag: int = node[0]
    kids: tuple = node[1]
    absorbing = tag == _OR
    kept: list[Residual] = []
    changed = False
    for k in kids:
        r = _simplify(k, ranges)
        if r is absorbing:
            return absorbing
        if r is (not absorbing):
            changed = True
            continue
        if r is not k:
            changed = True
        kept.append(r)
    if not changed:
        return node
    if not kept:
        return not absorbing
    return _combine(tag, kept)


def _residual_polys(node: tuple, acc: set[int]) -> set[int]:
    """Ids of the polynomials an undecided residual still mentions."""
    if node[0] == _LIT:
        acc.add(node[1])
    else:
        for k in node[1]:
            _residual_polys(k, acc)
    return acc


def _feasible_fraction(node: tuple, ranges: Mapping[int, tuple[int, int]], negate: bool) -> float:
    """Heuristic share of the box satisfying the residual: the satisfied part of each coefficient range."""
    if node[0] == _LIT:
        mn, mx = ranges[node[1]]
        op = node[2]
        if op == _EQ or op == _NE or mx <= mn:
            share = 0.0 if op == _EQ else 1.0
        elif op in (_GT, _GE):
            share = mx / (mx - mn)
        else:
            share = -mn / (mx - mn)
        return 1.0 - share if negate else share
    parts = [_feasible_fraction(k, ranges, negate) for k in node[1]]
    if (node[0] == _AND) != negate:
        return math.prod(parts)
    return max(parts)


def _dive_key(score: float, depth: int, nx: int) -> float:
    """Best-first priority: satisfied share times (relative side length)^6, so dives favour big boxes."""
    return -score * 2.0 ** (-_DIVE_SIDE_POWER * depth / max(nx, 1))


def _truth_from_signs(node: tuple, signs: Mapping[int, int]) -> bool:
    """Exact truth of a residual at a point, from the signs of its polynomials there."""
    if node[0] == _LIT:
        s = signs[node[1]]
        return _literal_status(node[2], s, s) is True
    if node[0] == _AND:
        return all(_truth_from_signs(k, signs) for k in node[1])
    return any(_truth_from_signs(k, signs) for k in node[1])


# ---------------------------------------------------------------------------- the search
class _Piece:
    """A quantified sub-box above a free box, with the tensors of the polynomials still undecided."""

    __slots__ = ("yk", "yd", "residual", "tensors", "active", "ranges")

    def __init__(self, yk: tuple[int, ...], yd: tuple[int, ...], residual: tuple,
                 tensors: dict[int, TensorSlot], active: tuple[int, ...]):
        self.yk, self.yd = yk, yd
        self.residual = residual
        self.tensors = tensors
        self.active = active
        self.ranges: dict[int, tuple[int, int]] = {}


class _Node:
    """A free box (dyadic cell ``xk / 2^xd`` of the unit box per axis) with its quantified pieces."""

    __slots__ = ("depth", "xk", "xd", "pieces", "done", "signs", "cut", "witness")

    def __init__(self, depth: int, xk: tuple[int, ...], xd: tuple[int, ...], pieces: list[_Piece], signs: int = 0):
        self.depth, self.xk, self.xd, self.pieces = depth, xk, xd, pieces
        self.done = False
        self.cut: tuple | None = None  # order "gap": the box's cut (_cut_of), computed when it is queued
        # an inner box of a projection: the quantified piece that proved it, and whether every point
        # of the piece is a witness (True) or some point is (an equation's sign certificate)
        self.witness: tuple[_Piece, bool] | None = None
        self.signs = signs  # single equation p = 0: bit 1 if p > 0 on some X x piece, bit 2 if p < 0


class _Search:
    """One approximation run: the compiled formula, root tensors, queues and counters."""

    def __init__(self, residual: Residual, polys: list[Poly], box: Box, free: list[str], quantified: list[str],
                 limits: BoxLimits, split: str, progress: ProgressCallback | None, time_budget: float | None,
                 complement: bool = False, order: str = "mixed", started: float | None = None, cuts: bool = True):
        self.box = box
        self.order = order
        self.complement = complement
        self.free, self.quantified = free, quantified
        self.axes = free + quantified
        self.nx = len(free)
        self.limits = limits
        self.split = split
        self.progress = progress
        self.time_budget = time_budget
        self.polys = polys
        self.residual = residual
        # only compared with each other: a width beyond the float range counts as the widest
        self.widths = [_or_inf(approx_float(box[v][1] - box[v][0])) for v in self.axes]
        self._grid = [(box[v][0].numerator, box[v][0].denominator, (box[v][1] - box[v][0]).numerator,
                       (box[v][1] - box[v][0]).denominator) for v in free]
        # Affine polynomials keep no tensor: their Bernstein coefficients are the corner values, whose
        # extremes have a closed form.  Others keep the tensor over their own variables.
        self.affine: list[tuple[int, list[tuple[int, int]]] | None] = []
        self.layout: list[list[tuple[int, int, int] | None]] = []
        self.masks: list[int] = []
        self.root_variation: list[list[tuple[int, float]]] = []
        self.root_tensors: dict[int, list[int]] = {}
        for pid, p in enumerate(polys):
            local = [v for v in self.axes if v in p.variables()]
            t = bernstein_coefficients(p, box, local)
            lay: list[tuple[int, int, int] | None] = [None] * len(self.axes)
            mask = 0
            for li, v in enumerate(local):
                a = self.axes.index(v)
                if t.degrees[li]:
                    lay[a] = axis_layout(t.shape, li)
                    mask |= 1 << a
            self.layout.append(lay)
            self.masks.append(mask)
            c = list(t.coeffs)
            # (axis, degree * max coefficient difference along it) on the root box, relative to the largest
            var = [(a, (la[1] - 1) * axis_variation(c, *la)) for a, la in enumerate(lay) if la]
            top = max((x for _, x in var), default=1) or 1
            self.root_variation.append([(a, x / top) for a, x in var])
            if p.degree() == 1:
                # p = scale * (e0 + sum e_a t_a) on the unit box: e0 is the corner coefficient at t = 0
                strides = {a: la[2] for a, la in enumerate(lay) if la}
                self.affine.append((c[0], [(a, c[s] - c[0]) for a, s in strides.items()]))
            else:
                self.affine.append(None)
                self.root_tensors[pid] = c
        # cuts of undecided boxes without quantifiers; a projection's boxes get the slices' inner cuts
        # below instead (its outer part would need every piece)
        self.cuts = cuts and not quantified and self.nx <= MAX_CUT_AXES
        # existential projections: inner cuts of a free box at a corner of a quantified piece (few
        # quantified variables: 2^ny corners are tried)
        self.slices = (cuts and bool(quantified) and not complement and self.nx <= MAX_CUT_AXES
                       and len(quantified) <= MAX_SLICE_AXES)
        # per polynomial, for the affine cuts: the size of the quantified axes' block (they are
        # innermost; 1 without quantifiers), each quantified axis's offset of its upper face in it, and
        # the free axes' layouts in the face (without quantifiers, the polynomial's own)
        self.face_layouts: list[tuple[int, list[tuple[int, int]], list[tuple[int, tuple[int, int, int]]]]] = []
        for lay in self.layout:
            block = 1
            ypos = []
            for a in range(len(self.axes) - 1, self.nx - 1, -1):
                ya = lay[a]
                if ya is not None:
                    _outer, m, inner = ya
                    ypos.append((a - self.nx, (m - 1) * inner))
                    block = m * inner
            self.face_layouts.append((block, ypos, [(a, (la[0], la[1], la[2] // block))
                                                     for a, la in enumerate(lay[:self.nx]) if la]))
        # order "gap" refines the box whose cut leaves the largest gap between inner and outer volume;
        # without cuts it is breadth first
        self.gap_order = order == "gap" and self.cuts
        # x_a = L + W t on the box (L = ln / ld, W = wn / wd) and t = (k + s) / 2^d on a node, so
        # s = (A x - B) / D with A = ld wd 2^d, B = ln wd 2^d + wn ld k, D = ld wn; times M = lcm D the
        # halfspace g.s + c times M has the integer coefficient g_a (M / D_a) A on x_a and the constant
        # c M - sum_a g_a (M / D_a) B; per axis the factors (M / D_a) ld wd, (M / D_a) ln wd and
        # (M / D_a) wn ld, to which a node adds 2^d and k (_halfspace_json)
        dens = [ld * wn for (_ln, ld, wn, _wd) in self._grid]
        self._cut_multiple = math.lcm(*dens) if dens else 1
        self._cut_axes = [(self._cut_multiple // D * ld * wd, self._cut_multiple // D * ln * wd,
                           self._cut_multiple // D * wn * ld)
                          for D, (ln, ld, wn, wd) in zip(dens, self._grid, strict=True)]
        self.has_equations = self._mentions_equation(residual)
        self.single_equation: int | None = None
        if isinstance(residual, tuple) and residual[0] == _LIT and residual[2] == _EQ and quantified:
            self.single_equation = residual[1]
        self.sign_change = 0
        self.free_mask = (1 << self.nx) - 1
        self.examined = 0
        self.decided = 0
        self.max_depth_seen = 0
        self.max_pieces_seen = 1
        self.miranda = 0
        # one clock for the budget and the output's cost (tests replace the module's time, which
        # approximate's start reads too)
        self.clock = time.perf_counter
        # the budget counts from the caller's start: parsing and the root tensors are part of it
        self.started = self.clock() if started is None else started

    @staticmethod
    def _mentions_equation(node: Residual) -> bool:
        if not isinstance(node, tuple):
            return False
        if node[0] == _LIT:
            return node[2] == _EQ
        return any(_Search._mentions_equation(k) for k in node[1])

    def root_piece(self) -> _Piece:
        ny = len(self.quantified)
        assert isinstance(self.residual, tuple)
        tensors: dict[int, TensorSlot] = dict(self.root_tensors)
        return _Piece((0,) * ny, (0,) * ny, self.residual, tensors, tuple(range(len(self.polys))))

    # -- ranges
    def _affine_range(self, pid: int, k: tuple[int, ...], d: tuple[int, ...], fixed: int = -1,
                      side: int = 0) -> tuple[int, int]:
        """Extremes of 2^M (e0 + sum e_a t_a) over the dyadic box (axis ``fixed`` pinned to one face)."""
        aff = self.affine[pid]
        assert aff is not None
        e0, terms = aff
        top = max(d)
        lo = hi = e0 << top
        for a, e in terms:
            sh = top - d[a]
            if a == fixed:
                v = (e * (k[a] + side)) << sh
                lo += v
                hi += v
            elif e > 0:
                lo += (e * k[a]) << sh
                hi += (e * (k[a] + 1)) << sh
            else:
                lo += (e * (k[a] + 1)) << sh
                hi += (e * k[a]) << sh
        return lo, hi

    def _tensor(self, pc: _Piece, pid: int) -> list[int]:
        """The piece's coefficients of a polynomial, finishing a deferred de Casteljau split if needed."""
        t = pc.tensors[pid]
        if isinstance(t, list):
            return t
        holder, side = t
        if holder[2] is None:
            lc, rc = split_coefficients(holder[0], *holder[1])
            # each split adds (degree) bits; dividing out the content now and then keeps them small
            if max(abs(lc[0]), abs(lc[-1])).bit_length() > _REDUCE_BITS:
                lc = reduce_content(lc)[0]
            if max(abs(rc[0]), abs(rc[-1])).bit_length() > _REDUCE_BITS:
                rc = reduce_content(rc)[0]
            holder[0], holder[2], holder[3] = None, lc, rc
        c = holder[2 + side]
        pc.tensors[pid] = c
        return c

    def _evaluate(self, pc: _Piece, k: tuple[int, ...], d: tuple[int, ...]) -> Residual:
        """Simplify the piece's residual with its coefficient ranges; drop tensors no longer needed."""
        ranges: dict[int, tuple[int, int]] = {}
        affine = self.affine
        need = []
        for pid in pc.active:
            if affine[pid] is None:
                need.append(pid)
            else:
                ranges[pid] = self._affine_range(pid, k, d)
        residual = pc.residual
        if need and ranges:
            # the affine atoms are cheap: they may decide the box before any tensor is subdivided
            first = _simplify(residual, ranges)
            if not isinstance(first, tuple):
                return first
            residual = first
            if residual is not pc.residual:
                live = _residual_polys(residual, set())
                need = [pid for pid in need if pid in live]
        for pid in need:
            c = self._tensor(pc, pid)
            ranges[pid] = (min(c), max(c))
        r = _simplify(residual, ranges)
        pc.ranges = ranges
        if not isinstance(r, tuple):
            return r
        if r is not pc.residual:
            active = tuple(sorted(_residual_polys(r, set())))
            pc.tensors = {pid: pc.tensors[pid] for pid in active if pid in pc.tensors}
            pc.active = active
            pc.residual = r
        return r

    def _mask(self, pc: _Piece) -> int:
        m = 0
        for pid in pc.active:
            m |= self.masks[pid]
        return m

    def _split_piece_tensors(self, pc: _Piece, axis: int) -> tuple[dict[int, TensorSlot], dict[int, TensorSlot]]:
        """Tensors of both halves; the de Casteljau work is deferred until a half needs its coefficients."""
        left: dict[int, TensorSlot] = {}
        right: dict[int, TensorSlot] = {}
        for pid in pc.tensors:
            c = self._tensor(pc, pid)
            lay = self.layout[pid][axis]
            if lay is None:
                left[pid] = right[pid] = c
            else:
                holder = [c, lay, None, None]
                left[pid], right[pid] = (holder, 0), (holder, 1)
        return left, right

    def _choose_axis(self, pieces: Sequence[_Piece], candidates: int, xd: tuple[int, ...]) -> int:
        """Axis to halve among ``candidates`` (bitmask): largest normalized coefficient variation, or widest."""
        axes = [a for a in range(len(self.axes)) if candidates >> a & 1]
        first = xd + pieces[0].yd
        width = {a: self.widths[a] / (1 << first[a]) for a in axes}
        if self.split == "variation":
            score = dict.fromkeys(axes, 0.0)
            for pc in pieces[:8]:
                depths = xd + pc.yd
                for pid in pc.active:
                    c = self._tensor(pc, pid) if pid in pc.tensors else None
                    if c is None or len(c) > _EXACT_VARIATION_SIZE:
                        # the root variation shrinks as 2^-d_a along a: exact for affine polynomials
                        # (whose range width is the sum of these), an estimate for large tensors
                        rv = self.root_variation[pid]
                        v = [x / (1 << depths[a]) for a, x in rv]
                        total = sum(v)
                        for (a, _), x in zip(rv, v, strict=True):
                            if a in score:
                                score[a] += x / total
                        continue
                    mn, mx = pc.ranges.get(pid, (0, 0))
                    if mx <= mn:
                        continue
                    lay_p = self.layout[pid]
                    for a in axes:
                        lay = lay_p[a]
                        if lay is not None:
                            score[a] += (lay[1] - 1) * axis_variation(c, *lay) / (mx - mn)
            best = max(axes, key=lambda a: (score[a], width[a], -a))
            if score[best] > 0:
                return best
        return max(axes, key=lambda a: (width[a], -a))

    def _face_range(self, pid: int, pc: _Piece, k: tuple[int, ...], d: tuple[int, ...], axis: int,
                    side: int) -> tuple[int, int]:
        if self.affine[pid] is not None:
            return self._affine_range(pid, k, d, axis, side)
        lay = self.layout[pid][axis]
        assert lay is not None
        rows = gather_rows(self._tensor(pc, pid), *lay)
        row = rows[-1] if side else rows[0]
        return min(row), max(row)

    def _equation_certificate(self, node: tuple, pc: _Piece, k: tuple[int, ...], d: tuple[int, ...]) -> bool:
        """Poincare-Miranda: the equations have opposite signs on opposite faces of the quantified box."""
        if node[0] == _OR:
            return any(self._equation_certificate(ch, pc, k, d) for ch in node[1])
        eqs = [node] if node[0] == _LIT else list(node[1])
        if not all(e[0] == _LIT and e[2] == _EQ for e in eqs) or len(eqs) > len(self.quantified):
            return False
        options: list[list[int]] = []
        for _, pid, _ in eqs:
            opts = []
            for a in range(self.nx, len(self.axes)):
                if self.layout[pid][a] is None:
                    continue
                lo_mn, lo_mx = self._face_range(pid, pc, k, d, a, 0)
                hi_mn, hi_mx = self._face_range(pid, pc, k, d, a, 1)
                if (lo_mx <= 0 <= hi_mn) or (hi_mx <= 0 <= lo_mn):
                    opts.append(a)
            if not opts:
                return False
            options.append(opts)

        def assign(i: int, used: frozenset[int]) -> bool:
            return i == len(options) or any(assign(i + 1, used | {a}) for a in options[i] if a not in used)

        if assign(0, frozenset()):
            self.miranda += 1
            return True
        return False

    # -- one free box
    def _examine(self, node: _Node) -> tuple[bool | None, list[_Piece]]:
        """Decide the free box from its pieces, refining quantified pieces down to the free box's scale."""
        fresh = node.pieces
        kept: list[_Piece] = []
        limits = self.limits
        while True:
            for pc in fresh:
                self.examined += 1
                k, d = node.xk + pc.yk, node.xd + pc.yd
                r = self._evaluate(pc, k, d)
                if r is True:
                    node.witness = (pc, True)
                    return _INNER, []
                if r is False:
                    if self.single_equation is not None:
                        # p keeps one sign on X x piece: with both signs somewhere above X, every x has a root
                        mn, mx = pc.ranges[self.single_equation]
                        node.signs |= 1 if mn > 0 else 2
                        if node.signs == 3:
                            self.sign_change += 1
                            # p has both signs over the connected quantified box: a root in it
                            node.witness = (self.root_piece(), False)
                            return _INNER, []
                    continue
                assert isinstance(r, tuple)
                if self.has_equations and self.quantified and self._equation_certificate(r, pc, k, d):
                    node.witness = (pc, False)
                    return _INNER, []
                kept.append(pc)
            if not kept:
                return _OUTSIDE, []
            if not self.quantified:
                return _UNDECIDED, kept
            xmask = 0
            for pc in kept:
                xmask |= self._mask(pc)
            xmask &= self.free_mask
            xscale = max((node.xd[a] for a in range(self.nx) if xmask >> a & 1), default=None)
            fresh, rest = [], []
            count = len(kept)
            for pc in kept:
                ymask = self._mask(pc) >> self.nx << self.nx
                ymin = min((pc.yd[a - self.nx] for a in range(self.nx, len(self.axes)) if ymask >> a & 1),
                           default=None)
                # only axes above the depth limit are split: the limit was tested on the shallowest
                # axis alone, and an axis at an equation's face, whose other half is always false, was
                # halved without end
                for a in range(self.nx, len(self.axes)):
                    if pc.yd[a - self.nx] >= limits.max_depth:
                        ymask &= ~(1 << a)
                if (ymask and ymin is not None and count < limits.max_pieces and (xscale is None or ymin < xscale)
                        and self.examined < limits.max_boxes):
                    a = self._choose_axis([pc], ymask, node.xd)
                    j = a - self.nx
                    lt, rt = self._split_piece_tensors(pc, a)
                    yd = pc.yd[:j] + (pc.yd[j] + 1,) + pc.yd[j + 1:]
                    fresh.append(_Piece(pc.yk[:j] + (2 * pc.yk[j],) + pc.yk[j + 1:], yd, pc.residual, lt, pc.active))
                    fresh.append(_Piece(pc.yk[:j] + (2 * pc.yk[j] + 1,) + pc.yk[j + 1:], yd, pc.residual, rt,
                                        pc.active))
                    count += 1
                else:
                    rest.append(pc)
            if not fresh:
                self.max_pieces_seen = max(self.max_pieces_seen, len(kept))
                return _UNDECIDED, kept
            kept = rest

    def _split_node(self, node: _Node, pieces: list[_Piece]) -> list[_Node] | None:
        xmask = 0
        for pc in pieces:
            xmask |= self._mask(pc)
        xmask &= self.free_mask
        if not xmask or node.depth >= self.limits.max_depth:
            return None
        a = self._choose_axis(pieces, xmask, node.xd)
        lp, rp = [], []
        for pc in pieces:
            lt, rt = self._split_piece_tensors(pc, a)
            lp.append(_Piece(pc.yk, pc.yd, pc.residual, lt, pc.active))
            rp.append(_Piece(pc.yk, pc.yd, pc.residual, rt, pc.active))
        xd = node.xd[:a] + (node.xd[a] + 1,) + node.xd[a + 1:]
        k = node.xk[a]
        return [_Node(node.depth + 1, node.xk[:a] + (2 * k,) + node.xk[a + 1:], xd, lp, node.signs),
                _Node(node.depth + 1, node.xk[:a] + (2 * k + 1,) + node.xk[a + 1:], xd, rp, node.signs)]

    def _corner_mixed(self, node: _Node, pieces: list[_Piece]) -> bool:
        """Vertex test: corner coefficients are exact values, so differing corner truths prove a boundary box."""
        pc = pieces[0]
        seen: set[bool] = set()
        forms = {pid: self._affine_form(pid, node) for pid in pc.active if self.affine[pid] is not None}
        for corner in range(1 << self.nx):
            signs = {}
            for pid in pc.active:
                if pid in forms:
                    g, v = forms[pid]
                    v += sum(ga for a, ga in enumerate(g) if corner >> a & 1)
                else:
                    idx = 0
                    for a, lay in enumerate(self.layout[pid]):
                        if lay is not None and corner >> a & 1:
                            idx += (lay[1] - 1) * lay[2]
                    v = self._tensor(pc, pid)[idx]
                signs[pid] = (v > 0) - (v < 0)
            seen.add(_truth_from_signs(pc.residual, signs))
            if len(seen) == 2:
                return True
        return False

    # -- affine cuts of an undecided box (cad.cuts)
    def _affine_form(self, pid: int, node: _Node, pc: _Piece | None = None, corner: int = 0
                     ) -> tuple[tuple[int, ...], int]:
        """(g, c) with 2^M p = g.s + c (up to the root's positive factor) for an affine polynomial, in the
        node box's coordinates s, the quantified variables at the piece's corner ``corner`` (bit j: the
        upper end of quantified axis j; M the largest depth)."""
        e0, terms = self.affine[pid]  # type: ignore[misc]
        nx = self.nx
        yk, yd = (pc.yk, pc.yd) if pc is not None else ((), ())
        top = max(node.xd + yd, default=0)
        c = e0 << top
        g = [0] * nx
        for a, e in terms:
            if a < nx:
                sh = top - node.xd[a]
                c += (e * node.xk[a]) << sh
                g[a] = e << sh
            else:
                j = a - nx
                c += (e * (yk[j] + (corner >> j & 1))) << (top - yd[j])
        return tuple(g), c

    def _enclosure(self, pc: _Piece, pid: int, node: _Node, corner: int = 0) -> tuple[tuple[int, ...], int, int]:
        """(g, lo, hi) with g.s + lo <= q p(x, y0) <= g.s + hi (q > 0) in the node box's coordinates s, y0
        the piece's corner ``corner`` (without quantifiers, p itself): the face's Bernstein
        coefficients are those of p(x, y0)."""
        if self.affine[pid] is not None:
            g, c = self._affine_form(pid, node, pc, corner)
            return g, c, c
        block, ypos, layouts = self.face_layouts[pid]
        coefficients = self._tensor(pc, pid)
        if block > 1:
            coefficients = coefficients[sum(pos for j, pos in ypos if corner >> j & 1)::block]
        g_, lo_, hi_, _q = affine_enclosure(coefficients, layouts, self.nx)
        return g_, lo_, hi_

    def _cut_of(self, r: tuple, enclose: Callable[[int], tuple[tuple[int, ...], int, int]]
                ) -> tuple[list[Halfspace] | None, int, list[Halfspace], int]:
        """(inner, f, outer, F) for the residual r on the node's box: halfspaces whose intersection with
        the box is inside the set (None: no such part) and a lower bound f of its volume fraction;
        halfspaces every point of the set in the box satisfies, and an upper bound F of the set's
        fraction of the box (f and F in units of 2^-_CUT_BITS)."""
        one = 1 << _CUT_BITS
        if r[0] == _LIT:
            _, pid, op = r
            if op == _EQ:
                return None, 0, [], one
            g, lo, hi = enclose(pid)
            ng = tuple(-x for x in g)
            if op == _NE:
                above, below = (g, lo, True), (ng, -hi, True)
                fa = halfspace_units(*above, _CUT_BITS, True)
                fb = halfspace_units(*below, _CUT_BITS, True)
                return ([above], fa, [], one) if fa >= fb else ([below], fb, [], one)
            strict = op in (_GT, _LT)
            # p > 0 holds where the lower plane is positive, and only where the upper one is
            if op in (_GT, _GE):
                inner, outer = (g, lo, strict), (g, hi, strict)
            else:
                inner, outer = (ng, -hi, strict), (ng, -lo, strict)
            return ([inner], halfspace_units(*inner, _CUT_BITS, True), [outer],
                    halfspace_units(*outer, _CUT_BITS, False))
        kids = [self._cut_of(k, enclose) for k in r[1]]
        if r[0] == _AND:
            if any(k[0] is None for k in kids):
                inner_and: list[Halfspace] | None = None
                f = 0
            else:
                inner_and = [h for k in kids for h in k[0]]  # type: ignore[union-attr]
                f = max(0, sum(k[1] for k in kids) - (len(kids) - 1) * one)  # Bonferroni
            return inner_and, f, [h for k in kids for h in k[2]], min(k[3] for k in kids)
        best = max((k for k in kids if k[0] is not None), key=lambda k: k[1], default=None)
        outer_or = min(one, sum(k[3] for k in kids))
        if best is None:
            return None, 0, [], outer_or
        return best[0], best[1], [], outer_or

    def _cut(self, node: _Node) -> tuple[dict, int, int] | None:
        """The cut of an undecided box: its JSON and the fractions (f, F); None without one."""
        if self.slices and node.pieces:
            return self._slice_cut(node)
        if not self.cuts or not node.pieces or not isinstance(node.pieces[0].residual, tuple):
            return None
        pc = node.pieces[0]
        inner, f, outer, F = node.cut if node.cut is not None else \
            self._cut_of(pc.residual, lambda pid: self._enclosure(pc, pid, node))
        if f == 0 and F == 1 << _CUT_BITS:
            return None
        return ({"inner": self._said(node, inner) if inner is not None and f > 0 else None,
                 "outer": self._said(node, outer)}, f, F)

    def _said(self, node: _Node, hs: list[Halfspace]) -> list[dict]:
        """The halfspaces' JSON, without planes of slope zero that hold everywhere (a symmetric
        polynomial's mean slope): they say nothing."""
        return [self._halfspace_json(node, h) for h in hs if any(h[0]) or halfspace_fraction(*h) < 1]

    def _slice_cut(self, node: _Node) -> tuple[dict, int, int] | None:
        """An inner cut of a projection: the free box's part where the matrix holds at one corner y0 of
        the quantified piece likeliest to be feasible, with y0 as its witness (outer bound: none)."""
        pc = max(node.pieces, key=lambda p: _feasible_fraction(p.residual, p.ranges, False))
        if not isinstance(pc.residual, tuple):
            return None
        best: tuple[list[Halfspace], int, int] | None = None
        for corner in range(1 << len(self.quantified)):
            def at_corner(pid: int, corner: int = corner) -> tuple[tuple[int, ...], int, int]:
                return self._enclosure(pc, pid, node, corner)

            inner, f, _outer, _F = self._cut_of(pc.residual, at_corner)
            if inner is not None and f > 0 and (best is None or f > best[1]):
                best = (inner, f, corner)
        if best is None:
            return None
        inner, f, corner = best
        ends = self._piece_box(pc)
        witness = {v: ends[v][corner >> j & 1] for j, v in enumerate(self.quantified)}
        return {"inner": self._said(node, inner), "outer": [], "witness": witness}, f, 1 << _CUT_BITS

    def _piece_box(self, pc: _Piece) -> dict:
        """The quantified piece's box {y: [lo, hi]} as exact text."""
        out = {}
        for j, v in enumerate(self.quantified):
            lo, hi = self.box[v]
            w = (hi - lo) / (1 << pc.yd[j])
            out[v] = [fraction_text(lo + w * pc.yk[j]), fraction_text(lo + w * (pc.yk[j] + 1))]
        return out

    def _halfspace_json(self, node: _Node, h: Halfspace) -> dict:
        """``sum coefficients[v] v + constant > 0`` (or ``>= 0``) in the box's own variables, integers."""
        g, c, strict = h
        # s_a = (A_a x_a - B_a) / D_a on the box; times the common multiple M of the D_a (see _Search)
        coef = []
        const = c * self._cut_multiple
        for a, ga in enumerate(g):
            if ga:
                p_, r_, s_ = self._cut_axes[a]
                d = node.xd[a]
                coef.append((ga * p_) << d)
                const -= ga * ((r_ << d) + s_ * node.xk[a])
            else:
                coef.append(0)
        gg = math.gcd(*coef, const)
        if gg > 1:
            coef = [x // gg for x in coef]
            const //= gg
        return {"coefficients": {v: str(x) for v, x in zip(self.free, coef, strict=True) if x},
                "constant": str(const), "relation": ">" if strict else ">="}

    # -- the whole run
    def _converted(self, node: _Node, undecided: bool = False) -> dict:
        """The output box of a node, timed: the cost per box estimates the reserve of the output (an
        undecided box, with its cut, costs several inner ones: its own running mean)."""
        if undecided:
            # as in the output (_boxes_of): the halves' deferred de Casteljau splits done beforehand
            # (siblings share them); measured without that (and with the cycle collector, before the
            # whole search ran without it), the sample was 1.4-1.6 times the output's cost per box,
            # and the budget's last quarter went unused
            for pc in node.pieces:
                for pid in pc.tensors:
                    self._tensor(pc, pid)
        t = self.clock()
        out = self._undecided_box(node)[0] if undecided else self._node_box(node)
        spent = self.clock() - t
        # a running mean, so that one slow conversion (a page fault, the other process) does not decide
        if undecided:
            self._undecided_seconds += (spent - self._undecided_seconds) / min(self._undecided_timed + 1, 64)
            self._undecided_timed += 1
        else:
            self._box_seconds += (spent - self._box_seconds) / min(self._boxes_timed + 1, 64)
            self._boxes_timed += 1
        return out

    def _reserve_per_box(self) -> float:
        """Seconds to write out one undecided box: sampled on the frontier, else an inner box's cost."""
        return self._undecided_seconds if self._undecided_timed else self._box_seconds

    def _undecided_box(self, node: _Node, tally: bool = False) -> tuple[dict, dict | None]:
        """An undecided node's output box and its cut (with ``tally``, its fractions go to the totals)."""
        out = self._node_box(node)
        cut = self._cut(node)
        if cut is not None:
            if tally:
                shift = self.limits.max_depth - node.depth
                self.cut_boxes += 1
                self.cut_inner += cut[1] << shift
                self.cut_outer += (cut[2] - (1 << _CUT_BITS)) << shift
            return out, cut[0]
        return out, None

    def _boxes_of(self, nodes: list[_Node]) -> tuple[list[dict], list[dict]]:
        """The output boxes of undecided nodes and their cuts (each naming its box's index)."""
        boxes, cuts = [], []
        for i, n in enumerate(nodes):
            box, cut = self._undecided_box(n, tally=True)
            boxes.append(box)
            if cut is not None:
                cuts.append({"undecided": i, **cut})
        return boxes, cuts

    def run(self) -> dict:
        limits = self.limits
        start = self.clock()
        D = limits.max_depth
        total = 1 << D
        self.inner_num = 0
        self.undec_num = total
        tol = limits.tolerance
        # inner boxes are final once decided: their output is built as they come, inside the budget
        self.inner_boxes: list[dict] = []
        self._box_seconds = 0.0
        self._boxes_timed = 0
        self._undecided_seconds = 0.0
        self._undecided_timed = 0
        # the cuts' volumes in units of 2^-(max_depth + _CUT_BITS) of the free box: the inner parts,
        # and the (negative) change of the outer volume
        self.cut_boxes = 0
        self.cut_inner = 0
        self.cut_outer = 0
        self.witnesses: list[dict] = []  # inner boxes of a projection: the quantified box that proved each
        self._pending = 0  # queued and not yet taken (the deque keeps nodes the best-first turns took)
        self.first_inner: float | None = None
        final: list[_Node] = []
        self.queue: deque[_Node] = deque()
        self.heap: list[tuple[float, int, int, _Node]] = []
        self.gaps: list[tuple[int, int, _Node]] = []  # order "gap": (-gap, seq, node)
        self.seq = 0
        stopped_by = "complete"
        zeros = (0,) * self.nx
        if not isinstance(self.residual, tuple):
            if self.residual != self.complement:
                self.inner_boxes.append(self._converted(_Node(0, zeros, zeros, [])))
                if self.quantified and not self.complement:  # a matrix true everywhere: any y
                    self.witnesses.append({"inner": 0, "box": self._piece_box(self.root_piece()), "every": True})
                self.first_inner = self.clock() - self.started
                self.inner_num = total
            self.undec_num = 0
            self.decided = 1
        else:
            self._admit(_Node(0, zeros, zeros, [self.root_piece()]))
        last_report = start
        turn = 0
        if self.time_budget is not None:
            # seed the cost per output box before any inner box is found (the undecided ones are
            # converted after the loop, and their conversion is part of the budget)
            self._converted(_Node(0, zeros, zeros, []))
        while self.queue or self.gaps:
            now = self.clock()
            # the boxes still undecided are written out within the budget, at the measured cost per box
            reserve = self._reserve_per_box() * (self._pending + len(final))
            if self.time_budget is not None and now - self.started + reserve >= self.time_budget:
                stopped_by = "time_budget"
                break
            if self.examined >= limits.max_boxes:
                stopped_by = "max_boxes"
                break
            # a split adds at most one box to the output: the check before it keeps the bound
            written = len(self.inner_boxes) + self._pending + len(final)
            if limits.max_output is not None and written >= limits.max_output:
                stopped_by = "max_output"
                break
            if tol and self.undec_num * tol.denominator <= tol.numerator * total:
                stopped_by = "tolerance"
                break
            node = self._next(turn)
            turn += 1
            if node is None:
                break
            if self.progress is not None and now - last_report >= _PROGRESS_EVERY:
                last_report = now
                self._report(now - start)
            if self.time_budget is not None and turn % 128 < 2:
                # the undecided boxes are deeper than most inner ones, their bounds longer, and they
                # carry cuts: sample the frontier's own cost (both turns of the mixed order) into the
                # reserve's estimate
                self._converted(node, undecided=True)
            children = self._split_node(node, node.pieces)
            if children is None:
                final.append(node)
                if stopped_by == "complete":
                    stopped_by = "max_depth"
                continue
            node.pieces = []  # the children own the coefficients now
            node.cut = None
            for child in children:
                self._admit(child)
        elapsed = self.clock() - start
        leftovers = [n for n in self.queue if not n.done] + [n for _, _, n in self.gaps if not n.done]
        undecided = final + leftovers
        if self.progress is not None:
            self._report(elapsed)
        mixed = 0
        checked = 0
        # the vertex test costs 2^n corner evaluations per box: only for moderate outputs, and only
        # while the budget lasts beyond the output (it is a statistic, not part of the answer)
        if not self.quantified and len(undecided) * (1 << self.nx) <= 1 << 20:
            every = max(1, 4096 >> self.nx)  # about 4,096 corner evaluations between two looks at the clock
            for n in undecided:
                if checked % every == 0 and self.time_budget is not None and \
                        self.clock() - self.started + self._reserve_per_box() * len(undecided) >= self.time_budget:
                    break
                mixed += self._corner_mixed(n, n.pieces)
                checked += 1
        boxes, cuts = self._boxes_of(undecided)
        # the young collection the paused collector deferred (approximate runs the search without it),
        # here so that its cost is in the output's seconds (0.3-0.7 s after 107,000 boxes written out,
        # quadrotor_theta_3d at depth 26: up to a sixth of the output)
        gc.collect(0)
        out = self._output(self.inner_boxes, boxes, self.inner_num, self.undec_num, total, elapsed, stopped_by, mixed)
        out["cuts"] = cuts
        out["witnesses"] = self.witnesses
        stats = out["stats"]
        stats["undecided_checked_mixed"] = checked
        # before the search (parsing, root tensors) and after it (the vertex statistic, the undecided
        # boxes' output); the inner boxes' output is inside the search's seconds
        stats["setup_seconds"] = start - self.started
        stats["output_seconds"] = self.clock() - start - elapsed
        stats["first_inner_seconds"] = self.first_inner
        return out

    def _admit(self, node: _Node) -> None:
        """Examine a new box: account its volume if decided, else queue it for subdivision."""
        if node.depth > self.max_depth_seen:
            self.max_depth_seen = node.depth
        verdict, pieces = self._examine(node)
        if self.complement and verdict is not _UNDECIDED:
            verdict = _OUTSIDE if verdict is _INNER else _INNER
        if verdict is _UNDECIDED:
            node.pieces = pieces
            self._pending += 1
            if not self.gap_order:
                self.queue.append(node)
            else:
                # the box's share of the gap between the cuts' bounds, largest first
                pc0 = pieces[0]
                node.cut = cut = self._cut_of(pc0.residual, lambda pid: self._enclosure(pc0, pid, node))
                self.seq += 1
                gap = (cut[3] - cut[1]) << (self.limits.max_depth - node.depth)
                heapq.heappush(self.gaps, (-gap, self.seq, node))
            if self.order == "mixed":
                score = max(_feasible_fraction(pc.residual, pc.ranges, self.complement) for pc in pieces)
                self.seq += 1
                key = _dive_key(score, node.depth, self.nx)
                heapq.heappush(self.heap, (key, -node.depth, self.seq, node))
            return
        vol = 1 << (self.limits.max_depth - node.depth)
        self.undec_num -= vol
        self.decided += 1
        if verdict is _INNER:
            if self.first_inner is None:
                self.first_inner = self.clock() - self.started
            self.inner_boxes.append(self._converted(node))
            self.inner_num += vol
            # a projection's inner boxes (those of forall come from the complement's outside: none)
            if node.witness is not None and self.quantified:
                pc, every = node.witness
                self.witnesses.append({"inner": len(self.inner_boxes) - 1, "box": self._piece_box(pc), "every": every})

    def _take(self, items: Sized, pop: Callable[[], _Node]) -> _Node | None:
        """The first node ``pop`` gives from ``items`` that no other queue has given out yet."""
        while items:
            node = pop()
            if not node.done:
                node.done = True
                self._pending -= 1
                return node
        return None

    def _next(self, turn: int) -> _Node | None:
        """Alternate breadth first (uniform refinement) with best first (dive where the set is most likely);
        in the gap order, the largest gap first."""
        if self.order == "mixed" and turn & 1:
            node = self._take(self.heap, lambda: heapq.heappop(self.heap)[3])
            if node is not None:
                return node
        if self.gap_order:
            return self._take(self.gaps, lambda: heapq.heappop(self.gaps)[2])
        return self._take(self.queue, self.queue.popleft)

    def _report(self, elapsed: float) -> None:
        vol = self._free_volume()
        total = 1 << self.limits.max_depth
        assert self.progress is not None
        self.progress({"boxes_decided": self.decided, "boxes_examined": self.examined,
                       "inner_volume": approx_float(vol * Fraction(self.inner_num, total)),
                       "undecided_volume": approx_float(vol * Fraction(self.undec_num, total)),
                       "depth": self.max_depth_seen, "elapsed": elapsed})

    def _free_volume(self) -> Fraction:
        return box_volume({v: self.box[v] for v in self.free})

    def _node_box(self, node: _Node) -> dict:
        exact: dict = {}
        approx: dict = {}
        for a, v in enumerate(self.free):
            ln, ld, wn, wd = self._grid[a]
            d, k = node.xd[a], node.xk[a]
            # lo + w k / 2^d over the common denominator ld * wd * 2^d, reduced once per bound
            den = ld * wd << d
            base = ln * wd << d
            pair = []
            fl = []
            for kk in (k, k + 1):
                num = base + wn * kk * ld
                g = math.gcd(num, den)
                n_, d_ = num // g, den // g
                pair.append(str(n_) if d_ == 1 else f"{n_}/{d_}")
                fl.append(approx_float(Fraction(n_, d_)))
            exact[v] = pair
            approx[v] = fl
        exact["approx"] = approx
        return exact

    def _output(self, inner: list[dict], undecided: list[dict], inner_num: int, undec_num: int, total: int,
                elapsed: float, stopped_by: str, mixed: int) -> dict:
        vol = self._free_volume()
        vi = vol * Fraction(inner_num, total)
        vu = vol * Fraction(undec_num, total)
        ratio = vi / (vi + vu) if vi + vu else Fraction(1)  # an empty set is approximated exactly
        unit = Fraction(vol, total << _CUT_BITS)
        ci, co = vi + unit * self.cut_inner, vi + vu + unit * self.cut_outer
        cut_ratio = ci / co if co else Fraction(1)
        return {
            "inner": inner,
            "undecided": undecided,
            "volume": {"inner": fraction_text(vi), "undecided": fraction_text(vu), "outer": fraction_text(vi + vu),
                       "box": fraction_text(vol), "ratio": fraction_text(ratio),
                       "approx": {"inner": approx_float(vi), "undecided": approx_float(vu),
                                  "outer": approx_float(vi + vu), "box": approx_float(vol),
                                  "ratio": approx_float(ratio)},
                       # with the undecided boxes' cuts: inner <= the set's volume in the box <= outer
                       "cut": {"inner": fraction_text(ci), "outer": fraction_text(co),
                               "ratio": fraction_text(cut_ratio), "boxes": self.cut_boxes,
                               "approx": {"inner": approx_float(ci), "outer": approx_float(co),
                                          "ratio": approx_float(cut_ratio)}}},
            "depth": self.max_depth_seen,
            "boxes_examined": self.examined,
            "variables": list(self.free),
            "quantified": list(self.quantified),
            "stopped_by": stopped_by,
            "stats": {"seconds": elapsed,
                      "boxes_decided": self.decided,
                      "boxes_decided_per_second": self.decided / elapsed if elapsed > 0 else 0.0,
                      "boxes_examined_per_second": self.examined / elapsed if elapsed > 0 else 0.0,
                      "inner_boxes": len(inner), "undecided_boxes": len(undecided),
                      "undecided_proven_mixed": mixed,
                      "polynomials": len(self.polys), "split_rule": self.split,
                      "max_pieces": self.max_pieces_seen, "miranda_certificates": self.miranda,
                      "sign_change_certificates": self.sign_change},
        }


# ---------------------------------------------------------------------------- public entry points
def _prepare(formula: str | Formula, box: Mapping[str, Sequence[object]]
             ) -> tuple[str | None, list[str], list[str], Box, Residual, list[Poly]]:
    if isinstance(formula, str):
        f = parse_formula(formula)
    elif isinstance(formula, (Rel, Const, Not, And, Or, Implies, Iff, Quantified)):
        f = normalize_atoms(formula)
    else:
        raise InvalidInputError("formula must be a string or a cad.formula AST", formula)
    exact = parse_box(box)
    kind, qvars, matrix = _prenex(f)
    for v in qvars:
        if v not in exact:
            raise InvalidInputError(f"quantified variable {v!r} needs bounds in the box", v)
    missing = sorted(free_variables(f) - set(exact))
    if missing:
        raise InvalidInputError(f"variables without box bounds: {', '.join(missing)}", missing)
    free = [v for v in exact if v not in qvars]
    comp = _Compiler()
    # forall y: psi is the complement of exists y: not psi, so only the existential search is needed
    residual = comp.nnf(matrix, positive=kind != "forall")
    return kind, free, list(qvars), exact, residual, comp.polys


def approximate(formula: str | Formula, box: Mapping[str, Sequence[object]], limits: BoxLimits = BoxLimits(),
                progress: ProgressCallback | None = None, time_budget: float | None = None,
                split: str = "variation", order: str = "mixed", cuts: bool = True) -> dict:
    """Disjoint boxes I on which the formula holds everywhere, and U with {feasible points} in I + U.

    ``box`` maps every variable, free and quantified, to ``[lo, hi]`` (numbers, or exact strings such
    as ``"-5/8"``; a float is read as the decimal it prints as).  The result is a JSON-ready dict::

        {"inner": [BOX], "undecided": [BOX], "cuts": [CUT], "witnesses": [WITNESS],
         "volume": {"inner", "undecided", "outer", "box", "ratio": exact strings, "approx": {... floats},
                    "cut": {"inner", "outer", "ratio": exact strings, "boxes": int, "approx": {...}}},
         "depth": int, "boxes_examined": int, "variables": [free], "quantified": [bound],
         "quantifier": "exists" | "forall" | None, "stopped_by": "complete" | "max_depth" | "max_boxes"
         | "max_output" | "tolerance" | "time_budget", "limits": {...}, "stats": {"seconds", "boxes_decided",
         "boxes_decided_per_second", ...}}

    with ``BOX = {var: [lo, hi], "approx": {var: [float, float]}}`` over the free variables and
    ``ratio = inner / (inner + undecided)`` (1 when both are empty: the set is certified empty).
    ``CUT = {"undecided": i, "inner": [HALFSPACE] | None, "outer": [HALFSPACE]}`` for undecided box
    ``i``: the points of the box satisfying every inner halfspace are in the set, and every point of
    the set in the box satisfies the outer ones; ``HALFSPACE = {"coefficients": {var: int},
    "constant": int, "relation": ">" | ">="}``.  For ``exists y: psi`` (at most MAX_SLICE_AXES bound
    variables) a cut has a ``"witness"`` ``{y: exact}`` at which psi holds on its inner part, and no
    outer halfspaces.  ``volume.cut`` bounds the set's volume in the box with them: ``inner <= volume
    <= outer``.  ``WITNESS = {"inner": i, "box": {y: [lo, hi]}, "every": bool}`` for inner box ``i`` of
    ``exists y: psi``, each one: the quantified box that proved it (every: psi holds on the product of
    both boxes; else an equation's sign certificate, on a piece or over the whole quantified box:
    some y of the box completes each x).
    Limits stop the refinement and are reported in ``stopped_by``; they never raise.

    ``cuts=False`` leaves the undecided boxes uncut (``cuts`` is empty and ``volume.cut`` repeats
    the boxes' bounds): their output costs about half as much.  ``split`` is ``"variation"`` (halve
    the direction of largest normalized Bernstein coefficient variation) or ``"widest"``.  ``order``
    is ``"mixed"`` (alternate breadth first with a best-first dive into boxes whose coefficient
    ranges are mostly satisfied, which finds inner boxes of thin sets early), ``"breadth"``, or
    ``"gap"``: the box whose cut leaves the largest gap between the inner and outer volume first (its
    cut is computed when it is queued and kept for the output; without cuts, breadth first).
    ``progress(dict)`` is called about twice a second with ``{"boxes_decided", "boxes_examined",
    "inner_volume", "undecided_volume", "depth", "elapsed"}``.
    """
    if split not in _SPLIT_RULES:
        raise InvalidInputError(f"split must be one of {_SPLIT_RULES}, got {split!r}", split)
    if order not in _ORDERS:
        raise InvalidInputError(f"order must be one of {_ORDERS}, got {order!r}", order)
    if time_budget is not None and (isinstance(time_budget, bool) or not isinstance(time_budget, (int, float))
                                    or not time_budget > 0):
        raise InvalidInputError(f"time_budget must be a positive number of seconds, got {time_budget!r}", time_budget)
    if not isinstance(limits, BoxLimits):
        raise InvalidInputError("limits must be a BoxLimits", limits)
    limits = limits.validated()
    setup = time.perf_counter()
    kind, free, qvars, exact, residual, polys = _prepare(formula, box)
    search = _Search(residual, polys, exact, free, qvars, limits, split, progress, time_budget,
                     complement=kind == "forall", order=order, started=setup, cuts=cuts)
    # the search holds no reference cycles (checked with gc.DEBUG_SAVEALL: none left after a run), and
    # the collector's full passes over a large queue's tensors made it about half as fast
    # (quadrotor_theta_3d in benchmarks/boxes_bench.py: 8.7k boxes decided a second with it, 17.9k without)
    with collector_paused():
        out = search.run()
    out["quantifier"] = kind
    out["limits"] = {"max_depth": limits.max_depth, "max_boxes": limits.max_boxes,
                     "tolerance": fraction_text(limits.tolerance), "max_pieces": limits.max_pieces,
                     "max_output": limits.max_output, "time_budget": time_budget}
    return out


def certify_box(formula: str | Formula, box: Mapping[str, Sequence[object]]) -> bool | None:
    """Truth of a formula on every point of a box from one Bernstein range test (None: undecided)."""
    kind, free, qvars, exact, residual, polys = _prepare(formula, box)
    if not isinstance(residual, tuple):
        return residual if kind != "forall" else not residual
    search = _Search(residual, polys, exact, free, qvars, BoxLimits(max_depth=0, max_boxes=1), "widest", None, None)
    verdict, _ = search._examine(_Node(0, (0,) * len(free), (0,) * len(free), [search.root_piece()]))
    if verdict is _UNDECIDED:
        return None
    inner = verdict is _INNER
    return (not inner) if kind == "forall" else inner
