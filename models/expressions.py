r"""Signals of a flat model as exact rational functions of the flat outputs and their time derivatives.

A resolved signal is a :class:`cad.formula.Expr` ``num/den`` whose variables are

* ``y'k`` for the k-th time derivative of the flat output y (the quote keeps these names
  apart from every identifier of the language), and
* the parameters kept symbolic;

numeric parameter values are substituted, other signals are inlined, ``d(e, k)`` is
differentiated with the quotient rule, and common factors of num and den are cancelled
(python-flint gcd) so that repeated differentiation does not square the denominator.

>>> ctx = SignalContext(
...     {"flat_outputs": ["x", "z"], "parameters": [{"name": "g", "unit": "", "default": "10"}],
...      "signals": {"theta": "d(x, 2)/(d(z, 2) + g)"}}, {"g": Fraction(10)})
>>> e = ctx.parse("d(theta, 1)", "example")
>>> str(e.num), str(e.den)
("-x'2*z'3 + x'3*z'2 + 10*x'3", "z'2^2 + 20*z'2 + 100")
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any, Mapping

from flint import fmpq, fmpq_mpoly, fmpq_mpoly_ctx

from cad.errors import FormulaSyntaxError
from cad.formula import Expr, parse_rational_expression
from cad.poly import Poly

from .errors import InvalidModelError, InvalidProblemError, ModelError
from .registry import DERIVATIVE

__all__ = ["SignalContext", "derivative_name", "split_derivative_name", "time_derivative", "reduce_expr",
           "substitute_expr", "MAX_DERIVATIVE_ORDER"]

MAX_DERIVATIVE_ORDER = 64


def derivative_name(output: str, k: int) -> str:
    """The variable standing for the k-th time derivative of a flat output."""
    return f"{output}'{k}"


def split_derivative_name(name: str) -> tuple[str, int] | None:
    """``(y, k)`` for a derivative variable ``y'k``, else None."""
    head, sep, tail = name.partition("'")
    if not sep or not tail.isdigit():
        return None
    return head, int(tail)


# ---------------------------------------------------------------------------- exact rational functions
def _to_flint(polys: list[Poly]) -> tuple[fmpq_mpoly_ctx | None, list[fmpq_mpoly]]:
    names = sorted(set().union(*(p.variables() for p in polys)))
    if not names:
        return None, []
    # positional names: flint needs nothing of ours but the order
    ctx = fmpq_mpoly_ctx.get(tuple(f"v{i}" for i in range(len(names))), "lex")
    index = {n: i for i, n in enumerate(names)}
    out = []
    for p in polys:
        terms = {}
        for mono, c in p:
            exps = [0] * len(names)
            for v, e in mono:
                exps[index[v]] = e
            terms[tuple(exps)] = fmpq(c.numerator, c.denominator)
        out.append(ctx.from_dict(terms))
    return ctx, out


def _from_flint(q: fmpq_mpoly, names: list[str]) -> Poly:
    terms = {}
    for exps, c in q.to_dict().items():
        mono = tuple((names[i], int(e)) for i, e in enumerate(exps) if e)
        terms[mono] = Fraction(int(c.p), int(c.q))
    return Poly(terms)


def reduce_expr(e: Expr) -> Expr:
    """``num/den`` in lowest terms with a primitive integer denominator, positive at rest when that decides.

    The sign of the denominator matters to the builder, which requires den > 0: it is chosen
    so that den is positive when every flat-output derivative is 0 (``z'' + g`` rather than
    ``-z'' - g``); when den vanishes there, the sign stays as written.
    """
    if e.den.is_zero():
        raise ZeroDivisionError("division by zero")
    if e.den.is_constant():
        return Expr.of(e.num / e.den)
    if e.num.is_zero():
        return Expr.of(Poly())
    names = sorted(e.num.variables() | e.den.variables())
    _, (fn, fd) = _to_flint([e.num, e.den])
    g = fn.gcd(fd)
    num, den = e.num, e.den
    if not g.is_constant():
        num, den = _from_flint(fn / g, names), _from_flint(fd / g, names)
    if den.is_constant():
        return Expr.of(num / den)
    c, _ = den.primitive_integer()
    rest = den.substitute({v: 0 for v in den.variables() if split_derivative_name(v) is not None})
    if not rest.is_zero() and rest.primitive_integer()[0] * c < 0:
        c = -c
    elif rest.is_zero() and c < 0:
        c = -c  # primitive_integer made the leading term positive; keep the written sign instead
    return Expr(num / c, den / c)


def time_derivative_poly(p: Poly) -> Poly:
    """``dp/dt = sum over y'k of dp/d(y'k) * y'(k+1)``; parameters are constant in time."""
    out = Poly()
    for v in sorted(p.variables()):
        parts = split_derivative_name(v)
        if parts is not None:
            out = out + p.diff(v) * Poly.var(derivative_name(parts[0], parts[1] + 1))
    return out


def time_derivative(e: Expr, order: int = 1) -> Expr:
    """The order-th time derivative of ``num/den`` (quotient rule, reduced after each step)."""
    for _ in range(order):
        if e.den.is_constant():
            e = Expr.of(time_derivative_poly(e.num) / e.den)
        else:
            dn, dd = time_derivative_poly(e.num), time_derivative_poly(e.den)
            e = reduce_expr(Expr(dn * e.den - e.num * dd, e.den * e.den))
    return e


def substitute_expr(e: Expr, name: str, value: Expr) -> Expr:
    """``e`` with the variable ``name`` replaced by the rational function ``value = A/B`` (homogenised in B)."""
    a, b = value.num, value.den

    def homogenised(p: Poly) -> tuple[Poly, int]:
        coeffs = p.coefficients(name) if not p.is_zero() else {0: Poly()}
        n = max(coeffs)
        total = Poly()
        for k, c in coeffs.items():
            total = total + c * a ** k * b ** (n - k)
        return total, n

    num, n = homogenised(e.num)
    den, m = homogenised(e.den)
    # num(A/B)/den(A/B) = num_h B^m / (den_h B^n)
    if m >= n:
        num = num * b ** (m - n)
    else:
        den = den * b ** (n - m)
    return reduce_expr(Expr(num, den))


# ---------------------------------------------------------------------------- signals of a model
class SignalContext:
    """Resolves expressions over one model, with numeric values for some parameters and the others symbolic."""

    def __init__(self, model: Mapping[str, Any], values: Mapping[str, Fraction],
                 symbolic: frozenset[str] | set[str] = frozenset()):
        self.outputs: list[str] = list(model["flat_outputs"])
        self.signals: dict[str, str] = dict(model.get("signals", {}))
        self.values = dict(values)
        self.symbolic = frozenset(symbolic)
        self._cache: dict[str, Expr] = {}

    def signal(self, name: str, stack: tuple[str, ...] = ()) -> Expr:
        """The resolved expression of a model signal."""
        if name in stack:
            cycle = " -> ".join(stack + (name,))
            raise InvalidModelError(f"the signals refer to each other in a cycle: {cycle}",
                                    f"model.signals.{name}", self.signals[name])
        if name not in self._cache:
            self._cache[name] = self._parse(self.signals[name], f"model.signals.{name}", InvalidModelError,
                                            stack + (name,))
        return self._cache[name]

    def parse(self, text: str, field: str, error: type[ModelError] = InvalidProblemError) -> Expr:
        """The resolved expression of ``text`` (signal names, flat outputs, parameters and ``d(e, k)``)."""
        if not isinstance(text, str):
            raise error("an expression must be a string", field, text)
        return self._parse(text, field, error, ())

    def _parse(self, text: str, field: str, error: type[ModelError], stack: tuple[str, ...]) -> Expr:
        def call(fname: str, args: list[Expr], pos: int) -> Expr:
            if fname != DERIVATIVE:
                raise FormulaSyntaxError(f"unknown function {fname!r}", text, pos, f"{DERIVATIVE}(expression, order)")
            if len(args) not in (1, 2):
                raise FormulaSyntaxError(f"{DERIVATIVE}() takes an expression and an order", text, pos,
                                         f"{DERIVATIVE}(expression, order)")
            k = 1
            if len(args) == 2:
                order = self._resolve(args[1], field, error, stack)
                if not (order.num.is_constant() and order.den.is_constant()):
                    raise FormulaSyntaxError("the derivative order must be a number (not a symbolic parameter)",
                                             text, pos, "a non-negative integer order")
                q = order.num.constant_value()
                if q.denominator != 1 or q < 0 or q > MAX_DERIVATIVE_ORDER:
                    raise FormulaSyntaxError(f"the derivative order {q} is not an integer in 0..{MAX_DERIVATIVE_ORDER}",
                                             text, pos, "a non-negative integer order")
                k = int(q)
            return time_derivative(self._resolve(args[0], field, error, stack), k)

        try:
            raw = parse_rational_expression(text, call=call)
        except FormulaSyntaxError as err:
            raise error(f"{err}", field, text, err.position) from None
        except ZeroDivisionError:
            raise error("the expression divides by zero", field, text) from None
        return self._resolve(raw, field, error, stack)

    def _resolve(self, e: Expr, field: str, error: type[ModelError], stack: tuple[str, ...]) -> Expr:
        names = sorted(e.num.variables() | e.den.variables())
        direct: dict[str, Poly | Fraction] = {}
        inlined: list[str] = []
        for v in names:
            if split_derivative_name(v) is not None or v in self.symbolic:
                continue
            if v in self.outputs:
                direct[v] = Poly.var(derivative_name(v, 0))
            elif v in self.values:
                direct[v] = self.values[v]
            elif v in self.signals:
                inlined.append(v)
            else:
                raise error(f"unknown name {v!r}: not a flat output, parameter or signal of the model", field, v)
        try:
            if direct:
                e = Expr(e.num.substitute(direct), e.den.substitute(direct))
            for v in inlined:
                e = substitute_expr(e, v, self.signal(v, stack))
            return reduce_expr(e)
        except ZeroDivisionError:
            raise error("the expression divides by zero", field) from None

    @staticmethod
    def outputs_of(e: Expr) -> dict[str, int]:
        """``{y: highest derivative order of y}`` over the flat outputs occurring in e."""
        out: dict[str, int] = {}
        for v in e.num.variables() | e.den.variables():
            parts = split_derivative_name(v)
            if parts is not None:
                out[parts[0]] = max(out.get(parts[0], 0), parts[1])
        return out
