"""Test-only independent decision procedure: z3's nonlinear real arithmetic.

Given a formula of :mod:`cad.formula` and exact rational values for its free variables,
:func:`decide` substitutes the values and asks z3 whether the resulting sentence holds.
It shares nothing with the CAD engine except the AST: polynomials are rebuilt term by term
as z3 expressions with exact rational constants.

* quantifier-free after substitution: decided exactly with rational arithmetic (no z3 needed);
* one block of one kind (``exists ...`` or ``forall ...``): z3's QF_NRA solver (nlsat) on the
  matrix (``forall`` through the negation);
* anything else (alternations, quantifiers under connectives): z3's ``nlqsat`` tactic on the sentence.

Coordinates may also be real algebraic numbers (:class:`Algebraic`: the k-th real root of an integer
polynomial, as the engine prints sample points ``root(x^2 - 2, 1)``); they enter z3 as existential
variables pinned by their defining polynomial and an exact isolating interval (from sympy), which
determines them uniquely, so the answer stays a decision of the original question.

z3 answers ``unknown`` on time-outs; :func:`decide` then returns ``None`` so callers skip the point
instead of counting it as agreement.
"""

from __future__ import annotations

import random
import re
from dataclasses import dataclass
from fractions import Fraction
from typing import Mapping, Sequence, Union

import sympy
import z3
from flint import fmpz_poly

from cad.algebraic import NumberField, real_roots
from cad.formula import (
    And,
    Const,
    Formula,
    Iff,
    Implies,
    Not,
    Or,
    Quantified,
    Rel,
    evaluate_at,
    parse_number_text,
    parse_polynomial,
)
from cad.poly import Poly

DEFAULT_TIMEOUT_MS = 10_000
_X = sympy.Symbol("x")


# ---------------------------------------------------------------------------- algebraic numbers
@dataclass(frozen=True)
class Algebraic:
    """The ``index``-th (1-based, ascending) real root of the univariate ``poly`` (a Poly in ``x``)."""

    poly: Poly
    index: int

    def sympy_poly(self) -> sympy.Poly:
        return sympy.Poly(poly_to_sympy(self.poly, {"x": _X}), _X)

    def interval(self) -> tuple[Fraction, Fraction]:
        """An exact closed isolating interval of the root (sympy's real root isolation)."""
        sp = self.sympy_poly().sqf_part()
        ivs = sorted((Fraction(int(a.p), int(a.q)), Fraction(int(b.p), int(b.q))) for (a, b), _ in sp.intervals())
        if not 1 <= self.index <= len(ivs):
            raise ValueError(f"{self} does not exist: {len(ivs)} real roots")
        return ivs[self.index - 1]

    def __float__(self) -> float:
        return float(sympy.CRootOf(self.sympy_poly().sqf_part(), self.index - 1).evalf(30))

    def __str__(self) -> str:
        return f"root({self.poly}, {self.index})"


Value = Union[Fraction, Algebraic]
_ROOT_TEXT = re.compile(r"^\s*root\((?P<poly>.*),\s*(?P<index>\d+)\s*\)\s*$")


def parse_value(text: str) -> Value:
    """An exact sample coordinate as printed by the engine: ``-3/7`` or ``root(x^2 - 2, 1)``."""
    m = _ROOT_TEXT.match(text)
    if m:
        return Algebraic(parse_polynomial(m.group("poly")), int(m.group("index")))
    return parse_number_text(text)


def poly_to_sympy(p: Poly, env: Mapping[str, object]) -> sympy.Expr:
    total = sympy.Integer(0)
    for mono, c in p:
        t = sympy.Rational(c.numerator, c.denominator)
        for v, e in mono:
            t = t * env[v] ** e  # type: ignore[operator]
        total = total + t
    return total


def real_roots_exact(p: Poly, var: str) -> list[sympy.Expr]:
    """Distinct real roots (ascending) of a univariate polynomial, as exact sympy numbers."""
    extra = p.variables() - {var}
    if extra:
        raise ValueError(f"{p} is not univariate in {var}")
    if p.is_constant():
        return []
    s = sympy.Symbol(var)
    sp = sympy.Poly(poly_to_sympy(p, {var: s}), s).sqf_part()
    return sorted(sympy.real_roots(sp), key=lambda r: sympy.N(r, 50))


def bound_value(bound: Mapping[str, object], var: str, prefix: Mapping[str, Fraction] | None = None):
    """Exact value (sympy) of a cell bound ``{"poly", "index"}`` (or ``{"max"|"min": [bounds]}``) once earlier
    variables take rational values; None if a root does not exist there."""
    for kind, pick in (("max", max), ("min", min)):
        if kind in bound:
            values = [bound_value(e, var, prefix) for e in bound[kind]]  # type: ignore[attr-defined]
            if any(v is None for v in values):
                return None
            return pick(values, key=lambda r: sympy.N(r, 50))
    p = parse_polynomial(str(bound["poly"]))
    if prefix:
        p = p.substitute({v: x for v, x in prefix.items() if v in p.variables()})
    roots = real_roots_exact(p, var)
    k = int(bound["index"])  # type: ignore[call-overload]
    return roots[k - 1] if 1 <= k <= len(roots) else None


# ---------------------------------------------------------------------------- random points
def _small_rationals(lo: Fraction, hi: Fraction) -> list[Fraction]:
    out = {lo, hi}
    if lo <= 0 <= hi:
        out.add(Fraction(0))
    for d in (1, 2, 3, 4, 5, 8):
        k0 = int((lo * d) // 1)
        for k in range(k0, k0 + int((hi - lo) * d) + 2):
            q = Fraction(k, d)
            if lo <= q <= hi:
                out.add(q)
    return sorted(out)


def random_points(box: Mapping[str, tuple[Fraction, Fraction]], n: int, seed: int = 0,
                  extra: Sequence[Mapping[str, Fraction]] = ()) -> list[dict[str, Fraction]]:
    """``n`` rational points of the box, biased to corners: every corner (up to 2^3), points with
    coordinates 0 and small-denominator rationals, then random rationals; ``extra`` points first."""
    rng = random.Random(seed)
    names = list(box)
    lo = {v: Fraction(box[v][0]) for v in names}
    hi = {v: Fraction(box[v][1]) for v in names}
    pts: list[dict[str, Fraction]] = [dict(p) for p in extra]
    corners: list[dict[str, Fraction]] = [{}]
    for v in names:
        corners = [dict(c, **{v: x}) for c in corners for x in (lo[v], hi[v])]
    pts.extend(corners[:8])
    smalls = {v: _small_rationals(lo[v], hi[v]) for v in names}
    while len(pts) < n:
        r = rng.random()
        p: dict[str, Fraction] = {}
        for v in names:
            u = rng.random()
            if r < 0.4 or u < 0.3:
                p[v] = rng.choice(smalls[v])
            elif u < 0.4 and lo[v] <= 0 <= hi[v]:
                p[v] = Fraction(0)
            else:
                den = rng.choice((7, 16, 97, 1000, 65536))
                p[v] = lo[v] + (hi[v] - lo[v]) * Fraction(rng.randint(0, den), den)
        pts.append(p)
    return pts[: max(n, len(extra))]


def grid_points(names: Sequence[str], n: int, seed: int) -> list[dict[str, Fraction]]:
    """``n`` points with coordinates k/d (|k| <= 9, d <= 4): the all-0, all-1 and all--1 points first."""
    rng = random.Random(seed)
    pts = [{v: Fraction(c) for v in names} for c in (0, 1, -1)]
    while len(pts) < n:
        pts.append({v: Fraction(rng.randint(-9, 9), rng.choice([1, 1, 2, 3, 4])) for v in names})
    return pts


def assert_same_set(f: Formula, results: Sequence[object], pts: Sequence[Mapping[str, Fraction]]) -> None:
    """Every result (a cad.qe.QeResult) says the same at every point, and what z3 says where it decides."""
    memberships = [r.contains(pts) for r in results]  # type: ignore[attr-defined]
    for i, pt in enumerate(pts):
        said = {m[i] for m in memberships}
        assert len(said) == 1, (pt, [m[i] for m in memberships])
        want = decide(f, pt)
        if want is not None:
            assert said == {want}, (pt, said, want)


def _rational(c: Fraction) -> z3.ArithRef:
    c = Fraction(c)
    return z3.RealVal(f"{c.numerator}/{c.denominator}") if c.denominator != 1 else z3.RealVal(str(c.numerator))


def poly_to_z3(p: Poly, env: Mapping[str, object]) -> z3.ArithRef:
    """The polynomial p as a z3 real expression; ``env`` maps names to z3 terms or rationals."""
    total: z3.ArithRef | None = None
    for mono, c in p:
        term: object = _rational(c)
        for v, e in mono:
            val = env[v]
            factor = _rational(val) if isinstance(val, (int, Fraction)) else val
            for _ in range(e):
                term = term * factor  # type: ignore[operator]
        total = term if total is None else total + term  # type: ignore[operator]
    return total if total is not None else z3.RealVal(0)


def _rel(lhs: z3.ArithRef, op: str) -> z3.BoolRef:
    zero = z3.RealVal(0)
    if op == "<":
        return lhs < zero
    if op == "<=":
        return lhs <= zero
    if op == ">":
        return lhs > zero
    if op == ">=":
        return lhs >= zero
    if op == "=":
        return lhs == zero
    if op == "!=":
        return lhs != zero
    raise ValueError(op)


def formula_to_z3(f: Formula, env: Mapping[str, object]) -> z3.BoolRef:
    """The formula as a z3 Boolean term; bound variables become z3 Reals (fresh per binder)."""
    if isinstance(f, Rel):
        return _rel(poly_to_z3(f.poly, env), f.op)
    if isinstance(f, Const):
        return z3.BoolVal(f.value)
    if isinstance(f, Not):
        return z3.Not(formula_to_z3(f.arg, env))
    if isinstance(f, And):
        return z3.And([formula_to_z3(a, env) for a in f.args])
    if isinstance(f, Or):
        return z3.Or([formula_to_z3(a, env) for a in f.args])
    if isinstance(f, Implies):
        return z3.Implies(formula_to_z3(f.lhs, env), formula_to_z3(f.rhs, env))
    if isinstance(f, Iff):
        return formula_to_z3(f.lhs, env) == formula_to_z3(f.rhs, env)
    if isinstance(f, Quantified):
        inner = dict(env)
        zs = []
        for v in f.variables:
            z = z3.Real(f"q_{v}_{id(f)}")
            inner[v] = z
            zs.append(z)
        body = formula_to_z3(f.body, inner)
        return z3.ForAll(zs, body) if f.kind == "forall" else z3.Exists(zs, body)
    raise TypeError(f)


def _has_quantifier(f: Formula) -> bool:
    if isinstance(f, Quantified):
        return True
    if isinstance(f, (Rel, Const)):
        return False
    if isinstance(f, Not):
        return _has_quantifier(f.arg)
    if isinstance(f, (And, Or)):
        return any(_has_quantifier(a) for a in f.args)
    if isinstance(f, (Implies, Iff)):
        return _has_quantifier(f.lhs) or _has_quantifier(f.rhs)
    raise TypeError(f)


def _single_block(f: Formula) -> tuple[str, list[str], Formula] | None:
    """(kind, variables, quantifier-free matrix) if f is one block of one kind of quantifier."""
    if not isinstance(f, Quantified):
        return None
    kind = f.kind
    names: list[str] = []
    body: Formula = f
    while isinstance(body, Quantified) and body.kind == kind:
        names.extend(body.variables)
        body = body.body
    if _has_quantifier(body):
        return None
    return kind, names, body


def _answer(solver: z3.Solver) -> z3.CheckSatResult:
    return solver.check()


def decide(f: Formula, point: Mapping[str, Value | int], timeout_ms: int = DEFAULT_TIMEOUT_MS) -> bool | None:
    """Truth of f at the point (exact values of its free variables); None if z3 cannot tell."""
    values: dict[str, object] = {}
    pins: list[z3.BoolRef] = []
    for v, x in point.items():
        if isinstance(x, Algebraic):
            z = z3.Real(f"alg_{v}")
            a, b = x.interval()
            pins += [poly_to_z3(x.poly, {"x": z}) == 0, z >= _rational(a), z <= _rational(b)]
            values[v] = z
        else:
            values[v] = Fraction(x)
    if not _has_quantifier(f) and not pins:
        return evaluate_at(f, values)  # type: ignore[arg-type]
    block = ("exists", [], f) if not _has_quantifier(f) else _single_block(f)
    if block is not None:
        # the pinned algebraic coordinates are unique, so they may join either kind of block
        kind, names, matrix = block
        env: dict[str, object] = dict(values)
        for v in names:
            env[v] = z3.Real(f"e_{v}")
        m = formula_to_z3(matrix, env)
        s = z3.SolverFor("QF_NRA")
        s.set("timeout", timeout_ms)
        s.add(*pins)
        if kind == "exists":
            s.add(m)
            r = s.check()
            return True if r == z3.sat else False if r == z3.unsat else None
        s.add(z3.Not(m))
        r = s.check()
        return False if r == z3.sat else True if r == z3.unsat else None
    sentence = formula_to_z3(f, values)
    alg = [z for z in values.values() if isinstance(z, z3.ArithRef)]
    if alg:
        sentence = z3.Exists(alg, z3.And(*pins, sentence))
    s = z3.Then("simplify", "nlqsat").solver()
    s.set("timeout", timeout_ms)
    s.add(sentence)
    r = s.check()
    return True if r == z3.sat else False if r == z3.unsat else None


def checked_against_z3(f: Formula, pts: Sequence[Mapping[str, Fraction]], got: Sequence[bool],
                       formula: Formula | None = None) -> int:
    """Assert that each membership in ``got`` (and ``formula``, a quantifier-free answer, if given) is f's
    truth where z3 decides it; the number of points decided."""
    decided = 0
    for pt, inside in zip(pts, got, strict=True):
        want = decide(f, pt)
        if want is None:
            continue
        decided += 1
        assert inside == want, pt
        if formula is not None:
            assert evaluate_at(formula, pt) == want, pt
    return decided


def sample_of(cell: Mapping[str, object]) -> dict[str, Value]:
    """The exact sample point of an output cell."""
    return {e["var"]: parse_value(e["exact"]) for e in cell["sample"]}  # type: ignore[index,union-attr]


def breakpoints(cells: Sequence[Mapping], names: Sequence[str]) -> list[float]:
    """Where the description of the second variable changes along the first (approximately): the
    ends of the first variable's cells, and inside a cell the values where a max (or min) bounding
    the second variable passes from one bound to another (two entries meet, none beyond them)."""
    v, w = names[:2]
    x, y = sympy.symbols(f"{v} {w}")
    out: list[float] = []
    for cell in cells:
        first, second = cell["conditions"][:2]
        ends = [float(sympy.N(bound_value(first[k], v), 30)) if first.get(k) else None for k in ("lower", "upper")]
        out += [e for e in ends if e is not None]
        if first.get("equals"):
            out.append(float(sympy.N(bound_value(first["equals"], v), 30)))
        lo = -float("inf") if ends[0] is None else ends[0]
        hi = float("inf") if ends[1] is None else ends[1]
        for key, kind, pick in (("lower", "max", max), ("upper", "min", min)):
            b = second.get(key)
            if not isinstance(b, Mapping) or kind not in b:
                continue
            lines = [sympy.Poly(poly_to_sympy(parse_polynomial(e["poly"]), {v: x, w: y}), y) for e in b[kind]]
            roots = [-ln.all_coeffs()[1] / ln.all_coeffs()[0] for ln in lines]  # each entry is linear in w
            for i in range(len(roots)):
                for j in range(i + 1, len(roots)):
                    for t in sympy.Poly(sympy.numer(sympy.together(roots[i] - roots[j])), x).real_roots():
                        t = float(sympy.N(t, 30))
                        values = [float(r.subs(x, t)) for r in roots]
                        if lo < t < hi and abs(pick(values) - values[i]) < 1e-9:
                            out.append(t)
    return sorted(set(out))


__all__ = ["Algebraic", "bound_value", "breakpoints", "decide", "formula_to_z3", "parse_value", "poly_to_z3",
           "random_points", "real_roots_exact", "sample_of"]


def random_number_field(rng: random.Random) -> NumberField:
    """Q(theta) for a real root theta of a random irreducible monic integer polynomial of degree 2 to 4."""
    while True:
        d = rng.choice([2, 3, 4])
        h = fmpz_poly([rng.randint(-6, 6) for _ in range(d)] + [1])
        facs = h.factor()[1]
        if len(facs) == 1 and facs[0][1] == 1 and facs[0][0].degree() == d:
            roots = real_roots(h)
            if roots:
                return NumberField(rng.choice(roots))
