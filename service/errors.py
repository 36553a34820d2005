"""Errors of the service and their JSON envelope ``{"error": {"code", "message", "detail"}}``.

:func:`describe` maps any exception to (status, code, message, detail) without touching
the web framework, so worker processes use it too and send plain dicts back (engine
exceptions with extra constructor arguments do not survive pickling).

Client errors are 4xx: the request's problems are raised as dedicated types (ServiceError, the
errors of cad, bezier and models, pydantic's validation errors). Storage faults and overload are
503. Anything else, a plain ValueError included, is a fault of ours: 500 ``internal_error`` with
an ``error_id`` in the detail, and the traceback in the server log under that id (never in the
response).
"""

from __future__ import annotations

import asyncio
import logging
import sqlite3
import traceback
import uuid
from typing import Any

from fastapi import FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import ValidationError
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from bezier.errors import BezierError
from cad.errors import (
    BudgetExceededError,
    CadError,
    CannotDecideError,
    FormulaSyntaxError,
    InvalidInputError,
    NotSupportedError,
    ParseLimitError,
)

log = logging.getLogger("flatcad.service")

# Input the server cannot process: a malformed or too large request, or one beyond a limit.
UNPROCESSABLE = 422

# Error code of each parse limit (the limit's name is in the detail).
LIMIT_CODES = {
    "max_number_digits": "number_too_large",
    "max_decimal_exponent": "number_too_large",
    "max_number_bits": "number_too_large",
    "max_nesting_depth": "nesting_too_deep",
    "max_term_products": "expansion_too_large",
}


class ServiceError(Exception):
    """An error already classified for the client; ``traceback`` (server log only) for our own faults."""

    def __init__(self, status: int, code: str, message: str, detail: dict[str, Any] | None = None,
                 traceback: str | None = None, headers: dict[str, str] | None = None):
        super().__init__(message)
        self.status = status
        self.code = code
        self.message = message
        self.detail = detail or {}
        self.traceback = traceback
        self.headers = headers  # of the HTTP response (Retry-After of overloaded)

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status, "code": self.code, "message": self.message, "detail": self.detail,
                "traceback": self.traceback}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ServiceError:
        return cls(int(d["status"]), str(d["code"]), str(d["message"]), dict(d.get("detail") or {}),
                   d.get("traceback"))


def internal_error(exc: BaseException) -> ServiceError:
    """A 500 for a fault of ours, under a fresh error id; the traceback is kept for the server log."""
    error_id = uuid.uuid4().hex
    return ServiceError(500, "internal_error",
                        f"internal error {error_id}: a fault of the service, not of the request "
                        f"({type(exc).__name__}); the server log has the details under this id",
                        {"error_id": error_id},
                        "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)))


def log_fault(err: ServiceError, where: str = "") -> None:
    """Log a fault with its traceback, once (the client only gets the error id)."""
    if err.traceback is None:
        return
    at = f" in {where}" if where else ""
    if err.code == "internal_error":
        log.error("internal error %s%s\n%s", err.detail.get("error_id"), at, err.traceback)
    else:
        log.warning("%s%s: %s\n%s", err.code, at, err.message, err.traceback)
    err.traceback = None


def not_found(what: str, id: str) -> ServiceError:
    return ServiceError(404, "not_found", f"no {what} with id {id!r}", {"id": id, "resource": what})


def limit_error(code: str, limit: str, maximum: float, value: float | None, message: str) -> ServiceError:
    return ServiceError(UNPROCESSABLE, code, message, {"limit": limit, "max": maximum, "value": value})


def _short(value: Any) -> Any:
    if isinstance(value, (int, float, bool)) or value is None:
        return value
    text = str(value)
    return text if len(text) <= 500 else text[:500] + "..."


def describe(exc: BaseException, field: str | None = None, log_faults: bool = True) -> ServiceError:
    """Classify an exception raised while serving a request; faults are logged unless ``log_faults`` is False.

    Worker processes pass ``log_faults=False``: the traceback travels with the error, and the
    server logs it under the error id.
    """
    err = _classify(exc, field)
    if log_faults:
        log_fault(err)
    return err


def _classify(exc: BaseException, field: str | None) -> ServiceError:
    if isinstance(exc, ServiceError):
        return exc
    if isinstance(exc, asyncio.CancelledError):
        return ServiceError(503, "cancelled", "the computation was cancelled (the service is stopping)")
    detail: dict[str, Any] = {"field": field} if field else {}
    if isinstance(exc, ParseLimitError):
        detail.update({"limit": exc.limit, "max": exc.maximum, "value": exc.value, "position": exc.position,
                       "text": exc.text})
        return ServiceError(UNPROCESSABLE, LIMIT_CODES.get(exc.limit, "limit_exceeded"), exc.reason, detail)
    if isinstance(exc, FormulaSyntaxError):
        detail.update({"position": exc.position, "expected": exc.expected, "text": exc.text})
        return ServiceError(UNPROCESSABLE, "formula_syntax", f"{exc.reason} at position {exc.position}"
                            + (f"; expected {exc.expected}" if exc.expected else ""), detail)
    if isinstance(exc, BudgetExceededError):
        detail.update({"limit": exc.limit, "value": exc.value})
        return ServiceError(UNPROCESSABLE, "budget_exceeded", str(exc), detail)
    if isinstance(exc, InvalidInputError):
        detail["value"] = _short(exc.value)
        return ServiceError(UNPROCESSABLE, "invalid_input", str(exc), detail)
    if isinstance(exc, NotSupportedError):
        detail["value"] = _short(exc.value)
        return ServiceError(UNPROCESSABLE, "not_supported", str(exc), detail)
    if isinstance(exc, CannotDecideError):
        return ServiceError(UNPROCESSABLE, "cannot_decide", str(exc), detail)
    if isinstance(exc, CadError):
        return ServiceError(UNPROCESSABLE, "cad_error", str(exc), detail)
    model_error = _model_error(exc)
    if model_error is not None:
        return model_error
    if isinstance(exc, ValidationError):
        return validation_error(_pydantic_errors(exc.errors()))
    if isinstance(exc, BezierError):
        detail["value"] = _short(exc.value)
        return ServiceError(UNPROCESSABLE, "invalid_input", str(exc), detail)
    # A plain ValueError (or TypeError, KeyError...) is not classified: the request's problems raise the
    # dedicated types above, so one that reaches here is a bug, a 500 below.
    if isinstance(exc, (RecursionError, MemoryError)):
        return ServiceError(UNPROCESSABLE, "too_complex",
                            f"the problem is too large to process ({type(exc).__name__})", detail)
    if isinstance(exc, sqlite3.Error):
        # the store is a dependency that can fail (disk full, a damaged file): not the request's fault
        return ServiceError(503, "storage_unavailable", f"the result store failed: {type(exc).__name__}: "
                            f"{_short(exc)}", {"exception": type(exc).__name__},
                            "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)))
    return internal_error(exc)


def _model_error(exc: BaseException) -> ServiceError | None:
    try:
        from models.errors import ModelError
    except ImportError:
        return None
    if not isinstance(exc, ModelError):
        return None
    detail: dict[str, Any] = {}
    field = getattr(exc, "field", None)
    if field is not None:
        detail["field"] = _short(field)
    if type(exc).__name__ == "UnknownModelError":
        return ServiceError(404, "unknown_model", str(exc), detail)
    return ServiceError(UNPROCESSABLE, "invalid_model_input", str(exc), detail)


def envelope(err: ServiceError) -> dict[str, Any]:
    return {"error": {"code": err.code, "message": err.message, "detail": jsonable_encoder(err.detail)}}


def error_response(err: ServiceError) -> JSONResponse:
    return JSONResponse(envelope(err), status_code=err.status, headers=err.headers)


_HTTP_CODES = {400: "bad_request", 404: "not_found", 405: "method_not_allowed", 406: "not_acceptable",
               413: "request_too_large", 415: "unsupported_media_type"}


def _pydantic_errors(errors: Any) -> list[dict[str, Any]]:
    out = []
    for e in errors:
        item: dict[str, Any] = {"loc": [str(p) if not isinstance(p, int) else p for p in e.get("loc", ())],
                                "msg": str(e.get("msg", "")), "type": str(e.get("type", ""))}
        ctx = e.get("ctx") or {}
        if item["type"] == "json_invalid" and ctx.get("error"):
            item["msg"] = f"{item['msg']}: {ctx['error']}"  # what is wrong with the JSON, not only that it is
        if item["type"] in LIMIT_CODES:
            item.update({k: ctx.get(k) for k in ("limit", "max", "value")})
        out.append(item)
    return out


def validation_error(errors: list[dict[str, Any]]) -> ServiceError:
    """The envelope of schema errors; a parse limit met while validating keeps its own code."""
    first: dict[str, Any] = errors[0] if errors else {"loc": [], "msg": "invalid request", "type": ""}
    where = ".".join(str(p) for p in first["loc"])
    message = f"{where}: {first['msg']}" if where else str(first["msg"])
    code = LIMIT_CODES.get(str(first.get("type")))
    if code is not None:
        return ServiceError(UNPROCESSABLE, code, message,
                            {"limit": first["limit"], "max": first["max"], "value": first["value"],
                             "loc": first["loc"], "errors": errors})
    return ServiceError(UNPROCESSABLE, "validation_error", message, {"errors": errors})


def install_handlers(app: FastAPI) -> None:
    @app.exception_handler(ServiceError)
    async def _service_error(request: Request, exc: ServiceError) -> JSONResponse:
        return error_response(exc)

    @app.exception_handler(RequestValidationError)
    async def _request_validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        return error_response(validation_error(_pydantic_errors(exc.errors())))

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        if exc.status_code == 400:
            # FastAPI's "error parsing the body" (undecodable bytes): the same class of problem as
            # malformed JSON, which arrives as a validation error, so answer it the same way
            return error_response(ServiceError(UNPROCESSABLE, "validation_error", f"body: {exc.detail}",
                                               {"errors": [{"loc": ["body"], "msg": str(exc.detail),
                                                            "type": "body_invalid"}]}))
        code = _HTTP_CODES.get(exc.status_code, "http_error")
        message = str(exc.detail) if isinstance(exc.detail, str) else code.replace("_", " ")
        if exc.status_code == 404 and message == "Not Found":
            message = f"no route {request.url.path}"
        resp = error_response(ServiceError(exc.status_code, code, message, {}))
        if exc.headers:
            resp.headers.update(exc.headers)
        return resp

    @app.exception_handler(CadError)
    async def _cad_error(request: Request, exc: CadError) -> JSONResponse:
        return error_response(describe(exc))


class CatchAllMiddleware:
    """Last line of defence: any exception that escaped the handlers becomes a JSON envelope.

    A plain ASGI middleware rather than an ``Exception`` handler, because Starlette's
    ServerErrorMiddleware re-raises after calling such a handler.
    """

    def __init__(self, app: ASGIApp):
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = False

        async def _send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, receive, _send)
        except Exception as exc:  # noqa: BLE001 - this is the catch-all by design
            err = _classify(exc, None)
            log_fault(err, f"{scope.get('method')} {scope.get('path')}")
            if started:
                log.error("error after the response started on %s %s: %s", scope.get("method"),
                          scope.get("path"), err.message)
                return
            await error_response(err)(scope, receive, send)


class BodySizeLimitMiddleware:
    """Reject bodies over ``max_bytes`` with 413 before any route parses them."""

    def __init__(self, app: ASGIApp, max_bytes: int):
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        for name, value in scope.get("headers", []):
            if name == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    declared = 0
                if declared > self.max_bytes:
                    await self._reject(scope, receive, send, declared)
                    return
        # A chunked body has no length up front: buffer it (it is small by definition of the
        # limit) and replay it to the application.
        chunks: list[bytes] = []
        size = 0
        more = True
        while more:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.max_bytes:
                await self._reject(scope, receive, send, size)
                return
            chunks.append(chunk)
            more = message.get("more_body", False)
        body = b"".join(chunks)
        replayed = False

        async def _receive() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, _receive, send)

    async def _reject(self, scope: Scope, receive: Receive, send: Send, size: int) -> None:
        err = ServiceError(413, "request_too_large",
                           f"request body of {size} bytes exceeds the limit of {self.max_bytes} bytes",
                           {"limit": "max_request_bytes", "max": self.max_bytes, "value": size})
        await error_response(err)(scope, receive, send)
