"""Dependencies of the routes, as ``Annotated`` aliases.

They are ``async def`` on purpose: FastAPI runs a plain ``def`` dependency in its thread pool, and a
hop to a thread and back (with the GIL handed over twice) for reading an attribute cost more than
the rest of a cached GET (see benchmarks/results_service.md).
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import Depends, Request
from fastapi.exceptions import RequestValidationError

from service.compute import Computations
from service.exact import ExactRequest
from service.settings import Settings
from service.store import SqliteStore


async def _settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


async def _compute(request: Request) -> Computations:
    compute: Computations = request.state.compute
    return compute


async def _store(request: Request) -> SqliteStore:
    store: SqliteStore = request.state.compute.store
    return store


async def _exact_json(request: Request) -> Any:
    """The request body with its JSON numbers as written (see service.exact), as FastAPI validated it."""
    if not isinstance(request, ExactRequest):
        # a router without route_class=ExactRoute: its body was read with floats, a fault of ours
        raise RuntimeError(f"{request.url.path} is not served by an ExactRoute")
    try:
        return await request.json()
    except ValueError as err:
        # FastAPI parses only JSON bodies itself: an empty or non-JSON body is read first here
        raise RequestValidationError([{"type": "json_invalid", "loc": ("body",),
                                       "msg": f"JSON decode error: {err}", "input": None}]) from None


SettingsDep = Annotated[Settings, Depends(_settings)]
ComputeDep = Annotated[Computations, Depends(_compute)]
StoreDep = Annotated[SqliteStore, Depends(_store)]
ExactJson = Annotated[Any, Depends(_exact_json)]
