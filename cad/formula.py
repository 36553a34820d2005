"""The formula language shared by every layer: AST, parser and printer.

Grammar (precedence low to high)::

    formula  := ('exists' | 'forall') names ':' formula | iff
    iff      := or (('implies' | '->' | 'iff' | '<->') or)*     (implies is right-associative)
    or       := and (('or' | '|') and)*
    and      := not (('and' | '&') not)*
    not      := ('not' | '!') not | atom
    atom     := 'true' | 'false' | '(' formula ')' | expr (relop expr)+
    expr     := ['+'|'-'] term (('+'|'-') term)*,  term := factor (('*'|'/') factor)*
    factor   := primary (('^'|'**') exponent)?, primary := number | name | '(' expr ')'

Numbers are exact (``0.1`` is 1/10). Division is by constants only, unless a caller
asks for rational expressions (:func:`parse_rational_expression`).

Parsing expands products and powers exactly, so a short text can ask for unbounded work
(``1e999999999``, ``((9^99)^99)^99``). Given :class:`ParseLimits` (as an argument, or for a
whole context with :func:`parse_limits`), the parser estimates the size of every number,
product and power before computing it and raises :class:`~cad.errors.ParseLimitError`
instead; without limits (the engine's own texts) nothing is bounded.

>>> f = parse_formula("forall x: x^2 + b*x + c > 0")
>>> to_text(f)
'forall x: b*x + x^2 + c > 0'
"""

from __future__ import annotations

import math
import re
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from fractions import Fraction
from typing import Callable, Iterator, Sequence, TypeVar, Union

from .errors import FormulaSyntaxError, ParseLimitError
from .poly import Monomial, Poly

_T = TypeVar("_T")

RELOPS = ("<", "<=", ">", ">=", "=", "!=")
NEGATED = {"<": ">=", "<=": ">", ">": "<=", ">=": "<", "=": "!=", "!=": "="}
FLIPPED = {"<": ">", "<=": ">=", ">": "<", ">=": "<=", "=": "=", "!=": "!="}
KEYWORDS = {"and", "or", "not", "implies", "iff", "exists", "forall", "true", "false"}


# ---------------------------------------------------------------------------- AST
@dataclass(frozen=True)
class Rel:
    """The atom ``poly op 0``."""

    poly: Poly
    op: str

    def holds(self, value: Fraction | int) -> bool:
        """Whether ``value op 0`` (value is the polynomial's value or its sign)."""
        return sign_satisfies(value, self.op)


@dataclass(frozen=True)
class Const:
    value: bool


@dataclass(frozen=True)
class Not:
    arg: Formula


@dataclass(frozen=True)
class And:
    args: tuple[Formula, ...]


@dataclass(frozen=True)
class Or:
    args: tuple[Formula, ...]


@dataclass(frozen=True)
class Implies:
    lhs: Formula
    rhs: Formula


@dataclass(frozen=True)
class Iff:
    lhs: Formula
    rhs: Formula


@dataclass(frozen=True)
class Quantified:
    kind: str  # 'exists' or 'forall'
    variables: tuple[str, ...]
    body: Formula


Formula = Union[Rel, Const, Not, And, Or, Implies, Iff, Quantified]
TRUE = Const(True)
FALSE = Const(False)


def sign_satisfies(value: Fraction | int, op: str) -> bool:
    """Whether ``value op 0``."""
    if op == "<":
        return value < 0
    if op == "<=":
        return value <= 0
    if op == ">":
        return value > 0
    if op == ">=":
        return value >= 0
    if op == "=":
        return value == 0
    if op == "!=":
        return value != 0
    raise ValueError(f"unknown relation {op!r}")


def conj(args: Sequence[Formula]) -> Formula:
    """Conjunction with the trivial cases folded."""
    flat: list[Formula] = []
    for a in args:
        if isinstance(a, And):
            flat.extend(a.args)
        elif a == TRUE:
            continue
        elif a == FALSE:
            return FALSE
        else:
            flat.append(a)
    if not flat:
        return TRUE
    return flat[0] if len(flat) == 1 else And(tuple(flat))


def disj(args: Sequence[Formula]) -> Formula:
    """Disjunction with the trivial cases folded."""
    flat: list[Formula] = []
    for a in args:
        if isinstance(a, Or):
            flat.extend(a.args)
        elif a == FALSE:
            continue
        elif a == TRUE:
            return TRUE
        else:
            flat.append(a)
    if not flat:
        return FALSE
    return flat[0] if len(flat) == 1 else Or(tuple(flat))


def free_variables(f: Formula) -> set[str]:
    """Variables occurring free in f."""
    if isinstance(f, Rel):
        return f.poly.variables()
    if isinstance(f, Const):
        return set()
    if isinstance(f, Not):
        return free_variables(f.arg)
    if isinstance(f, (And, Or)):
        out: set[str] = set()
        for a in f.args:
            out |= free_variables(a)
        return out
    if isinstance(f, (Implies, Iff)):
        return free_variables(f.lhs) | free_variables(f.rhs)
    if isinstance(f, Quantified):
        return free_variables(f.body) - set(f.variables)
    raise TypeError(f)


def atoms(f: Formula) -> list[Rel]:
    """All relations of f, in order of appearance."""
    if isinstance(f, Rel):
        return [f]
    if isinstance(f, Const):
        return []
    if isinstance(f, Not):
        return atoms(f.arg)
    if isinstance(f, (And, Or)):
        return [r for a in f.args for r in atoms(a)]
    if isinstance(f, (Implies, Iff)):
        return atoms(f.lhs) + atoms(f.rhs)
    if isinstance(f, Quantified):
        return atoms(f.body)
    raise TypeError(f)


def evaluate(f: Formula, sign_of: Callable[[Poly], int | Fraction]) -> bool:
    """Truth of a quantifier-free f, given the sign (or value) of each polynomial."""
    if isinstance(f, Rel):
        return sign_satisfies(sign_of(f.poly), f.op)
    if isinstance(f, Const):
        return f.value
    if isinstance(f, Not):
        return not evaluate(f.arg, sign_of)
    if isinstance(f, And):
        return all(evaluate(a, sign_of) for a in f.args)
    if isinstance(f, Or):
        return any(evaluate(a, sign_of) for a in f.args)
    if isinstance(f, Implies):
        return (not evaluate(f.lhs, sign_of)) or evaluate(f.rhs, sign_of)
    if isinstance(f, Iff):
        return evaluate(f.lhs, sign_of) == evaluate(f.rhs, sign_of)
    raise ValueError("evaluate needs a quantifier-free formula")


def evaluate_at(f: Formula, point: dict[str, Fraction]) -> bool:
    """Exact truth of a quantifier-free f at a rational point."""
    return evaluate(f, lambda p: p.evaluate(point))


# ---------------------------------------------------------------------------- printing
def to_text(f: Formula) -> str:
    """Formula in the input language (parseable back by :func:`parse_formula`)."""
    return _text(f, 0)


def _text(f: Formula, ctx: int) -> str:
    # ctx: 0 top, 1 inside implies/iff, 2 inside or, 3 inside and, 4 inside not
    if isinstance(f, Rel):
        return f"{f.poly} {f.op} 0"
    if isinstance(f, Const):
        return "true" if f.value else "false"
    if isinstance(f, Not):
        return "not " + _text(f.arg, 4)
    if isinstance(f, And):
        s = " and ".join(_text(a, 3) for a in f.args)
        return f"({s})" if ctx > 3 else s
    if isinstance(f, Or):
        s = " or ".join(_text(a, 2) for a in f.args)
        return f"({s})" if ctx > 2 else s
    if isinstance(f, Implies):
        s = f"{_text(f.lhs, 2)} implies {_text(f.rhs, 1)}"
        return f"({s})" if ctx > 1 else s
    if isinstance(f, Iff):
        s = f"{_text(f.lhs, 2)} iff {_text(f.rhs, 2)}"
        return f"({s})" if ctx > 1 else s
    if isinstance(f, Quantified):
        s = f"{f.kind} {', '.join(f.variables)}: {_text(f.body, 0)}"
        return f"({s})" if ctx > 0 else s
    raise TypeError(f)


# ---------------------------------------------------------------------------- lexer
_TOKEN = re.compile(
    r"""\s*(?:
      (?P<num>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)
    | (?P<name>[A-Za-z_][A-Za-z0-9_]*)
    | (?P<op><->|->|<=|>=|==|!=|\*\*|[-+*/^()<>=!&|:,])
    )""",
    re.VERBOSE,
)


@dataclass(frozen=True)
class Token:
    kind: str  # 'num', 'name', 'op', 'end'
    text: str
    pos: int


def tokenize(text: str) -> list[Token]:
    """Split formula text into tokens; raise FormulaSyntaxError on an unknown character."""
    out: list[Token] = []
    i = 0
    n = len(text)
    while True:
        while i < n and text[i].isspace():
            i += 1
        if i >= n:
            break
        m = _TOKEN.match(text, i)
        if not m or m.end() == i:
            raise FormulaSyntaxError(f"unexpected character {text[i]!r}", text, i,
                                     "a number, a name, an operator or a parenthesis")
        kind = m.lastgroup or "op"
        start = m.start(kind)
        out.append(Token(kind, m.group(kind), start))
        i = m.end()
    out.append(Token("end", "", n))
    return out


# ---------------------------------------------------------------------------- limits
@dataclass(frozen=True)
class ParseLimits:
    """Bounds on the exact arithmetic one text may ask of the parser, each checked before the work."""

    max_number_digits: int = 4000  # digits of one literal (Python converts at most 4300)
    max_decimal_exponent: int = 1000  # |e| of a literal such as 1e-3
    max_number_bits: int = 10_000  # bits of any number: a literal, a power, a product, a scaled coefficient
    max_nesting_depth: int = 100  # parentheses, signs, not, quantifiers, implications and powers
    max_term_products: int = 100_000  # term-by-term products of all the text's multiplications and powers


_ACTIVE_LIMITS: ContextVar[ParseLimits | None] = ContextVar("flatcad_parse_limits", default=None)


@contextmanager
def parse_limits(limits: ParseLimits | None) -> Iterator[None]:
    """Apply ``limits`` to every parse in this context that is not given limits of its own."""
    token = _ACTIVE_LIMITS.set(limits)
    try:
        yield
    finally:
        _ACTIVE_LIMITS.reset(token)


def _effective(limits: ParseLimits | None) -> ParseLimits | None:
    return limits if limits is not None else _ACTIVE_LIMITS.get()


def _snippet(text: str, start: int = 0, end: int | None = None) -> str:
    piece = text[start:end].strip() if end is not None else text[start:].strip()
    return piece if len(piece) <= 60 else piece[:57] + "..."


_LITERAL = re.compile(r"\s*[-+]?(\d*)(?:\.(\d*))?(?:[eE]([-+]?)(\d+))?\s*\Z")
_LOG2_10 = math.log2(10)


def _check_literal(text: str, limits: ParseLimits, source: str, position: int) -> None:
    """Raise ParseLimitError if the decimal literal ``text`` is too long or too large to convert."""
    m = _LITERAL.match(text)
    if m is None or not (m.group(1) or m.group(2)):
        raise ValueError(f"not a decimal literal: {_snippet(text)!r}")
    whole, frac, esign, edigits = m.group(1), m.group(2) or "", m.group(3), m.group(4)
    shown = _snippet(text)
    digits = len(whole) + len(frac)
    if digits > limits.max_number_digits:
        raise ParseLimitError("max_number_digits", limits.max_number_digits, digits,
                              f"number {shown!r} at position {position} has {digits} digits; the limit is "
                              f"{limits.max_number_digits} (max_number_digits)", shown, position)
    exponent = 0
    if edigits is not None:
        e = edigits.lstrip("0")
        # an exponent too long to be within any limit is not even converted
        value = int(e or "0") if len(e) <= 30 else None
        if value is None or value > limits.max_decimal_exponent:
            raise ParseLimitError("max_decimal_exponent", limits.max_decimal_exponent, value,
                                  f"number {shown!r} at position {position} has a decimal exponent of "
                                  f"{'more than 30 digits' if value is None else esign + str(value)}; the limit "
                                  f"is {limits.max_decimal_exponent} (max_decimal_exponent)", shown, position)
        exponent = -value if esign == "-" else value
    # value = M * 10^scale with M of `significant` digits: bits of its numerator and denominator
    significant = len((whole + frac).lstrip("0"))
    scale = exponent - len(frac)
    bits = math.ceil(max(significant + max(scale, 0), max(-scale, 0)) * _LOG2_10) if significant else 0
    if bits > limits.max_number_bits:
        raise ParseLimitError("max_number_bits", limits.max_number_bits, bits,
                              f"number {shown!r} at position {position} has about {bits} bits; the limit is "
                              f"{limits.max_number_bits} (max_number_bits)", shown, position)


def parse_number(text: str, limits: ParseLimits | None = None, *, source: str | None = None,
                 position: int = 0) -> Fraction:
    """Exact value of a decimal literal such as ``0.25``, ``-1.5e3`` or ``1e-3``, within ``limits``.

    The one reader of decimal literals: the parser reads its number tokens with it, and the
    service its JSON numbers. ``source`` and ``position`` place the literal in a larger text
    for error messages.

    >>> parse_number("1e-3")
    Fraction(1, 1000)
    """
    lim = _effective(limits)
    if lim is not None:
        _check_literal(text, lim, source if source is not None else text, position)
    return Fraction(text)


def _bits(q: Fraction) -> int:
    return max(abs(q.numerator).bit_length(), q.denominator.bit_length())


def _height(p: Poly) -> int:
    """Bits of the largest numerator or denominator among p's coefficients."""
    return max((_bits(c) for c in p.terms.values()), default=0)


def _common_size(p: Poly, cap: int) -> int:
    """Bits of p's coefficients over one common denominator (an upper bound), or more than cap."""
    num = max((abs(c.numerator).bit_length() for c in p.terms.values()), default=0)
    den = 1
    for c in p.terms.values():
        den = den * c.denominator // math.gcd(den, c.denominator)
        # stop at once: the common denominator of many coprime ones grows without bound
        if num + den.bit_length() > cap:
            return cap + 1
    return num + (den.bit_length() if den > 1 else 0)


def _comb_capped(n: int, k: int, cap: int) -> int:
    """comb(n, k), or cap + 1 as soon as it is known to exceed cap."""
    k = min(k, n - k)
    if k < 0:
        return 0
    r = 1
    for i in range(1, k + 1):
        r = r * (n - k + i) // i
        if r > cap:
            return cap + 1
    return r


def _power_terms(p: Poly, j: int, cap: int) -> int:
    """Upper bound (capped at cap + 1) on the number of terms of p^j."""
    t = len(p.terms)
    if j == 0 or t <= 1:
        return 1
    # products of j of the t terms, and monomials of degree <= deg(p)*j in p's variables
    return min(_comb_capped(t + j - 1, j, cap), _comb_capped(len(p.variables()) + p.degree() * j,
                                                            len(p.variables()), cap))


def _power_work(p: Poly, k: int, cap: int) -> int:
    """Term-by-term products of Poly.__pow__(p, k) (binary powering), estimated before computing it."""
    work, res, base, n = 0, 0, 1, k
    while n and work <= cap:
        if n & 1:
            if res:  # the first factor is taken as it is
                work += _power_terms(p, res, cap) * _power_terms(p, base, cap)
            res += base
        n >>= 1
        if n:
            work += _power_terms(p, base, cap) ** 2
            base *= 2
    return work


# ---------------------------------------------------------------------------- parser
_ALIASES = {"&": "and", "|": "or", "!": "not", "->": "implies", "<->": "iff", "==": "="}

CallHandler = Callable[[str, list["Expr"], int], "Expr"]


@dataclass(frozen=True)
class Expr:
    """A parsed arithmetic expression: numerator / denominator."""

    num: Poly
    den: Poly

    @staticmethod
    def of(p: Poly) -> Expr:
        return Expr(p, Poly.const(1))


_ONE = {(): Fraction(1)}


class _Parser:
    def __init__(self, text: str, rational: bool = False, call: CallHandler | None = None,
                 limits: ParseLimits | None = None):
        self.text = text
        self.toks = tokenize(text)
        self.i = 0
        self.rational = rational
        self.call = call
        self.furthest: FormulaSyntaxError | None = None
        self.limits = _effective(limits)
        self.depth = 0
        self.products = 0  # term-by-term products spent so far (max_term_products)

    # -- helpers
    def peek(self) -> Token:
        return self.toks[self.i]

    def norm(self, t: Token) -> str:
        return _ALIASES.get(t.text, t.text) if t.kind in ("op", "name") else t.text

    def at(self, *words: str) -> bool:
        t = self.peek()
        return t.kind in ("op", "name") and self.norm(t) in words

    def take(self) -> Token:
        t = self.toks[self.i]
        self.i += 1
        return t

    def fail(self, message: str, expected: str | None = None, tok: Token | None = None) -> FormulaSyntaxError:
        t = tok or self.peek()
        err = FormulaSyntaxError(message, self.text, t.pos, expected)
        if self.furthest is None or err.position >= self.furthest.position:
            self.furthest = err
        return err

    def expect(self, word: str, what: str | None = None) -> Token:
        if not self.at(word):
            t = self.peek()
            found = "end of input" if t.kind == "end" else repr(t.text)
            raise self.fail(f"unexpected {found}", what or repr(word))
        return self.take()

    # -- limits (each checked before the work it guards)
    def nested(self, fn: Callable[[], _T]) -> _T:
        """fn() one level deeper; deep nesting costs Python recursion, so it is bounded."""
        self.depth += 1
        try:
            if self.limits is not None and self.depth > self.limits.max_nesting_depth:
                t = self.peek()
                near = _snippet(self.text, t.pos, t.pos + 40)
                raise ParseLimitError("max_nesting_depth", self.limits.max_nesting_depth, self.depth,
                                      f"nesting deeper than {self.limits.max_nesting_depth} levels at position "
                                      f"{t.pos} (near {near!r}); the limit is {self.limits.max_nesting_depth} "
                                      "(max_nesting_depth)", near, t.pos)
            return fn()
        finally:
            self.depth -= 1

    def _too_large(self, what: str, bits: float, start: Token) -> ParseLimitError:
        assert self.limits is not None
        piece = _snippet(self.text, start.pos, self.peek().pos)
        cap = self.limits.max_number_bits
        size = math.ceil(bits)
        # estimates that stopped at the cap say so rather than print a made-up size
        amount = f"more than {cap}" if size == cap + 1 else f"about {size}"
        return ParseLimitError("max_number_bits", cap, size,
                               f"{what} {piece!r} at position {start.pos} would need numbers of {amount} bits; "
                               f"the limit is {cap} (max_number_bits)", piece, start.pos)

    def _spend(self, products: int, start: Token) -> None:
        assert self.limits is not None
        self.products += products
        if self.products > self.limits.max_term_products:
            piece = _snippet(self.text, start.pos, self.peek().pos)
            raise ParseLimitError("max_term_products", self.limits.max_term_products, self.products,
                                  f"expanding {piece!r} at position {start.pos} takes more than "
                                  f"{self.limits.max_term_products} term-by-term products; the limit is "
                                  f"{self.limits.max_term_products} (max_term_products)", piece, start.pos)

    def mul(self, a: Poly, b: Poly, start: Token) -> Poly:
        """a*b, once its work and the size of its coefficients are known to be within the limits."""
        # a factor 1 (the denominator of most expressions) is no work
        if b.terms == _ONE:
            return a
        if a.terms == _ONE:
            return b
        if self.limits is not None:
            ta, tb = len(a.terms), len(b.terms)
            cap = self.limits.max_number_bits
            bits = _common_size(a, cap) + _common_size(b, cap) + math.log2(max(1, min(ta, tb)))
            if bits > self.limits.max_number_bits:
                raise self._too_large("product", bits, start)
            self._spend(ta * tb, start)
        return a * b

    def pow(self, p: Poly, k: int, start: Token) -> Poly:
        """p^k, once its work and the size of its coefficients are known to be within the limits."""
        if self.limits is not None and k > 1 and p.terms:
            if p.is_constant():
                q = p.constant_value()
                # |q|^k: k times the bits of q's larger part (0, 1 and -1 stay small)
                bits = k * max(math.log2(abs(q.numerator)), math.log2(q.denominator))
            else:
                bits = k * (_common_size(p, self.limits.max_number_bits) + math.log2(len(p.terms)))
            if bits > self.limits.max_number_bits:
                raise self._too_large("power", bits, start)
            if len(p.terms) > 1:  # a monomial's power is computed directly
                self._spend(_power_work(p, k, self.limits.max_term_products), start)
        return p**k

    def check_size(self, p: Poly, start: Token) -> None:
        """After a (linear-time) sum or quotient: its coefficients are within max_number_bits."""
        if self.limits is not None:
            bits = _height(p)
            if bits > self.limits.max_number_bits:
                raise self._too_large("expression", bits, start)

    def check_scaled(self, p: Poly, start: Token) -> None:
        """A relation is scaled to integer coefficients: the scaled ones are within max_number_bits."""
        if self.limits is not None:
            bits = _common_size(p, self.limits.max_number_bits)
            if bits > self.limits.max_number_bits:
                raise self._too_large("relation", bits, start)

    # -- formulas
    def formula(self) -> Formula:
        if self.at("exists", "forall"):
            kind = self.norm(self.take())
            names = [self.name()]
            while self.at(","):
                self.take()
                names.append(self.name())
            self.expect(":", "':' after the quantified variables")
            body = self.nested(self.formula)
            return Quantified(kind, tuple(names), body)
        return self.iff()

    def name(self) -> str:
        t = self.peek()
        if t.kind != "name" or t.text in KEYWORDS:
            raise self.fail(f"unexpected {t.text!r}" if t.kind != "end" else "unexpected end of input",
                            "a variable name")
        self.take()
        return t.text

    def iff(self) -> Formula:
        lhs = self.disj()
        if self.at("implies"):
            self.take()
            rhs = self.nested(self.iff if not self.at("exists", "forall") else self.formula)
            return Implies(lhs, rhs)
        if self.at("iff"):
            self.take()
            rhs = self.disj() if not self.at("exists", "forall") else self.formula()
            out: Formula = Iff(lhs, rhs)
            while self.at("iff"):
                self.take()
                out = Iff(out, self.disj())
            return out
        return lhs

    def disj(self) -> Formula:
        args = [self.conj()]
        while self.at("or"):
            self.take()
            args.append(self.conj() if not self.at("exists", "forall") else self.formula())
        return args[0] if len(args) == 1 else Or(tuple(args))

    def conj(self) -> Formula:
        args = [self.neg()]
        while self.at("and"):
            self.take()
            args.append(self.neg() if not self.at("exists", "forall") else self.formula())
        return args[0] if len(args) == 1 else And(tuple(args))

    def neg(self) -> Formula:
        if self.at("not"):
            self.take()
            if self.at("exists", "forall"):
                return Not(self.nested(self.formula))
            return Not(self.nested(self.neg))
        return self.atom()

    def atom(self) -> Formula:
        t = self.peek()
        if t.kind == "name" and t.text in ("true", "false"):
            self.take()
            return Const(t.text == "true")
        if self.at("exists", "forall"):
            return self.formula()
        if self.at("("):
            start = self.i
            try:
                return self.relation()
            except FormulaSyntaxError:
                self.i = start
            self.take()
            f = self.nested(self.formula)
            self.expect(")", "')' closing the parenthesis")
            return f
        return self.relation()

    def relation(self) -> Formula:
        start = self.peek()
        first = self.expr()
        if not self.at(*RELOPS):
            t = self.peek()
            found = "end of input" if t.kind == "end" else repr(t.text)
            raise self.fail(f"unexpected {found}", "a relation (<, <=, >, >=, =, !=) or an operator")
        rels: list[Formula] = []
        lhs = first
        while self.at(*RELOPS):
            op = self.norm(self.take())
            rhs = self.expr()
            diff = self.mul(lhs.num, rhs.den, start) - self.mul(rhs.num, lhs.den, start)
            poly = self._poly_of(Expr(diff, self.mul(lhs.den, rhs.den, start)))
            self.check_size(poly, start)
            self.check_scaled(poly, start)
            rels.append(Rel(poly, op))
            lhs = rhs
        return rels[0] if len(rels) == 1 else And(tuple(rels))

    def _poly_of(self, e: Expr) -> Poly:
        # denominators here are constants (rational mode is for expressions only)
        return e.num / e.den

    # -- expressions
    def expr(self) -> Expr:
        start = self.peek()
        if self.at("-", "+"):
            neg = self.take().text == "-"
            e = self.term()
            parts = [Expr(-e.num, e.den) if neg else e]
        else:
            parts = [self.term()]
        while self.at("+", "-"):
            op = self.take().text
            r = self.term()
            parts.append(r if op == "+" else Expr(-r.num, r.den))
        return parts[0] if len(parts) == 1 else self._sum(parts, start)

    def _sum(self, parts: list[Expr], start: Token) -> Expr:
        if all(p.den.is_constant() for p in parts):
            # one pass over all the terms: adding them up pairwise copies the partial sum once per term
            acc: dict[Monomial, Fraction] = {}
            cap = self.limits.max_number_bits if self.limits is not None else None
            for p in parts:
                d = p.den.constant_value()
                for m, c in p.num.terms.items():
                    acc[m] = s = acc.get(m, Fraction(0)) + (c if d == 1 else c / d)
                    # x/p1 + x/p2 + ... grows one coefficient step by step, each step dearer
                    if cap is not None and _bits(s) > cap:
                        raise self._too_large("sum", _bits(s), start)
            e = Expr.of(Poly(acc))
        else:
            e = parts[0]
            for r in parts[1:]:
                e = self._reduce(Expr(self.mul(e.num, r.den, start) + self.mul(r.num, e.den, start),
                                      self.mul(e.den, r.den, start)))
        self.check_size(e.num, start)
        self.check_size(e.den, start)
        return e

    def _reduce(self, e: Expr) -> Expr:
        if e.den.is_constant():
            # dividing every coefficient by 1 is the common case, and not free
            return Expr.of(e.num if e.den.constant_value() == 1 else e.num / e.den)
        return e

    def term(self) -> Expr:
        start = self.peek()
        e = self.unary()
        while self.at("*", "/"):
            optok = self.take()
            r = self.unary()
            if optok.text == "*":
                e = Expr(self.mul(e.num, r.num, start), self.mul(e.den, r.den, start))
            else:
                if r.num.is_zero():
                    raise self.fail("division by zero", "a non-zero divisor", optok)
                if not self.rational and not (r.num.is_constant() and r.den.is_constant()):
                    raise self.fail("division by a non-constant expression", "a constant divisor", optok)
                e = Expr(self.mul(e.num, r.den, start), self.mul(e.den, r.num, start))
            e = self._reduce(e)
            self.check_size(e.num, start)
        return e

    def unary(self) -> Expr:
        if self.at("-", "+"):
            neg = self.take().text == "-"
            e = self.nested(self.unary)
            return Expr(-e.num, e.den) if neg else e
        return self.power()

    def power(self) -> Expr:
        base_tok = self.peek()
        base = self.primary()
        if self.at("^", "**"):
            optok = self.take()
            start = self.peek()
            exp = self.nested(self.unary)
            if not (exp.num.is_constant() and exp.den.is_constant()):
                raise self.fail("exponent must be a constant", "a non-negative integer exponent", start)
            k = exp.num.constant_value() / exp.den.constant_value()
            if k.denominator != 1 or k < 0:
                raise self.fail(f"exponent {k} is not a non-negative integer", "a non-negative integer exponent", start)
            if k > 10_000:
                raise self.fail(f"exponent {k} is too large", "an exponent of at most 10000", optok)
            return Expr(self.pow(base.num, int(k), base_tok), self.pow(base.den, int(k), base_tok))
        return base

    def primary(self) -> Expr:
        t = self.peek()
        if t.kind == "num":
            self.take()
            return Expr.of(Poly.const(parse_number(t.text, self.limits, source=self.text, position=t.pos)))
        if t.kind == "name" and t.text not in KEYWORDS:
            self.take()
            if self.at("(") and self.call is not None:
                self.take()
                args = [self.nested(self.expr)]
                while self.at(","):
                    self.take()
                    args.append(self.nested(self.expr))
                self.expect(")", "')' closing the argument list")
                return self.call(t.text, args, t.pos)
            return Expr.of(Poly.var(t.text))
        if self.at("("):
            self.take()
            e = self.nested(self.expr)
            self.expect(")", "')'")
            return e
        found = "end of input" if t.kind == "end" else repr(t.text)
        raise self.fail(f"unexpected {found}", "a number, a variable or '('")

    def finish(self) -> None:
        if self.peek().kind != "end":
            t = self.peek()
            raise self.fail(f"unexpected {t.text!r}", "end of input or a connective (and, or, implies, iff)")


def _run(p: _Parser, fn: Callable[[], object]) -> object:
    try:
        out = fn()
        p.finish()
        return out
    except FormulaSyntaxError as err:
        # report the error that got furthest into the text: it names the real problem
        if p.furthest is not None and p.furthest.position > err.position:
            raise p.furthest from None
        raise


def parse_formula(text: str, limits: ParseLimits | None = None) -> Formula:
    """Parse a formula of the language (within ``limits``, if given or set by :func:`parse_limits`).

    >>> to_text(parse_formula("0 < x < 1 & !(y = 0.5)"))
    'x > 0 and x - 1 < 0 and not 2*y - 1 = 0'
    """
    if not isinstance(text, str) or not text.strip():
        raise FormulaSyntaxError("empty formula", str(text), 0, "a formula")
    p = _Parser(text, limits=limits)
    f = _run(p, p.formula)
    return normalize_atoms(f)  # type: ignore[arg-type]


def parse_polynomial(text: str, limits: ParseLimits | None = None) -> Poly:
    """Parse a polynomial expression (division by constants only).

    >>> str(parse_polynomial("(x + 1)^2 / 2"))
    '1/2*x^2 + x + 1/2'
    """
    if not isinstance(text, str) or not text.strip():
        raise FormulaSyntaxError("empty expression", str(text), 0, "an expression")
    p = _Parser(text, limits=limits)
    e = _run(p, p.expr)
    assert isinstance(e, Expr)
    return e.num / e.den


def parse_rational_expression(text: str, call: CallHandler | None = None,
                              limits: ParseLimits | None = None) -> Expr:
    """Parse an expression allowing division by polynomials; returns numerator/denominator.

    ``call(name, args, position)`` interprets function calls such as ``d(x, 2)``.
    """
    if not isinstance(text, str) or not text.strip():
        raise FormulaSyntaxError("empty expression", str(text), 0, "an expression")
    p = _Parser(text, rational=True, call=call, limits=limits)
    e = _run(p, p.expr)
    assert isinstance(e, Expr)
    return e


def parse_number_text(text: str, limits: ParseLimits | None = None) -> Fraction:
    """Exact rational from a string like ``-3/7``, ``0.25`` or ``1e-3`` (a constant expression)."""
    p = parse_polynomial(text, limits)
    if not p.is_constant():
        raise FormulaSyntaxError("expected a number", text, 0, "a rational number")
    return p.constant_value()


def map_relations(f: Formula, fn: Callable[[Rel], Formula]) -> Formula:
    """f with every relation r replaced by fn(r) (inside quantifiers too)."""
    if isinstance(f, Rel):
        return fn(f)
    if isinstance(f, Const):
        return f
    if isinstance(f, Not):
        return Not(map_relations(f.arg, fn))
    if isinstance(f, And):
        return And(tuple(map_relations(a, fn) for a in f.args))
    if isinstance(f, Or):
        return Or(tuple(map_relations(a, fn) for a in f.args))
    if isinstance(f, Implies):
        return Implies(map_relations(f.lhs, fn), map_relations(f.rhs, fn))
    if isinstance(f, Iff):
        return Iff(map_relations(f.lhs, fn), map_relations(f.rhs, fn))
    if isinstance(f, Quantified):
        return Quantified(f.kind, f.variables, map_relations(f.body, fn))
    raise TypeError(f)


def _normalized(r: Rel) -> Formula:
    if r.poly.is_constant():
        return Const(sign_satisfies(r.poly.constant_value(), r.op))
    c, p = r.poly.primitive_integer()
    return Rel(p, r.op if c > 0 else FLIPPED[r.op])


def normalize_atoms(f: Formula) -> Formula:
    """Scale every relation to a primitive integer polynomial with positive leading coefficient."""
    return map_relations(f, _normalized)
