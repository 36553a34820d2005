"""From request bodies to :class:`~service.compute.Plan` s: limits, canonical form, id, payload.

Everything here is synchronous and CPU-bound (parsing expands powers), so routes call it
through a thread.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from fractions import Fraction
from typing import Any

from cad.approx import approx_float
from cad.boxes import approximate
from cad.coverings import applies as coverings_apply
from cad.cuts import MAX_CUT_AXES
from cad.formula import Formula, Quantified, atoms, free_variables, parse_formula, parse_number, tokenize
from cad.options import QeOptions, answer_values
from cad.rationals import fraction_text
from service.compute import Plan
from service.errors import limit_error
from service.exact import to_fraction
from service.ids import canonical_formula_text, canonical_json, make_id
from service.settings import Settings

# The engine's options that change the answer, with their defaults: they make up the id (an absent
# one counts as its default); budgets only decide whether an answer arrives and are left out.
ANSWER_OPTIONS = answer_values(QeOptions())


def answer_options(options: Mapping[str, Any]) -> dict[str, Any]:
    """The options of a request that belong in its id, every one of them given (defaults filled in; one
    added after ids were published only when it differs from its default, so that those ids stay)."""
    out = {k: options.get(k, default) for k, default in ANSWER_OPTIONS.items()}
    return {k: v for k, v in out.items() if k not in LATER_OPTIONS or v != ANSWER_OPTIONS[k]}


# answer options added after result ids were published
LATER_OPTIONS = frozenset({"open_coverings", "parameter_position"})


def _bound_variables(f: Formula) -> set[str]:
    out: set[str] = set()
    stack: list[Any] = [f]
    while stack:
        g = stack.pop()
        if isinstance(g, Quantified):
            out |= set(g.variables)
        for attr in ("arg", "lhs", "rhs", "body"):
            if hasattr(g, attr):
                stack.append(getattr(g, attr))
        if hasattr(g, "args"):
            stack.extend(g.args)
    return out


def check_formula_text(text: str, settings: Settings) -> None:
    """Limits that must hold before parsing (the parser expands powers eagerly)."""
    if len(text) > settings.max_formula_length:
        raise limit_error("formula_too_long", "max_formula_length", settings.max_formula_length, len(text),
                          f"formula of {len(text)} characters exceeds the limit of {settings.max_formula_length}")
    toks = tokenize(text)
    limits = settings.parse_limits()
    for prev, tok in zip(toks, toks[1:], strict=False):
        if prev.kind == "op" and prev.text in ("^", "**") and tok.kind == "num":
            value = parse_number(tok.text, limits, source=text, position=tok.pos)
            if value > settings.max_degree:
                raise limit_error("degree_too_high", "max_degree", settings.max_degree, approx_float(value),
                                  f"exponent {tok.text} at position {tok.pos} exceeds the degree limit "
                                  f"of {settings.max_degree}")


def parse_checked(text: str, settings: Settings, extra_names: list[str] | None = None,
                  trusted: bool = False) -> Formula:
    """Parse with every size limit applied; errors carry positions in ``text``.

    ``trusted`` text was built by the service itself (trajectory builder): its length follows
    from the validated request, so only the variable and degree limits apply.
    """
    if not trusted:
        check_formula_text(text, settings)
    f = parse_formula(text, settings.parse_limits())
    names = free_variables(f) | _bound_variables(f) | set(extra_names or [])
    if len(names) > settings.max_variables:
        raise limit_error("too_many_variables", "max_variables", settings.max_variables, len(names),
                          f"{len(names)} variables exceed the limit of {settings.max_variables}")
    degree = max((r.poly.degree() for r in atoms(f)), default=0)
    if degree > settings.max_degree:
        raise limit_error("degree_too_high", "max_degree", settings.max_degree, degree,
                          f"a polynomial of total degree {degree} exceeds the limit of {settings.max_degree}")
    return f


def time_budget(requested: float | None, settings: Settings) -> float:
    """The seconds a computation gets: the request's budget within the settings' cap (the cap when absent)."""
    return min(requested, settings.time_budget) if requested else settings.time_budget


def cell_budget(requested: int | None, settings: Settings) -> int:
    """The cells a computation may build: the request's budget within the settings' cap (the cap when absent)."""
    return min(requested, settings.cell_budget) if requested else settings.cell_budget


def qe_plan(formula: str, variables: list[str] | None, parameters: list[str] | None,
            options: dict[str, Any], settings: Settings, trusted: bool = False) -> Plan:
    """``options`` are validated engine options (schemas.QeOptionsIn); they reach the engine as given, with
    the budgets capped by the settings."""
    f = parse_checked(formula, settings, list(variables or []) + list(parameters or []), trusted)
    text = canonical_formula_text(f)
    canonical = {"formula": text, "variables": variables, "parameters": parameters or None,
                 "options": answer_options(options)}
    budget = time_budget(options.get("time_budget"), settings)
    engine_options = {**{k: v for k, v in options.items() if v is not None}, "time_budget": budget,
                      "cell_budget": cell_budget(options.get("cell_budget"), settings)}
    payload = {"formula": text, "variables": variables, "parameters": parameters or None,
               "options": engine_options}
    return Plan("qe", make_id("qe", canonical), canonical_json(canonical), "qe", payload, budget)


def open_cells_apply(formula: str) -> bool:
    """Whether open coverings can give the full-dimensional cells of a built system (exists only, strict)."""
    return coverings_apply(parse_formula(formula))


def approximate_plan(formula: str, box: dict[str, list[Fraction]], limits: dict[str, Any],
                     requested_budget: float | None, settings: Settings, trusted: bool = False,
                     cuts: bool = True, order: str = "mixed") -> Plan:
    f = parse_checked(formula, settings, list(box), trusted)
    text = canonical_formula_text(f)
    exact_box = {v: [fraction_text(lo), fraction_text(hi)] for v, (lo, hi) in sorted(box.items())}
    lim = {
        "max_depth": min(int(limits["max_depth"]), settings.max_depth) if limits.get("max_depth") is not None else None,
        "max_boxes": min(int(limits["max_boxes"]), settings.max_boxes) if limits.get("max_boxes") is not None else None,
        "max_output": min(int(limits["max_output"]), settings.max_boxes) if limits.get("max_output") is not None
        else None,
        "tolerance": fraction_text(to_fraction(limits["tolerance"])) if limits.get("tolerance") is not None else None,
    }
    lim = {k: v for k, v in lim.items() if v is not None}
    # the search's options only where they differ from the library's defaults, so that earlier ids stay
    # valid; the gap order without cuts (a quantified formula, or cuts off) is breadth first: one id
    bound = {v for a in atoms(f) for v in a.poly.variables()} - free_variables(f)
    if order == "gap" and (not cuts or bound or len(box) > MAX_CUT_AXES):
        order = "breadth"
    defaults = inspect.signature(approximate).parameters
    search = {k: v for k, v in (("cuts", cuts), ("order", order)) if v != defaults[k].default}
    canonical = {"formula": text, "box": exact_box, "limits": lim, **search}
    budget = time_budget(requested_budget, settings)
    payload = {"formula": text, "box": exact_box, "limits": lim, "time_budget": budget, **search}
    return Plan("approximate", make_id("approximate", canonical), canonical_json(canonical), "approximate",
                payload, budget)
