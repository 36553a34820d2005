"""Quantifier elimination: compute, read back, test points, instantiate parameters."""

from __future__ import annotations

import json
from fractions import Fraction
from typing import Annotated

import anyio.to_thread
from fastapi import APIRouter, Body, Path, Request
from fastapi.responses import Response

from cad.rationals import fraction_text
from service import examples as ex
from service.deps import ComputeDep, SettingsDep
from service.engine import ProgressSink
from service.errors import limit_error
from service.exact import ExactRoute
from service.ids import canonical_json, make_id
from service.problems import qe_plan, time_budget
from service.responses import ERRORS, accepted, result_response
from service.schemas import (
    ContainsRequest,
    ContainsResponse,
    InstantiateRequest,
    JobAccepted,
    PointsRequest,
    PointsResponse,
    QeRequest,
    QeResponse,
)

router = APIRouter(prefix="/v1/qe", tags=["qe"], route_class=ExactRoute)

ResultId = Annotated[str, Path(min_length=1, max_length=128, description="Result id from POST /v1/qe.",
                               examples=[ex.QE_RESPONSE["id"]])]

QE_EXAMPLES = {
    "vehicle": {"summary": "Reference chapter vehicle, degree 3 (0 < u < 10)", "value": ex.QE_REQUEST},
    "quadratic": {"summary": "forall x: x^2 + b*x + c > 0", "value": ex.QUADRATIC_REQUEST},
    "closed": {"summary": "A closed formula (truth value)", "value": {"formula": "exists x: x^2 = 2"}},
    "async": {"summary": "Asynchronous job", "value": {**ex.QE_REQUEST, "async": True}},
}


@router.post(
    "",
    response_model=QeResponse,
    operation_id="qe_create",
    summary="Eliminate quantifiers and decompose the free variables' space into cells",
    responses={202: {"model": JobAccepted, "description": "Accepted as a job (\"async\": true)"}, **ERRORS},
)
async def create_qe(
    body: Annotated[QeRequest, Body(openapi_examples=QE_EXAMPLES)],
    compute: ComputeDep,
    settings: SettingsDep,
    request: Request,
) -> Response:
    # fast path: the same body bytes are the same canonical request, so a repeat of a cached
    # problem is answered without parsing its formula again
    raw = await request.body()
    content_type = request.headers.get("content-type", "").encode("latin-1")
    if not body.async_:
        known = compute.body_id("qe", raw, content_type)
        if known is not None:
            stored = await compute.lookup(known)
            if stored is not None:
                return result_response(known, stored.result_json, True)
    plan = await anyio.to_thread.run_sync(
        qe_plan, body.formula, body.variables, body.parameters, body.options.model_dump(), settings)
    if not body.async_:
        compute.remember_body("qe", raw, content_type, plan.id)
    if body.async_:
        async def work(progress: ProgressSink) -> tuple[str, str]:
            await compute.result(plan, progress)
            return plan.id, f"/v1/qe/{plan.id}"

        return accepted(compute.start_job("qe", work))
    text, cached = await compute.result(plan)
    return result_response(plan.id, text, cached)


@router.get("/{id}", response_model=QeResponse, operation_id="qe_get", summary="A stored QE result",
            responses=ERRORS)
async def get_qe(id: ResultId, compute: ComputeDep) -> Response:
    stored = await compute.require(id, "qe", "qe result")
    return result_response(id, stored.result_json, True)


@router.post(
    "/{id}/contains",
    response_model=ContainsResponse,
    operation_id="qe_contains",
    summary="Exact membership of rational points in a stored result's set",
    description="Points are read exactly: a JSON number means the decimal written (0.1 is 1/10), and a string "
    "may hold a fraction such as \"1/3\". Nothing is recomputed.",
    responses=ERRORS,
)
async def contains(
    id: ResultId,
    body: Annotated[ContainsRequest, Body(openapi_examples={"vehicle": {"summary": "Two points of the vehicle "
                                          "problem", "value": ex.CONTAINS_REQUEST}})],
    compute: ComputeDep,
    settings: SettingsDep,
) -> ContainsResponse:
    points = body.points
    if len(points) > settings.max_points:
        raise limit_error("too_many_points", "max_points", settings.max_points, len(points),
                          f"{len(points)} points exceed the limit of {settings.max_points}")
    stored = await compute.require(id, "qe", "qe result")
    # exact membership runs in a worker, under the time budget (a big set or many points take a while)
    text = await compute.run_task("contains", {"id": id, "result": stored.result_json, "points": points},
                                  settings.time_budget)
    return ContainsResponse(id=id, contains=[bool(b) for b in json.loads(text)])


@router.post(
    "/{id}/instantiate",
    response_model=QeResponse,
    operation_id="qe_instantiate",
    summary="Cells over the remaining free variables for given parameter values",
    description="Substitutes exact values for some leading free variables (parameters) in the stored "
    "decomposition, without recomputing it. Parameters that the variable order put last (stats.parameters_last: "
    "their leading order was out of reach) are substituted into the input instead, and the instance is "
    "decomposed anew. The instance is stored under its own id.",
    responses=ERRORS,
)
async def instantiate(
    id: ResultId,
    body: Annotated[InstantiateRequest, Body(openapi_examples={"quadratic": {"summary": "Fix b in the quadratic "
                                             "result", "value": ex.INSTANTIATE_REQUEST}})],
    compute: ComputeDep,
    settings: SettingsDep,
) -> Response:
    values: dict[str, Fraction] = body.values
    canonical = {"of": id, "values": {k: fraction_text(v) for k, v in sorted(values.items())}}
    inst_id = make_id("qe_instance", canonical)
    stored = await compute.get(inst_id)
    if stored is not None:
        return result_response(inst_id, stored.result_json, True)
    base = await compute.require(id, "qe", "qe result")
    # substitution runs in a worker, under the time budget
    # (an instance at trailing parameters is a new decomposition: the service's budgets bound it)
    text = await compute.run_task("instantiate", {"id": id, "result": base.result_json, "values": values,
                                                  "options": {"time_budget": settings.time_budget,
                                                              "cell_budget": settings.cell_budget}},
                                  settings.time_budget)
    await compute.put("qe", inst_id, canonical_json(canonical), text)
    return result_response(inst_id, text, False)


@router.post(
    "/{id}/points",
    response_model=PointsResponse,
    operation_id="qe_points",
    summary="Rational points well inside a stored set, each verified, with certified margins",
    description="Strategies center (middle of each cell, level by level), chebyshev (centre of the largest "
    "inscribed ball of a polyhedral set) and random (uniform in the cells). Every point is checked by exact "
    "membership; its margin is the half-width of a box proven inside the set.",
    responses=ERRORS,
)
async def qe_points(id: ResultId, body: PointsRequest, compute: ComputeDep, settings: SettingsDep) -> Response:
    stored = await compute.require(id, "qe", "qe result")
    result = json.loads(stored.result_json)
    payload = {"result": result, "count": body.count, "strategy": body.strategy, "seed": body.seed}
    text = await compute.run_task("points", payload, time_budget(body.time_budget, settings))
    return Response(content=json.dumps({"id": id, **json.loads(text)}), media_type="application/json")
