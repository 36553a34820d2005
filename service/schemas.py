"""Request and response bodies of the HTTP API (kept separate from the engine's own types)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StringConstraints,
    WrapValidator,
    create_model,
    field_validator,
)

from cad.options import option_fields
from models.request import CheckTrajectoryRequest, FlatOutputSpec, ProblemRequest, SampleCount, Value
from service import examples as ex
from service.exact import ExactNumber, NumberText

Name = Annotated[str, StringConstraints(pattern=r"^[A-Za-z_][A-Za-z0-9_]*$", max_length=64)]
NumberOrText = Annotated[NumberText, Field(examples=["1/3", 0.5, "Umax"])]


def _examples(*items: dict[str, Any]) -> ConfigDict:
    return ConfigDict(json_schema_extra={"examples": list(items)})


def _unique(names: list[str] | None) -> list[str] | None:
    if names is not None and len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"repeated names: {', '.join(dup)}")
    return names


# ---------------------------------------------------------------------------- errors
class ErrorBody(BaseModel):
    """An error: a stable code for programs, a message for people, and where the problem is."""

    model_config = _examples(ex.ERROR_RESPONSE["error"])
    code: str = Field(description="Stable machine-readable error code, e.g. formula_syntax, budget_exceeded.")
    message: str = Field(description="Explanation for people (its wording may change: match on code).")
    detail: dict[str, Any] = Field(default_factory=dict,
                                   description="Where the problem is: position/expected for a parse error, "
                                   "limit/max/value for a limit, field for model input, errors for validation.")


class ErrorResponse(BaseModel):
    """The body of every error response, 4xx and 5xx alike (never a stack trace or an HTML page)."""

    model_config = _examples(ex.ERROR_RESPONSE)
    error: ErrorBody = Field(description="The error.")


# ---------------------------------------------------------------------------- QE
# What the service changes in the engine's options (cad.qe.QeOptions): a budget is never unlimited here
# (absent, it is the settings' cap), so its description says so, and it gets a sanity bound. The caps
# themselves are applied in one place, service.problems.time_budget() and cell_budget().
SERVICE_OPTION_LIMITS: dict[str, dict[str, Any]] = {
    "time_budget": {"le": 86_400, "note": "At most FLATCAD_TIME_BUDGET, which is also the default."},
    "cell_budget": {"le": 10**9, "note": "At most FLATCAD_CELL_BUDGET, which is also the default."},
}
_ENGINE_OPTIONS = option_fields()


def engine_option(name: str) -> tuple[Any, Any]:
    """(type, Field) of a request field for the engine option ``name``, from its declaration in QeOptions."""
    spec, kind = _ENGINE_OPTIONS[name]
    service = SERVICE_OPTION_LIMITS.get(name, {})
    bounds = {k: v for k, v in {**spec.metadata, **service}.items() if k in ("gt", "ge", "le")}
    doc = " ".join([spec.metadata["doc"], *([service["note"]] if "note" in service else [])])
    return kind, Field(spec.default, description=doc, **bounds)


def options_model(name: str, options: list[str]) -> Any:
    """A request model whose fields are the engine options named (typed Any: mypy cannot see dynamic fields)."""
    fields: dict[str, Any] = {option: engine_option(option) for option in options}
    return create_model(name, __config__=ConfigDict(extra="forbid"), **fields)


class QeOptionsIn(options_model("QeOptionsFields", list(_ENGINE_OPTIONS))):  # type: ignore[misc]
    """Budgets and answer options of an exact computation (the budgets do not change the result's id)."""

    model_config = ConfigDict(extra="forbid",
                              json_schema_extra={"examples": [{"time_budget": 60, "cell_budget": 200000}]})


class QeRequest(BaseModel):
    """A formula whose quantifiers to eliminate, and the order of its free variables."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True,
                              json_schema_extra={"examples": [ex.QE_REQUEST, ex.QUADRATIC_REQUEST]})
    formula: str = Field(min_length=1, description="Formula in the project's language (see README).")
    variables: list[Name] | None = Field(None, description="Free variables in CAD order (optional).")
    parameters: list[Name] | None = Field(None, description="Parameters, ordered first (optional; "
                                         "option parameter_position says when they go last instead).")
    options: QeOptionsIn = Field(default_factory=QeOptionsIn, description="Budgets and answer options.")
    async_: bool = Field(False, alias="async", description="Answer 202 with a job URL instead of waiting.")

    _check_variables = field_validator("variables", "parameters")(_unique)


class Root(BaseModel):
    """An indexed real root: the index-th distinct real root, in the condition's variable, of poly once the
    earlier variables are replaced by their values (exact: poly and index describe it)."""

    model_config = ConfigDict(extra="allow",
                              json_schema_extra={"examples": [{"poly": "b^2 - 4*c", "index": 1, "approx": 0.25}]})
    poly: str = Field(description="Polynomial in this variable and the earlier free variables.")
    index: int = Field(description="1-based index of the distinct real root, ascending.")
    approx: float | None = Field(None, description="A float approximation of this root at the cell's sample point, "
                                 "given beside the exact value (poly, index) for reading and plotting; null beyond "
                                 "the float range. Nothing is decided from it.")


class BoundRoot(Root):
    """One root of a max / min bound, with its own closedness."""

    closed: bool = Field(False, description="Whether the bound itself belongs to the cell.")


class LowerMax(BaseModel):
    """A lower bound that is the largest of several roots (cells of polyhedra, one root per facet)."""

    model_config = ConfigDict(extra="allow")
    max: list[BoundRoot] = Field(description="The variable is above every one of these roots.")
    approx: float | None = Field(None, description="The largest root at the cell's sample (approximation).")


class UpperMin(BaseModel):
    """An upper bound that is the smallest of several roots (cells of polyhedra, one root per facet)."""

    model_config = ConfigDict(extra="allow")
    min: list[BoundRoot] = Field(description="The variable is below every one of these roots.")
    approx: float | None = Field(None, description="The smallest root at the cell's sample (approximation).")


class Condition(BaseModel):
    """Either an interval between two bounds (a missing bound is unbounded) or one root.

    A bound is one root, or for cells read off a polyhedron the max (lower) or min (upper) of
    several roots, each with its own ``closed`` flag; ``lower_closed`` / ``upper_closed`` are then null.
    """

    model_config = ConfigDict(extra="allow", json_schema_extra={"examples": [
        {"var": "c", "lower": {"poly": "b^2 - 4*c", "index": 1, "approx": 0.25}, "upper": None,
         "lower_closed": False, "upper_closed": False},
        {"var": "b", "equals": {"poly": "b", "index": 1, "approx": 0.0}}]})
    var: str = Field(description="The variable this condition bounds (conditions follow the CAD order).")
    lower: Root | LowerMax | None = Field(None, description="Lower bound; null: unbounded below (or an equals "
                                          "condition).")
    upper: Root | UpperMin | None = Field(None, description="Upper bound; null: unbounded above (or an equals "
                                          "condition).")
    lower_closed: bool | None = Field(None, description="Whether the variable may equal its lower bound (null with "
                                      "a max bound, whose roots carry their own closed flags).")
    upper_closed: bool | None = Field(None, description="Whether the variable may equal its upper bound (null with "
                                      "a min bound).")
    equals: Root | None = Field(None, description="A section: the variable equals this root (then lower and upper "
                                "are absent).")


class SampleCoordinate(BaseModel):
    """One coordinate of a cell's sample point."""

    model_config = ConfigDict(extra="allow",
                              json_schema_extra={"examples": [{"var": "b", "exact": "0", "approx": 0.0}]})
    var: str = Field(description="The variable.")
    exact: str | None = Field(None, description="Exact value: a rational, or an algebraic number description.")
    approx: float | None = Field(None, description="A float approximation of the exact value (null beyond the float "
                                 "range or when no exact value is known).")


class Cell(BaseModel):
    """A cylindrical cell of the true set: one condition per free variable, in CAD order."""

    model_config = ConfigDict(extra="allow", json_schema_extra={"examples": [ex.QE_RESPONSE["cells"][0]]})
    dimension: int = Field(description="Dimension of the cell (the number of its conditions that are not equals).")
    conditions: list[Condition] = Field(description="One condition per free variable, in CAD order; a bound may "
                                        "depend on the earlier variables.")
    sample: list[SampleCoordinate] = Field(default_factory=list, description="A point of the cell, exact "
                                           "(samples may lie close to the cell's boundary).")


class QeResponse(BaseModel):
    """The exact set of the free variables where the formula holds: cells, and an equivalent formula."""

    model_config = ConfigDict(extra="allow", json_schema_extra={"examples": [ex.QE_RESPONSE]})
    id: str = Field(description="Id of the stored result (sha256 of the canonical request).")
    free_variables: list[str] = Field(description="Free variables in CAD order (parameters "
                                   "first, or last when stats.parameters_last names them).")
    parameters: list[str] | None = Field(None, description="The leading free variables that are parameters "
                                         "(POST /v1/qe/{id}/instantiate fixes them); [] when the order put them "
                                         "last (stats.parameters_last; instantiate decomposes such an instance "
                                         "anew).")
    truth: bool | None = Field(None, description="Truth value of a closed formula, else null.")
    empty: bool | None = Field(None, description="Whether the set is empty (then cells is [] and formula is false).")
    cells: list[Cell] = Field(description="Disjoint cylindrical cells covering exactly the true set.")
    formula: str | None = Field(None, description="Equivalent quantifier-free formula, in the input language.")
    formula_status: str = Field(description="exact, or unavailable: <reason> (then formula is null and the cells "
                                "stay exact).")
    cached: bool = Field(description="Whether the answer came from the cache instead of a computation.")
    stats: dict[str, Any] = Field(default_factory=dict, description="Variable order, heuristic, phase times in "
                                  "seconds, factor and cell counts.")
    input_formula: str | None = Field(None, description="The request's formula in canonical form (the cache key's "
                                      "text).")


class ContainsRequest(BaseModel):
    """Points to test for exact membership in a stored set."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [ex.CONTAINS_REQUEST]})
    points: list[dict[Name, ExactNumber]] = Field(
        min_length=1,
        description="Points as {variable: value}. JSON numbers are read as the exact decimal written "
        "(0.1 is 1/10, not the nearest float); strings may hold fractions such as \"1/3\".")


class ContainsResponse(BaseModel):
    """Exact membership of each point, in request order."""

    model_config = _examples(ex.CONTAINS_RESPONSE)
    id: str = Field(description="Id of the QE result tested.")
    contains: list[bool] = Field(description="Whether each point lies in the set, in the order of the request.")


class InstantiateRequest(BaseModel):
    """Exact values for some parameters of a stored result."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [ex.INSTANTIATE_REQUEST]})
    values: dict[Name, ExactNumber] = Field(description="Exact values of some parameters.")


class PointsRequest(options_model("PointsRequestFields", ["time_budget"])):  # type: ignore[misc]
    """Which points worth flying to return from a stored set (the time budget bounds the exact witnesses of
    eliminated control points)."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [{"count": 3, "strategy": "center"}]})
    count: int = Field(1, ge=1, le=100, description="How many points (at most one per cell for center and "
                       "chebyshev).")
    strategy: Literal["center", "chebyshev", "random"] = Field(
        "center", description="center: middle of each cell level by level; chebyshev: centre of the largest "
        "inscribed ball of a polyhedral set (center otherwise); random: uniform in the cells (seeded).")
    seed: int = Field(0, ge=0, le=2**31, description="Seed of the random strategy.")


class FlyingPoint(BaseModel):
    """One rational point of the set, verified exactly, with a certified margin."""

    model_config = ConfigDict(extra="allow")
    point: dict[str, str] = Field(description="Exact rational coordinates of the free variables.")
    approx: dict[str, float] = Field(description="Float approximations of the coordinates.")
    cell: int = Field(description="Index of the cell the point lies in.")
    margin: str | None = Field(None, description="Half-width r of a box [x - r, x + r] certified inside the set "
                               "(exact Bernstein enclosure); null on a lower-dimensional set.")
    margin_approx: float | None = Field(None, description="A float approximation of margin.")
    control_points: dict[str, list[str] | list[list[str]]] | None = Field(
        None, description="Feasible-set points: exact control points of every flat output (one list per segment "
        "for a piecewise output), ready for "
        "/v1/trajectories/check (eliminated ones from an exact witness).")


class PointsResponse(BaseModel):
    """Points of a stored set, each verified exactly."""

    model_config = ConfigDict(extra="allow")
    id: str = Field(description="Id of the stored set.")
    strategy: str = Field(description="The strategy used.")
    points: list[FlyingPoint] = Field(description="The points (fewer than count when the set has fewer cells).")


# ---------------------------------------------------------------------------- jobs
class JobAccepted(BaseModel):
    """An asynchronous computation accepted (status 202)."""

    model_config = _examples(ex.JOB_ACCEPTED)
    job_id: str = Field(description="Id of the job.")
    status: str = Field(description="queued (or already running or done).")
    url: str = Field(description="Poll this URL (GET /v1/jobs/{job_id}).")


class JobProgress(BaseModel):
    """How far a job has got; other keys (such as factors) may appear."""

    model_config = ConfigDict(extra="allow", json_schema_extra={"examples": [ex.JOB_STATUS["progress"]]})
    level: int | None = Field(None, description="Projection or lifting level reached.")
    cells: int | None = Field(None, description="Cells lifted so far.")
    elapsed: float | None = Field(None, description="Seconds since the job started.")


class JobStatus(BaseModel):
    """State of an asynchronous computation."""

    model_config = _examples(ex.JOB_STATUS)
    job_id: str = Field(description="Id of the job.")
    kind: str = Field(description="qe, feasible_set or approximate.")
    status: Literal["queued", "running", "done", "failed"] = Field(description="Where the job is.")
    phase: str | None = Field(None, description="projection, lifting, formula, building or done.")
    progress: JobProgress = Field(description="Level, cells and elapsed seconds so far.")
    result_id: str | None = Field(None, description="Id of the result, once status is done.")
    result_url: str | None = Field(None, description="Where the result is, once status is done.")
    error: ErrorBody | None = Field(None, description="Why the job failed (status failed): the error envelope's body.")
    created: float | None = Field(None, description="When the job was created, in seconds since the Unix epoch.")


# ---------------------------------------------------------------------------- models
class ModelParameter(BaseModel):
    """A physical parameter of a model."""

    model_config = ConfigDict(extra="allow", json_schema_extra={"examples": [ex.MODEL_INFO["parameters"][0]]})
    name: str = Field(description="Name, usable in signals, bounds and the request's parameters.")
    unit: str | None = Field(None, description="SI unit, e.g. kg, m, kg*m^2 (empty: dimensionless).")
    default: Any = Field(None, description="Default value as exact number text (null: it must be given).")


class ModelInfo(BaseModel):
    """A differentially flat model: flat outputs, parameters, and signals as expressions in the flat outputs."""

    model_config = ConfigDict(extra="allow", json_schema_extra={"examples": [ex.MODEL_INFO]})
    name: str = Field(description="Name to give as a request's model.")
    description: str | None = Field(None, description="The dynamics in words and equations.")
    flat_outputs: list[str] = Field(default_factory=list, description="Flat outputs: each is a Bézier curve of the "
                                    "request, its control points named <output>_<j>.")
    parameters: list[ModelParameter] = Field(default_factory=list, description="Physical parameters with units "
                                             "and defaults.")
    signals: dict[str, str] = Field(default_factory=dict, description="States and inputs as expressions in the "
                                    "flat outputs, their derivatives d(y, k), the parameters and other signals.")


class ModelList(BaseModel):
    """The built-in models."""

    model_config = _examples({"models": [ex.MODEL_INFO]})
    models: list[ModelInfo] = Field(description="Every built-in model.")


class CustomModelParameter(BaseModel):
    """A parameter of a custom model."""

    model_config = ConfigDict(extra="forbid")
    name: Name = Field(description="Identifier, distinct from the model's other names, not of the form "
                       "<output>_<j>, not d or t or a keyword.")
    unit: str = Field("", description="Unit, for people (e.g. kg).")
    default: NumberOrText | None = Field(None, description="Default value, an exact number (\"0.53\" is "
                                              "53/100); null: the request must give it.")


class CustomModel(BaseModel):
    """A custom flat-system model, in the shape GET /v1/models returns (checked by models.registry.validate_model).

    Signal expressions are in the formula language over the flat outputs, their time derivatives d(y, k)
    (d(e, k) also differentiates any expression), the parameters and the other signals; division by
    expressions is allowed (the builder then adds the denominator's positivity).
    """

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [
        {"name": "damped_cart", "flat_outputs": ["x"],
         "parameters": [{"name": "m", "unit": "kg", "default": "2"}, {"name": "c", "unit": "N*s/m", "default": "1"}],
         "signals": {"v": "d(x, 1)", "F": "m*d(x, 2) + c*v"}}]})
    name: str = Field("custom", description="Name, for people.")
    description: str = Field("", description="Description, for people.")
    flat_outputs: list[Name] = Field(min_length=1, description="Names of the flat outputs (distinct identifiers).")
    parameters: list[CustomModelParameter] = Field(default_factory=list, description="Physical parameters.")
    signals: dict[Name, str] = Field(default_factory=dict, description="{name: expression} of states and inputs.")


def _as_given(value: Any, handler: Any) -> Any:
    return handler(value)


# A custom model is validated by the builder (errors invalid_model_input with the field); the schema shows its shape.
CustomModelObject = Annotated[dict[str, Any], WrapValidator(_as_given, json_schema_input_type=CustomModel)]


# ---------------------------------------------------------------------------- trajectories
class BoxLimitsIn(BaseModel):
    """When the subdivision of certified boxes stops."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [ex.APPROXIMATE_REQUEST["limits"]]})
    max_depth: int | None = Field(None, ge=0, le=1000, description="Subdivision depth; capped by FLATCAD_MAX_DEPTH.")
    max_boxes: int | None = Field(None, ge=1, le=10**9, description="Boxes examined; capped by FLATCAD_MAX_BOXES.")
    max_output: int | None = Field(None, ge=1, le=10**9, description="Boxes written out (inner and undecided); "
                                   "capped by FLATCAD_MAX_BOXES.")
    tolerance: ExactNumber | None = Field(None, description="Stop when the undecided volume is below this.")


class TimeOptions(options_model("TimeOptionsFields", ["time_budget"])):  # type: ignore[misc]
    """The time budget of a computation."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [{"time_budget": 30}]})


class TrajectoryBase(BaseModel):
    """What a trajectory body over HTTP adds to the shared shape (models.request): the custom model documented,
    an explicit horizon and flat outputs."""

    model: str | CustomModelObject = Field(description="A built-in model name (GET /v1/models) or a custom model "
                                           "object (see CustomModel).")
    horizon: Value = Field(description="Final time T in seconds, or the name of a symbolic parameter "
                           "(listed in symbolic_parameters) to ask for the feasible horizons: minimum time.")
    flat_outputs: dict[str, FlatOutputSpec | None] = Field(description="The curve of every flat output of the "
                                                           "model, by name.")


class FeasibleSetRequest(TrajectoryBase, ProblemRequest):
    """A trajectory problem whose feasible control points to describe, exactly or by certified boxes."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True, json_schema_extra={"examples": [
        ex.TRAJECTORY_REQUEST,
        {**ex.TRAJECTORY_REQUEST, "method": "boxes", "box": {"V_1": [-0.5, 2.5], "V_2": [-1.5, 2]},
         "limits": {"max_depth": 6}}]})
    method: Literal["auto", "cad", "boxes"] = Field(
        "auto", description="\"auto\": the exact set when it is found within half the time budget, else "
        "certified boxes in the rest (\"exact\": false, with the reason the exact route stopped); "
        "\"cad\": exact only; \"boxes\": certified box approximation only.")
    box: dict[Name, Annotated[list[ExactNumber], Field(min_length=2, max_length=2)]] | None = Field(
        None, description="For boxes (method boxes, or auto's fallback): bounds [lo, hi] of every control point "
        "(also from flat_outputs bounds; where none is given, auto takes the box the relations imply: the linear ones' "
        "tightest, narrowed by all of them).")
    limits: BoxLimitsIn | None = Field(None, description="Limits of the certified boxes.")
    options: QeOptionsIn = Field(default_factory=QeOptionsIn, description="Budgets and answer options of the exact "
                                 "route.")
    async_: bool = Field(False, alias="async", description="Answer 202 with a job URL instead of waiting.")


class CheckByReference(BaseModel):
    """Check a point of a stored feasible set: its trajectory problem is not sent again."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [
        {"feasible_set": "5b391cb9a66f8ad557ca72ffd26ca0699c7d9a11e2eceecfc98b4a4e198b1972",
         "point": {"V_1": "1/2", "V_2": "1"}}]})
    feasible_set: str = Field(min_length=1, max_length=128, description="Id of a feasible-set result.")
    point: dict[Name, ExactNumber] = Field(description="Values of the kept control points (eliminated ones "
                                           "get an exact witness).")
    sample_count: SampleCount | None = Field(None, description="Points of the sampled signals.")
    options: TimeOptions = Field(default_factory=TimeOptions, description="Time budget.")


class CheckRequest(TrajectoryBase, CheckTrajectoryRequest):
    """A trajectory problem with numeric control points to check exactly."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True, json_schema_extra={"examples": [ex.CHECK_REQUEST]})
    options: TimeOptions = Field(default_factory=TimeOptions, description="Time budget.")


class FeasibleSetResponse(BaseModel):
    """The control-point system of a trajectory problem and its solution set."""

    model_config = ConfigDict(extra="allow", json_schema_extra={"examples": [ex.FEASIBLE_SET_RESPONSE]})
    id: str = Field(description="Id of the stored feasible set.")
    cached: bool = Field(description="Whether the answer came from the cache instead of a computation.")
    method: str = Field(description="The method asked for: auto, cad or boxes.")
    control_points: dict[str, Any] = Field(default_factory=dict, description="Control points of every flat output: "
                                           "exact values or names <output>_<j> of free ones.")
    signals: dict[str, Any] = Field(default_factory=dict, description="Bernstein coefficients of every constrained "
                                    "signal, polynomials in the free control points.")
    system: list[str] = Field(default_factory=list, description="The relations on the control points, one per "
                              "coefficient and bound.")
    formula: str | None = Field(None, description="The system as one formula (control points not kept are "
                                "existentially quantified).")
    exact: bool | None = Field(None, description="Whether the answer is the exact set (qe) or certified boxes.")
    exact_stopped: str | None = Field(None, description="Method auto: why the exact route stopped.")
    horizon: dict[str, Any] | None = Field(None, description="Symbolic horizon: {symbol, feasible, infimum (exact), "
                                           "approx, attained}, the minimum time.")
    qe: QeResponse | None = Field(None, description="The exact set (method cad, or auto when exact is true), a QE "
                                  "result with its own id.")
    full_dimensional: QeResponse | None = Field(
        None, description="Method auto when the exact route stopped and the system has only exists and strict "
        "relations: its exact full-dimensional cells by open coverings (a QE result with its own id; the "
        "lower-dimensional cells are not decided, and there is no formula).")
    boxes: ApproximateResponse | None = Field(None, description="Certified boxes (method boxes, or auto's fallback "
                                              "when exact is false and there are no full-dimensional cells).")


class ConstraintCheck(BaseModel):
    """The exact check of one constraint."""

    model_config = ConfigDict(extra="allow", json_schema_extra={"examples": [ex.CHECK_RESPONSE["constraints"][0]]})
    signal: str = Field(description="The constrained signal, as written in the request.")
    satisfied: bool = Field(description="Whether the bounds hold at every t in [0, T].")
    min: Any = Field(None, description="Exact minimum on [0, T] and its earliest time (algebraic numbers with floats).")
    max: Any = Field(None, description="Exact maximum on [0, T] and its earliest time.")
    first_violation: Any = Field(None, description="Earliest time a bound fails: {bound, t, attained}; null if none.")
    envelope: dict[str, Any] | None = Field(
        None, description="Nairn-Peters-Lutterkort envelope of a polynomial signal: exact vertices at the Greville "
        "abscissae (lower, upper), clipped by the min-max box; null for rational signals.")


class CheckResponse(BaseModel):
    """The exact check of a trajectory against its constraints and boundary conditions."""

    model_config = ConfigDict(extra="allow", json_schema_extra={"examples": [ex.CHECK_RESPONSE]})
    satisfied: bool = Field(description="Whether every constraint and every condition holds.")
    constraints: list[ConstraintCheck] = Field(description="One check per constraint, in request order.")
    samples: dict[str, Any] = Field(default_factory=dict, description="Floats for plotting: t (seconds) and every "
                                    "flat output and signal at those times (null at a pole).")


# ---------------------------------------------------------------------------- boxes
class ApproximateRequest(BaseModel):
    """A formula and a box: certified inner and undecided boxes of its set within the box."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True,
                              json_schema_extra={"examples": [ex.APPROXIMATE_REQUEST]})
    formula: str = Field(min_length=1, description="Formula in the project's language; bound variables need a box too.")
    box: dict[Name, Annotated[list[ExactNumber], Field(min_length=2, max_length=2)]] = Field(
        description="Bounding box {variable: [lo, hi]}, exact (JSON numbers are read as written).")
    limits: BoxLimitsIn = Field(default_factory=BoxLimitsIn, description="When the subdivision stops.")
    options: TimeOptions = Field(default_factory=TimeOptions, description="Time budget.")
    cuts: bool = Field(True, description="Cut the undecided boxes: affine halfspaces proven inside (with a "
                       "witness under an existential block) and bounding the set; false halves the output's cost.")
    order: Literal["mixed", "breadth", "gap"] = Field(
        "mixed", description="Which box is refined next: mixed (breadth first alternated with a dive into "
        "likely feasible boxes), breadth, or gap (the largest gap between the cuts' inner and outer volume).")
    async_: bool = Field(False, alias="async", description="Answer 202 with a job URL instead of waiting.")


class ApproximateResponse(BaseModel):
    """Certified boxes: inner ones lie in the set, inner and undecided together cover it (within the box)."""

    model_config = ConfigDict(extra="allow", json_schema_extra={"examples": [ex.APPROXIMATE_RESPONSE]})
    id: str = Field(description="Id of the stored approximation.")
    cached: bool = Field(description="Whether the answer came from the cache instead of a computation.")
    inner: list[dict[str, Any]] = Field(description="Disjoint boxes in which every point is feasible.")
    undecided: list[dict[str, Any]] = Field(description="Boxes not decided; inner + undecided covers the set.")
    volume: dict[str, Any] = Field(description="Exact volumes (inner, undecided, outer, box, ratio) as fraction text, "
                                   "with floats under approx; under cut, the bounds with the cuts: inner <= the "
                                   "set's volume in the box <= outer, their ratio, and the number of cut boxes.")
    cuts: list[dict[str, Any]] = Field(default_factory=list, description="Affine cuts of undecided boxes: "
                                       "{undecided: index of the box, inner: halfspaces whose part of the box lies "
                                       "in the set (or null), outer: halfspaces every point of the set in the box "
                                       "satisfies, and under an existential block witness: {bound variable: exact} "
                                       "at which the matrix holds on the inner part}; a halfspace is {coefficients: "
                                       "{variable: integer}, constant, relation: '>' or '>='}.")
    witnesses: list[dict[str, Any]] = Field(default_factory=list, description="Inner boxes of an existential "
                                            "projection: {inner: index of the box, box: {bound variable: [lo, hi]} "
                                            "(exact), every: true when every point of that box completes every "
                                            "point of the inner box, false when some point does (an equation's "
                                            "sign certificate)}.")
    depth: int | None = Field(None, description="Subdivision depth reached.")
    boxes_examined: int | None = Field(None, description="Boxes examined.")
    variables: list[str] = Field(default_factory=list, description="The free variables, the boxes' coordinates.")
    quantified: list[str] = Field(default_factory=list, description="The quantified variables (bounded by the box).")
    stats: dict[str, Any] = Field(default_factory=dict, description="Seconds and counts of the subdivision.")


FeasibleSetResponse.model_rebuild()


# ---------------------------------------------------------------------------- health
class Health(BaseModel):
    """Liveness of the service: its version, worker pool and result store."""

    model_config = _examples({"status": "ok", "version": "0.1.0",
                              "workers": {"size": 2, "alive": 2, "busy": 0, "tasks_started": 3, "replaced": 0},
                              "store": {"path": "flatcad-cache.sqlite3", "results": 3}})
    status: Literal["ok", "degraded"] = Field(
        description="ok, or degraded (still answering) when workers are missing or the store failed or is "
        "read-only; reasons says why.")
    reasons: list[str] = Field(default_factory=list, description="Why the status is degraded (empty when ok).")
    version: str = Field(description="Version of flatcad.")
    workers: dict[str, Any] = Field(description="Worker processes: size, alive, busy, tasks_started, replaced.")
    store: dict[str, Any] = Field(description="Result store: the file name and the number of stored results.")
