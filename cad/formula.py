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

>>> f = parse_formula("forall x: x^2 + b*x + c > 0")
>>> to_text(f)
'forall x: b*x + x^2 + c > 0'
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from fractions import Fraction
from typing import Callable, Sequence, Union

from .errors import FormulaSyntaxError
from .poly import Poly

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


def parse_number(text: str) -> Fraction:
    """Exact value of a decimal literal such as ``0.25`` or ``1e-3``."""
    return Fraction(text)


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


class _Parser:
    def __init__(self, text: str, rational: bool = False, call: CallHandler | None = None):
        self.text = text
        self.toks = tokenize(text)
        self.i = 0
        self.rational = rational
        self.call = call
        self.furthest: FormulaSyntaxError | None = None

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

    # -- formulas
    def formula(self) -> Formula:
        if self.at("exists", "forall"):
            kind = self.norm(self.take())
            names = [self.name()]
            while self.at(","):
                self.take()
                names.append(self.name())
            self.expect(":", "':' after the quantified variables")
            body = self.formula()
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
            rhs = self.iff() if not self.at("exists", "forall") else self.formula()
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
                return Not(self.formula())
            return Not(self.neg())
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
            f = self.formula()
            self.expect(")", "')' closing the parenthesis")
            return f
        return self.relation()

    def relation(self) -> Formula:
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
            rels.append(Rel(self._poly_of(Expr(lhs.num * rhs.den - rhs.num * lhs.den, lhs.den * rhs.den)), op))
            lhs = rhs
        return rels[0] if len(rels) == 1 else And(tuple(rels))

    def _poly_of(self, e: Expr) -> Poly:
        # denominators here are constants (rational mode is for expressions only)
        return e.num / e.den

    # -- expressions
    def expr(self) -> Expr:
        if self.at("-", "+"):
            neg = self.take().text == "-"
            e = self.term()
            if neg:
                e = Expr(-e.num, e.den)
        else:
            e = self.term()
        while self.at("+", "-"):
            op = self.take().text
            r = self.term()
            if op == "+":
                e = Expr(e.num * r.den + r.num * e.den, e.den * r.den)
            else:
                e = Expr(e.num * r.den - r.num * e.den, e.den * r.den)
            e = self._reduce(e)
        return e

    def _reduce(self, e: Expr) -> Expr:
        if e.den.is_constant():
            return Expr.of(e.num / e.den)
        return e

    def term(self) -> Expr:
        e = self.unary()
        while self.at("*", "/"):
            optok = self.take()
            r = self.unary()
            if optok.text == "*":
                e = Expr(e.num * r.num, e.den * r.den)
            else:
                if r.num.is_zero():
                    raise self.fail("division by zero", "a non-zero divisor", optok)
                if not self.rational and not (r.num.is_constant() and r.den.is_constant()):
                    raise self.fail("division by a non-constant expression", "a constant divisor", optok)
                e = Expr(e.num * r.den, e.den * r.num)
            e = self._reduce(e)
        return e

    def unary(self) -> Expr:
        if self.at("-", "+"):
            neg = self.take().text == "-"
            e = self.unary()
            return Expr(-e.num, e.den) if neg else e
        return self.power()

    def power(self) -> Expr:
        base = self.primary()
        if self.at("^", "**"):
            optok = self.take()
            start = self.peek()
            exp = self.unary()
            if not (exp.num.is_constant() and exp.den.is_constant()):
                raise self.fail("exponent must be a constant", "a non-negative integer exponent", start)
            k = exp.num.constant_value() / exp.den.constant_value()
            if k.denominator != 1 or k < 0:
                raise self.fail(f"exponent {k} is not a non-negative integer", "a non-negative integer exponent", start)
            if k > 10_000:
                raise self.fail(f"exponent {k} is too large", "an exponent of at most 10000", optok)
            return Expr(base.num ** int(k), base.den ** int(k))
        return base

    def primary(self) -> Expr:
        t = self.peek()
        if t.kind == "num":
            self.take()
            return Expr.of(Poly.const(parse_number(t.text)))
        if t.kind == "name" and t.text not in KEYWORDS:
            self.take()
            if self.at("(") and self.call is not None:
                self.take()
                args = [self.expr()]
                while self.at(","):
                    self.take()
                    args.append(self.expr())
                self.expect(")", "')' closing the argument list")
                return self.call(t.text, args, t.pos)
            return Expr.of(Poly.var(t.text))
        if self.at("("):
            self.take()
            e = self.expr()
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


def parse_formula(text: str) -> Formula:
    """Parse a formula of the language.

    >>> to_text(parse_formula("0 < x < 1 & !(y = 0.5)"))
    'x > 0 and x - 1 < 0 and not 2*y - 1 = 0'
    """
    if not isinstance(text, str) or not text.strip():
        raise FormulaSyntaxError("empty formula", str(text), 0, "a formula")
    p = _Parser(text)
    f = _run(p, p.formula)
    return normalize_atoms(f)  # type: ignore[arg-type]


def parse_polynomial(text: str) -> Poly:
    """Parse a polynomial expression (division by constants only).

    >>> str(parse_polynomial("(x + 1)^2 / 2"))
    '1/2*x^2 + x + 1/2'
    """
    if not isinstance(text, str) or not text.strip():
        raise FormulaSyntaxError("empty expression", str(text), 0, "an expression")
    p = _Parser(text)
    e = _run(p, p.expr)
    assert isinstance(e, Expr)
    return e.num / e.den


def parse_rational_expression(text: str, call: CallHandler | None = None) -> Expr:
    """Parse an expression allowing division by polynomials; returns numerator/denominator.

    ``call(name, args, position)`` interprets function calls such as ``d(x, 2)``.
    """
    if not isinstance(text, str) or not text.strip():
        raise FormulaSyntaxError("empty expression", str(text), 0, "an expression")
    p = _Parser(text, rational=True, call=call)
    e = _run(p, p.expr)
    assert isinstance(e, Expr)
    return e


def parse_number_text(text: str) -> Fraction:
    """Exact rational from a string like ``-3/7``, ``0.25`` or ``1e-3``."""
    p = parse_polynomial(text)
    if not p.is_constant():
        raise FormulaSyntaxError("expected a number", text, 0, "a rational number")
    return p.constant_value()


def normalize_atoms(f: Formula) -> Formula:
    """Scale every relation to a primitive integer polynomial with positive leading coefficient."""
    if isinstance(f, Rel):
        if f.poly.is_constant():
            return Const(sign_satisfies(f.poly.constant_value(), f.op))
        c, p = f.poly.primitive_integer()
        return Rel(p, f.op if c > 0 else FLIPPED[f.op])
    if isinstance(f, Const):
        return f
    if isinstance(f, Not):
        return Not(normalize_atoms(f.arg))
    if isinstance(f, And):
        return And(tuple(normalize_atoms(a) for a in f.args))
    if isinstance(f, Or):
        return Or(tuple(normalize_atoms(a) for a in f.args))
    if isinstance(f, Implies):
        return Implies(normalize_atoms(f.lhs), normalize_atoms(f.rhs))
    if isinstance(f, Iff):
        return Iff(normalize_atoms(f.lhs), normalize_atoms(f.rhs))
    if isinstance(f, Quantified):
        return Quantified(f.kind, f.variables, normalize_atoms(f.body))
    raise TypeError(f)
