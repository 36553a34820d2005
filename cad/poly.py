"""Sparse multivariate polynomials over Q with named variables: the exchange type of every layer.

The formula language, the Bézier layer and the service exchange polynomials as
:class:`Poly`; the CAD itself converts them once to python-flint (see
:mod:`cad.flintbridge`).

>>> x, y = Poly.var("x"), Poly.var("y")
>>> str((x + y) ** 2 - 2 * x * y)
'x^2 + y^2'
"""

from __future__ import annotations

from fractions import Fraction
from typing import Iterator, Mapping, Union

from .rationals import fraction_text

Monomial = tuple[tuple[str, int], ...]
Number = Union[int, Fraction]


def _mono_mul(a: Monomial, b: Monomial) -> Monomial:
    if not a:
        return b
    if not b:
        return a
    d = dict(a)
    for v, e in b:
        d[v] = d.get(v, 0) + e
    return tuple(sorted(d.items()))


def _mono_key(m: Monomial) -> tuple:
    # total degree first, then lexicographic on (variable, exponent) with larger exponent first
    return (-sum(e for _, e in m), tuple((v, -e) for v, e in m))


class Poly:
    """An immutable polynomial with rational coefficients in named variables."""

    __slots__ = ("terms", "_hash")

    def __init__(self, terms: Mapping[Monomial, Number] | None = None):
        clean: dict[Monomial, Fraction] = {}
        if terms:
            for m, c in terms.items():
                c = Fraction(c)
                if c:
                    clean[m] = c
        self.terms: dict[Monomial, Fraction] = clean
        self._hash: int | None = None

    # -- constructors -------------------------------------------------------
    @staticmethod
    def const(c: Number) -> Poly:
        """The constant polynomial c."""
        return Poly({(): Fraction(c)})

    @staticmethod
    def var(name: str) -> Poly:
        """The polynomial consisting of the variable ``name``."""
        return Poly({((name, 1),): Fraction(1)})

    # -- queries ------------------------------------------------------------
    def is_zero(self) -> bool:
        return not self.terms

    def is_constant(self) -> bool:
        return all(not m for m in self.terms)

    def constant_value(self) -> Fraction:
        """The value of a constant polynomial (raises ValueError otherwise)."""
        if not self.is_constant():
            raise ValueError(f"{self} is not constant")
        return self.terms.get((), Fraction(0))

    def variables(self) -> set[str]:
        return {v for m in self.terms for v, _ in m}

    def degree(self, var: str | None = None) -> int:
        """Total degree, or the degree in ``var``; -1 for the zero polynomial."""
        if not self.terms:
            return -1
        if var is None:
            return max(sum(e for _, e in m) for m in self.terms)
        return max(dict(m).get(var, 0) for m in self.terms)

    def coefficients(self, var: str) -> dict[int, Poly]:
        """Coefficients of self as a polynomial in ``var``: {k: coefficient of var^k}."""
        out: dict[int, dict[Monomial, Fraction]] = {}
        for m, c in self.terms.items():
            d = dict(m)
            k = d.pop(var, 0)
            out.setdefault(k, {})[tuple(sorted(d.items()))] = c
        return {k: Poly(t) for k, t in out.items()}

    def __iter__(self) -> Iterator[tuple[Monomial, Fraction]]:
        return iter(self.terms.items())

    # -- arithmetic ---------------------------------------------------------
    @staticmethod
    def _coerce(other: object) -> Poly:
        if isinstance(other, Poly):
            return other
        if isinstance(other, (int, Fraction)):
            return Poly.const(other)
        return NotImplemented

    def __add__(self, other: object) -> Poly:
        o = self._coerce(other)
        if o is NotImplemented:
            return NotImplemented
        t = dict(self.terms)
        for m, c in o.terms.items():
            t[m] = t.get(m, Fraction(0)) + c
        return Poly(t)

    __radd__ = __add__

    def __neg__(self) -> Poly:
        return Poly({m: -c for m, c in self.terms.items()})

    def __sub__(self, other: object) -> Poly:
        o = self._coerce(other)
        if o is NotImplemented:
            return NotImplemented
        return self + (-o)

    def __rsub__(self, other: object) -> Poly:
        o = self._coerce(other)
        if o is NotImplemented:
            return NotImplemented
        return o - self

    def __mul__(self, other: object) -> Poly:
        o = self._coerce(other)
        if o is NotImplemented:
            return NotImplemented
        t: dict[Monomial, Fraction] = {}
        for m1, c1 in self.terms.items():
            for m2, c2 in o.terms.items():
                m = _mono_mul(m1, m2)
                t[m] = t.get(m, Fraction(0)) + c1 * c2
        return Poly(t)

    __rmul__ = __mul__

    def __truediv__(self, other: object) -> Poly:
        o = self._coerce(other)
        if o is NotImplemented:
            return NotImplemented
        c = o.constant_value() if o.is_constant() else None
        if c is None or c == 0:
            raise ZeroDivisionError("division by a non-constant or zero polynomial")
        return Poly({m: v / c for m, v in self.terms.items()})

    def __pow__(self, n: int) -> Poly:
        if not isinstance(n, int) or n < 0:
            raise ValueError("exponent must be a non-negative integer")
        if len(self.terms) == 1:  # a monomial: no products to expand
            ((m, c),) = self.terms.items()
            return Poly({tuple((v, e * n) for v, e in m): c**n}) if n else Poly.const(1)
        result: Poly | None = None
        base = self
        while n:
            if n & 1:
                result = base if result is None else result * base
            n >>= 1
            if n:  # squaring once more than needed would cost more than all the rest
                base = base * base
        return result if result is not None else Poly.const(1)

    def __eq__(self, other: object) -> bool:
        o = self._coerce(other)
        if o is NotImplemented:
            return NotImplemented
        return self.terms == o.terms

    def __hash__(self) -> int:
        if self._hash is None:
            self._hash = hash(frozenset(self.terms.items()))
        return self._hash

    # -- evaluation ---------------------------------------------------------
    def evaluate(self, values: Mapping[str, Number]) -> Fraction:
        """Exact value at a rational point (every variable must be given)."""
        total = Fraction(0)
        for m, c in self.terms.items():
            t = c
            for v, e in m:
                t *= Fraction(values[v]) ** e
            total += t
        return total

    def substitute(self, values: Mapping[str, Poly | Number]) -> Poly:
        """Replace the given variables by polynomials or numbers."""
        result = Poly()
        cache: dict[tuple[str, int], Poly] = {}
        for m, c in self.terms.items():
            t = Poly.const(c)
            rest: list[tuple[str, int]] = []
            for v, e in m:
                if v in values:
                    key = (v, e)
                    if key not in cache:
                        cache[key] = Poly._coerce(values[v]) ** e
                    t = t * cache[key]
                else:
                    rest.append((v, e))
            if rest:
                t = t * Poly({tuple(rest): 1})
            result = result + t
        return result

    def diff(self, var: str) -> Poly:
        """Partial derivative with respect to ``var``."""
        t: dict[Monomial, Fraction] = {}
        for m, c in self.terms.items():
            d = dict(m)
            e = d.get(var, 0)
            if e:
                if e == 1:
                    del d[var]
                else:
                    d[var] = e - 1
                mm = tuple(sorted(d.items()))
                t[mm] = t.get(mm, Fraction(0)) + c * e
        return Poly(t)

    # -- normal forms -------------------------------------------------------
    def primitive_integer(self) -> tuple[Fraction, Poly]:
        """(c, p) with self = c*p, p with coprime integer coefficients and positive leading term."""
        from math import gcd

        if not self.terms:
            return Fraction(0), self
        den = 1
        for c in self.terms.values():
            den = den * c.denominator // gcd(den, c.denominator)
        nums = [int(c * den) for c in self.terms.values()]
        g = 0
        for n in nums:
            g = gcd(g, n)
        lead = self.terms[self.sorted_monomials()[0]]
        if lead < 0:
            g = -g
        scale = Fraction(g, den)
        return scale, Poly({m: c / scale for m, c in self.terms.items()})

    def sorted_monomials(self) -> list[Monomial]:
        return sorted(self.terms, key=_mono_key)

    # -- printing -----------------------------------------------------------
    def __str__(self) -> str:
        if not self.terms:
            return "0"
        parts: list[str] = []
        for i, m in enumerate(self.sorted_monomials()):
            c = self.terms[m]
            sign = "-" if c < 0 else "+"
            a = -c if c < 0 else c
            mono = "*".join(v if e == 1 else f"{v}^{e}" for v, e in m)
            if not mono:
                body = fraction_text(a)
            elif a == 1:
                body = mono
            else:
                body = f"{fraction_text(a)}*{mono}"
            if i == 0:
                parts.append(("-" if sign == "-" else "") + body)
            else:
                parts.append(f" {sign} {body}")
        return "".join(parts)

    def __repr__(self) -> str:
        return f"Poly({str(self)!r})"
