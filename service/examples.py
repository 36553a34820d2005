"""Worked examples shown in /docs and /openapi.json (request bodies and real responses).

The vehicle problem is the reference chapter's degree-3 longitudinal vehicle (V(0) = 0,
V(1) = 1, rM = rCa = 1, 0 < u < 10) from the shared benchmark set.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

VEHICLE_FORMULA = (
    "0 < 3*a1 < 10 and 0 < a1 + a2 < 10 and 0 < 3*a1^2/5 - 2*a1/5 + 7*a2/5 + 1/5 < 10 and "
    "0 < 9*a1*a2/10 - 6*a1/5 + 6*a2/5 + 3/5 < 10 and 0 < -a1 + 3*a2^2/5 + 2*a2/5 + 6/5 < 10 and "
    "0 < 2 - a1 < 10 and 0 < 4 - 3*a2 < 10"
)

QE_REQUEST: dict[str, Any] = {
    "formula": VEHICLE_FORMULA,
    "variables": ["a1", "a2"],
    "options": {"time_budget": 60, "cell_budget": 200000},
}

QUADRATIC_REQUEST: dict[str, Any] = {"formula": "forall x: x^2 + b*x + c > 0", "variables": ["b", "c"]}

CONTAINS_REQUEST: dict[str, Any] = {"points": [{"a1": "1/3", "a2": 0.5}, {"a1": 2.5, "a2": 0}]}

INSTANTIATE_REQUEST: dict[str, Any] = {"values": {"b": "1/2"}}

TRAJECTORY_REQUEST: dict[str, Any] = {
    "model": "vehicle_longitudinal",
    "parameters": {"M": "1", "r": "1", "Ca": "1"},
    "horizon": "1",
    "flat_outputs": {"V": {"degree": 3, "initial": ["0"], "final": ["1"]}},
    "constraints": [{"signal": "u", "lower": "0", "upper": "10", "strict": True}],
    "keep": ["V_1", "V_2"],
    "variables": ["V_1", "V_2"],
}

CHECK_REQUEST: dict[str, Any] = {
    "model": "vehicle_longitudinal",
    "parameters": {"M": "1", "r": "1", "Ca": "1"},
    "horizon": "1",
    "flat_outputs": {"V": {"degree": 4, "initial": ["0"], "final": ["1"]}},
    "constraints": [{"signal": "u", "lower": "0", "upper": "10", "strict": True}],
    "control_points": {"V": ["0", "2", "2.3", "1.3", "1"]},
}

APPROXIMATE_REQUEST: dict[str, Any] = {
    "formula": VEHICLE_FORMULA,
    "box": {"a1": [-0.5, 2.5], "a2": [-1.5, 2.0]},
    "limits": {"max_depth": 8, "max_boxes": 20000, "tolerance": "0"},
}

# Responses of the service to the requests above: real output, written by docs/make_examples.py
# into example_responses.json (tests/service/test_service_examples.py recomputes them, so they
# cannot drift); long lists are shortened here for the docs (first cell, first 3 samples).
_RESPONSES: dict[str, Any] = json.loads((Path(__file__).with_name("example_responses.json")).read_text())


def _shortened(d: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(d)
    qe_part: dict[str, Any] = out["qe"] if isinstance(out.get("qe"), dict) else out
    if isinstance(qe_part.get("cells"), list):
        qe_part["cells"] = qe_part["cells"][:1]
    if isinstance(out.get("samples"), dict):
        out["samples"] = {k: v[:3] for k, v in out["samples"].items()}
    for key in ("inner", "undecided", "cuts"):
        if isinstance(out.get(key), list):
            out[key] = out[key][:2]
    return out


QE_RESPONSE: dict[str, Any] = _shortened(_RESPONSES["qe"])
CONTAINS_RESPONSE: dict[str, Any] = _RESPONSES["contains"]
CHECK_RESPONSE: dict[str, Any] = _shortened(_RESPONSES["check"])
APPROXIMATE_RESPONSE: dict[str, Any] = _shortened(_RESPONSES["approximate"])
FEASIBLE_SET_RESPONSE: dict[str, Any] = _shortened(_RESPONSES["feasible_set"])

JOB_ACCEPTED: dict[str, Any] = {
    "job_id": "85a4960c5b4b44a6abfcb63e798c3145",
    "status": "queued",
    "url": "/v1/jobs/85a4960c5b4b44a6abfcb63e798c3145",
}

JOB_STATUS: dict[str, Any] = {
    "job_id": "85a4960c5b4b44a6abfcb63e798c3145",
    "kind": "qe",
    "status": "running",
    "phase": "lifting",
    "progress": {"level": 1, "cells": 584, "elapsed": 8.795, "factors": 16},
    "result_id": None,
    "result_url": None,
    "error": None,
    "created": 1797126961.090621,
}

JOB_DONE: dict[str, Any] = {
    "job_id": "85a4960c5b4b44a6abfcb63e798c3145",
    "kind": "qe",
    "status": "done",
    "phase": "done",
    "progress": {"level": 3, "cells": 162, "elapsed": 0.024, "factors": 1},
    "result_id": "6628c8128310cfb6faa3d70274f122c65cb290fad82b838e27045d4b1d0df783",
    "result_url": "/v1/qe/6628c8128310cfb6faa3d70274f122c65cb290fad82b838e27045d4b1d0df783",
    "error": None,
    "created": 1797126961.090621,
}

MODEL_INFO: dict[str, Any] = {
    "name": "vehicle_longitudinal",
    "description": "Longitudinal vehicle dynamics M V' = u/r - Ca V^2 with the speed V as flat output; "
    "open-loop torque u = r (M V' + Ca V^2). Academic values M = r = Ca = 1 as in the reference "
    "chapter.",
    "flat_outputs": ["V"],
    "parameters": [
        {"name": "M", "unit": "kg", "default": "1"},
        {"name": "r", "unit": "m", "default": "1"},
        {"name": "Ca", "unit": "kg/m", "default": "1"},
    ],
    "signals": {"u": "r*(M*d(V, 1) + Ca*V^2)"},
}


ERROR_RESPONSE: dict[str, Any] = {
    "error": {
        "code": "formula_syntax",
        "message": "unexpected end of input at position 10; expected a number, a variable or '('",
        "detail": {"position": 10, "expected": "a number, a variable or '('", "text": "0 < 3*a1 <"},
    }
}


def _error(code: str, message: str, detail: dict[str, Any], summary: str) -> dict[str, Any]:
    return {"summary": summary, "value": {"error": {"code": code, "message": message, "detail": detail}}}


# Error bodies per HTTP status, shown under each operation's responses (real messages of the service).
ERROR_EXAMPLES: dict[int, dict[str, dict[str, Any]]] = {
    404: {
        "not_found": _error("not_found", "no qe result with id '0000'", {"id": "0000", "resource": "qe result"},
                            "Unknown result or job id"),
        "unknown_model": _error(
            "unknown_model", "unknown model 'boat'; built-in models are vehicle_longitudinal, double_integrator, "
            "chain_of_integrators, quadrotor_simplified (model)", {"field": "model"}, "Unknown model name"),
    },
    413: {
        "request_too_large": _error(
            "request_too_large", "request body of 1100032 bytes exceeds the limit of 1000000 bytes",
            {"limit": "max_request_bytes", "max": 1000000, "value": 1100032}, "Body over FLATCAD_MAX_REQUEST_BYTES"),
    },
    422: {
        "validation_error": _error(
            "validation_error", "body.variabls: Extra inputs are not permitted",
            {"errors": [{"loc": ["body", "variabls"], "msg": "Extra inputs are not permitted",
                         "type": "extra_forbidden"}]}, "The body does not match the schema (a misspelt key)"),
        "formula_syntax": _error(**ERROR_RESPONSE["error"], summary="A formula that does not parse"),
        "number_too_large": _error(
            "number_too_large", "number '1e999999999' at position 4 has a decimal exponent of 999999999; the limit "
            "is 1000 (max_decimal_exponent)", {"limit": "max_decimal_exponent", "max": 1000, "value": 999999999,
                                               "position": 4, "text": "1e999999999"}, "A size limit"),
        "budget_exceeded": _error("budget_exceeded", "cell_budget of 3 cells exceeded",
                                  {"limit": "cell_budget", "value": 3}, "A time or cell budget ran out"),
        "invalid_model_input": _error(
            "invalid_model_input", "signal 'u': unexpected end of input at position 6; expected ')' closing the "
            "argument list (near 'd(y, 2') (model.signals.u)", {"field": "model.signals.u"},
            "A custom model or trajectory field the builder rejects"),
    },
    500: {
        "internal_error": _error(
            "internal_error", "internal error 3f2a9c4e8b7d4f0a9e1c2b3d4e5f6a7b: a fault of the service, not of the "
            "request (KeyError); the server log has the details under this id",
            {"error_id": "3f2a9c4e8b7d4f0a9e1c2b3d4e5f6a7b"}, "A fault of the service (logged under error_id)"),
    },
    503: {
        "storage_unavailable": _error(
            "storage_unavailable", "the result store failed: OperationalError: database or disk is full",
            {"exception": "OperationalError"}, "The SQLite store failed"),
        "worker_unavailable": _error("worker_unavailable", "a computation worker failed to start",
                                     {"start_timeout": 60.0}, "No worker could take the computation"),
        "unavailable": _error("unavailable", "the service is shutting down", {}, "The service is stopping"),
    },
}
