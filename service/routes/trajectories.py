"""Trajectory problems of flat systems: feasible sets of control points, and exact checks."""

from __future__ import annotations

import json
from fractions import Fraction
from typing import Annotated, Any

import anyio.to_thread
from fastapi import APIRouter, Body, Path
from fastapi.responses import Response

from service import examples as ex
from service.compute import Computations
from service.deps import ComputeDep, ExactJson, SettingsDep
from service.errors import ServiceError
from service.exact import decimal_texts_to_str, to_fraction
from service.ids import canonical_json, make_id
from service.problems import ANSWER_OPTIONS, SERVICE_KEYS, approximate_plan, qe_plan, time_budget
from service.responses import ERRORS, accepted, json_text, result_response
from service.schemas import CheckRequest, CheckResponse, FeasibleSetRequest, FeasibleSetResponse, JobAccepted
from service.settings import Settings
from service.workers import ProgressSink, to_json

router = APIRouter(prefix="/v1/trajectories", tags=["trajectories"])


def _builder_input(exact: Any) -> dict[str, Any]:
    raw = decimal_texts_to_str(exact)
    if not isinstance(raw, dict):
        raise ServiceError(422, "validation_error", "the body must be a JSON object", {})
    return {k: v for k, v in raw.items() if k not in SERVICE_KEYS}


def _box_from(body: FeasibleSetRequest, exact: dict[str, Any]) -> dict[str, list[Fraction]]:
    """Boxes of the control points: the flat outputs' ``bounds``, overridden by ``box``."""
    box: dict[str, list[Fraction]] = {}
    for out, spec in (exact.get("flat_outputs") or {}).items():
        for j, pair in ((spec or {}).get("bounds") or {}).items():
            try:
                lo, hi = (to_fraction(v) for v in pair)
            except (TypeError, ValueError) as exc:
                raise ServiceError(422, "invalid_input", f"bounds of {out}_{j} must be two numbers: {exc}",
                                   {"field": f"flat_outputs.{out}.bounds.{j}"}) from None
            box[f"{out}_{j}"] = [lo, hi]
    for var, pair in (exact.get("box") or {}).items():
        lo, hi = (to_fraction(v) for v in pair)
        box[var] = [lo, hi]
    return box


async def _feasible(compute: Computations, settings: Settings, fs_id: str, canonical: dict[str, Any],
                    body: FeasibleSetRequest, exact: dict[str, Any], builder_input: dict[str, Any],
                    progress: ProgressSink | None) -> tuple[str, bool]:
    stored = await compute.get(fs_id)
    if stored is not None:
        return stored.result_json, True
    budget = time_budget(body.options.time_budget, settings)

    def building(data: dict[str, Any]) -> None:
        if progress is not None:
            progress({"phase": "building", **{k: v for k, v in data.items() if k != "phase"}})

    if progress is not None:
        progress({"phase": "building"})
    built = json.loads(await compute.run_task("build", builder_input, budget, building))
    out: dict[str, Any] = {"method": body.method}
    for key in ("control_points", "signals", "system", "formula", "variables", "parameters"):
        out[key] = built.get(key)
    if body.method == "cad":
        plan = await anyio.to_thread.run_sync(
            lambda: qe_plan(built["formula"], built.get("variables"), built.get("parameters"),
                            body.options.model_dump(), settings, trusted=True))
        text, _ = await compute.result(plan, progress)
        out["qe"] = {"id": plan.id, **json.loads(text)}
    else:
        box = _box_from(body, exact)
        limits = body.limits.model_dump() if body.limits else {}
        plan = await anyio.to_thread.run_sync(
            lambda: approximate_plan(built["formula"], box, limits, body.options.time_budget, settings, trusted=True))
        text, _ = await compute.result(plan, progress)
        out["boxes"] = {"id": plan.id, **json.loads(text)}
    result = to_json(out)
    await compute.put("feasible_set", fs_id, canonical_json(canonical), result)
    return result, False


def _mark_cached(text: str, cached: bool) -> str:
    """Nested results report whether this answer needed a computation."""
    d = json.loads(text)
    for key in ("qe", "boxes"):
        if isinstance(d.get(key), dict):
            d[key] = {"cached": cached, **{k: v for k, v in d[key].items() if k != "cached"}}
    return json.dumps(d, separators=(",", ":"))


@router.post(
    "/feasible-set",
    response_model=FeasibleSetResponse,
    summary="Build the control-point system of a trajectory problem and solve it",
    description="Builds the semi-algebraic system on the Bézier control points (models.builder) and "
    "describes its solution set exactly by CAD (method \"cad\", result under \"qe\" with its own id "
    "usable with /v1/qe/{id}/contains) or by certified boxes (method \"boxes\", result under \"boxes\").",
    responses={202: {"model": JobAccepted, "description": "Accepted as a job (\"async\": true)"}, **ERRORS},
)
async def feasible_set(
    body: Annotated[FeasibleSetRequest, Body(openapi_examples={
        "vehicle": {"summary": "Reference chapter vehicle, degree 3, 0 < u < 10", "value": ex.TRAJECTORY_REQUEST},
        "boxes": {"summary": "Same problem by certified boxes", "value": {
            **ex.TRAJECTORY_REQUEST, "method": "boxes", "box": {"V_1": [-0.5, 2.5], "V_2": [-1.5, 2]},
            "limits": {"max_depth": 6}}}})],
    exact: ExactJson,
    compute: ComputeDep,
    settings: SettingsDep,
) -> Response:
    body = FeasibleSetRequest.model_validate(exact)  # exact box and tolerance
    builder_input = _builder_input(exact)
    canonical: dict[str, Any] = {"request": builder_input, "method": body.method}
    if body.method == "cad":
        canonical["options"] = {k: getattr(body.options, k) for k in ANSWER_OPTIONS}
    else:
        canonical["box"] = {k: [str(v) for v in pair] for k, pair in sorted(_box_from(body, exact).items())}
        canonical["limits"] = body.limits.model_dump(mode="json") if body.limits else {}
    fs_id = make_id("feasible_set", canonical)
    if body.async_:
        async def work(progress: ProgressSink) -> tuple[str, str]:
            await _feasible(compute, settings, fs_id, canonical, body, exact, builder_input, progress)
            return fs_id, f"/v1/trajectories/feasible-set/{fs_id}"

        return accepted(compute.start_job("feasible_set", work))
    text, cached = await _feasible(compute, settings, fs_id, canonical, body, exact, builder_input, None)
    return result_response(fs_id, _mark_cached(text, cached), cached)


@router.get(
    "/feasible-set/{id}",
    response_model=FeasibleSetResponse,
    summary="A stored feasible-set result",
    responses=ERRORS,
)
async def get_feasible_set(
    id: Annotated[str, Path(min_length=1, max_length=128, description="Id from POST /v1/trajectories/feasible-set.",
                            examples=[ex.FEASIBLE_SET_RESPONSE["id"]])],
    compute: ComputeDep,
) -> Response:
    stored = await compute.require(id, "feasible_set", "feasible-set result")
    return result_response(id, _mark_cached(stored.result_json, True), True)


@router.post(
    "/check",
    response_model=CheckResponse,
    summary="Exact check of numeric control points against the constraints",
    description="For every constrained signal: its exact range on [0, T] (from the roots of the "
    "curve's derivative), whether each bound holds everywhere, where it first fails, and samples.",
    responses=ERRORS,
)
async def check(
    body: Annotated[CheckRequest, Body(openapi_examples={
        "vehicle": {"summary": "The reference chapter's simulated choice V = (0, 2, 2.3, 1.3, 1)",
                    "value": ex.CHECK_REQUEST}})],
    exact: ExactJson,
    compute: ComputeDep,
    settings: SettingsDep,
) -> Response:
    payload = _builder_input(exact)
    text = await compute.run_task("check", payload, time_budget(body.options.time_budget, settings))
    return json_text(text)

