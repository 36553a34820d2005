"""service.engine.to_json: the encoder's fast path prints what the json_ready walk prints."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from fractions import Fraction

from hypothesis import given
from hypothesis import strategies as st

from models.values import json_ready
from service.engine import to_json


@dataclass
class _Point:
    x: Fraction
    label: str


_leaves = st.one_of(
    st.none(), st.booleans(), st.integers(), st.text(max_size=5),
    st.floats(allow_nan=True, allow_infinity=True),
    st.fractions(), st.builds(_Point, st.fractions(), st.text(max_size=3)),
)
_data = st.recursive(
    _leaves,
    lambda kids: st.one_of(
        st.lists(kids, max_size=4), st.tuples(kids, kids), st.frozensets(st.integers(), max_size=3),
        st.dictionaries(st.one_of(st.text(max_size=4), st.integers()), kids, max_size=4)),
    max_leaves=20)


@given(_data)
def test_to_json_equals_the_json_ready_walk(obj: object) -> None:
    assert to_json(obj) == json.dumps(json_ready(obj), separators=(",", ":"), allow_nan=False)


def test_to_json_maps_non_finite_floats_and_odd_keys() -> None:
    # a non-finite float and a tuple key make the encoder refuse: the whole object takes the walk
    assert to_json({"a": [1.5, math.inf], "b": Fraction(1, 3)}) == '{"a":[1.5,null],"b":"1/3"}'
    assert to_json({(1, 2): Fraction(2)}) == '{"(1, 2)":"2"}'


def test_implied_box_keeps_the_variables_bounded_on_both_sides():
    # the fallback's box, in a worker task: exact LP bounds x and z, and y below only; the quadratic then
    # bounds y above (cad.propagation, rounded up to a multiple of 2^-24); w is bounded below only: left out
    from service.engine import implied_box, task_implied_box

    formula = "0 < x and x + z < 1 and z > -2 and y > x and x^2 + y^2 < 9 and w > y"
    box = implied_box(formula)
    assert set(box) == {"x", "y", "z"}
    assert box["x"] == [Fraction(0), Fraction(3)] and box["z"] == [Fraction(-2), Fraction(1)]
    assert box["y"][0] == 0 and 3 <= box["y"][1] <= 3 + Fraction(1, 2**20)
    assert json.loads(task_implied_box({"formula": formula}, lambda _: None))["z"] == ["-2", "1"]
