"""Progress and outcome of asynchronous computations."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Path

from service import examples as ex
from service.deps import ComputeDep
from service.exact import ExactRoute
from service.responses import ERRORS
from service.schemas import JobStatus

router = APIRouter(prefix="/v1/jobs", tags=["jobs"], route_class=ExactRoute)


@router.get(
    "/{job_id}",
    response_model=JobStatus,
    operation_id="job_get",
    summary="Status, phase and progress of a job",
    description="status is queued, running, done or failed; progress has the projection/lifting level, "
    "the cells lifted so far and the elapsed seconds. When done, result_url points at the stored result.",
    responses=ERRORS,
)
async def get_job(
    job_id: Annotated[str, Path(min_length=1, max_length=128, description="Job id from a 202 answer.",
                                examples=[ex.JOB_STATUS["job_id"]])],
    compute: ComputeDep,
) -> dict[str, Any]:
    return await compute.job(job_id)
