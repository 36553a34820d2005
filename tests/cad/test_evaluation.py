"""evaluation: the compiled matrix's three-valued truth against a direct Kleene evaluation of the formula."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from cad.evaluation import Matrix
from cad.formula import RELOPS, And, Const, Formula, Or, Rel
from cad.poly import Poly

_ATOMS = [Rel(Poly.var(f"x{i}"), op) for i in range(4) for op in RELOPS]


def _formulas() -> st.SearchStrategy[Formula]:
    leaves = st.one_of(st.sampled_from(_ATOMS), st.builds(Const, st.booleans()))
    return st.recursive(leaves, lambda kids: st.one_of(
        st.builds(lambda a: And(tuple(a)), st.lists(kids, min_size=1, max_size=4)),
        st.builds(lambda a: Or(tuple(a)), st.lists(kids, min_size=1, max_size=4))), max_leaves=12)


def _kleene(f: Formula, sign: dict[int, int | None]) -> bool | None:
    """Reference: Kleene's strong three-valued logic, written out on the formula itself."""
    if isinstance(f, Rel):
        s = sign[id(f)]
        return None if s is None else {"<": s < 0, "<=": s <= 0, ">": s > 0, ">=": s >= 0, "=": s == 0,
                                       "!=": s != 0}[f.op]
    if isinstance(f, Const):
        return f.value
    assert isinstance(f, (And, Or))
    vals = [_kleene(a, sign) for a in f.args]
    if isinstance(f, And):
        return False if False in vals else None if None in vals else True
    return True if True in vals else None if None in vals else False


@given(_formulas(), st.lists(st.sampled_from([-1, 0, 1, None]), min_size=len(_ATOMS), max_size=len(_ATOMS)))
def test_matrix_truth_is_kleene_truth(f: Formula, signs: list[int | None]) -> None:
    sign = {id(a): s for a, s in zip(_ATOMS, signs, strict=True)}
    # each atom is one factor (level 1, id = its position) with exponent 1 and constant sign +1
    atom_data = {id(a): (1, [(1, i, 1)]) for i, a in enumerate(_ATOMS)}
    m = Matrix(f, atom_data)
    order = {i: sign[id(_ATOMS[items[0][1]])] for i, (_sgn, items) in enumerate(m.atoms)}
    assert m.truth(lambda i: order[i]) == _kleene(f, sign)
