"""Leaf stacks over number fields: roots from certified balls against exact Sturm isolation."""

from __future__ import annotations

import random
import sys
from fractions import Fraction
from pathlib import Path

import pytest
from flint import fmpq, fmpq_poly, fmpz_poly

from cad import leaves, lifting
from cad.algebraic import KPoly, NumberField, kpoly_sturm_count, kpoly_trim, real_roots
from cad.formula import evaluate_at, parse_formula
from cad.qe import qe
from tests.cad.oracle import random_number_field

sys.path.insert(0, str(Path(__file__).resolve().parent))
from oracle import random_points  # noqa: E402


def _element(rng: random.Random, K: NumberField, small: bool = False) -> fmpq_poly:
    top = 1 if small else K.degree
    return fmpq_poly([fmpq(rng.randint(-4, 4), rng.choice([1, 1, 2, 3])) for _ in range(top)])


def _times(K: NumberField, a: KPoly, b: KPoly) -> KPoly:
    out = [fmpq_poly(0) for _ in range(len(a) + len(b) - 1)]
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            out[i + j] = K.reduce(out[i + j] + K.mul(x, y))
    return kpoly_trim(out)


def _factor(rng: random.Random, K: NumberField) -> KPoly:
    # x - c (a real root), or x^2 + b x + c (two real roots or none)
    if rng.random() < 0.6:
        return [K.reduce(-_element(rng, K)), fmpq_poly([1])]
    return [_element(rng, K), _element(rng, K), fmpq_poly([rng.choice([1, -2])])]


def _residues(rng: random.Random, K: NumberField) -> list[KPoly]:
    pool = [_factor(rng, K) for _ in range(4)]
    out = []
    for _ in range(rng.randint(1, 4)):
        R: KPoly = [fmpq_poly([rng.choice([1, -1, 3])])]
        for f in rng.sample(pool, rng.randint(1, 2)):  # shared factors give shared roots
            R = _times(K, R, f)
        if rng.random() < 0.1:
            R = _times(K, R, pool[0])  # a square factor: a multiple root, which never validates
        out.append(R)
    return out


@pytest.mark.parametrize("seed", range(40))
def test_ball_roots_agree_with_exact_isolation(seed):
    rng = random.Random(seed)
    K = random_number_field(rng)
    residues = _residues(rng, K)
    got = leaves.ball_roots(K, list(enumerate(residues)))
    groups = [leaves.isolate_kroots(K, R, fid) for fid, R in enumerate(residues)]
    exact = leaves.merge_roots(K, groups)
    if got is None:
        return  # allowed only for a multiple root: checked below
    assert [sorted(o for o, _ in r.owners) for r in got] == [sorted(o for o, _ in r.owners) for r in exact]
    for a, b in zip(got, exact, strict=True):
        assert a.lo < b.hi and b.lo <= a.hi or a.lo == a.hi == b.lo  # the same root in both intervals
        for fid, index in a.owners:
            # each owner has exactly one root in (lo, hi], and it is its index-th real root
            assert kpoly_sturm_count(K, residues[fid], a.lo, a.hi) == 1
            assert (fid, index) in b.owners
    for r, s in zip(got, got[1:], strict=False):
        assert r.hi < s.lo


@pytest.mark.parametrize("seed", range(40))
def test_ball_roots_refuse_only_multiple_roots(seed):
    rng = random.Random(seed)
    K = random_number_field(rng)
    residues = _residues(rng, K)
    if leaves.ball_roots(K, list(enumerate(residues))) is not None:
        return
    # a residue with a repeated factor: gcd(R, R') over K is not constant
    assert any(len(leaves.gcd_up_to_unit(K, R, [K.reduce(R[i] * i) for i in range(1, len(R))])) > 1
               for R in residues)


def test_a_complex_pair_is_no_real_root():
    K = NumberField(real_roots(fmpz_poly([-2, 0, 1]))[1])  # Q(sqrt 2)
    R = [fmpq_poly([1]), fmpq_poly([0]), fmpq_poly([1])]  # x^2 + 1
    S = [fmpq_poly([0, -1]), fmpq_poly([1])]  # x - sqrt 2
    got = leaves.ball_roots(K, [(0, R), (1, S)])
    assert got is not None and [r.owners for r in got] == [[(1, 1)]]
    assert float(got[0]) == pytest.approx(2 ** 0.5)


@pytest.mark.parametrize("text, variables", [
    ("(x^2 - 2)*(y^2 - 3*x*y + 1) <= 0 and z^2 < x*y + 3", ["x", "y", "z"]),
    ("x^2 + y^2 + z^2 <= 4 and 3*x*y*z >= 1 and y^2 <= 3*x", ["x", "y", "z"]),
])
def test_free_stacks_over_fields_keep_ball_roots_until_lifted(monkeypatch, text, variables):
    # a free stack below the top over Q(theta) isolates its roots by balls; only the sections that are
    # lifted or output become Q-algebraic (Cell.coords), and the cells equal the norm-based stacks'
    made = {"exact": 0, "roots": 0}
    real, balls = lifting.coordinate_of, leaves.ball_roots

    def counted(K, root):
        made["exact"] += 1
        return real(K, root)

    def isolated(K, residues, check=None, split=False):
        roots = balls(K, residues, check, split)
        made["roots"] += len(roots or [])
        return roots

    monkeypatch.setattr(lifting, "coordinate_of", counted)
    monkeypatch.setattr(leaves, "ball_roots", isolated)
    fast = qe(text, variables=variables)
    assert 0 < made["exact"] < made["roots"]  # some sections were made exact, most never were
    monkeypatch.setattr(leaves, "ball_roots", lambda K, residues, check=None, split=False: None)
    monkeypatch.setattr(lifting, "LARGE_FIELD", 10**6)
    slow = qe(text, variables=variables)
    assert [c["conditions"] for c in fast.cells] == [c["conditions"] for c in slow.cells]
    assert fast.formula == slow.formula
    pts = random_points({v: (Fraction(-2), Fraction(2)) for v in variables}, 150, seed=11)
    assert fast.contains(pts) == slow.contains(pts)
    f = parse_formula(text)
    assert fast.contains(pts) == [evaluate_at(f, p) for p in pts]


@pytest.mark.parametrize("text, variables", [
    ("exists z: z^2 = x^2 + y^2 - 1 and y^2 < 2*x and x*z < 1", ["x", "y"]),
    ("x^2 + y^2 + z^2 < 4 and x*y*z > 1/5", ["x", "y", "z"]),
    ("z^2 + x*z + y < 0 and x^2 + y^2 < 1 and y*z^2 > x - 1/2", ["x", "y", "z"]),
    ("exists z: z^3 - x*z + y = 0 and z^2 + y^2 < 1", ["x", "y"]),
])
def test_leaf_stacks_from_balls_describe_the_exact_set(monkeypatch, text, variables):
    # the same decomposition when every leaf stack over a field is isolated exactly
    seen = {"validated": 0, "shared": 0}
    real = leaves.ball_roots

    def counted(K, residues, check=None, split=False):
        roots = real(K, residues, check, split)
        if roots is not None:
            seen["validated"] += 1
            seen["shared"] += any(len(r.owners) > 1 for r in roots)
        return roots

    monkeypatch.setattr(leaves, "ball_roots", counted)
    fast = qe(text, variables=variables)
    assert seen["validated"] and seen["shared"]  # the balls decided stacks, some with shared roots
    monkeypatch.setattr(leaves, "ball_roots", lambda K, residues, check=None, split=False: None)
    monkeypatch.setattr(lifting, "LARGE_FIELD", 10**6)  # the norm-based stack everywhere
    slow = qe(text, variables=variables)
    assert [c["conditions"] for c in fast.cells] == [c["conditions"] for c in slow.cells]
    assert [c["sample"] for c in fast.cells] == [c["sample"] for c in slow.cells]
    assert fast.formula == slow.formula


@pytest.mark.slow  # about 15 s: Sturm sequences with 15,000-bit coefficients
def test_roots_with_a_leading_coefficient_thousands_of_bits_small():
    # regression: the root bound of R = (sqrt(2) - c)*x + 1, with c within 2^-15000 of sqrt(2), gave
    # up with a RuntimeError after 200 rounds (12,864 bits); the growing schedule certifies it
    from math import isqrt

    theta = next(r for r in real_roots(fmpz_poly([-2, 0, 1])) if not isinstance(r, fmpq) and r.lo > 0)
    K = NumberField(theta)
    c = fmpq(isqrt(2 * 4**15000), 2**15000)
    R: KPoly = [fmpq_poly([1]), fmpq_poly([-c, 1])]
    roots = leaves.isolate_kroots(K, R, 0)
    assert len(roots) == 1
    assert roots[0].lo < -(2**15000)  # the root is -1/(sqrt(2) - c) < -2^15000


@pytest.mark.parametrize("seed", range(40))
def test_split_multiple_roots_two_ways(seed):
    """Two ways: with ``split``, residues with multiple roots get their roots from balls (the square-free
    factors over K) against exact Sturm isolation; the signs each residue takes between its roots
    (the sign far right, flipped at each root of odd multiplicity) against its exact signs at the
    samples, on products of shared and repeated linear and quadratic factors."""
    from cad.algebraic import between, kpoly_eval_rational

    rng = random.Random(1000 + seed)
    K = random_number_field(rng)
    pool = [_factor(rng, K) for _ in range(3)]
    residues = []
    for _ in range(rng.randint(1, 4)):
        R: KPoly = [fmpq_poly([rng.choice([1, -1, 3])])]
        for f in rng.sample(pool, rng.randint(1, 2)):
            for _ in range(rng.choice([1, 1, 2, 3])):  # repeated factors: multiple roots
                R = _times(K, R, f)
        residues.append(R)
    got = leaves.ball_roots(K, list(enumerate(residues)), split=True)
    exact = leaves.merge_roots(K, [leaves.isolate_kroots(K, R, fid) for fid, R in enumerate(residues)])
    if got is None:
        return  # the precision tried did not separate the roots: the caller's exact stack then
    assert [sorted(o for o, _ in r.owners) for r in got] == [sorted(o for o, _ in r.owners) for r in exact]
    for a, b in zip(got, exact, strict=True):
        assert a.lo < b.hi and b.lo <= a.hi or a.lo == a.hi == b.lo
        assert all((fid, index) in b.owners for fid, index in a.owners)
    for fid, R in enumerate(residues):
        sign = K.sign(R[-1])
        for i in range(len(got), -1, -1):
            x = between(got[i - 1].enclosure[1] if i else None, got[i].enclosure[0] if i < len(got) else None)
            assert K.sign(kpoly_eval_rational(K, R, x)) == sign
            if i and any(o == fid for o, _ in got[i - 1].owners) and got[i - 1].multiplicity.get(fid, 1) % 2:
                sign = -sign


@pytest.mark.parametrize("seed", range(60))
def test_low_degree_real_roots_two_ways(seed):
    """Two ways: the real roots of a linear or quadratic residue from its closed form in balls (used)
    against arb's root finder, each ball holding an exact root (Sturm over K), on random residues over
    Q(theta) with rational roots, close roots, a double root and no real root among them."""
    from flint import acb_poly

    from cad.flintbridge import ball_interval, working_precision

    rng = random.Random(2000 + seed)
    K = random_number_field(rng)
    kind = rng.choice(["linear", "product", "product", "random", "square", "close"])
    if kind == "linear":
        R = _factor(rng, K) if rng.random() < 0.5 else [_element(rng, K), _element(rng, K)]
    elif kind == "product":
        R = _times(K, [K.reduce(-_element(rng, K, small=rng.random() < 0.5)), fmpq_poly([1])],
                   [K.reduce(-_element(rng, K)), fmpq_poly([rng.choice([1, -3])])])
    elif kind == "square":
        c = [K.reduce(-_element(rng, K)), fmpq_poly([1])]
        R = _times(K, c, c)
    elif kind == "close":
        c = _element(rng, K)
        R = _times(K, [K.reduce(-c), fmpq_poly([1])], [K.reduce(-c - fmpq_poly([fmpq(1, 2**40)])), fmpq_poly([1])])
    else:
        R = [_element(rng, K), _element(rng, K), fmpq_poly([rng.choice([1, -2])])]
    R = kpoly_trim(R)
    if len(R) < 2:
        return
    K.theta.refine_to(Fraction(1, 2**96))
    with working_precision(96):
        th = K.theta.ball()
        balls = [leaves.eval_fmpq_poly_arb(c, th) for c in R]
        if 0 in balls[-1]:
            return
        mine = leaves._low_degree_real_roots(balls)
        try:
            theirs = [z.real for z in acb_poly(balls).roots(maxprec=96) if 0 in z.imag]
        except ValueError:
            theirs = None
    exact = leaves.isolate_kroots(K, R, 0)
    if mine is None:
        # only a discriminant ball holding 0: a double root, or roots too close for the precision
        assert kind in ("square", "close") or theirs is None
        return
    assert len(mine) == len(exact)
    if theirs is not None:
        assert len(theirs) == len(mine)
        for a, b in zip(sorted(theirs, key=lambda z: z.mid()), mine, strict=True):
            assert a.overlaps(b)
    for ball, root in zip(mine, exact, strict=True):
        lo, hi = ball_interval(ball)
        # the ball lies in the exact root's isolating interval or meets it: one root of R inside
        assert lo <= root.hi and root.lo <= hi
        assert kpoly_sturm_count(K, R, lo - Fraction(1, 2**200), hi) == 1
