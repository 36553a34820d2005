"""Building responses from stored JSON text without decoding it again."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Any

from fastapi.responses import JSONResponse, Response

from service.examples import ERROR_EXAMPLES
from service.schemas import ErrorResponse

if TYPE_CHECKING:
    from service.compute import Job

_DESCRIPTIONS: dict[int, str] = {
    404: "Unknown id, model or route (not_found, unknown_model)",
    413: "Request body larger than FLATCAD_MAX_REQUEST_BYTES (request_too_large)",
    422: "Invalid input, a limit or budget exceeded, or an input the engine cannot process; detail points at "
    "the problem (validation_error, formula_syntax, a size limit, budget_exceeded, invalid_model_input, ...)",
    500: "A fault of the service (internal_error): detail.error_id names the traceback in the server log",
    503: "The result store failed, or no worker can take the computation (storage_unavailable, "
    "worker_unavailable, unavailable, cancelled)",
}


def _error_response(status: int) -> dict[str, Any]:
    return {"model": ErrorResponse, "description": _DESCRIPTIONS[status],
            "content": {"application/json": {"examples": ERROR_EXAMPLES[status]}}}


# Documented error responses of the operations, each status with its own examples.
ERRORS: dict[int | str, dict[str, Any]] = {status: _error_response(status) for status in (404, 413, 422, 500, 503)}
# Operations that take no input still fail when the service does.
SERVICE_ERRORS: dict[int | str, dict[str, Any]] = {status: ERRORS[status] for status in (500, 503)}


def with_fields(fields: dict[str, Any], text: str) -> str:
    """JSON object text with ``fields`` prepended to the object ``text`` (results can be large)."""
    head = json.dumps(fields, separators=(",", ":"))[1:-1]
    body = text.strip()
    if not body.startswith("{"):
        raise ValueError("stored result is not a JSON object")
    rest = body[1:]
    return "{" + head + ("" if rest.lstrip().startswith("}") else ",") + rest


def json_text(text: str, status_code: int = 200) -> Response:
    return Response(content=text, media_type="application/json", status_code=status_code)


def result_response(id: str, text: str, cached: bool) -> Response:
    return json_text(with_fields({"id": id, "cached": cached}, text))


def accepted(job: Job) -> JSONResponse:
    url = f"/v1/jobs/{job.job_id}"
    return JSONResponse({"job_id": job.job_id, "status": job.status, "url": url}, status_code=202,
                        headers={"Location": url})
