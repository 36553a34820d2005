"""Built-in models, custom model validation and the resolution of signal expressions."""

from __future__ import annotations

import doctest
import json
import pickle
from fractions import Fraction

import pytest

import models.expressions
import models.registry
from cad.poly import Poly
from models.errors import InvalidModelError, ModelError, UnknownModelError
from models.expressions import SignalContext
from models.registry import get_model, list_models, validate_model


def test_built_in_models_and_their_values():
    models = {m["name"]: m for m in list_models()}
    assert set(models) == {"vehicle_longitudinal", "double_integrator", "chain_of_integrators", "quadrotor_simplified"}
    json.dumps(models)  # JSON-ready
    quad = {p["name"]: p for p in models["quadrotor_simplified"]["parameters"]}
    assert {k: Fraction(v["default"]) for k, v in quad.items()} == {
        "m": Fraction("0.53"), "Ix": Fraction("6.22e-3"), "Iy": Fraction("6.22e-3"), "Iz": Fraction("1.12e-2"),
        "g": Fraction("9.81")}
    assert models["quadrotor_simplified"]["flat_outputs"] == ["x", "y", "z", "psi"]
    assert set(models["quadrotor_simplified"]["signals"]) == {"u1", "theta", "phi", "u2", "u3", "u4"}
    for m in models.values():
        assert validate_model(m) == m
        for p in m["parameters"]:
            assert set(p) == {"name", "unit", "default"}


def test_get_model_returns_a_copy_and_unknown_names_raise():
    m = get_model("double_integrator")
    m["signals"]["u"] = "changed"
    assert get_model("double_integrator")["signals"]["u"] == "d(y, 2)"
    with pytest.raises(UnknownModelError) as err:
        get_model("bicycle")
    assert isinstance(err.value, ValueError) and isinstance(err.value, ModelError)
    assert err.value.field == "model" and err.value.value == "bicycle"


def test_model_errors_survive_pickling():
    err = InvalidModelError("bad", "model.signals.u", "x", 3)
    back = pickle.loads(pickle.dumps(err))
    assert (back.field, back.value, back.position, str(back)) == ("model.signals.u", "x", 3, str(err))


@pytest.mark.parametrize("model, field", [
    ("vehicle", "model"),
    ({"flat_outputs": []}, "model.flat_outputs"),
    ({"flat_outputs": ["1y"]}, "model.flat_outputs.0"),
    ({"flat_outputs": ["y", "y"]}, "model.flat_outputs.1"),
    ({"flat_outputs": ["and"]}, "model.flat_outputs.0"),
    ({"flat_outputs": ["y"], "parameters": [{"name": "y_1", "default": "1"}]}, "model.parameters.0.name"),
    ({"flat_outputs": ["y"], "parameters": [{"name": "k", "default": "one"}]}, "model.parameters.0.default"),
    ({"flat_outputs": ["y"], "parameters": [{"name": "k", "colour": "red"}]}, "model.parameters.0"),
    ({"flat_outputs": ["y"], "signals": {"u": "d(y, 2"}}, "model.signals.u"),
    ({"flat_outputs": ["y"], "signals": {"u": "sin(y)"}}, "model.signals.u"),
    ({"flat_outputs": ["y"], "signals": {"y": "d(y, 1)"}}, "model.signals.y"),
    ({"flat_outputs": ["y"], "signals": {"u": 3}}, "model.signals.u"),
    ({"flat_outputs": ["y"], "extra": 1}, "model.extra"),
])
def test_invalid_custom_models_name_the_field(model, field):
    with pytest.raises(InvalidModelError) as err:
        validate_model(model)
    assert err.value.field == field
    assert isinstance(err.value, ValueError)


def test_syntax_errors_in_signals_carry_the_position():
    with pytest.raises(InvalidModelError) as err:
        validate_model({"flat_outputs": ["y"], "signals": {"u": "y + * 2"}})
    assert err.value.position == 4


def test_quadrotor_signals_resolve_to_the_chapters_formulas():
    m = get_model("quadrotor_simplified")
    values = {p["name"]: Fraction(p["default"]) for p in m["parameters"]}
    ctx = SignalContext(m, values)
    g = values["g"]
    theta = ctx.signal("theta")
    # theta = x''/(z'' + g), reduced to a primitive denominator
    x2, z2 = Poly.var("x'2"), Poly.var("z'2")
    assert theta.num * (z2 + g) == x2 * theta.den
    # u2 = Ix theta'' = Ix/(Z) (x4 - 2 (x3 Z - x2 z3) z3 / Z^2 - x2 z4 / Z) with Z = z'' + g (chapter)
    u2 = ctx.signal("u2")
    P = Poly.var
    x3, x4, z3, z4 = P("x'3"), P("x'4"), P("z'3"), P("z'4")
    Z = z2 + g
    chapter_num = values["Ix"] * (x4 * Z ** 2 - 2 * (x3 * Z - x2 * z3) * z3 - x2 * z4 * Z)
    assert u2.num * Z ** 3 == chapter_num * u2.den
    assert u2.den.degree() == 3  # the gcd reduction keeps (z'' + g)^3, not a higher power


def test_the_chain_of_integrators_order_is_a_parameter():
    m = get_model("chain_of_integrators")
    assert str(SignalContext(m, {"q": Fraction(5)}).signal("u").num) == "y'5"
    assert str(SignalContext(m, {"q": Fraction(3)}).signal("u").num) == "y'3"


def test_doctests():
    assert doctest.testmod(models.registry).failed == 0
    assert doctest.testmod(models.expressions).failed == 0
