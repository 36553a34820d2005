"""The options of a quantifier elimination, declared once: the engine, the Python API and the service read them here.

Kept apart from :mod:`cad.qe` so that reading the declaration imports nothing of the engine.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, Mapping

from .errors import InvalidInputError

# The projection operators a computation may ask for; "auto" computes both and lifts the smaller.
Projection = Literal["auto", "mccallum", "lazard"]
# Where the parameters go in the variable order (see cad.ordering.trailing_parameters).
ParameterPosition = Literal["auto", "first"]


def _option(default: Any, doc: str, *, answer: bool, **bounds: float) -> Any:
    """A field of QeOptions: ``doc`` is its meaning for people, ``answer`` whether its value changes the
    result (budgets only decide whether a result arrives), ``bounds`` (gt, ge, le) the values it admits."""
    return field(default=default, metadata={"doc": doc, "answer": answer, **bounds})


@dataclass
class QeOptions:
    """Limits and switches of one computation.

    This is the one declaration of the options: the service builds its request schema (types,
    defaults, descriptions, bounds) and its cache key (the ``answer`` options) from these fields,
    the Python API passes them through and ``flatcad qe`` makes a flag of each, so an option added
    here reaches all three. A budget of None is no limit; the bounds in the metadata are enforced by
    the service's schema, not here.
    """

    time_budget: float | None = _option(None, "Seconds of wall-clock time for this computation.",
                                        answer=False, gt=0)
    cell_budget: int | None = _option(None, "Most CAD cells built during lifting (a free plane estimated at more "
                                      "than 4 times as many stops the decomposition before its resultants).",
                                      answer=False, ge=1)
    full_dimensional_only: bool = _option(
        False, "Return only full-dimensional cells (sectors, no lower-dimensional cells); formulas of strict "
        "inequalities (<, >, !=) only.", answer=True)
    open_coverings: bool = _option(
        False, "With full_dimensional_only, for a formula whose quantifiers are all exists: decide the "
        "full-dimensional cells by open cylindrical algebraic coverings (a characterization per sample, no "
        "projection of the whole set; the cells come without a formula).", answer=True)
    simplify: bool = _option(
        True, "Preprocess the input: eliminate innermost quantified variables by equations linear in them "
        "(Gauss elimination), merge relations on the same polynomial and drop relations implied by the others "
        "(exact LP, Bernstein); order the free variables (when no order is given) and each quantifier block of up to "
        "three variables by the smallest projection.", answer=True)
    solution_formula: bool = _option(True, "Construct an equivalent quantifier-free formula.", answer=True)
    merge: bool = _option(True, "Merge adjacent true cells into larger cylindrical cells.", answer=True)
    monotone_split: bool = _option(
        True, "When the leading variable occurs only in relations linear in it with constant coefficients, all "
        "bounding it on one side (a symbolic bound such as u <= Umax), decompose only between the exact cuts where "
        "the set is empty and where it stops changing.", answer=True)
    equational_constraints: bool = _option(
        True, "Use the reduced projection for an equation of the innermost exists block.", answer=True)
    projection: Projection = _option(
        "auto", "Projection operator. mccallum: McCallum's, reduced to the coefficients that fix the degree, "
        "checked during lifting and replaced by Lazard's where the input is not well oriented; lazard: "
        "Lazard's; auto: both are computed and the smaller (sum of total degrees) is lifted.", answer=True)

    parameter_position: ParameterPosition = _option(
        "auto", "Where the parameters go in the variable order. first: before the other free variables, so that "
        "instantiate restricts the cells; auto: first, unless the formula is a quantifier-free conjunction whose "
        "plane is out of reach with them first (counted in resultants, cad.ordering.TRAIL_PAIRS) and far smaller "
        "with them last: then they go last, stats.parameters_last names them, and instantiate decomposes the "
        "instance anew.",
        answer=True)

    @staticmethod
    def coerce(o: QeOptions | Mapping[str, Any] | None) -> QeOptions:
        if o is None:
            return QeOptions()
        if isinstance(o, QeOptions):
            return o
        known = set(QeOptions.__dataclass_fields__)
        bad = set(o) - known
        if bad:
            raise InvalidInputError(f"unknown options {sorted(bad)}", sorted(bad))
        return QeOptions(**dict(o))


def answer_values(o: QeOptions) -> dict[str, Any]:
    """The values of the options that change the answer (``answer`` in their metadata)."""
    import dataclasses

    return {f.name: getattr(o, f.name) for f in dataclasses.fields(QeOptions) if f.metadata["answer"]}


def option_fields() -> dict[str, tuple[Any, Any]]:
    """Each option's name -> (its dataclass field, with default and metadata; its type)."""
    import dataclasses
    from typing import get_type_hints

    hints = get_type_hints(QeOptions)
    return {f.name: (f, hints[f.name]) for f in dataclasses.fields(QeOptions)}


__all__ = ["QeOptions", "ParameterPosition", "Projection", "answer_values", "option_fields"]
