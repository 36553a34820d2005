"""Tensor-product Bernstein expansion of polynomials over boxes, in exact integer arithmetic.

Over a box ``B = prod [lo_i, hi_i]`` a polynomial of degree ``n_i`` in ``x_i`` is
``p(x) = sum_I b_I prod_i C(n_i, I_i) t_i^I_i (1 - t_i)^(n_i - I_i)`` with
``x_i = lo_i + (hi_i - lo_i) t_i``.  The coefficients ``b_I`` enclose the range of ``p`` on ``B``
(``min b <= p <= max b``) and the corner coefficients are the values of ``p`` at the corners.

A :class:`BernsteinTensor` stores ``b_I = scale * coeffs[I]`` with integer ``coeffs`` in row-major
order and a positive rational ``scale``: signs, minima and maxima are read off the integers, and
de Casteljau subdivision at the midpoint stays in integers (sums and shifts, no division).

>>> from cad.poly import Poly
>>> x = Poly.var("x")
>>> t = bernstein_coefficients(x * x - 1, {"x": (Fraction(-1), Fraction(2))})
>>> [str(c) for c in true_coefficients(t)]
['0', '-3', '3']
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache
from itertools import chain, pairwise, product
from math import comb, gcd, prod
from operator import add, sub
from typing import Mapping, Sequence

from flint import fmpq, fmpq_mat

from .poly import Poly

Interval = tuple[Fraction, Fraction]


@dataclass(frozen=True)
class BernsteinTensor:
    """Bernstein coefficients ``scale * coeffs`` of a polynomial over ``box`` (one interval per axis)."""

    variables: tuple[str, ...]
    degrees: tuple[int, ...]
    box: tuple[Interval, ...]
    coeffs: tuple[int, ...]
    scale: Fraction

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(n + 1 for n in self.degrees)


# ---------------------------------------------------------------------------- power basis -> Bernstein
@lru_cache(maxsize=1024)  # every factor of a projection is taken to the same box: few distinct (n, lo, hi)
def interval_transform_matrix(n: int, lo: Fraction, hi: Fraction) -> fmpq_mat:
    """Matrix sending power coefficients ``(p_0..p_n)`` in x to Bernstein coefficients on [lo, hi].

    Shared between calls (cached): read it, never write to it."""
    w = hi - lo
    # x = lo + w t: q_k = sum_{j >= k} C(j, k) lo^(j-k) w^k p_j  (power coefficients in t)
    shift = fmpq_mat(n + 1, n + 1)
    for k in range(n + 1):
        wk = w ** k
        for j in range(k, n + 1):
            c = comb(j, k) * lo ** (j - k) * wk
            shift[k, j] = fmpq(c.numerator, c.denominator)
    # b_i = sum_{k <= i} C(i, k) / C(n, k) q_k
    to_bernstein = fmpq_mat(n + 1, n + 1)
    for i in range(n + 1):
        for k in range(i + 1):
            to_bernstein[i, k] = fmpq(comb(i, k), comb(n, k))
    return to_bernstein * shift


def _mode_product(values: list, shape: Sequence[int], axis: int, matrix: fmpq_mat) -> list:
    """Apply ``matrix`` to every fibre of a row-major tensor along ``axis`` (one flint product)."""
    m = shape[axis]
    outer = prod(shape[:axis])
    inner = prod(shape[axis + 1:])
    cols = outer * inner
    # gather fibres as the columns of an m x cols matrix
    data: list = [None] * (m * cols)
    for o in range(outer):
        for i in range(m):
            base = (o * m + i) * inner
            row_off = i * cols + o * inner
            data[row_off: row_off + inner] = values[base: base + inner]
    mat = fmpq_mat(m, cols, data)
    entries = (matrix * mat).entries()
    out: list = [None] * len(values)
    for o in range(outer):
        for i in range(m):
            base = (o * m + i) * inner
            row_off = i * cols + o * inner
            out[base: base + inner] = entries[row_off: row_off + inner]
    return out


def dense_power_coefficients(poly: Poly, variables: Sequence[str]) -> tuple[tuple[int, ...], list[Fraction]]:
    """Degrees per variable and the row-major dense tensor of power-basis coefficients of ``poly``."""
    degrees = tuple(max(poly.degree(v), 0) for v in variables)
    shape = [n + 1 for n in degrees]
    strides = [prod(shape[i + 1:]) for i in range(len(shape))]
    position = {v: i for i, v in enumerate(variables)}
    values = [Fraction(0)] * prod(shape)
    for mono, c in poly.terms.items():
        idx = 0
        for v, e in mono:
            if v not in position:
                raise ValueError(f"variable {v!r} of {poly} is not an axis of the tensor")
            idx += e * strides[position[v]]
        values[idx] += c
    return degrees, values


def bernstein_coefficients(poly: Poly, box: Mapping[str, tuple[Fraction, Fraction]],
                           variables: Sequence[str] | None = None) -> BernsteinTensor:
    """Tensor Bernstein coefficients of ``poly`` over the box (axes ``variables``, default its own, sorted)."""
    if variables is None:
        variables = sorted(poly.variables())
    variables = tuple(variables)
    intervals = []
    for v in variables:
        lo, hi = (Fraction(box[v][0]), Fraction(box[v][1]))
        if not lo < hi:
            raise ValueError(f"empty or degenerate interval for {v!r}: [{lo}, {hi}]")
        intervals.append((lo, hi))
    degrees, power = dense_power_coefficients(poly, variables)
    shape = [n + 1 for n in degrees]
    values: list = [fmpq(c.numerator, c.denominator) for c in power]
    for axis, (n, (lo, hi)) in enumerate(zip(degrees, intervals, strict=True)):
        if n:
            values = _mode_product(values, shape, axis, interval_transform_matrix(n, lo, hi))
    coeffs, scale = _integer_form([Fraction(int(c.p), int(c.q)) for c in values])
    return BernsteinTensor(variables, degrees, tuple(intervals), tuple(coeffs), scale)


def _integer_form(values: Sequence[Fraction]) -> tuple[list[int], Fraction]:
    """Coprime integers ``c`` and positive ``s`` with ``values = s * c``."""
    den = 1
    for v in values:
        den = den * v.denominator // gcd(den, v.denominator)
    ints = [int(v * den) for v in values]
    g = gcd(*ints)
    if g > 1:
        ints = [c // g for c in ints]
        return ints, Fraction(g, den)
    return ints, Fraction(1, den)


def true_coefficients(t: BernsteinTensor) -> list[Fraction]:
    """The Bernstein coefficients as rationals, row-major."""
    return [t.scale * c for c in t.coeffs]


def coefficient_range(t: BernsteinTensor) -> tuple[Fraction, Fraction]:
    """(min b_I, max b_I): an enclosure of the range of the polynomial over the box."""
    return t.scale * min(t.coeffs), t.scale * max(t.coeffs)


def corner_coefficients(t: BernsteinTensor) -> dict[tuple[Fraction, ...], Fraction]:
    """Coefficients at the corner multi-indices, keyed by the corner point: the exact values there."""
    shape = t.shape
    strides = [prod(shape[i + 1:]) for i in range(len(shape))]
    out: dict[tuple[Fraction, ...], Fraction] = {}
    for choice in product((0, 1), repeat=len(shape)):
        idx = sum(ch * t.degrees[i] * strides[i] for i, ch in enumerate(choice))
        point = tuple(t.box[i][ch] for i, ch in enumerate(choice))
        out[point] = t.scale * t.coeffs[idx]
    return out


# ---------------------------------------------------------------------------- subdivision
def axis_layout(shape: Sequence[int], axis: int) -> tuple[int, int, int]:
    """(outer, m, inner): the row-major tensor is ``outer`` blocks of ``m`` slabs of ``inner`` entries."""
    return prod(shape[:axis]), shape[axis], prod(shape[axis + 1:])


def gather_rows(c: Sequence[int], outer: int, m: int, inner: int) -> list[list[int]]:
    """Rows ``i = 0..m-1`` along the axis, each the entries with that index (consistent order)."""
    blk = m * inner
    if outer == 1:
        return [list(c[i * inner: (i + 1) * inner]) for i in range(m)]
    if outer <= inner:
        return [list(chain.from_iterable(c[o * blk + i * inner: o * blk + (i + 1) * inner] for o in range(outer)))
                for i in range(m)]
    # many short blocks: strided slices are cheaper
    return [list(chain.from_iterable(c[i * inner + r:: blk] for r in range(inner))) for i in range(m)]


def scatter_rows(rows: Sequence[Sequence[int]], outer: int, m: int, inner: int) -> list[int]:
    """Inverse of :func:`gather_rows`."""
    if outer == 1:
        return list(chain.from_iterable(rows))
    blk = m * inner
    out = [0] * (outer * blk)
    if outer <= inner:
        for i, row in enumerate(rows):
            for o in range(outer):
                out[o * blk + i * inner: o * blk + (i + 1) * inner] = row[o * inner: (o + 1) * inner]
    else:
        for i, row in enumerate(rows):
            for r in range(inner):
                out[i * inner + r:: blk] = row[r * outer: (r + 1) * outer]
    return out


def split_rows(rows: list[list[int]]) -> tuple[list[list[int]], list[list[int]]]:
    """De Casteljau at t = 1/2 on rows b_0..b_k, both halves scaled by 2^k (sums and shifts only)."""
    k = len(rows) - 1
    left: list[list[int]] = [rows[0]] + [[]] * k
    right: list[list[int]] = [[]] * k + [rows[k]]
    work = list(rows)
    for r in range(1, k + 1):
        for i in range(k - r + 1):
            work[i] = list(map(add, work[i], work[i + 1]))
        left[r] = work[0]
        right[k - r] = work[k - r]
    # after r steps the sums carry 2^r; bring every row to the common factor 2^k
    for j in range(k):
        left[j] = [x << (k - j) for x in left[j]]
        if j:
            right[j] = [x << j for x in right[j]]
    right[k] = [x << k for x in right[k]]
    return left, right


def split_coefficients(c: Sequence[int], outer: int, m: int, inner: int) -> tuple[list[int], list[int]]:
    """Integer coefficients of both halves along one axis (each equal to 2^(m-1) times the true ones)."""
    if m == 1:
        return list(c), list(c)
    if m == 2:
        # linear along the axis: halves are (2 b0, b0 + b1) and (b0 + b1, 2 b1)
        if outer == 1:
            b0, b1 = c[:inner], c[inner:]
            s = list(map(add, b0, b1))
            return [x << 1 for x in b0] + s, s + [x << 1 for x in b1]
        b0, b1 = gather_rows(c, outer, 2, inner)
        s = list(map(add, b0, b1))
        return (scatter_rows(([x << 1 for x in b0], s), outer, 2, inner),
                scatter_rows((s, [x << 1 for x in b1]), outer, 2, inner))
    left, right = split_rows(gather_rows(c, outer, m, inner))
    return scatter_rows(left, outer, m, inner), scatter_rows(right, outer, m, inner)


def reduce_content(c: list[int]) -> tuple[list[int], int]:
    """(c / g, g) with g the gcd of the entries (1 when they are coprime or all zero)."""
    g = gcd(*c)
    if g > 1:
        return [x // g for x in c], g
    return c, 1


def split_tensor(t: BernsteinTensor, var: str) -> tuple[BernsteinTensor, BernsteinTensor]:
    """Bernstein tensors of the same polynomial on both halves of the box, cut at the midpoint of ``var``."""
    axis = t.variables.index(var)
    outer, m, inner = axis_layout(t.shape, axis)
    lo, hi = t.box[axis]
    mid = (lo + hi) / 2
    left, right = split_coefficients(t.coeffs, outer, m, inner)
    halves = []
    for coeffs, interval in ((left, (lo, mid)), (right, (mid, hi))):
        coeffs, g = reduce_content(coeffs)
        box = t.box[:axis] + (interval,) + t.box[axis + 1:]
        halves.append(BernsteinTensor(t.variables, t.degrees, box, tuple(coeffs),
                                      t.scale * Fraction(int(g), 2 ** (m - 1))))
    return halves[0], halves[1]


def axis_variation(c: Sequence[int], outer: int, m: int, inner: int) -> int:
    """max |b_{I+e} - b_I| along the axis (times the degree it bounds the partial derivative on [0,1])."""
    if m == 1:
        return 0
    rows = gather_rows(c, outer, m, inner)
    return max(max(map(abs, map(sub, rows[i + 1], rows[i]))) for i in range(m - 1))


# ---------------------------------------------------------------------------- evaluation and back-conversion
def evaluate_bernstein(t: BernsteinTensor, point: Mapping[str, Fraction]) -> Fraction:
    """Value of the Bernstein form at a point of the box (de Casteljau per axis, exact)."""
    values: list = list(t.coeffs)
    shape = list(t.shape)
    for axis in range(len(shape) - 1, -1, -1):
        lo, hi = t.box[axis]
        s = (Fraction(point[t.variables[axis]]) - lo) / (hi - lo)
        m = shape[axis]
        outer = prod(shape[:axis])
        new: list[Fraction] = []
        for o in range(outer):
            fibre = values[o * m: (o + 1) * m]
            for _ in range(1, m):
                fibre = [(1 - s) * a + s * b for a, b in pairwise(fibre)]
            new.append(fibre[0])
        values = new
        shape[axis] = 1
    return t.scale * values[0]


def bernstein_to_poly(t: BernsteinTensor) -> Poly:
    """The polynomial (in the box variables) whose Bernstein coefficients over the box are ``t``."""
    shape = list(t.shape)
    values: list = [fmpq(c) for c in t.coeffs]
    for axis, (n, (lo, hi)) in enumerate(zip(t.degrees, t.box, strict=True)):
        if n:
            values = _mode_product(values, shape, axis, interval_transform_matrix(n, lo, hi).inv())
    strides = [prod(shape[i + 1:]) for i in range(len(shape))]
    terms: dict = {}
    for idx, c in enumerate(values):
        if c == 0:
            continue
        mono = tuple(sorted((t.variables[i], (idx // strides[i]) % shape[i])
                            for i in range(len(shape)) if (idx // strides[i]) % shape[i]))
        terms[mono] = Fraction(int(c.p), int(c.q)) * t.scale
    return Poly(terms)
