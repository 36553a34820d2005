"""Property tests (hypothesis) of the CAD/QE engine, the formula language and the algebraic layer.

* random small formulas (1-2 free variables, optionally one existential variable, polynomials of degree
  <= 2 with small integer coefficients, every relation, and/or/not): membership equals direct exact
  evaluation (z3 oracle when quantified) at random rational points, on relation boundaries and at the
  cells' sample points; every sample point lies in its cell and satisfies the formula;
* parser round trip: ``to_text(parse_formula(s))`` reparses to an equivalent formula;
* real root isolation of irreducible integer polynomials against an independent exact Sturm count;
* ``simplest_between`` is strictly inside and has the least denominator there.
"""

from __future__ import annotations

import atexit
import multiprocessing
import random
import sys
from fractions import Fraction
from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest
from flint import fmpz_poly
from hypothesis import HealthCheck, assume, event, given, reject, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parent))

from oracle import Algebraic, decide, random_points, sample_of  # noqa: E402

from cad.algebraic import RealAlgebraic, real_roots, simplest_between  # noqa: E402
from cad.cells import cell_contains  # noqa: E402
from cad.formula import Quantified, atoms, evaluate_at, free_variables, parse_formula, to_text  # noqa: E402
from cad.poly import Poly  # noqa: E402
from cad.qe import QeResult  # noqa: E402

F = Fraction
# Small formulas are usually solved in well under a second; the few that are slow are rejected rather than
# failed: these properties are about correct answers, not speed.  The engine runs in a worker process that
# is killed when it overruns its time budget (it does not always stop promptly, see test_known_answers).
# Each rejected formula costs its whole budget, so the budget is kept short: on a loaded machine more
# formulas are rejected, none fails.
PROPERTY_BUDGET = 5.0
HARD_LIMIT = PROPERTY_BUDGET + 10.0
SETTINGS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
RELS = ["<", "<=", ">", ">=", "=", "!="]


# ---------------------------------------------------------------------------- strategies
@st.composite
def polynomials(draw, names: list[str]) -> str:
    """A polynomial of total degree <= 2 in ``names`` with small integer coefficients, as text."""
    monos = [""] + names + [f"{a}*{b}" if a != b else f"{a}^2" for i, a in enumerate(names) for b in names[i:]]
    chosen = draw(st.lists(st.sampled_from(monos), min_size=1, max_size=4, unique=True))
    terms = []
    for m in chosen:
        c = draw(st.sampled_from([1, -1, 2, -2, 3, -3]))
        terms.append(f"({c})" if not m else f"({c})*{m}")
    return " + ".join(terms)


@st.composite
def matrices(draw, names: list[str], depth: int = 2) -> str:
    if depth == 0 or draw(st.integers(0, 2)) == 0:
        return f"{draw(polynomials(names))} {draw(st.sampled_from(RELS))} 0"
    kind = draw(st.sampled_from(["and", "or", "not"]))
    if kind == "not":
        return f"not ({draw(matrices(names, depth - 1))})"
    parts = draw(st.lists(matrices(names, depth - 1), min_size=2, max_size=3))
    return "(" + f" {kind} ".join(f"({p})" for p in parts) + ")"


@st.composite
def formulas(draw, quantified: bool) -> tuple[str, list[str]]:
    free = ["x"] if draw(st.booleans()) else ["x", "y"]
    if quantified:
        body = draw(matrices(free + ["z"]))
        assume("z" in body)
        q = draw(st.sampled_from(["exists", "forall"]))
        return f"{q} z: {body}", free
    return draw(matrices(free)), free


# ---------------------------------------------------------------------------- engine worker
def _serve(conn) -> None:
    from cad.errors import BudgetExceededError as Budget
    from cad.qe import qe as run

    while True:
        msg = conn.recv()
        if msg is None:
            return
        text, free, budget = msg
        try:
            conn.send(("ok", run(text, variables=free, options={"time_budget": budget}).to_dict()))
        except Budget as err:
            conn.send(("budget", str(err)))
        except Exception as err:  # noqa: BLE001 - reported by the parent as a failure
            conn.send(("error", f"{type(err).__name__}: {err}"))


class _Engine:
    """One persistent engine process; a call that overruns the hard limit kills it (restarted on demand)."""

    def __init__(self) -> None:
        self.proc = None
        self.conn = None

    def _start(self) -> None:
        ctx = multiprocessing.get_context("spawn")
        conn, child = ctx.Pipe()
        proc = ctx.Process(target=_serve, args=(child,), daemon=True)
        proc.start()
        child.close()
        self.proc, self.conn = proc, conn

    def solve(self, text: str, free: list[str]) -> tuple[str, object]:
        if self.proc is None or not self.proc.is_alive():
            self._start()
        assert self.conn is not None and self.proc is not None
        self.conn.send((text, free, PROPERTY_BUDGET))
        if not self.conn.poll(HARD_LIMIT + 5.0):  # + start-up of a fresh worker
            self.stop(kill=True)
            return "killed", None
        return self.conn.recv()

    def stop(self, kill: bool = False) -> None:
        if self.proc is None:
            return
        if kill or not self.conn:
            self.proc.kill()
        else:
            try:
                self.conn.send(None)
            except OSError:
                pass
        self.proc.join(5)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join()
        self.proc = None
        self.conn = None


ENGINE = _Engine()
atexit.register(ENGINE.stop)


def solve(text: str, free: list[str]) -> QeResult:
    status, value = ENGINE.solve(text, free)
    if status in ("budget", "killed"):
        event(f"rejected: not solved within the property-test time budget ({status})")
        reject()
    assert status == "ok", f"engine error on {text!r}: {value}"
    return QeResult.from_dict(value)  # type: ignore[arg-type]


# ---------------------------------------------------------------------------- membership
def _boundary_points(f, free: list[str], rng: random.Random) -> list[dict[str, Fraction]]:
    """Points on the zero sets of the atoms that are linear in a free variable (rational points)."""
    out = []
    for a in atoms(f):
        q = a.poly
        if not q.variables() <= set(free):
            continue
        for v in free:
            if q.degree(v) == 1:
                cs = q.coefficients(v)
                for _ in range(3):
                    pt = {w: F(rng.randint(-6, 6), rng.choice((1, 2, 3))) for w in free if w != v}
                    c1 = cs[1].evaluate(pt)
                    if c1:
                        pt[v] = -cs.get(0, Poly()).evaluate(pt) / c1
                        out.append(pt)
                break
            if q.degree(v) == 2 and q.variables() == {v}:
                cs = q.coefficients(v)
                a2, a1, a0 = (cs.get(k, Poly()).constant_value() for k in (2, 1, 0))
                d = a1 * a1 - 4 * a2 * a0
                if d >= 0:
                    n, m = d.numerator, d.denominator
                    rn, rm = int(round(n ** 0.5)), int(round(m ** 0.5))
                    if rn * rn == n and rm * rm == m:  # rational roots: points on the curve
                        for s in (1, -1):
                            x = (-a1 + s * F(rn, rm)) / (2 * a2)
                            out.append({w: (x if w == v else F(rng.randint(-3, 3))) for w in free})
    return out


def _check_result(text: str, free: list[str], seed: int) -> None:
    f = parse_formula(text)
    r = solve(text, free)
    assert r.free_variables == free
    quantified = isinstance(f, Quantified)
    rng = random.Random(seed)
    box = {v: (F(-4), F(4)) for v in free}
    pts = random_points(box, 30, seed=seed, extra=_boundary_points(f, free, rng)[:15])
    samples = []
    for cell in r.cells:
        s = sample_of(cell)
        assert set(s) == set(free)
        # every listed cell is true: so is its sample (None: z3 could not decide it, skipped)
        assert decide(f, s) is not False, (text, cell)
        if not any(isinstance(v, Algebraic) for v in s.values()):
            assert cell_contains(cell, s), (text, cell)
            samples.append(s)
    pts += samples
    got = r.contains(pts)
    qf = parse_formula(r.formula) if r.formula is not None and r.formula_status == "exact" else None
    for p, g in zip(pts, got, strict=True):
        want = decide(f, p) if quantified else evaluate_at(f, p)
        if want is None:
            continue
        assert g == want, f"{text!r} at {p}: contains says {g}, direct evaluation {want}"
        if qf is not None:
            assert evaluate_at(qf, p) == want, f"{text!r}: formula {r.formula!r} wrong at {p}"
        inside = [i for i, c in enumerate(r.cells) if cell_contains(c, p)]
        assert len(inside) <= 1, f"{text!r}: {p} in cells {inside}"


@SETTINGS
@given(formulas(quantified=False), st.integers(0, 10**6))
def test_random_quantifier_free_formulas(fv, seed):
    text, free = fv
    _check_result(text, free, seed)


@pytest.mark.slow  # about 10 s on 2 cores
@SETTINGS
@given(formulas(quantified=True), st.integers(0, 10**6))
def test_random_quantified_formulas(fv, seed):
    text, free = fv
    _check_result(text, free, seed)


# ---------------------------------------------------------------------------- parser round trip
@st.composite
def texts(draw) -> str:
    names = ["x", "y", "z"]
    kind = draw(st.sampled_from(["plain", "implies", "iff", "exists", "forall", "chain", "decimal"]))
    a = draw(matrices(names, 2))
    if kind == "plain":
        return a
    b = draw(matrices(names, 1))
    if kind == "implies":
        return f"({a}) implies ({b})"
    if kind == "iff":
        return f"({a}) <-> ({b})"
    if kind == "chain":
        return f"-1/2 < {draw(polynomials(names))} <= 3 and ({b})"
    if kind == "decimal":
        return f"0.25*x^2 - 1.5*y + 1e-1 > 0 or ({b})"
    return f"{kind} z: ({a}) and ({b})"


@SETTINGS
@given(texts(), st.integers(0, 10**6))
def test_parser_round_trip(s, seed):
    f = parse_formula(s)
    t = to_text(f)
    g = parse_formula(t)
    assert to_text(g) == t  # printing is a fixed point
    assert free_variables(g) == free_variables(f)
    rng = random.Random(seed)
    names = sorted(free_variables(f))
    if isinstance(f, Quantified) or isinstance(g, Quantified):
        for _ in range(2):
            pt = {v: F(rng.randint(-5, 5), rng.choice((1, 2, 3))) for v in names}
            a, b = decide(f, pt), decide(g, pt)
            if a is not None and b is not None:
                assert a == b, (s, t, pt)
        return
    for _ in range(25):
        pt = {v: F(rng.randint(-8, 8), rng.choice((1, 2, 3, 7))) for v in names}
        assert evaluate_at(f, pt) == evaluate_at(g, pt), (s, t, pt)


# ---------------------------------------------------------------------------- algebraic layer
def _sturm_sequence(c: list[Fraction]) -> list[list[Fraction]]:
    """Sturm sequence of a polynomial given by coefficients, highest degree first (exact)."""

    def trim(p):
        while p and p[0] == 0:
            p = p[1:]
        return p

    def rem(a, b):
        a = list(a)
        while len(a) >= len(b) and a:
            q = a[0] / b[0]
            for i in range(len(b)):
                a[i] -= q * b[i]
            a = trim(a[1:]) if a[0] == 0 else trim(a)
        return a

    n = len(c) - 1
    seq = [trim(list(c)), trim([c[i] * (n - i) for i in range(n)])]
    while seq[-1] and len(seq[-1]) > 1:
        r = rem(seq[-2], seq[-1])
        if not r:
            break
        seq.append([-x for x in r])
    return seq


def _horner(p: list[Fraction], x: Fraction) -> Fraction:
    v = Fraction(0)
    for a in p:
        v = v * x + a
    return v


def _variations(vals: list) -> int:
    s = [v for v in vals if v != 0]
    return sum(1 for a, b in pairwise(s) if (a > 0) != (b > 0))


def sturm_count(c: list[Fraction], lo: Fraction | None, hi: Fraction | None) -> int:
    """Distinct real roots in (lo, hi] (None: infinite ends) of a polynomial, by Sturm's theorem."""
    seq = _sturm_sequence(c)

    def at(x):
        if x is None:
            return None
        return _variations([_horner(p, x) for p in seq])

    def at_inf(sign):
        return _variations([p[0] * (sign ** (len(p) - 1)) for p in seq if p])

    vlo = at_inf(-1) if lo is None else at(lo)
    vhi = at_inf(1) if hi is None else at(hi)
    return vlo - vhi


@SETTINGS
@given(st.lists(st.integers(-12, 12), min_size=2, max_size=7), st.integers(0, 10**6))
def test_real_roots_of_irreducible_factors(coeffs, seed):
    h = fmpz_poly(coeffs)
    assume(h.degree() >= 1)
    _, facs = h.factor()
    rng = random.Random(seed)
    for g, _ in facs:
        if g.degree() < 1:
            continue
        c = [Fraction(int(a)) for a in reversed(g.coeffs())]  # highest degree first
        roots = real_roots(g)
        assert len(roots) == sturm_count(c, None, None), (str(g), roots)
        prev_hi = None
        for k, r in enumerate(roots):
            if isinstance(r, Fraction):
                assert _horner(c, r) == 0
                lo = hi = r
            else:
                assert isinstance(r, RealAlgebraic) and r.index == k + 1
                lo, hi = r.lo, r.hi
                assert lo < hi
                assert sturm_count(c, lo, hi) == 1, (str(g), lo, hi)
                r.refine(5)
                assert sturm_count(c, r.lo, r.hi) == 1
                assert lo <= r.lo < r.hi <= hi
            if prev_hi is not None:
                assert prev_hi < lo
            prev_hi = hi
        # numpy sees the same number of real roots (square-free, small coefficients: well separated)
        z = np.roots([float(x) for x in c])
        approx = sorted(float(x.real) for x in z if abs(x.imag) < 1e-7)
        if all(abs(a - b) > 1e-4 for a, b in pairwise(approx)) and not any(
                1e-9 < abs(x.imag) < 1e-5 for x in z):
            assert len(approx) == len(roots), (str(g), approx, roots)
            for a, r in zip(approx, roots, strict=True):
                assert abs(a - float(r)) < 1e-6 * (1 + abs(a)), (str(g), a, r)
        # the number of sign changes on a rational grid never exceeds the number of roots
        grid = sorted({Fraction(rng.randint(-400, 400), rng.choice((1, 3, 8, 25))) for _ in range(60)})
        vals = [_horner(c, x) for x in grid]
        changes = sum(1 for a, b in pairwise(vals) if a * b < 0)
        assert changes <= len(roots)
        for (x0, x1), (a, b) in zip(pairwise(grid), pairwise(vals), strict=True):
            if a * b < 0:  # some root lies strictly between x0 and x1
                assert any(x0 < r < x1 if isinstance(r, Fraction) else (r.hi > x0 and r.lo < x1)
                           for r in roots), (str(g), x0, x1)


fractions_st = st.builds(Fraction, st.integers(-200, 200), st.integers(1, 40))


@SETTINGS
@given(st.one_of(st.none(), fractions_st), st.one_of(st.none(), fractions_st))
def test_simplest_between(lo, hi):
    assume(lo is None or hi is None or lo < hi)
    q = simplest_between(lo, hi)
    assert isinstance(q, Fraction)
    assert lo is None or lo < q
    assert hi is None or q < hi
    if lo is not None and hi is not None:
        # no fraction of a smaller denominator lies strictly inside
        for d in range(1, q.denominator):
            k = (lo * d).__floor__() + 1
            assert not Fraction(k, d) < hi, (lo, hi, q, Fraction(k, d))
    elif lo is None and hi is None:
        assert q == 0
    else:
        assert q.denominator == 1
