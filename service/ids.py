"""Canonical forms of requests and the ids derived from them.

An id is the sha256 of a canonical JSON document describing everything that changes the
answer (formula, variable order, parameters, answer-shaping options) and nothing that does
not (time or cell budgets, async, whitespace, operator spelling).  The same problem written
differently therefore maps to one id and is computed once.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

from cad.formula import (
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
    conj,
    disj,
    to_text,
)

# Bump when the engine's output for a given canonical request changes shape or meaning, so
# stale cached results are not served.
CANONICAL_VERSION = 1


def canonical_json(doc: Any) -> str:
    return json.dumps(doc, sort_keys=True, separators=(",", ":"), ensure_ascii=True)


def make_id(kind: str, canonical: dict[str, Any]) -> str:
    text = canonical_json({"v": CANONICAL_VERSION, "kind": kind, **canonical})
    return hashlib.sha256(text.encode()).hexdigest()


def normalize(f: Formula) -> Formula:
    """An equivalent formula in a canonical shape.

    ``parse_formula`` already scales each relation to a primitive integer polynomial with a
    positive leading coefficient; on top of that, negations of relations are absorbed
    (over the reals ``not p < 0`` is ``p >= 0``), nested connectives are flattened,
    the arguments of and/or are sorted and deduplicated, and adjacent quantifier blocks of
    one kind are merged with their variables sorted (the order inside a block does not
    change the set described).
    """
    if isinstance(f, (Rel, Const)):
        return f
    if isinstance(f, Not):
        a = normalize(f.arg)
        if isinstance(a, Rel):
            return Rel(a.poly, NEGATED[a.op])
        if isinstance(a, Const):
            return Const(not a.value)
        if isinstance(a, Not):
            return a.arg
        return Not(a)
    if isinstance(f, (And, Or)):
        args = [normalize(a) for a in f.args]
        folded = conj(args) if isinstance(f, And) else disj(args)
        if not isinstance(folded, (And, Or)):
            return folded
        unique = {to_text(a): a for a in folded.args}
        ordered = tuple(unique[k] for k in sorted(unique))
        if len(ordered) == 1:
            return ordered[0]
        return And(ordered) if isinstance(folded, And) else Or(ordered)
    if isinstance(f, Implies):
        return Implies(normalize(f.lhs), normalize(f.rhs))
    if isinstance(f, Iff):
        lhs, rhs = normalize(f.lhs), normalize(f.rhs)
        a, b = sorted((lhs, rhs), key=to_text)
        return Iff(a, b)
    if isinstance(f, Quantified):
        body = normalize(f.body)
        names = list(f.variables)
        while isinstance(body, Quantified) and body.kind == f.kind:
            names.extend(body.variables)
            body = body.body
        return Quantified(f.kind, tuple(sorted(dict.fromkeys(names))), body)
    raise TypeError(f)


def canonical_formula_text(f: Formula) -> str:
    return to_text(normalize(f))
