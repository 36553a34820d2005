"""The engine's options are declared once (cad.options.QeOptions): every one of them is exposed, validated
and part of the cache key exactly when it changes the answer; JSON numbers in request bodies are read exactly.
"""

from __future__ import annotations

import dataclasses
import json
import typing
from fractions import Fraction
from typing import Any

import pytest
from fastapi.routing import APIRoute
from fastapi.testclient import TestClient

from cad.errors import InvalidInputError
from cad.options import QeOptions
from cad.projection import OPERATORS
from models import api
from service import examples as ex
from service.exact import ExactRoute, loads_exact, to_fraction
from service.problems import ANSWER_OPTIONS, qe_plan
from service.schemas import QeOptionsIn
from service.settings import Settings
from tests.service.helpers import QUADRATIC, error_of, make_settings

FIELDS = dataclasses.fields(QeOptions)


def _other_value(spec: dataclasses.Field[Any]) -> Any:
    """A valid value of the option other than its default."""
    kind = typing.get_type_hints(QeOptions)[spec.name]
    if kind is bool:
        return not spec.default
    if typing.get_origin(kind) is typing.Literal:
        return next(v for v in typing.get_args(kind) if v != spec.default)
    if spec.name == "time_budget":
        return 12.5
    if spec.name == "cell_budget":
        return 1234
    raise AssertionError(f"option {spec.name}: the test does not know a value for it; teach _other_value")


@pytest.fixture(scope="module")
def plain_settings(tmp_path_factory: pytest.TempPathFactory) -> Settings:
    return make_settings(tmp_path_factory.mktemp("options"))


# ---------------------------------------------------------------------------- one declaration
@pytest.mark.parametrize("spec", FIELDS, ids=lambda f: f.name)
def test_every_engine_option_is_in_the_request_schema(spec: dataclasses.Field[Any]) -> None:
    field = QeOptionsIn.model_fields[spec.name]
    assert field.default == spec.default
    assert spec.metadata["doc"] and field.description is not None
    assert field.description.startswith(spec.metadata["doc"])
    assert isinstance(spec.metadata["answer"], bool)


def test_the_schema_has_nothing_else() -> None:
    assert list(QeOptionsIn.model_fields) == [f.name for f in FIELDS]


@pytest.mark.parametrize("spec", FIELDS, ids=lambda f: f.name)
def test_every_option_reaches_the_engine_and_the_key_holds_the_answer_options(
        spec: dataclasses.Field[Any], plain_settings: Settings) -> None:
    base = QeOptionsIn().model_dump()
    changed = QeOptionsIn.model_validate({spec.name: _other_value(spec)}).model_dump()
    plain = qe_plan(QUADRATIC, ["b", "c"], None, base, plain_settings)
    other = qe_plan(QUADRATIC, ["b", "c"], None, changed, plain_settings)
    assert other.payload["options"][spec.name] == changed[spec.name]
    assert set(other.payload["options"]) == {f.name for f in FIELDS}
    QeOptions.coerce(other.payload["options"])  # the engine takes the payload as it is
    if spec.metadata["answer"]:
        assert spec.name in ANSWER_OPTIONS and other.id != plain.id
    else:
        assert spec.name not in ANSWER_OPTIONS and other.id == plain.id


def test_budgets_are_capped_by_the_settings(plain_settings: Settings) -> None:
    asked = QeOptionsIn.model_validate({"time_budget": 86_400, "cell_budget": 10**9}).model_dump()
    plan = qe_plan(QUADRATIC, None, None, asked, plain_settings)
    assert plan.payload["options"]["time_budget"] == plain_settings.time_budget == plan.budget
    assert plan.payload["options"]["cell_budget"] == plain_settings.cell_budget
    default = qe_plan(QUADRATIC, None, None, QeOptionsIn().model_dump(), plain_settings)
    assert default.payload["options"]["cell_budget"] == plain_settings.cell_budget


def test_the_projection_choices_are_the_engine_operators() -> None:
    assert set(typing.get_args(typing.get_type_hints(QeOptions)["projection"])) == {"auto", *OPERATORS}


def test_openapi_documents_every_option(client: TestClient) -> None:
    doc = client.get("/openapi.json").json()
    props = doc["components"]["schemas"]["QeOptionsIn"]["properties"]
    assert set(props) == {f.name for f in FIELDS}
    for spec in FIELDS:
        assert props[spec.name]["description"].startswith(spec.metadata["doc"]), spec.name
    assert props["projection"]["enum"] == ["auto", "mccallum", "lazard"]


def test_an_exposed_option_works_end_to_end(client: TestClient) -> None:
    default = client.post("/v1/qe", json={"formula": QUADRATIC, "variables": ["b", "c"]}).json()
    lazard = client.post("/v1/qe", json={"formula": QUADRATIC, "variables": ["b", "c"],
                                         "options": {"projection": "lazard"}})
    assert lazard.status_code == 200, lazard.text
    assert lazard.json()["id"] != default["id"] and lazard.json()["stats"]["projection"] == "lazard"
    assert lazard.json()["formula"] == default["formula"]


@pytest.mark.parametrize(("options", "loc"), [
    ({"projectoin": "lazard"}, "projectoin"),
    ({"projection": "brown"}, "projection"),
    ({"merge": "perhaps"}, "merge"),
    ({"time_budget": 0}, "time_budget"),
])
def test_bad_options_are_422_naming_the_key(client: TestClient, options: dict[str, Any], loc: str) -> None:
    r = client.post("/v1/qe", json={"formula": "x > 0", "options": options})
    assert r.status_code == 422, r.text
    err = error_of(r)
    assert err["code"] == "validation_error" and err["detail"]["errors"][0]["loc"] == ["body", "options", loc]


def test_the_python_api_refuses_unknown_options() -> None:
    with pytest.raises(InvalidInputError, match="projectoin"):
        api.qe("x > 0", projectoin="lazard")
    with pytest.raises(InvalidInputError, match="projectoin"):
        api.feasible_set({**ex.TRAJECTORY_REQUEST, "options": {"projectoin": "lazard"}})
    assert api.qe(QUADRATIC, ["b", "c"], projection="lazard")["stats"]["projection"] == "lazard"


# ---------------------------------------------------------------------------- exact JSON numbers
def _post_raw(client: TestClient, url: str, raw: str) -> Any:
    return client.post(url, content=raw, headers={"content-type": "application/json"})


TEN_TO_400 = "1" + "0" * 400


def _api_routes(routes: list[Any]) -> list[APIRoute]:
    out: list[APIRoute] = []
    for route in routes:
        if isinstance(route, APIRoute):
            out.append(route)
        elif hasattr(route, "original_router"):  # FastAPI keeps an included router as one entry
            out.extend(_api_routes(route.original_router.routes))
    return out


def test_every_route_with_a_body_reads_it_exactly(client: TestClient) -> None:
    routes = [r for r in _api_routes(client.app.routes)  # type: ignore[attr-defined]
              if r.dependant.body_params]
    assert len(routes) >= 8
    assert [r.path for r in routes if not isinstance(r, ExactRoute)] == []


def test_json_numbers_keep_their_literal() -> None:
    body = loads_exact('{"a": 0.1, "b": 1e400, "c": -2.50e-3, "d": 7}')
    assert to_fraction(body["a"]) == Fraction(1, 10)
    assert to_fraction(body["b"]) == 10**400
    assert to_fraction(body["c"]) == Fraction(-1, 400)
    assert body["d"] == 7 and type(body["d"]) is int


def test_1e400_as_a_box_bound_is_ten_to_the_400(client: TestClient) -> None:
    as_number = _post_raw(client, "/v1/approximate",
                          '{"formula": "x^2 < 2", "box": {"x": [0, 1e400]}, "limits": {"max_depth": 2}}')
    as_text = client.post("/v1/approximate", json={"formula": "x^2 < 2", "box": {"x": [0, TEN_TO_400]},
                                                   "limits": {"max_depth": 2}})
    assert as_number.status_code == 200, as_number.text
    assert as_number.json()["id"] == as_text.json()["id"]


def test_1e400_and_0_1_as_point_coordinates(client: TestClient) -> None:
    qe_id = client.post("/v1/qe", json={"formula": QUADRATIC, "variables": ["b", "c"]}).json()["id"]
    r = _post_raw(client, f"/v1/qe/{qe_id}/contains", '{"points": [{"b": 1e400, "c": 1}, {"b": 0.1, "c": 1}]}')
    assert r.status_code == 200, r.text
    assert r.json()["contains"] == [False, True]
    by_number = _post_raw(client, f"/v1/qe/{qe_id}/instantiate", '{"values": {"b": 1e400}}')
    by_text = client.post(f"/v1/qe/{qe_id}/instantiate", json={"values": {"b": TEN_TO_400}})
    assert by_number.status_code == 200, by_number.text
    assert by_number.json()["id"] == by_text.json()["id"]
    tenth = _post_raw(client, f"/v1/qe/{qe_id}/instantiate", '{"values": {"b": 0.1}}')
    assert tenth.json()["id"] == client.post(f"/v1/qe/{qe_id}/instantiate", json={"values": {"b": "1/10"}}).json()["id"]


def test_1e400_as_a_trajectory_bound(client: TestClient) -> None:
    raw = json.dumps({**ex.CHECK_REQUEST, "constraints": [{"signal": "u", "lower": "0", "upper": "BIG"}]})
    r = _post_raw(client, "/v1/trajectories/check", raw.replace('"BIG"', "1e400"))
    assert r.status_code == 200, r.text
    (check,) = r.json()["constraints"]
    assert check["upper"] == TEN_TO_400 and check["first_violation"]["bound"] == "lower"


@pytest.mark.parametrize(("url", "raw", "loc"), [
    ("/v1/approximate", '{"formula": "x < 1", "box": {"x": [0, 1e400000]}}', ["body", "box", "x", 1]),
    ("/v1/approximate", '{"formula": "x < 1", "box": {"x": [0, ' + "9" * 5000 + "]}}", ["body", "box", "x", 1]),
    ("/v1/trajectories/feasible-set", json.dumps({**ex.TRAJECTORY_REQUEST, "horizon": "BIG"}).replace(
        '"BIG"', "1e400000"), ["body", "horizon"]),
])
def test_a_number_beyond_the_limits_is_422_naming_its_field(client: TestClient, url: str, raw: str,
                                                            loc: list[Any]) -> None:
    r = _post_raw(client, url, raw)
    assert r.status_code == 422, r.text
    err = error_of(r)
    assert err["code"] == "number_too_large" and err["detail"]["loc"] == loc, err


def test_a_big_number_in_an_integer_field_is_422_naming_it(client: TestClient) -> None:
    r = _post_raw(client, "/v1/qe", '{"formula": "x > 0", "options": {"cell_budget": ' + "9" * 5000 + "}}")
    assert r.status_code == 422, r.text
    assert error_of(r)["detail"]["errors"][0]["loc"] == ["body", "options", "cell_budget"]


@pytest.mark.parametrize("constant", ["NaN", "Infinity", "-Infinity"])
def test_non_numbers_are_invalid_json(client: TestClient, constant: str) -> None:
    r = _post_raw(client, "/v1/qe/" + "0" * 64 + "/contains", '{"points": [{"x": ' + constant + "}]}")
    assert r.status_code == 422, r.text
    err = error_of(r)
    assert err["code"] == "validation_error" and f"{constant} is not a number" in err["message"]

