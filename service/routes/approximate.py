"""Certified inner/outer box approximations of semi-algebraic sets."""

from __future__ import annotations

from typing import Annotated

import anyio.to_thread
from fastapi import APIRouter, Body, Path
from fastapi.responses import Response

from service import examples as ex
from service.deps import ComputeDep, SettingsDep
from service.engine import ProgressSink
from service.exact import ExactRoute
from service.problems import approximate_plan
from service.responses import ERRORS, accepted, result_response
from service.schemas import ApproximateRequest, ApproximateResponse, JobAccepted

router = APIRouter(prefix="/v1/approximate", tags=["approximate"], route_class=ExactRoute)


@router.post(
    "",
    response_model=ApproximateResponse,
    operation_id="approximate",
    summary="Inner boxes (every point feasible) and undecided boxes of a set",
    description="Bernstein expansion and subdivision in exact arithmetic. Box bounds are exact: JSON "
    "numbers are read as the decimal written.",
    responses={202: {"model": JobAccepted, "description": "Accepted as a job (\"async\": true)"}, **ERRORS},
)
async def create_approximation(
    body: Annotated[ApproximateRequest, Body(openapi_examples={
        "vehicle": {"summary": "Reference chapter vehicle, degree 3", "value": ex.APPROXIMATE_REQUEST}})],
    compute: ComputeDep,
    settings: SettingsDep,
) -> Response:
    plan = await anyio.to_thread.run_sync(
        lambda: approximate_plan(body.formula, body.box, body.limits.model_dump(), body.options.time_budget, settings,
                                 cuts=body.cuts, order=body.order))
    if body.async_:
        async def work(progress: ProgressSink) -> tuple[str, str]:
            await compute.result(plan, progress)
            return plan.id, f"/v1/approximate/{plan.id}"

        return accepted(compute.start_job("approximate", work))
    text, cached = await compute.result(plan)
    return result_response(plan.id, text, cached)


@router.get("/{id}", response_model=ApproximateResponse, operation_id="approximate_get",
            summary="A stored approximation", responses=ERRORS)
async def get_approximation(
    id: Annotated[str, Path(min_length=1, max_length=128, description="Id from POST /v1/approximate.",
                            examples=[ex.APPROXIMATE_RESPONSE["id"]])],
    compute: ComputeDep,
) -> Response:
    stored = await compute.require(id, "approximate", "approximation")
    return result_response(id, stored.result_json, True)
