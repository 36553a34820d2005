"""Trajectory problems of flat systems: feasible sets of control points, and exact checks."""

from __future__ import annotations

import json
from fractions import Fraction
from typing import Annotated, Any

import anyio.to_thread
from fastapi import APIRouter, Body, Path
from fastapi.responses import Response

from cad.rationals import fraction_text
from models.api import builder_input, horizon_summary, route_options
from models.request import bound_key_point
from service import examples as ex
from service.compute import Computations
from service.deps import ComputeDep, ExactJson, SettingsDep
from service.engine import ProgressSink, to_json
from service.errors import ServiceError
from service.exact import ExactRoute, literal_texts, to_fraction
from service.ids import canonical_json, make_id
from service.problems import answer_options, approximate_plan, open_cells_apply, qe_plan, time_budget
from service.responses import ERRORS, accepted, json_text, result_response
from service.schemas import (
    CheckByReference,
    CheckRequest,
    CheckResponse,
    FeasibleSetRequest,
    FeasibleSetResponse,
    JobAccepted,
    PointsRequest,
    PointsResponse,
)
from service.settings import Settings

router = APIRouter(prefix="/v1/trajectories", tags=["trajectories"], route_class=ExactRoute)


def _builder_input(exact: Any) -> dict[str, Any]:
    raw = literal_texts(exact)
    if not isinstance(raw, dict):
        raise ServiceError(422, "validation_error", "the body must be a JSON object", {})
    return builder_input(raw)


def _box_from(body: FeasibleSetRequest) -> dict[str, list[Fraction]]:
    """Boxes of the control points: the flat outputs' ``bounds``, overridden by ``box``."""
    box: dict[str, list[Fraction]] = {}
    for out, spec in body.flat_outputs.items():
        if spec is None:
            continue
        for j, pair in (spec.bounds or {}).items():
            if any(v is None for v in pair):
                continue  # one-sided: no side of a box (the certified boxes say so if they need it)
            try:
                lo, hi = (to_fraction(v) for v in pair)
            except (TypeError, ValueError):
                continue  # symbolic ("Umax"): the builder reads it; the boxes need numbers and say so
            # a key is an index j ("2"; "1_2" for segment 1 of a piecewise output) or the full name: the
            # builder's reading names the point (a key it cannot read is its 422, not a box entry)
            point = bound_key_point(out, j, piecewise=spec.segments is not None)
            if point is not None:
                box["_".join([out, *map(str, point)])] = [lo, hi]
    for var, given in (body.box or {}).items():
        box[var] = list(given)
    return box


async def _feasible(compute: Computations, settings: Settings, fs_id: str, canonical: dict[str, Any],
                    body: FeasibleSetRequest, builder_input: dict[str, Any],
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
    for key in ("control_points", "signals", "system", "formula", "variables", "parameters", "free_variables",
                "quantified", "horizon_symbol"):
        out[key] = built.get(key)
    store = True
    if body.method in ("cad", "auto"):
        opts = {**body.options.model_dump(), **route_options(built.get("horizon_symbol"))}
        started = anyio.current_time()
        unboxed: list[str] = []
        fallback: dict[str, list[Fraction]] | None = None
        if body.method == "auto":
            # with a variable the boxes cannot bound there is no fallback: the exact route gets it all.
            # A symbolic parameter without a box is the usual such variable (u <= Umax bounds Umax on one
            # side only); the implied box's LP is only worth a worker's time then (on the 6-point
            # quadrotor request it took 0.5 s, more than the exact answer)
            if set(built.get("parameters") or []) - set(_box_from(body)):
                fallback, unboxed = await _fallback_box(compute, body, built, True, budget)
            # the LP's time is the request's too
            opts["time_budget"] = budget - (anyio.current_time() - started) if unboxed else budget * AUTO_EXACT_SHARE
        plan = await anyio.to_thread.run_sync(
            lambda: qe_plan(built["formula"], built.get("variables"), built.get("parameters"),
                            opts, settings, trusted=True))
        try:
            text, _ = await compute.result(plan, progress)
        except ServiceError as err:
            if body.method != "auto" or err.code != "budget_exceeded":
                raise
            out["exact"] = False
            out["exact_stopped"] = err.message
            store = False  # a fallback depends on the budget: a later request may get the exact set
            cells = await _open_cells(compute, settings, built, opts, budget - (anyio.current_time() - started),
                                      progress)
            if cells is not None:
                out["full_dimensional"] = cells
            else:
                if unboxed:
                    raise _unboxed_error(unboxed, err) from None
                remaining = max(1.0, budget - (anyio.current_time() - started))
                out["boxes"] = await _boxes(compute, settings, body, built, remaining, progress, err, fallback)
        else:
            out["exact"] = True
            out["qe"] = {"id": plan.id, **json.loads(text)}
            if built.get("horizon_symbol"):
                out["horizon"] = await anyio.to_thread.run_sync(
                    lambda: horizon_summary(built["horizon_symbol"], out["qe"]))
    else:
        out["exact"] = False
        out["boxes"] = await _boxes(compute, settings, body, built, budget, progress, None)
    result = to_json(out)
    if store:
        await compute.put("feasible_set", fs_id, canonical_json(canonical), result)
    return result, False


# Share of the time budget that method "auto" gives the exact route before it turns to boxes.
AUTO_EXACT_SHARE = 0.5
# Share of what is left that the open coverings get before the boxes (see _open_cells).
AUTO_COVERINGS_SHARE = 0.5


async def _open_cells(compute: Computations, settings: Settings, built: dict[str, Any], opts: dict[str, Any],
                      left: float, progress: ProgressSink | None) -> dict[str, Any] | None:
    """Method auto after the exact route stopped: the exact full-dimensional cells by open coverings
    (cad.coverings) when the system has only exists and strict relations and they fit their share of
    the time left; None otherwise (the boxes follow)."""
    if left <= 1.0 or not await anyio.to_thread.run_sync(lambda: open_cells_apply(built["formula"])):
        return None
    options = {**opts, "full_dimensional_only": True, "open_coverings": True,
               "time_budget": left * AUTO_COVERINGS_SHARE}
    plan = await anyio.to_thread.run_sync(
        lambda: qe_plan(built["formula"], built.get("variables"), built.get("parameters"), options, settings,
                        trusted=True))
    try:
        text, _ = await compute.result(plan, progress)
    except ServiceError as err:
        if err.code not in ("budget_exceeded", "not_supported"):
            raise
        return None
    return {"id": plan.id, **json.loads(text)}
# boxes written out for a trajectory request without limits: with the service's caps on depth and
# boxes examined the 4-point quadrotor problem would write 84,782 boxes (and their cuts); 20,000 boxes
# with their cuts are 16.5 MB of JSON there
TRAJECTORY_OUTPUT = 20_000


async def _boxes(compute: Computations, settings: Settings, body: FeasibleSetRequest, built: dict[str, Any],
                 budget: float, progress: ProgressSink | None, stopped: ServiceError | None,
                 box: dict[str, list[Fraction]] | None = None) -> dict[str, Any]:
    """Certified boxes of the built system, in the request's box or, after the exact route ``stopped``,
    over the box its linear relations imply (``box`` when that is already known)."""
    if box is None:
        started = anyio.current_time()
        box, missing = await _fallback_box(compute, body, built, stopped is not None, budget)
        budget = max(1.0, budget - (anyio.current_time() - started))  # the LP's time was the boxes' too
    else:
        missing = []
    if missing:
        if stopped is not None:
            raise _unboxed_error(missing, stopped)
        raise ServiceError(422, "invalid_input", f"certified boxes need bounds of {missing}: {_GIVE_BOUNDS}",
                           {"missing": missing})
    requested = body.limits.model_dump() if body.limits else {}
    # a trajectory's boxes may go as deep and examine as many boxes as the service allows; what a
    # planner receives is bounded instead (see TRAJECTORY_OUTPUT)
    limits = {"max_depth": settings.max_depth, "max_boxes": settings.max_boxes, "max_output": TRAJECTORY_OUTPUT,
              **{k: v for k, v in requested.items() if v is not None}}
    plan = await anyio.to_thread.run_sync(
        lambda: approximate_plan(built["formula"], box, limits, budget, settings, trusted=True))
    text, _ = await compute.result(plan, progress)
    return {"id": plan.id, **json.loads(text)}


_GIVE_BOUNDS = "give them in \"box\" or in the flat outputs' \"bounds\""


async def _fallback_box(compute: Computations, body: FeasibleSetRequest, built: dict[str, Any], implied: bool,
                        budget: float) -> tuple[dict[str, list[Fraction]], list[str]]:
    """The box of the certified boxes (the request's, over the one the relations imply when ``implied``:
    exact LP of the linear ones narrowed by all, in a worker) and the variables of the built system it leaves
    without bounds."""
    box = _box_from(body)
    if implied:
        try:
            found = json.loads(await compute.run_task("implied_box", {"formula": built["formula"]}, budget))
        except ServiceError as err:
            if err.code != "budget_exceeded":
                raise
            found = {}  # no time left for the LP: only the request's box, and the caller says what is missing
        box = {**{v: [Fraction(lo), Fraction(hi)] for v, (lo, hi) in found.items()}, **box}
    names = sorted(set(built.get("variables") or []) | set(built.get("quantified") or [])
                   | set(built.get("free_variables") or []) | set(built.get("parameters") or []))
    return box, [v for v in names if v not in box]


def _unboxed_error(missing: list[str], stopped: ServiceError) -> ServiceError:
    """The exact route ran out of budget and no fallback can run: both reasons, and what would help."""
    return ServiceError(422, "budget_exceeded",
                        f"{stopped.message}; certified boxes need bounds of {missing}: {_GIVE_BOUNDS}",
                        {**(stopped.detail or {}), "missing": missing})


def _mark_cached(text: str, cached: bool) -> str:
    """Nested results report whether this answer needed a computation."""
    d = json.loads(text)
    for key in ("qe", "full_dimensional", "boxes"):
        if isinstance(d.get(key), dict):
            d[key] = {"cached": cached, **{k: v for k, v in d[key].items() if k != "cached"}}
    return json.dumps(d, separators=(",", ":"))


@router.post(
    "/feasible-set",
    response_model=FeasibleSetResponse,
    operation_id="feasible_set_create",
    summary="Build the control-point system of a trajectory problem and solve it",
    description="Builds the semi-algebraic system on the Bézier control points (models.builder) and "
    "describes its solution set exactly (result under \"qe\" with its own id usable with "
    "/v1/qe/{id}/contains) or by certified boxes (result under \"boxes\"). Method \"auto\" (the "
    "default) answers exactly when that fits half the time budget; otherwise, with \"exact\": false "
    "and the reason, the exact full-dimensional cells by open coverings (under \"full_dimensional\": "
    "systems of strict relations only, in half the time left) or else certified boxes (the whole "
    "budget goes to the exact route when no box can bound a symbolic parameter and the coverings do "
    "not apply); \"cad\" and \"boxes\" ask for one route only.",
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
    builder_input = _builder_input(exact)
    canonical: dict[str, Any] = {"request": builder_input, "method": body.method}
    if body.method != "boxes":
        canonical["options"] = answer_options(body.options.model_dump())
    if body.method != "cad":
        canonical["box"] = {k: [str(v) for v in pair] for k, pair in sorted(_box_from(body).items())}
        canonical["limits"] = body.limits.model_dump(mode="json") if body.limits else {}
    fs_id = make_id("feasible_set", canonical)
    if body.async_:
        async def work(progress: ProgressSink) -> tuple[str, str]:
            await _feasible(compute, settings, fs_id, canonical, body, builder_input, progress)
            return fs_id, f"/v1/trajectories/feasible-set/{fs_id}"

        return accepted(compute.start_job("feasible_set", work))
    text, cached = await _feasible(compute, settings, fs_id, canonical, body, builder_input, None)
    return result_response(fs_id, _mark_cached(text, cached), cached)


@router.get(
    "/feasible-set/{id}",
    response_model=FeasibleSetResponse,
    operation_id="feasible_set_get",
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


def _problem_of(result: dict[str, Any]) -> dict[str, Any]:
    """What a stored feasible set needs to turn a point into control points (see models.witness)."""
    return {"formula": result["formula"], "control_points": result["control_points"],
            "quantified": result.get("quantified") or []}


@router.post(
    "/feasible-set/{id}/points",
    response_model=PointsResponse,
    operation_id="feasible_set_points",
    summary="Trajectories worth flying from a stored exact feasible set",
    description="Points of the exact set (see POST /v1/qe/{id}/points), each with the exact control points of "
    "every flat output, ready for /v1/trajectories/check (eliminated control points get an exact witness).",
    responses=ERRORS,
)
async def feasible_set_points(
    id: Annotated[str, Path(min_length=1, max_length=128, description="Id from POST /v1/trajectories/feasible-set.")],
    body: PointsRequest,
    compute: ComputeDep,
    settings: SettingsDep,
) -> Response:
    stored = await compute.require(id, "feasible_set", "feasible-set result")
    result = json.loads(stored.result_json)
    if not isinstance(result.get("qe"), dict):
        raise ServiceError(422, "not_exact", "this feasible set is certified boxes, not an exact set: points come "
                           "from exact results", {"id": id})
    payload = {"result": result["qe"], "count": body.count, "strategy": body.strategy, "seed": body.seed,
               "problem": _problem_of(result)}
    budget = time_budget(body.time_budget, settings)
    payload["time_budget"] = budget
    text = await compute.run_task("points", payload, budget)
    return Response(content=json.dumps({"id": id, **json.loads(text)}), media_type="application/json")


async def _check_by_reference(compute: Computations, settings: Settings, ref: CheckByReference) -> str:
    stored = await compute.require(ref.feasible_set, "feasible_set", "feasible-set result")
    result = json.loads(stored.result_json)
    request = json.loads(stored.request_canonical)["request"]
    kept = list((result.get("qe") or {}).get("free_variables") or result.get("free_variables") or [])
    missing, extra = sorted(set(kept) - set(ref.point)), sorted(set(ref.point) - set(kept))
    if missing or extra:
        raise ServiceError(422, "bad_points", f"the point must give exactly the kept control points {kept}",
                           {"missing": missing, "unexpected": extra, "free_variables": kept})
    budget = time_budget(ref.options.time_budget, settings)
    payload = {"request": request, "problem": _problem_of(result), "sample_count": ref.sample_count,
               "point": {k: fraction_text(v) for k, v in ref.point.items()}, "time_budget": budget}
    return await compute.run_task("check_point", payload, budget)


@router.post(
    "/check",
    response_model=CheckResponse,
    operation_id="trajectory_check",
    summary="Exact check of numeric control points against the constraints",
    description="For every constrained signal: its exact range on [0, T] (from the roots of the "
    "curve's derivative), whether each bound holds everywhere, where it first fails, and samples.",
    responses=ERRORS,
)
async def check(
    body: Annotated[CheckRequest | CheckByReference, Body(openapi_examples={
        "vehicle": {"summary": "The reference chapter's simulated choice V = (0, 2, 2.3, 1.3, 1)",
                    "value": ex.CHECK_REQUEST},
        "reference": {"summary": "A point of a stored feasible set (its problem is not sent again)",
                      "value": {"feasible_set": ex.FEASIBLE_SET_RESPONSE["id"],
                                "point": {"V_1": "1/2", "V_2": "1"}}}})],
    exact: ExactJson,
    compute: ComputeDep,
    settings: SettingsDep,
) -> Response:
    if isinstance(body, CheckByReference):
        return json_text(await _check_by_reference(compute, settings, body))
    payload = _builder_input(exact)
    text = await compute.run_task("check", payload, time_budget(body.options.time_budget, settings))
    return json_text(text)

